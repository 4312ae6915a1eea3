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
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from sim.counterbalance.config import CorrectionConfig
from sim.counterbalance.observer import Corrections, JacobianSource, JacobianTable, Observer
from sim.counterbalance.shaping import as_played, lean, merge, motion_trajectory, shape, single_support_legs
from sim.engine.batch import default_threads
from sim.interpolate import Trajectory
from sim.jacobian import JacobianSetup
from sim.motion import Motion
from sim.robot import Robot
from sim.robots import robot_spec
from sim.runner import Monitor, RunConfig, RunResult, Summary, run, sample_targets

ProgressFn = Callable[..., None]
"""``progress(fraction, iteration=i, fzmp_count=n)``: called before and after every run."""


@dataclass
class Iteration:
    """One compensation + Jacobian update iteration."""

    index: int
    alpha: float
    corrections: Corrections
    compensation: Summary
    summary: Summary  # the update run of the adjusted motion MG'
    accepted: bool
    traj_targets: np.ndarray | None = None  # (steps, 22) MG' sampled at every step [rad]
    lean: np.ndarray | None = None  # (k,) the lean its motion holds at t = 0, limits applied [rad]
    requested: np.ndarray | None = None  # (k,) the lean asked for before the joint limits [rad]
    tried: tuple[tuple[float, Summary], ...] = ()  # (lean size [rad], run) of each lean played


@dataclass(frozen=True)
class Candidate:
    """A motion of the loop with its run: the last one that did not fall, or the best so far."""

    trajectory: Trajectory
    motion: Motion
    run: RunResult
    observer: Observer
    corrections: Corrections  # every accepted correction that made it, in the order applied
    held: np.ndarray  # (k,) the summed lean it holds at t = 0, joint limits applied [rad]
    requested: np.ndarray  # (k,) the summed lean asked for [rad]

    @property
    def summary(self) -> Summary:
        return self.run.summary


@dataclass
class CounterbalanceResult:
    """Everything the loop produced; ``actual`` is the run of ``corrected``."""

    joints: tuple[str, ...]
    regular: RunResult
    iterations: list[Iteration]
    actual: RunResult
    trajectory: Trajectory
    corrected: Motion
    corrections: Corrections  # all accepted corrections, in time order
    settings: CorrectionConfig = field(repr=False)
    held: np.ndarray | None = None
    """(k,) constant posture offset [rad] of each corrected joint that ``lean`` added from t = 0,
    as ``corrected`` holds it (its START_POSE less the motion's own t = 0 pose): the joint limits
    applied; None = zeros."""
    held_requested: np.ndarray | None = None
    """(k,) the lean the iterations asked for [rad], before the joint limits."""
    limits: tuple[tuple[float, float], ...] = ()
    """(lower, upper) range [rad] of each corrected joint."""

    @property
    def summary(self) -> Summary:
        return self.actual.summary

    @property
    def trace(self):
        return self.actual.trace

    def clipped(self) -> dict[str, dict[str, float]]:
        """The corrected joints whose lean the joint limits cut: joint -> the lean asked for,
        the lean held and the limit that cut it [rad]."""
        k = len(self.joints)
        held = self.held if self.held is not None else np.zeros(k)
        asked = self.held_requested if self.held_requested is not None else held
        out = {}
        for j, name in enumerate(self.joints):
            if abs(asked[j] - held[j]) > 1e-9 and self.limits:
                lo, hi = self.limits[j]
                out[name] = {"requested_rad": float(asked[j]), "held_rad": float(held[j]),
                             "limit_rad": float(hi if asked[j] > held[j] else lo)}
        return out

    def to_dict(self) -> dict:
        held = self.held if self.held is not None else np.zeros(len(self.joints))

        def lean_of(v):
            return None if v is None else {name: float(x) for name, x in zip(self.joints, v)}

        return {
            "joints": list(self.joints),
            "regular": self.regular.summary.to_dict(),
            "iterations": [dict(it.summary.to_dict(), iteration=it.index, alpha=it.alpha,
                                accepted=it.accepted, corrections=int(len(it.corrections.times)),
                                compensation=it.compensation.to_dict(), lean_rad=lean_of(it.lean),
                                lean_requested_rad=lean_of(it.requested),
                                leans_tried=[{"lean_rad": size, "fell": r.fell, "duration_s": r.duration_s,
                                              "fzmp_episodes": r.fzmp_episodes, "edge_events": r.edge_events}
                                             for size, r in it.tried])
                           for it in self.iterations],
            "actual": self.actual.summary.to_dict(),
            "held_offset_rad": {name: float(v) for name, v in zip(self.joints, held)},
            "held_clipped": self.clipped(),
        }


class _Player:
    """Plays trajectories on one loaded robot with an ``Observer`` watching each run."""

    def __init__(self, config: RunConfig | None, settings: CorrectionConfig | None, monitor: Monitor | None,
                 robot: str | None = None) -> None:
        self.settings = settings = settings or CorrectionConfig()
        self.config = config = config or RunConfig(interp=settings.interp)
        if config.interp != settings.interp:
            raise ValueError(f"the run's interpolation {config.interp!r} is not the settings' "
                             f"{settings.interp!r}")
        self.monitor = monitor
        self.robot = Robot.load(config.slope, robot)
        self.dt = float(self.robot.model.opt.timestep)
        self.setup = JacobianSetup.create(self.robot.model, settings.joints, self.robot.spec)

    def play(self, trajectory: Trajectory, *, learn: bool, live: bool = False, alpha: float | None = None,
             table: JacobianTable | None = None) -> tuple[RunResult, Observer]:
        t, q_t = sample_targets(trajectory, self.config, self.dt)
        obs = Observer(JacobianSource(self.robot, self.setup, self.settings, q_t), self.robot, self.setup,
                       self.settings, learn=learn, dt=self.dt, live=live, alpha=alpha, table=table)
        aero = self.config.wind_mode == "aero" and any(v != 0.0 for v in self.config.wind)
        if live or aero:  # closed loop, or the air's forces: the per-step engine
            result = run(None, self.config, controller=obs, robot=self.robot, targets=(t, q_t),
                         monitor=self.monitor)
            return result, obs
        # open loop: the rollout engine, the observer afterwards
        if self.settings.source == "analytic":
            result = run(None, self.config, robot=self.robot, targets=(t, q_t), monitor=self.monitor)
            obs.replay(result)
            return result, obs
        # rollout Jacobians: the run keeps its state where J is wanted, then every horizon at once
        wanted = obs.jacobian_steps(len(t))
        if not self.settings.table:  # online: J at the flagged steps, known once the run is seen
            first = run(None, self.config, robot=self.robot, targets=(t, q_t))
            wanted = obs.jacobian_steps(len(t), np.flatnonzero(first.trace.flag))
        result = run(None, self.config, robot=self.robot, targets=(t, q_t), monitor=self.monitor,
                     snapshots=wanted)
        xfrc = np.zeros((self.robot.model.nbody, 6))
        xfrc[self.robot.trunk, :3] = self.config.wind
        obs.replay(result, obs.source.batch(result.states, xfrc, threads=default_threads()))
        return result, obs

    def play_all(self, trajectories: list[Trajectory], *, learn: bool) -> list[tuple[RunResult, Observer]]:
        """:meth:`play` of each trajectory (open loop), side by side on the cores when nothing
        watches the runs: the results are those of playing them one by one (deterministic
        physics; the runs only read the shared model). A run in the "aero" wind mode writes the
        model's ``opt.wind`` and ``opt.density`` for its duration and restores them after, so
        those runs are played one by one: side by side, one run's restore switched the air off
        under another (the robustness suite's aero cases differed from run to run)."""
        threads = min(default_threads(), len(trajectories))
        aero = self.config.wind_mode == "aero" and any(v != 0.0 for v in self.config.wind)
        if self.monitor is not None or threads < 2 or aero:  # a monitor sees the runs in order
            return [self.play(t, learn=learn) for t in trajectories]
        with ThreadPoolExecutor(max_workers=threads) as pool:
            return list(pool.map(lambda t: self.play(t, learn=learn), trajectories))


def counterbalance(motion: Motion, config: RunConfig | None = None, settings: CorrectionConfig | None = None,
                   *, progress: ProgressFn | None = None, monitor: Monitor | None = None
                   ) -> CounterbalanceResult:
    """Figure 4.5 on ``motion``: regular, learning, iterations, actual.

    ``monitor`` (``sim.runner.Monitor``) watches every run the loop makes, in order; ``progress``
    is told the iteration before each run starts, so whatever labels the runs is right."""
    player = _Player(config, settings, monitor, motion.robot)
    settings, dt, setup = player.settings, player.dt, player.setup
    progress = progress or (lambda *a, **k: None)
    k = len(setup.joints)
    traj, spans = motion_trajectory(motion, settings.interp)
    runs = {"done": 0, "planned": 1 + (2 if settings.live else 1) * settings.iterations}

    def tell(iteration: int, episodes: int) -> None:
        progress(min(1.0, runs["done"] / runs["planned"]), iteration=iteration, fzmp_count=episodes)

    def play(trajectory, *, iteration, episodes, live=False, alpha=None, table=None):
        tell(iteration, episodes)
        result, obs = player.play(trajectory, learn=settings.table and not live, live=live, alpha=alpha,
                                  table=table)
        runs["done"] += 1
        tell(iteration, result.summary.fzmp_episodes)
        return result, obs

    def play_all(trajectories, *, iteration, episodes):
        runs["planned"] += len(trajectories) - 1
        tell(iteration, episodes)
        played = player.play_all(trajectories, learn=settings.table)
        runs["done"] += len(trajectories)
        tell(iteration, min(r.summary.fzmp_episodes for r, _ in played))
        return played

    regular, watch = play(traj, iteration=0, episodes=0)
    # a falling regular run's tilt is the fall's: it bounds nothing
    tilt_limit = math.inf if regular.summary.fell else regular.summary.max_sole_tilt_deg + TILT_SLACK_DEG
    table: JacobianTable | None = watch.new_table() if settings.table else None
    none = Corrections.none(setup.joints)
    cur = best = Candidate(traj, motion, regular, watch, none, np.zeros(k), np.zeros(k))
    alpha = settings.alpha
    iterations: list[Iteration] = []
    seen: set[bytes] = set()  # the motions played so far, by digest
    for index in range(1, settings.iterations + 1):
        if cur.summary.fzmp_episodes == 0 and not cur.summary.fell:
            break
        comp_run, comp = cur.run, cur.observer
        if settings.live:
            comp_run, comp = play(cur.trajectory, iteration=index, episodes=cur.summary.fzmp_episodes,
                                  live=True, alpha=alpha, table=table)
        mode = settings.lean if settings.lean != "auto" else ("only" if cur.summary.fell else "off")
        corr, _ = comp.corrections(alpha, table, minus_mean=mode == "split")
        corr = shape(corr, settings, dt)
        if settings.leg_double == "drop":
            corr = single_support_legs(corr, comp_run.trace.flat, comp.leg_columns, dt)
        if mode == "only":
            corr = none
        merged = merge(cur.trajectory, corr, settings.width, settings.max_total, motion.robot)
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
        tried = []
        for offset in leans:
            leaned = lean(merged, setup.joints, offset, motion.robot) if mode != "off" else merged
            # what the file holds, the joint limits applied (HOAP-2's back_1 stops at 1 degree)
            held = (_start_values(leaned, setup.joints, motion.robot)
                    - _start_values(merged, setup.joints, motion.robot))
            new_motion, new_traj = as_played(leaned, spans, motion)
            key = hashlib.sha256(new_traj.times.tobytes() + new_traj.values.tobytes()).digest()
            if key not in seen:  # leans cut to the same limit are the same motion: play it once
                seen.add(key)
                tried.append((offset, held, new_traj, new_motion))
        if not tried:
            break  # nothing new to play: every motion this iteration would make was played already
        if len(tried) == 1:
            played = [play(tried[0][2], iteration=index, episodes=cur.summary.fzmp_episodes)]
        else:
            played = play_all([t[2] for t in tried], iteration=index, episodes=cur.summary.fzmp_episodes)
        # the best of the leans tried: by the judge, then the smaller lean
        pick = 0
        for j in range(1, len(played)):
            a, b = played[j][0].summary, played[pick][0].summary
            if better(a, b, tilt_limit=tilt_limit) or (not better(b, a, tilt_limit=tilt_limit)
                                                       and _size(tried[j][1]) < _size(tried[pick][1])):
                pick = j
        offset, held, new_traj, new_motion = tried[pick]
        update, obs = played[pick]
        # Kept if it does not fall; a motion that corrects a falling one is also kept while it
        # still falls if the judge ranks it above that one (falls no earlier and with no more
        # imbalance events: falling later with more episodes is not a gain).
        ok = not update.summary.fell or (cur.summary.fell and better(update.summary, cur.summary,
                                                                        tilt_limit=tilt_limit))
        # and if it commands no more joints faster than their motors turn (sim.motors)
        ok = ok and update.summary.over_speed_joints <= cur.summary.over_speed_joints
        iterations.append(Iteration(index, alpha, corr, comp_run.summary, update.summary, ok,
                                    update.trace.q_target, lean=cur.held + held, requested=cur.requested + offset,
                                    tried=tuple((float(_size(o)), r.summary) for o, (r, _) in
                                                zip([t[0] for t in tried], played)) if len(tried) > 1 else ()))
        if ok:
            cur = Candidate(new_traj, new_motion, update, obs, cur.corrections + corr, cur.held + held,
                            cur.requested + offset)
            if settings.table:
                table = obs.new_table()
            if better(cur.summary, best.summary, tilt_limit=tilt_limit):
                best = cur
        else:
            alpha = alpha / 2  # back to the last motion that did not fall, gentler
    progress(1.0, iteration=len(iterations), fzmp_count=best.summary.fzmp_episodes)
    spec = robot_spec(motion.robot)
    return CounterbalanceResult(joints=setup.joints, regular=regular, iterations=iterations, actual=best.run,
                                trajectory=best.trajectory, corrected=best.motion,
                                corrections=best.corrections.sorted(), settings=settings, held=best.held,
                                held_requested=best.requested,
                                limits=tuple((spec.lower[spec.index[j]], spec.upper[spec.index[j]])
                                             for j in setup.joints))


def _start_values(traj: Trajectory, joints: tuple[str, ...], robot: str) -> np.ndarray:
    """(k,) the trajectory's t = 0 values of ``joints`` [rad]."""
    spec = robot_spec(robot)
    return traj.values[0, [spec.index[j] for j in joints]]


def _size(offset: np.ndarray) -> float:
    """The size of a lean (k,) [rad]: its largest joint offset."""
    return float(np.max(np.abs(offset))) if len(offset) else 0.0


TILT_SLACK_DEG = 0.05
"""How much more a loaded sole may tilt than in the regular run before a motion counts as worse
[deg]: a sole's tilt in single support varies by a few hundredths of a degree from run to run."""


def better(a: Summary, b: Summary, *, tilt_limit: float = float("inf")) -> bool:
    """Whether run ``a`` is better balanced than ``b``, judged on the flag, the edge time and the
    sole tilt together:

    1. no fall; of two runs that fall, ``a`` is better only if it falls no earlier and has no
       more imbalance events (FZMP episodes plus edge events), one of the two strictly: a later
       fall with more episodes is not a gain (walk_tuned.xml in a 1.2 N side wind: falls at 10.6
       and 11.6 s with 88 and 96 episodes were kept over the regular run's 6.6 s and 57, and the
       loop ended on the worst of them);
    2. no loaded sole tilted beyond ``tilt_limit`` [deg] (the regular run's largest tilt and a
       slack): a correction that props the robot on a tilted sole is no better;
    3. fewer imbalance events: FZMP episodes plus edge events, so trading a flagged tip for a prop
       on the other foot's edge is not a gain;
    4. less time on an edge, then fewer flagged steps.
    """
    if a.fell != b.fell:
        return not a.fell
    if a.fell:
        ea, eb = _events(a), _events(b)
        return a.steps >= b.steps and ea <= eb and (a.steps > b.steps or ea < eb)
    over_a, over_b = a.max_sole_tilt_deg > tilt_limit, b.max_sole_tilt_deg > tilt_limit
    if over_a != over_b:
        return not over_a
    key = lambda s: (_events(s), s.edge_time_s, s.fzmp_steps)  # noqa: E731
    return key(a) < key(b)


def _events(s: Summary) -> int:
    """Imbalance events of a run: FZMP episodes plus edge events."""
    return s.fzmp_episodes + s.edge_events


@dataclass
class LearnResult:
    """A learning run: the regular run of the motion and the (q_a, J) table it filled."""

    run: RunResult
    table: JacobianTable

    @property
    def summary(self) -> Summary:
        return self.run.summary

    @property
    def trace(self):
        return self.run.trace

    def to_dict(self) -> dict:
        return {"summary": self.summary.to_dict(), "table_entries": int(len(self.table.keys))}


def learn(motion: Motion, config: RunConfig | None = None, settings: CorrectionConfig | None = None, *,
          progress: ProgressFn | None = None, monitor: Monitor | None = None) -> LearnResult:
    """The learning run: play ``motion`` and store (q_a, J) every ``sample_dt`` (section 4.4.1)."""
    player = _Player(config, settings, monitor, motion.robot)
    traj, _ = motion_trajectory(motion, player.settings.interp)
    result, obs = player.play(traj, learn=True)
    if progress is not None:
        progress(1.0, iteration=0, fzmp_count=result.summary.fzmp_episodes)
    return LearnResult(run=result, table=obs.new_table())
