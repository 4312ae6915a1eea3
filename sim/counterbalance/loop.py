"""The loop of Figure 4.5: regular (= learning) run, compensation and Jacobian update
iterations, actual run.

1. regular run: MG as it is. It is also the learning run: the observer stores (q_a, J) every
   ``sample_dt`` (table modes, section 4.4.1) and the flagged steps; it commands nothing.
2. iterations, each a compensation run and a Jacobian update run:
   - compensation: at every flagged step, dp = the shortest vector from the FZMP to the polygon
     of the soles that should be flat, dq = alpha J# dp for the selected joints. Without
     ``live`` (the default) nothing is commanded, and the compensation run of MG is MG's run
     already made: its flagged steps are kept and their dq computed with this iteration's alpha
     and table, which is what playing it again would give on this deterministic physics;
   - the corrections, pooled, moved ``lead`` earlier and spread over ``width``, are merged into
     MG by Figure B.3's adjustment (``sim.counterbalance.shaping``): MG -> MG', written as a
     Figure 4.1 motion and read back, so what is played is what the file says;
   - Jacobian update run: play MG' and rebuild the table.
   The loop ends when an update run shows no FZMP or after ``iterations``. An iteration whose
   update run falls, or whose MG' commands more joints faster than their motors turn
   (``Summary.over_speed_joints``), is undone (back to the last MG that did not) and retried with
   half the alpha, which the thesis could not do (section 6.3).
3. actual run: the best MG'. Its update run played exactly the saved file on the same
   deterministic physics, so that run is the actual run.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sim.counterbalance.config import CorrectionConfig
from sim.counterbalance.jacobian_table import JacobianTable
from sim.counterbalance.judge import TILT_SLACK_DEG, better
from sim.counterbalance.observer import Corrections, Observer
from sim.counterbalance.player import Player
from sim.counterbalance.result import Candidate, CounterbalanceResult, Iteration, LearnResult
from sim.counterbalance.shaping import as_played, lean, merge, motion_trajectory, shape, single_support_legs
from sim.interpolate import Trajectory
from sim.motion import Motion
from sim.robots import robot_spec
from sim.runner import Monitor, RunConfig, RunResult, Summary, sample_targets

__all__ = ["TILT_SLACK_DEG", "Candidate", "CounterbalanceResult", "Iteration", "LearnResult", "better",
           "counterbalance", "learn", "sample_targets"]

ProgressFn = Callable[..., None]
"""``progress(fraction, iteration=i, fzmp_count=n)``: called before and after every run."""

Tried = tuple[np.ndarray, np.ndarray, Trajectory, Motion]
"""A motion an iteration plays: (lean asked for (k,) [rad], lean held (k,) [rad], trajectory,
motion)."""


def counterbalance(motion: Motion, config: RunConfig | None = None, settings: CorrectionConfig | None = None,
                   *, progress: ProgressFn | None = None, monitor: Monitor | None = None
                   ) -> CounterbalanceResult:
    """Figure 4.5 on ``motion``: regular, learning, iterations, actual.

    ``monitor`` (``sim.runner.Monitor``) watches every run the loop makes, in order; ``progress``
    is told the iteration before each run starts, so whatever labels the runs is right."""
    loop = _learning_run(motion, Player(config, settings, monitor, motion.robot), progress)
    for index in range(1, loop.settings.iterations + 1):
        if loop.cur.summary.fzmp_episodes == 0 and not loop.cur.summary.fell:
            break
        if not _iteration(loop, index):
            break  # nothing new to play: every motion this iteration would make was played already
    return _actual(loop)


@dataclass
class _Runs:
    """The loop's runs on its ``Player``, counted for ``progress`` (told before and after each)."""

    player: Player
    progress: ProgressFn
    planned: int
    done: int = 0

    def tell(self, iteration: int, episodes: int) -> None:
        self.progress(min(1.0, self.done / self.planned), iteration=iteration, fzmp_count=episodes)

    def play(self, trajectory: Trajectory, *, iteration: int, episodes: int, live: bool = False,
             alpha: float | None = None, table: JacobianTable | None = None) -> tuple[RunResult, Observer]:
        """One run (``Player.play``; learning in table modes unless live)."""
        self.tell(iteration, episodes)
        result, obs = self.player.play(trajectory, learn=self.player.settings.table and not live, live=live,
                                       alpha=alpha, table=table)
        self.done += 1
        self.tell(iteration, result.summary.fzmp_episodes)
        return result, obs

    def play_all(self, trajectories: list[Trajectory], *, iteration: int,
                 episodes: int) -> list[tuple[RunResult, Observer]]:
        """Runs side by side (``Player.play_all``)."""
        self.planned += len(trajectories) - 1
        self.tell(iteration, episodes)
        played = self.player.play_all(trajectories, learn=self.player.settings.table)
        self.done += len(trajectories)
        self.tell(iteration, min(r.summary.fzmp_episodes for r, _ in played))
        return played


@dataclass
class _Loop:
    """The loop's state: its runs, MG's spans, the regular run and its tilt bound, the table, the
    current motion (the last that did not fall) and the best, alpha, the iterations and the
    motions played so far (by digest)."""

    motion: Motion
    runs: _Runs
    spans: tuple
    regular: RunResult
    tilt_limit: float
    table: JacobianTable | None
    none: Corrections
    cur: Candidate
    best: Candidate
    alpha: float
    iterations: list[Iteration] = field(default_factory=list)
    seen: set[bytes] = field(default_factory=set)

    @property
    def settings(self) -> CorrectionConfig:
        return self.runs.player.settings

    @property
    def joints(self) -> tuple[str, ...]:
        return self.runs.player.setup.joints


def _learning_run(motion: Motion, player: Player, progress: ProgressFn | None) -> _Loop:
    """1.: the regular run of MG, which is also the learning run (the table, in table modes)."""
    settings, setup = player.settings, player.setup
    progress = progress or (lambda *a, **k: None)
    k = len(setup.joints)
    traj, spans = motion_trajectory(motion, settings.interp)
    runs = _Runs(player, progress, 1 + (2 if settings.live else 1) * settings.iterations)
    regular, watch = runs.play(traj, iteration=0, episodes=0)
    # a falling regular run's tilt is the fall's: it bounds nothing
    tilt_limit = math.inf if regular.summary.fell else regular.summary.max_sole_tilt_deg + TILT_SLACK_DEG
    table: JacobianTable | None = watch.new_table() if settings.table else None
    none = Corrections.none(setup.joints)
    cur = Candidate(traj, motion, regular, watch, none, np.zeros(k), np.zeros(k))
    return _Loop(motion, runs, spans, regular, tilt_limit, table, none, cur, cur, settings.alpha)


def _iteration(loop: _Loop, index: int) -> bool:
    """2.: one compensation and Jacobian update iteration; False if it had nothing new to play."""
    corr, compensation, merged, leans, mode = _compensation(loop, index)
    tried = _motions(loop, merged, leans, mode)
    if not tried:
        return False
    episodes = loop.cur.summary.fzmp_episodes
    if len(tried) == 1:
        played = [loop.runs.play(tried[0][2], iteration=index, episodes=episodes)]
    else:
        played = loop.runs.play_all([t[2] for t in tried], iteration=index, episodes=episodes)
    _update(loop, index, corr, compensation, tried, played)
    return True


def _compensation(loop: _Loop, index: int) -> tuple[Corrections, Summary, Trajectory, list[np.ndarray], str]:
    """The compensation (docstring, 2.): the current motion's run (played again, commanding, when
    ``live``), its corrections shaped and merged into the current motion, and the leans to try
    (zero, or a few sizes of the mean dq when the lean mode holds one). Returns (the corrections,
    the compensation run's summary, the merged trajectory, the leans, the lean mode)."""
    settings, cur, table, alpha = loop.settings, loop.cur, loop.table, loop.alpha
    dt, k = loop.runs.player.dt, len(loop.joints)
    comp_run, comp = cur.run, cur.observer
    if settings.live:
        comp_run, comp = loop.runs.play(cur.trajectory, iteration=index, episodes=cur.summary.fzmp_episodes,
                                        live=True, alpha=alpha, table=table)
    mode = settings.lean if settings.lean != "auto" else ("only" if cur.summary.fell else "off")
    corr, _ = comp.corrections(alpha, table, minus_mean=mode == "split")
    corr = shape(corr, settings, dt)
    if settings.leg_double == "drop":
        corr = single_support_legs(corr, comp_run.trace.flat, comp.leg_columns, dt)
    if mode == "only":
        corr = loop.none
    merged = merge(cur.trajectory, corr, settings.width, settings.max_total, loop.motion.robot)
    leans = [np.zeros(k)]
    if mode != "off":
        # A falling motion is corrected by a held lean, whose size decides everything: too
        # little falls as before, too much throws the robot over (walk_tuned.xml in a 1.2 N
        # side wind: the whole mean, 0.69 rad of back_2, fell at 2.5 s; half of it walks). So
        # the iteration plays a few sizes side by side and keeps the best; scaled by alpha,
        # which halves after a rejected iteration, so a retry tries smaller leans.
        mean = comp.corrections(settings.lean_alpha, table)[1]
        scale = alpha / settings.alpha
        leans = [mean * scale * 0.5 ** j for j in range(settings.lean_tries)]
    return corr, comp_run.summary, merged, leans, mode


def _motions(loop: _Loop, merged: Trajectory, leans: list[np.ndarray], mode: str) -> list[Tried]:
    """MG' for each lean, as its Figure 4.1 file plays, less those played already."""
    motion, joints = loop.motion, loop.joints
    tried: list[Tried] = []
    for offset in leans:
        leaned = lean(merged, joints, offset, motion.robot) if mode != "off" else merged
        # what the file holds, the joint limits applied (HOAP-2's back_1 stops at 1 degree)
        held = (_start_values(leaned, joints, motion.robot)
                - _start_values(merged, joints, motion.robot))
        new_motion, new_traj = as_played(leaned, loop.spans, motion)
        key = hashlib.sha256(new_traj.times.tobytes() + new_traj.values.tobytes()).digest()
        if key not in loop.seen:  # leans cut to the same limit are the same motion: play it once
            loop.seen.add(key)
            tried.append((offset, held, new_traj, new_motion))
    return tried


def _update(loop: _Loop, index: int, corr: Corrections, compensation: Summary, tried: list[Tried],
            played: list[tuple[RunResult, Observer]]) -> None:
    """The Jacobian update runs' outcome: the best of the leans tried, kept (the new current
    motion, its table, perhaps the best) or undone with half the alpha; the iteration recorded."""
    cur, tilt_limit = loop.cur, loop.tilt_limit
    pick = _pick(tried, played, tilt_limit)
    offset, held, new_traj, new_motion = tried[pick]
    update, obs = played[pick]
    # Kept if it does not fall; a motion that corrects a falling one is also kept while it
    # still falls if the judge ranks it above that one (falls no earlier and with no more
    # imbalance events: falling later with more episodes is not a gain).
    ok = not update.summary.fell or (cur.summary.fell and better(update.summary, cur.summary,
                                                                    tilt_limit=tilt_limit))
    # and if it commands no more joints faster than their motors turn (sim.motors)
    ok = ok and update.summary.over_speed_joints <= cur.summary.over_speed_joints
    loop.iterations.append(Iteration(index, loop.alpha, corr, compensation, update.summary, ok,
                                     update.trace.q_target, lean=cur.held + held, requested=cur.requested + offset,
                                     tried=tuple((float(_size(o)), r.summary) for o, (r, _) in
                                                 zip([t[0] for t in tried], played)) if len(tried) > 1 else ()))
    if ok:
        loop.cur = Candidate(new_traj, new_motion, update, obs, cur.corrections + corr, cur.held + held,
                             cur.requested + offset)
        if loop.settings.table:
            loop.table = obs.new_table()
        if better(loop.cur.summary, loop.best.summary, tilt_limit=tilt_limit):
            loop.best = loop.cur
    else:
        loop.alpha = loop.alpha / 2  # back to the last motion that did not fall, gentler


def _pick(tried: list[Tried], played: list[tuple[RunResult, Observer]], tilt_limit: float) -> int:
    """The best of the leans tried: by the judge, then the smaller lean."""
    pick = 0
    for j in range(1, len(played)):
        a, b = played[j][0].summary, played[pick][0].summary
        if better(a, b, tilt_limit=tilt_limit) or (not better(b, a, tilt_limit=tilt_limit)
                                                   and _size(tried[j][1]) < _size(tried[pick][1])):
            pick = j
    return pick


def _actual(loop: _Loop) -> CounterbalanceResult:
    """3.: the best MG' (its update run played exactly its saved file: that run is the actual
    run), and the result."""
    best = loop.best
    loop.runs.progress(1.0, iteration=len(loop.iterations), fzmp_count=best.summary.fzmp_episodes)
    spec = robot_spec(loop.motion.robot)
    joints = loop.joints
    return CounterbalanceResult(joints=joints, regular=loop.regular, iterations=loop.iterations, actual=best.run,
                                trajectory=best.trajectory, corrected=best.motion,
                                corrections=best.corrections.sorted(), settings=loop.settings, held=best.held,
                                held_requested=best.requested,
                                limits=tuple((spec.lower[spec.index[j]], spec.upper[spec.index[j]])
                                             for j in joints))


def _start_values(traj: Trajectory, joints: tuple[str, ...], robot: str) -> np.ndarray:
    """(k,) the trajectory's t = 0 values of ``joints`` [rad]."""
    spec = robot_spec(robot)
    return traj.values[0, [spec.index[j] for j in joints]]


def _size(offset: np.ndarray) -> float:
    """The size of a lean (k,) [rad]: its largest joint offset."""
    return float(np.max(np.abs(offset))) if len(offset) else 0.0


def learn(motion: Motion, config: RunConfig | None = None, settings: CorrectionConfig | None = None, *,
          progress: ProgressFn | None = None, monitor: Monitor | None = None) -> LearnResult:
    """The learning run: play ``motion`` and store (q_a, J) every ``sample_dt`` (section 4.4.1)."""
    player = Player(config, settings, monitor, motion.robot)
    traj, _ = motion_trajectory(motion, player.settings.interp)
    result, obs = player.play(traj, learn=True)
    if progress is not None:
        progress(1.0, iteration=0, fzmp_count=result.summary.fzmp_episodes)
    return LearnResult(run=result, table=obs.new_table())
