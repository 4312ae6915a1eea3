"""The second corrector: a search over the whole motion (``CorrectionConfig.method`` "optimize").

The correction is one offset curve per chosen joint (``sim.correct.curves``: cubic-spline knots
and a constant lean, over the gait cycle or over time), added at the motion's via points and
clipped to the joints' ranges. CMA-ES (pycma) searches the curves' parameters; each generation is
one batch of runs (``sim.correct.runners``: local threads, or Ray), ranked by a cost that orders
runs as the judge ``better`` does (``sim.correct.cost``).

1. regular run (the run the correction must beat; it streams to the monitor: the live ghost);
   a clean regular run (no fall, no episode, nothing on an edge) needs nothing.
2. warm start (``warm_start``): the thesis loop on the same settings; if its actual run costs less
   than the regular one and does not fall, the offsets are added to its corrected motion from
   then on (its actual run is that motion's run), and if that run is clean it is the result; if
   it costs less but falls, it is only the candidate to beat;
3. probe: per joint a constant lean of +-0.005, 0.02 and 0.08 rad, one batch: each joint's
   initial step is the largest lean that keeps the regular run's tier (no new fall, no new tilt
   over the limit), half of it; a joint that changes nothing the judge counts is of no use;
4. search: CMA-ES from the best point seen (zero, the warm start or a probe), per-parameter
   steps from the probe (or ``step``). After ``patience`` generations in which only the tie
   terms (the offsets' size) improved, or when CMA-ES itself stops (a collapsed search): stop if
   the best run is clean; else restart from the best point, first with joints added from
   ``sim.suggest``'s ranking (their left/right twins too) when ``add_joints`` allows, then with a
   doubled population. The budget (runs, everything included) ends it in any case;
5. actual run: the best candidate's motion, written as a Figure 4.1 file and read back, played
   once more (with the monitor): it equals the candidate's run, and corrected.xml replays it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim.correct.cost import CostModel, clean, score_of
from sim.correct.curves import OffsetCurves, choose_form
from sim.correct.runners import BatchRunner, LocalRunner
from sim.counterbalance.config import CorrectionConfig
from sim.counterbalance.loop import TILT_SLACK_DEG
from sim.counterbalance.observer import Corrections
from sim.counterbalance.shaping import as_played, motion_trajectory, to_motion
from sim.interpolate import Trajectory
from sim.motion import Motion
from sim.robot import Robot
from sim.robots import robot_spec
from sim.runner import RunConfig, RunResult, Summary, run

PROBE_LEANS = (0.005, 0.02, 0.08, 0.25)
"""The probe's constant leans [rad], each tried + and -."""
CANDIDATE_LEANS = (0.02, 0.08, 0.25)
"""The leans tried on joints the search may add [rad] (a joint worth adding moves the robot)."""
CANDIDATE_GROUPS = 5
"""How many of ``sim.suggest``'s best-ranked joints (each with its twin) are probed as candidates
(fewer, but at least one, if the budget has no room for them)."""
DEFAULT_STEP = 0.01
"""[rad] the initial step of a joint the budget left no room to probe."""
BOUND = 0.6
"""Every curve parameter stays within +-BOUND [rad] (the joints' ranges clip the sum anyway)."""
MAX_POPULATION = 256
PERTURBATIONS = ((("wind", 0, -0.3),), (("wind", 1, 0.3),), (("slope", 0, 0.005),), (("wind", 1, -0.3),))
"""The perturbed environments of ``perturb`` (in order): +0.3 N head wind, 0.3 N side wind, a
0.005 rad steeper slope, 0.3 N side wind the other way, each on top of the run's own."""

ProgressFn = Callable[..., None]


@dataclass
class Generation:
    """One population: its best and median cost, its best run's summary, and where the search was."""

    index: int
    runs: int  # runs made so far, everything included
    best_cost: float
    median_cost: float
    best: Summary
    sigma: float  # CMA-ES's overall step (the per-parameter steps are multiples of it)
    restart: int
    joints: tuple[str, ...]
    population: int
    best_so_far: float
    best_tier: str  # "kept", "over tilt" or "fell" (sim.correct.cost)

    def to_dict(self) -> dict:
        return dict(self.best.to_dict(), generation=self.index, runs=self.runs, best_cost=self.best_cost,
                    median_cost=self.median_cost, best_tier=self.best_tier, sigma=self.sigma,
                    restart=self.restart, joints=list(self.joints), population=self.population,
                    best_so_far=self.best_so_far)


@dataclass
class OptimizeResult:
    """What the search produced, in the thesis loop's shape (``CounterbalanceResult``):
    ``actual`` is the run of ``corrected``; ``generations`` stand where the loop's iterations do.

    Attributes:
        joints: The joints corrected (the settings' and any added).
        added: The joints the search added (``add_joints``), in the order added.
        offsets: (m, k) the offsets corrected.xml holds at ``trajectory.times`` [rad].
        params: The best curves' parameters (per joint: knots, then the lean) [rad].
        cost: The best cost (``sim.correct.cost``).
        runs: Runs made, everything included.
        stop: Why the search ended.
        form: The curves' form (``CurveForm.describe``).
        steps: Joint -> its initial step [rad].
        warm: The thesis loop's warm start: its actual summary, iterations, cost and whether the
            offsets were added to its motion, or None.
        probe: Joint -> whether a probe lean changed what the judge counts.
    """

    joints: tuple[str, ...]
    regular: RunResult
    actual: RunResult
    trajectory: Trajectory
    corrected: Motion
    corrections: Corrections
    settings: CorrectionConfig = field(repr=False)
    generations: list[Generation] = field(default_factory=list)
    added: tuple[str, ...] = ()
    offsets: np.ndarray | None = None
    params: np.ndarray | None = None
    cost: float = math.nan
    regular_cost: float = math.nan
    runs: int = 0
    stop: str = ""
    form: str = ""
    steps: dict = field(default_factory=dict)
    warm: dict | None = None
    probe: dict = field(default_factory=dict)
    wall_s: float = 0.0
    method = "optimize"

    @property
    def iterations(self) -> list:
        """No compensation iterations (the thesis loop's): the generations are this method's."""
        return []

    @property
    def held(self) -> np.ndarray:
        """(k,) the mean offset corrected.xml holds on each joint [rad]."""
        return self.offsets.mean(axis=0) if self.offsets is not None and len(self.offsets) else np.zeros(len(self.joints))

    @property
    def summary(self) -> Summary:
        return self.actual.summary

    @property
    def trace(self):
        return self.actual.trace

    def to_dict(self) -> dict:
        off = self.offsets if self.offsets is not None else np.zeros((0, len(self.joints)))
        k = self.params.reshape(len(self.joints), -1) if self.params is not None else np.zeros((len(self.joints), 1))
        return {
            "method": "optimize",
            "joints": list(self.joints),
            "added_joints": list(self.added),
            "regular": self.regular.summary.to_dict(),
            "iterations": [],
            "generations": [g.to_dict() for g in self.generations],
            "actual": self.actual.summary.to_dict(),
            "held_offset_rad": {n: float(v) for n, v in zip(self.joints, self.held)},
            "lean_rad": {n: float(v) for n, v in zip(self.joints, k[:, -1])},
            "offset_range_rad": {n: [float(off[:, i].min()), float(off[:, i].max())] if len(off) else [0.0, 0.0]
                                 for i, n in enumerate(self.joints)},
            "cost": self.cost,
            "regular_cost": self.regular_cost,
            "runs": self.runs,
            "stop": self.stop,
            "curve": self.form,
            "initial_steps_rad": dict(self.steps),
            "probe_effective": dict(self.probe),
            "warm_start": self.warm,
            "search_wall_s": round(self.wall_s, 3),
        }


def twin(name: str, robot: str) -> str | None:
    """The other side's joint of a left/right joint (None for a joint of the body's middle)."""
    for a, b in (("left_", "right_"), ("right_", "left_")):
        if name.startswith(a) and b + name[len(a):] in robot_spec(robot).index:
            return b + name[len(a):]
    return None


def ranked_joints(motion: Motion, config: RunConfig, settings: CorrectionConfig, have) -> tuple[str, ...]:
    """Every joint not in ``have``, best first, by ``sim.suggest``'s score of it alone on the
    regular run (its flagged steps' ZMP corrections; none if the run has no flagged step)."""
    from sim import suggest as sg

    need = sg.demand(motion, config, settings)
    ranked = sg.rank(need, sg.candidate_sets(sg.default_candidates(motion.robot), 1, motion.robot),
                     settings.max_step, "both")
    return tuple(r.joints[0] for r in ranked if r.joints[0] not in have)


def candidate_groups(ranked, robot: str, have, count: int) -> list[tuple[str, ...]]:
    """The first ``count`` groups of ``ranked`` joints: each with its twin (unless it has one
    in ``have``), in rank order, none twice."""
    out: list[tuple[str, ...]] = []
    seen = set(have)
    for name in ranked:
        if name in seen:
            continue
        other = twin(name, robot)
        group: tuple[str, ...] = (name, other) if other and other not in seen else (name,)
        out.append(group)
        seen.update(group)
        if len(out) >= count:
            break
    return out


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


class _Search:
    """The state of one optimisation: evaluates candidates, counts runs, keeps the best."""

    def __init__(self, motion: Motion, config: RunConfig, settings: CorrectionConfig, runs: BatchRunner) -> None:
        self.motion, self.config, self.settings, self.runner = motion, config, settings, runs
        self.configs = perturbed(config, settings.perturb)
        self.traj, self.spans = motion_trajectory(motion, settings.interp)
        self.original = self.traj
        self.used = 0
        self.cost: CostModel | None = None
        self.best: _Best | None = None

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
                self.best = _Best(cost, np.array(xs[i], dtype=float), curves, m, summary)
        return out


@dataclass
class _Best:
    """The best candidate so far: its cost, parameters, curves, motion and summary."""

    cost: float
    x: np.ndarray
    curves: OffsetCurves
    motion: Motion
    summary: Summary


def optimize(motion: Motion, config: RunConfig | None = None, settings: CorrectionConfig | None = None, *,
             runs: BatchRunner | None = None, progress: ProgressFn | None = None, monitor=None,
             journal: Callable[[dict], None] | None = None) -> OptimizeResult:
    """Correct ``motion`` by the search of the module docstring.

    Args:
        motion: The motion (MG).
        config: Its environment and run settings.
        settings: The correction settings (``method`` is not looked at: this is "optimize").
        runs: Where the populations run (default: this machine's threads).
        progress: ``progress(fraction, iteration=generation, fzmp_count=best episodes)`` after
            every batch; fraction = runs made / budget.
        monitor: Watches the regular and the actual run (``sim.runner.Monitor``).
        journal: Called with each generation's ``Generation.to_dict()`` as it ends.
    """
    import cma

    settings = settings or CorrectionConfig()
    config = config or RunConfig(interp=settings.interp)
    if config.interp != settings.interp:
        raise ValueError(f"the run's interpolation {config.interp!r} is not the settings' {settings.interp!r}")
    progress = progress or (lambda *a, **k: None)
    runs = runs or LocalRunner()
    started = time.perf_counter()
    robot = Robot.load(config.slope, motion.robot)
    dt = float(robot.model.opt.timestep)
    search = _Search(motion, config, settings, runs)
    budget = settings.budget
    generations: list[Generation] = []
    found: dict[str, Any] = dict(warm=None, steps={}, probe={}, added=())

    def tell() -> None:
        assert search.best is not None  # the regular run's, from before the first batch
        progress(min(1.0, search.used / budget), iteration=len(generations),
                 fzmp_count=search.best.summary.fzmp_episodes)

    progress(0.0, iteration=0, fzmp_count=0)
    regular = run(motion, config, robot=robot, monitor=monitor)
    search.used += 1
    reg = regular.summary
    tilt_limit = math.inf if reg.fell else reg.max_sole_tilt_deg + TILT_SLACK_DEG
    full_steps = int(round((search.traj.times[-1] + config.tail_s) / dt)) + 1
    search.cost = cost = CostModel(steps=full_steps, dt=dt, tilt_limit=tilt_limit, distance=reg.distance_m)
    regular_cost = cost(score_of(regular, dt))
    form = choose_form(settings.curve, search.spans, float(search.traj.times[-1]), config.environment.pushes)
    curves = OffsetCurves(search.traj, tuple(settings.joints), form, settings.knots, motion.robot)
    search.best = _Best(regular_cost, np.zeros(curves.size), curves, motion, reg)

    def finish(stop: str) -> OptimizeResult:
        best = search.best
        assert best is not None  # the regular run's at least
        x, cv, m = best.x, best.curves, best.motion
        if m is motion:  # nothing beat the regular run: no correction (the motion as its file plays)
            x = np.zeros(cv.size)
            m, _ = as_played(OffsetCurves(search.original, cv.joints, cv.form, cv.knots, motion.robot).trajectory(x),
                             motion_trajectory(motion, settings.interp)[1], motion)
        played, _ = motion_trajectory(m, settings.interp)
        actual = run(m, config, robot=robot, monitor=monitor)
        search.used += 1
        original = search.original  # the offsets against the motion given (a warm start's included)
        offsets = played.sample(original.times)[:, cv.columns] - original.values[:, cv.columns]
        progress(1.0, iteration=len(generations), fzmp_count=actual.summary.fzmp_episodes)
        return OptimizeResult(
            joints=cv.joints, regular=regular, actual=actual, trajectory=played, corrected=m,
            corrections=Corrections(cv.joints, original.times.copy(), offsets), settings=settings,
            generations=generations, added=found["added"], offsets=offsets, params=x, cost=float(best.cost),
            regular_cost=regular_cost, runs=search.used, stop=stop, form=cv.form.describe(),
            steps=found["steps"], warm=found["warm"], probe=found["probe"], wall_s=time.perf_counter() - started)

    if clean(reg):
        return finish("the regular run is clean: nothing to correct")

    # -- 2. warm start: the thesis loop's corrected motion. If it is better and does not fall, the
    #    offsets are added to it (its actual run is that motion's run); if it is better but falls,
    #    it is only a candidate to beat (a falling correction is no base: HOAP-2 exp3's held lean
    #    left the search 9 episodes, where the motion itself gave 0) ---------------------------
    if settings.warm_start:
        from sim.counterbalance import counterbalance

        thesis = counterbalance(motion, config, settings)
        search.used += 1 + len(thesis.iterations)
        thesis_cost = cost(score_of(thesis.actual, dt))
        used = thesis_cost < regular_cost and not thesis.actual.summary.fell
        found["warm"] = {"actual": thesis.actual.summary.to_dict(), "iterations": len(thesis.iterations),
                         "cost": thesis_cost, "used": used}
        if used:
            search.rebase(thesis.corrected)
            curves = OffsetCurves(search.traj, curves.joints, form, settings.knots, motion.robot)
        if thesis_cost < regular_cost:  # x = 0 of these curves: the search starts from their base
            search.best = _Best(thesis_cost, np.zeros(curves.size), curves, thesis.corrected, thesis.actual.summary)
        tell()
        if used and clean(thesis.actual.summary):  # only the offsets' size could improve: done
            return finish("clean: the thesis loop's correction (the warm start)")

    # -- 3. probe ----------------------------------------------------------------------------------
    def probe(cv: OffsetCurves, names, leans=PROBE_LEANS) -> dict[tuple[str, ...], float]:
        """Each of ``names``' initial step and usefulness from constant leans (docstring, 3.); a
        joint and its twin leant together, both the same way and opposite ways. Returns each
        group's best cost."""
        groups = probe_groups(names, motion.robot)
        runs_needed = sum(len(p) for _, p in groups) * len(leans) * 2 * len(search.configs)
        if settings.step > 0 or runs_needed > budget - search.used:  # asked for, or no room: no probe
            found["steps"].update({n: settings.step or DEFAULT_STEP for n in names})
            return {g: math.inf for g, _ in groups}
        xs, index = [], []
        for group, patterns in groups:
            cols = [cv.joints.index(n) * (cv.knots + 1) + cv.knots for n in group]
            for pattern in patterns:
                for s in leans:
                    for sign in (1.0, -1.0):
                        x = np.zeros(cv.size)
                        x[cols] = sign * s * np.asarray(pattern)
                        xs.append(x)
                        index.append((group, s))
        evaluated = search.evaluate(cv, xs)
        order = {"kept": 0, "over tilt": 1, "fell": 2}
        reg_counts, reg_tier = cost.counts(reg), cost.tier(regular_cost)
        best = {}
        for group, _ in groups:
            mine = [(s, c, summary) for (g, s), (c, summary) in zip(index, evaluated) if g == group]
            best[group] = min(c for _, c, _ in mine)
            useful = any(order[cost.tier(c)] < order[reg_tier] or cost.counts(summary) < reg_counts - _least(cost, reg_counts)
                         for _, c, summary in mine)
            if reg_tier == "fell":  # everything falls: the lean that did best sets the scale
                step = 0.5 * min(mine, key=lambda m: m[1])[0]
            else:
                keep = [s for s in leans if all(order[cost.tier(c)] <= order[reg_tier] for t, c, _ in mine if t == s)]
                step = 0.5 * (max(keep) if keep else leans[0] / 4)
            for name in group:
                found["probe"][name], found["steps"][name] = bool(useful), step
        tell()
        return best

    def add_joints(cv: OffsetCurves) -> OffsetCurves | None:
        """``cv`` with up to ``add_joints`` joints added: of sim.suggest's best-ranked joints (with
        their twins), the groups whose leans did best in a probe; None if none is left to add."""
        ranked = ranked_joints(motion, config, settings, cv.joints)
        search.used += 1  # sim.suggest plays the regular run
        per_group = 2 * 2 * len(CANDIDATE_LEANS) * len(search.configs)  # a pair: 2 patterns, +-
        room = (budget - search.used) // per_group if settings.step == 0 else CANDIDATE_GROUPS
        groups = candidate_groups(ranked, motion.robot, cv.joints, min(CANDIDATE_GROUPS, max(1, room)))
        if not groups:
            return None
        trial, _ = cv.extend(np.zeros(cv.size), cv.joints + tuple(n for g in groups for n in g))
        before = search.best
        best = probe(trial, [n for g in groups for n in g], CANDIDATE_LEANS)
        new: list[str] = []
        for group in sorted(best, key=best.__getitem__):
            if len(new) + len(group) <= settings.add_joints or not new:
                new.extend(group[:settings.add_joints - len(new)] if len(group) > settings.add_joints else group)
            if len(new) >= settings.add_joints:
                break
        for name in trial.joints:  # the probed joints not taken are not in the result
            if name not in new and name not in cv.joints:
                found["probe"].pop(name, None)
                found["steps"].pop(name, None)
        found["added"] = tuple(found["added"]) + tuple(new)
        wider, _ = cv.extend(np.zeros(cv.size), cv.joints + tuple(new))
        assert search.best is not None  # the regular run's at least
        if search.best.curves is trial:  # a probe is the best: on the joints kept, if it can be
            x = trial.carry(search.best.x, wider)
            search.best = before if x is None else _Best(search.best.cost, x, wider, search.best.motion,
                                                         search.best.summary)
        return wider

    probe(curves, curves.joints)
    # the given joints cannot do it: none of their leans improved what the judge counts (or, if
    # the regular run falls, kept it from falling)
    if settings.add_joints and found["probe"] and not any(found["probe"].values()):
        curves = add_joints(curves) or curves

    # -- 4. search, with restarts -----------------------------------------------------------------
    restart, popsize, stop = 0, settings.population, "budget"
    while True:
        best = search.best
        assert best is not None  # the regular run's at least
        x0 = best.curves.carry(best.x, curves) if best.curves.joints != curves.joints else best.x
        assert x0 is not None  # curves only widen: the best's joints are all among them
        lam = min(MAX_POPULATION, popsize or int(4 + 3 * math.log(curves.size)))
        stds = np.repeat([found["steps"][n] for n in curves.joints], curves.knots + 1)
        es = cma.CMAEvolutionStrategy(np.clip(x0, -BOUND, BOUND), 1.0, {
            "seed": settings.seed * 1000 + restart + 1, "popsize": lam, "CMA_stds": stds, "bounds": [-BOUND, BOUND],
            "verbose": -9, "tolfun": 0, "tolfunhist": 0, "tolflatfitness": 10 ** 9, "tolstagnation": 10 ** 9,
            "tolx": 1e-6, "maxiter": 10 ** 9})
        key_best, key_gen = cost.counts(search.best.summary), len(generations)
        why = None
        while (budget - search.used) // len(search.configs) >= lam:
            xs = es.ask()
            evaluated = search.evaluate(curves, xs)
            costs = [c for c, _ in evaluated]
            es.tell(xs, costs)
            i = int(np.argmin(costs))
            generations.append(Generation(
                index=len(generations) + 1, runs=search.used, best_cost=costs[i], median_cost=float(np.median(costs)),
                best=evaluated[i][1], sigma=float(es.sigma), restart=restart, joints=curves.joints, population=lam,
                best_so_far=search.best.cost, best_tier=cost.tier(costs[i])))
            if journal is not None:
                journal(generations[-1].to_dict())
            tell()
            key = cost.counts(search.best.summary)
            if key < key_best - _least(cost, key_best):
                key_best, key_gen = key, len(generations)
            if len(generations) - key_gen >= settings.patience:
                why = f"only the offset size improved for {settings.patience} generations"
                break
            if es.stop():
                why = "the search collapsed (" + ", ".join(sorted(es.stop())) + ")"
                break
        if why is None:
            stop = "budget"
            break
        if clean(search.best.summary) and cost.tier(search.best.cost) == "kept":
            stop = f"clean; {why}"
            break
        restart += 1  # not clean: restart from the best, with more joints first if there are any
        if settings.add_joints and not found["added"]:
            wider = add_joints(curves)
            if wider is not None:
                curves = wider
                continue
        popsize = 2 * lam
    return finish(stop)


def _least(model: CostModel, counts: float) -> float:
    """The least improvement of the counts' cost (``CostModel.counts``) that is progress: any in a
    tier that does not fall; among falls, falling 1% of the run later (or 1% of the run's steps
    / FALL_EVENT events fewer)."""
    return 0.0 if counts < model.fall else 0.01 * model.steps


def probe_groups(names, robot: str) -> list[tuple[tuple[str, ...], tuple[tuple[float, ...], ...]]]:
    """The probe's groups of ``names``: a joint alone (lean it + and -), or a joint with its twin
    (lean both the same way, and opposite ways)."""
    out: list[tuple[tuple[str, ...], tuple[tuple[float, ...], ...]]] = []
    seen: set[str] = set()
    for name in names:
        if name in seen:
            continue
        other = twin(name, robot)
        if other is not None and other in names and other not in seen:
            out.append(((name, other), ((1.0, 1.0), (1.0, -1.0))))
            seen.update((name, other))
        else:
            out.append(((name,), ((1.0,),)))
            seen.add(name)
    return out
