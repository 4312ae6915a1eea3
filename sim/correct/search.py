"""The state of one optimisation (``sim.correct.optimize``): the ``Evaluator`` that plays candidate
curves in the perturbed environments and keeps the best, and the ``SearchState`` the steps share
(the regular run, the cost model, the curves searched and what the warm start and the probes
found)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sim.correct.cost import CostModel
from sim.correct.curves import CurveForm, OffsetCurves
from sim.correct.result import Generation
from sim.correct.runners import BatchRunner
from sim.counterbalance.config import CorrectionConfig
from sim.counterbalance.shaping import motion_trajectory, to_motion
from sim.motion import Motion
from sim.robot import Robot
from sim.runner import Monitor, RunConfig, RunResult, Summary

PERTURBATIONS = ((("wind", 0, -0.3),), (("wind", 1, 0.3),), (("slope", 0, 0.005),), (("wind", 1, -0.3),))
"""The perturbed environments of ``perturb`` (in order): +0.3 N head wind, 0.3 N side wind, a
0.005 rad steeper slope, 0.3 N side wind the other way, each on top of the run's own."""

ProgressFn = Callable[..., None]


def perturbed(config: RunConfig, count: int) -> list[RunConfig]:
    """``config`` and ``count`` perturbed copies of it (``PERTURBATIONS``)."""
    out = [config]
    for changes in PERTURBATIONS[:count]:
        env = config.environment
        wind, slope = list(env.wind), env.slope
        for what, axis, value in changes:
            if what == "wind":
                wind[axis] += value
            else:
                slope += value
        out.append(RunConfig(environment=env.with_changes({"wind": tuple(wind), "slope": slope}),
                             interp=config.interp, settle_s=config.settle_s, tail_s=config.tail_s,
                             fall_height=config.fall_height, fall_tilt=config.fall_tilt, balance=config.balance))
    return out


class Evaluator:
    """The state of one optimisation: evaluates candidates, counts runs, keeps the best."""

    def __init__(self, motion: Motion, config: RunConfig, settings: CorrectionConfig, runs: BatchRunner) -> None:
        self.motion, self.config, self.settings, self.runner = motion, config, settings, runs
        self.configs = perturbed(config, settings.perturb)
        self.traj, self.spans = motion_trajectory(motion, settings.interp)
        self.original = self.traj
        self.used = 0
        self.cost: CostModel | None = None
        self.best: Best | None = None

    def rebase(self, motion: Motion) -> None:
        """Add the offsets to ``motion`` (the thesis loop's corrected motion) from now on."""
        self.motion = motion
        self.traj, self.spans = motion_trajectory(motion, self.settings.interp)

    def candidate(self, curves: OffsetCurves, x: np.ndarray) -> tuple[Motion, float, float]:
        """The motion of parameters ``x`` and the RMS of its applied and of its clipped-off offsets
        [rad]. The motion is its Figure 4.1 file's (``to_motion`` rounds the times as the file
        does, and the file writes every value exactly), so corrected.xml replays its run; made
        without writing and reading the file back (41 ms a candidate against 5 ms)."""
        applied = curves.applied(x)
        motion = to_motion(curves.trajectory(x), self.spans, self.motion)
        clipped = curves.requested(x) - applied
        return motion, float(np.sqrt(np.mean(applied ** 2))), float(np.sqrt(np.mean(clipped ** 2)))

    def evaluate(self, curves: OffsetCurves, xs: list[np.ndarray]) -> list[tuple[float, Summary]]:
        """Play the candidates (in every perturbed environment), one batch: (cost, summary) each,
        of the environment that costs most. Keeps the best."""
        made = [self.candidate(curves, x) for x in xs]
        items = [(m, c) for m, _, _ in made for c in self.configs]
        assert self.cost is not None  # set (optimize) before the first batch
        scores = self.runner.scores(items)
        self.used += len(items)
        out = []
        n = len(self.configs)
        for i, (m, applied, clipped) in enumerate(made):
            cost, summary = max(((self.cost(s, applied, clipped), s.summary) for s in scores[i * n:(i + 1) * n]),
                                key=lambda cs: cs[0])
            out.append((cost, summary))
            if self.best is None or cost < self.best.cost:
                self.best = Best(cost, np.array(xs[i], dtype=float), curves, m, summary)
        return out


@dataclass
class Best:
    """The best candidate so far: its cost, parameters, curves, motion and summary."""

    cost: float
    x: np.ndarray
    curves: OffsetCurves
    motion: Motion
    summary: Summary


@dataclass
class SearchState:
    """What the steps of one optimisation share (``sim.correct.optimize``'s docstring).

    Attributes:
        motion: The motion given (MG); ``evaluator.motion`` is the base the offsets are added to
            (a used warm start's corrected motion).
        robot, dt: The loaded robot and its time step [s].
        regular, regular_cost: The regular run and its cost.
        cost: The cost model (``sim.correct.cost``), of the regular run's length and tilt.
        form: The curves' form; curves: the curves searched now (they only widen).
        generations: The search's generations so far.
        warm, steps, probe, added: What the warm start found, each joint's initial step [rad],
            whether a probe lean changed what the judge counts, the joints added.
        point_steps: On the via form, each probed joint's initial step per via point [rad]
            (``steps`` holds the one of all its via points together).
        started: ``time.perf_counter()`` at the start [s].
    """

    motion: Motion
    config: RunConfig
    settings: CorrectionConfig
    evaluator: Evaluator
    robot: Robot
    dt: float
    regular: RunResult
    regular_cost: float
    cost: CostModel
    form: CurveForm
    curves: OffsetCurves
    progress: ProgressFn
    monitor: Monitor | None
    started: float
    generations: list[Generation] = field(default_factory=list)
    warm: dict | None = None
    steps: dict = field(default_factory=dict)
    point_steps: dict = field(default_factory=dict)
    probe: dict = field(default_factory=dict)
    added: tuple[str, ...] = ()

    @property
    def budget(self) -> int:
        """The most runs of the search, everything included."""
        return self.settings.budget

    def tell(self) -> None:
        """Report progress: runs made / budget, the generations, the best run's episodes."""
        assert self.evaluator.best is not None  # the regular run's, from before the first batch
        self.progress(min(1.0, self.evaluator.used / self.budget), iteration=len(self.generations),
                      fzmp_count=self.evaluator.best.summary.fzmp_episodes)

    def best_point(self, bound: float) -> np.ndarray:
        """(size,) the best point seen, carried onto the curves searched now and clipped to
        +-``bound`` [rad]: where a search starts."""
        best = self.evaluator.best
        assert best is not None  # the regular run's at least
        x = best.curves.carry(best.x, self.curves) if best.curves.joints != self.curves.joints else best.x
        assert x is not None  # curves only widen: the best's joints are all among them
        return np.clip(np.asarray(x, dtype=float), -bound, bound)

    def record(self, evaluated: list[tuple[float, Summary]], *, sigma: float, restart: int,
               journal: Callable[[dict], None] | None) -> None:
        """One generation's batch (``Evaluator.evaluate``'s (cost, summary) each) as a
        ``Generation``: kept, journalled and reported."""
        best = self.evaluator.best
        assert best is not None  # the evaluator keeps one
        costs = [c for c, _ in evaluated]
        i = int(np.argmin(costs))
        self.generations.append(Generation(
            index=len(self.generations) + 1, runs=self.evaluator.used, best_cost=costs[i],
            median_cost=float(np.median(costs)), best=evaluated[i][1], sigma=sigma, restart=restart,
            joints=self.curves.joints, population=len(evaluated), best_so_far=best.cost,
            best_tier=self.cost.tier(costs[i])))
        if journal is not None:
            journal(self.generations[-1].to_dict())
        self.tell()


class Stall:
    """The stop rule of ``patience``: generations since the counts of the best run last improved
    (by ``least_progress``), counted from the generation the rule starts at."""

    def __init__(self, st: SearchState) -> None:
        best = st.evaluator.best
        assert best is not None  # the regular run's at least
        self.key, self.at = st.cost.counts(best.summary), len(st.generations)

    def stalled(self, st: SearchState) -> bool:
        """After a generation: whether only the tie terms improved for ``patience`` of them."""
        best = st.evaluator.best
        assert best is not None  # the regular run's at least
        key = st.cost.counts(best.summary)
        if key < self.key - least_progress(st.cost, self.key):
            self.key, self.at = key, len(st.generations)
        return len(st.generations) - self.at >= st.settings.patience


def least_progress(model: CostModel, counts: float) -> float:
    """The least improvement of the counts' cost (``CostModel.counts``) that is progress: any in a
    tier that does not fall; among falls, falling 1% of the run later (or 1% of the run's steps
    / FALL_EVENT events fewer)."""
    return 0.0 if counts < model.fall else 0.01 * model.steps
