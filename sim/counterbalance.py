"""The ZMP Jacobian Counterbalance (thesis chapter 4, Figure 4.5).

Given a motion MG:

1. regular run: MG as it is. It is also the learning run: a watcher stores (q_a, J) every
   ``sample_dt`` along it (``table`` modes, section 4.4.1) and commands nothing.
2. iterations, each a compensation run and a Jacobian update run:
   - compensation run: play MG; at every step whose FZMP flag fires, dp = the shortest vector
     from the FZMP to the polygon of the soles that should be flat (capped at ``max_dp``),
     qdot = J# dp (Appendix C's pseudo-inverse, or damped least squares), dq = alpha qdot (qdot
     itself once |dp| < zeta), recorded for the selected joints. With ``live`` it is also
     commanded at the next step, as the thesis did; by default it is not (see ``live``), and then
     the compensation run of MG is the run of MG already made;
   - the recorded corrections, pooled, moved ``lead`` earlier and spread over ``width``, become
     correction via points merged into MG by Figure B.3's adjustment: MG -> MG';
   - Jacobian update run: play MG' and rebuild the table. Its summary is MG''s balance.
   The loop ends when an update run shows no FZMP or after ``iterations``. An iteration whose
   update run falls is undone (back to the last MG that did not fall) and retried with half the
   alpha, which the thesis could not do (section 6.3).
3. actual run: the best MG' as it is. Its update run already played it on the same
   deterministic physics, so that result is the actual run; it is not simulated twice.

Every departure from the thesis is an option of :class:`CorrectionConfig`, with the measurement
that motivated it in its docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import mujoco
import numpy as np

from sim.interpolate import Trajectory
from sim.jacobian import JacobianSetup, analytic_jacobian, damped_pinv, pinv
from sim.joints import BY_NAME, JOINT_NAMES
from sim.motion import Motion, Sequence
from sim.robot import Robot, initial_pose
from sim.runner import Monitor, RunConfig, RunResult, Summary, run
from sim.zmp import foot_contacts

JACOBIAN_MODES = ("table-analytic", "table-rollout", "online-analytic", "online-rollout")
INVERSES = ("pinv", "dls")
LEGS = ("both", "swing", "stance")
LEANS = ("off", "add", "only", "split", "auto")


@dataclass(frozen=True)
class CorrectionConfig:
    """Settings of the counterbalance.

    Attributes:
        joints: Joints used for correction (Table 3.3 names).
        alpha: Fraction of the correction taken per step, 0 < alpha <= 1 (section 4.4.2).
        zeta: Below this |dp| [m] the full correction is taken.
        iterations: Most compensation + update iterations.
        jacobian: ``table-`` or ``online-``, then ``analytic`` or ``rollout`` (see sim.jacobian).
        inverse: ``pinv`` (Appendix C) or ``dls`` (damped least squares, section 6.3).
        damping: DLS damping [m/rad].
        sample_dt: Spacing of the learning run's table entries [s].
        spacing: Correction via points of one episode are pooled over this many seconds [s]
            (0: one via point per corrected step, as the thesis did).
        lead: Correction via points are placed this long before the step that needed them [s]:
            a posture change moves the ZMP the quasi-static way only once the servos have made
            it (while they accelerate the trunk, the reaction pushes the ZMP the other way).
        rollout_horizon: Horizon of the rollout Jacobian [s].
        rollout_delta: Target change of the rollout Jacobian [rad].
        max_step: Largest correction of one joint at one step [rad] (a guard against a
            near-singular J; the thesis' extreme corrections of section 6.3).
        width: Each correction is spread over the motion's via points within this many seconds
            of it (raised cosine; 0 is Figure B.3 exactly, see :func:`merge`).
        max_dp: Longest ZMP correction used [m]; longer ones are shortened to it (an FZMP far
            outside says the foot is tipping fast, but a linear J means nothing that far out).
        max_total: Largest summed offset of one joint where spread corrections overlap [rad]
            (see :func:`merge`; inf: each point is bounded by ``max_step`` only, and three
            overlapping 0.05 rad points summed to about 0.12 rad: in exp2 that tilted the
            commanded swing sole enough to flip the flat-sole schedule, 110 steps flagged for
            lack of load at each step). Default 0.05, the same bound as ``max_step``.
        legs: Which leg's selected joints a flagged step corrects: ``both`` (one pseudo-inverse
            over all columns), ``swing`` (default: only the leg of the less loaded foot) or
            ``stance``. Why: in exp2 the episodes are the loaded foot tipping on its outer edge
            while the other foot, just landed, carries nothing; the stance hip roll's
            quasi-static column (about 68 mm/rad) says roll the upper body inwards, but that roll
            is a fast one and its reaction tips the foot harder (measured: a 0.02 rad blip of
            left_hip_3 inwards at t = 1.45-1.65 s gave 15-25 episodes, outwards 0-3; the
            stance leg alone fell in every iteration), while the unloaded leg's hip roll, in its
            column's direction, removed them (12 -> 5 in one iteration).
        leg_double: ``drop`` the leg joints' part of correction points that land where both
            soles are scheduled flat (see :func:`_single_support_legs`), or ``keep`` it
            (default; with ``legs = swing`` the corrected leg is the unloaded one, which
            can move without fighting the other: exp2's episodes all lie in scheduled double
            support, so ``drop`` left only back_1's ~1 mrad there).
        lean: What each iteration does with the mean of its run's per-step corrections dq (the
            least-squares constant fit to them, before ``max_step``): ``off``; ``add``: also add it
            as a constant posture offset to the whole motion, from t = 0 (so the settle already
            holds it); ``only``: add just that offset, no per-episode via points; ``split``: the
            offset plus via points of what each dq has beyond it (dq - mean, then clipped), so the
            mean is not counted twice; ``auto`` (default): ``only`` while the motion being
            corrected falls (a sustained imbalance: blips cannot hold it up), ``off`` once it
            stands (transient episodes, where a constant offset is the wrong shape: ``add`` and
            ``split`` threw exp1 and exp3, measured). Why: exp3's
            downhill walk needs about 0.5 rad of torso lean held all along (measured: a constant
            back_1 = -0.5 from t = 0 walks the 13.5 s with 1 FZMP episode, no fall), while
            via-point corrections are blips of at most ``max_step`` that die out within ``width``.
        live: Command each correction during the compensation run, as the thesis did. Off by
            default: a correction commanded for one 1 ms step is a torque spike to the servo
            (kp x dq), which on this model threw the robot (measured: 6 FZMP episodes in the
            regular run of a walk, 705 and a fall in its live compensation run, even at
            alpha = 0.03). Without it the compensation run records the corrections and the
            next motion carries them; that run is then the previous update run, not a new one.
    """

    joints: tuple[str, ...] = ("back_1", "back_2")
    alpha: float = 0.5
    zeta: float = 0.002
    iterations: int = 5
    jacobian: str = "table-analytic"
    inverse: str = "pinv"
    damping: float = 0.01
    sample_dt: float = 0.02
    spacing: float = 0.02
    lead: float = 0.1
    width: float = 0.1
    rollout_horizon: float = 0.06
    rollout_delta: float = 0.02
    max_step: float = 0.05
    max_dp: float = 0.03
    max_total: float = 0.05
    legs: str = "swing"
    leg_double: str = "keep"
    lean: str = "auto"
    live: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", tuple(self.joints))
        unknown = [j for j in self.joints if j not in BY_NAME]
        if not self.joints or unknown:
            raise ValueError(f"joints must be Table 3.3 names, got {list(self.joints)!r}")
        if not 0 < self.alpha <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha!r}")
        if not (self.zeta >= 0 and math.isfinite(self.zeta)):
            raise ValueError(f"zeta must be >= 0, got {self.zeta!r}")
        if not (isinstance(self.iterations, int) and 1 <= self.iterations <= 50):
            raise ValueError(f"iterations must be an integer in 1..50, got {self.iterations!r}")
        if self.jacobian not in JACOBIAN_MODES:
            raise ValueError(f"jacobian must be one of {JACOBIAN_MODES}, got {self.jacobian!r}")
        if self.legs not in LEGS:
            raise ValueError(f"legs must be one of {LEGS}, got {self.legs!r}")
        if self.leg_double not in ("drop", "keep"):
            raise ValueError(f"leg_double must be 'drop' or 'keep', got {self.leg_double!r}")
        if self.lean not in LEANS:
            raise ValueError(f"lean must be one of {LEANS}, got {self.lean!r}")
        if self.inverse not in INVERSES:
            raise ValueError(f"inverse must be one of {INVERSES}, got {self.inverse!r}")
        for name in ("damping", "sample_dt", "spacing", "lead", "width", "rollout_horizon", "rollout_delta", "max_step",
                     "max_dp"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not self.max_total > 0:  # inf allowed: no bound on the summed offset
            raise ValueError(f"max_total must be > 0, got {self.max_total!r}")

    @property
    def table(self) -> bool:
        return self.jacobian.startswith("table")

    @property
    def source(self) -> str:
        return self.jacobian.split("-", 1)[1]


@dataclass
class JacobianTable:
    """(q_a, J) pairs of a learning run; lookup by nearest q_a in squared joint distance."""

    keys: np.ndarray  # (n, 22) [rad]
    jacobians: np.ndarray  # (n, 2, k) [m/rad]

    def lookup(self, q: np.ndarray) -> np.ndarray:
        if len(self.keys) == 0:
            raise ValueError("the Jacobian table is empty (the learning run stored nothing)")
        d = self.keys - q
        return self.jacobians[int(np.argmin(np.einsum("ij,ij->i", d, d)))]


class _JacobianSource:
    """Computes J at the current state, analytically or by rollout."""

    def __init__(self, robot: Robot, setup: JacobianSetup, cfg: CorrectionConfig, targets: np.ndarray,
                 config: RunConfig) -> None:
        self.robot, self.setup, self.cfg, self.targets = robot, setup, cfg, targets
        self.model = robot.model
        self.feet = (self.model.body("left_foot").id, self.model.body("right_foot").id)
        self.scratch = mujoco.MjData(self.model) if cfg.source == "rollout" else None
        self.horizon = max(2, int(round(cfg.rollout_horizon / self.model.opt.timestep)))
        self.floor = self.model.geom("floor").id
        self.soles = (self.model.geom("left_sole").id, self.model.geom("right_sole").id)

    def __call__(self, step: int, record, data: mujoco.MjData) -> np.ndarray:
        support = self.feet[0] if record.foot_force[0] >= record.foot_force[1] else self.feet[1]
        if self.cfg.source == "analytic":
            return analytic_jacobian(self.model, data, self.setup, support, self.robot.frame.rotation)
        return self._rollout(step, data)

    def _rollout(self, step: int, data: mujoco.MjData) -> np.ndarray:
        """Finite-difference response of the mean CoP over the horizon's second half."""
        base = self._mean_cop(step, data, None)
        cols = []
        for k in range(len(self.setup.joints)):
            cols.append((self._mean_cop(step, data, k) - base) / self.cfg.rollout_delta)
        return np.array(cols).T

    def _mean_cop(self, step: int, data: mujoco.MjData, joint: int | None) -> np.ndarray:
        m, d = self.model, self.scratch
        mujoco.mj_copyData(d, m, data)
        acc = np.zeros(2)
        count = 0
        last = len(self.targets) - 1
        for h in range(self.horizon):
            q = self.targets[min(step + 1 + h, last)].copy()
            if joint is not None:
                q[self.setup.columns[joint]] += self.cfg.rollout_delta
            d.ctrl[:] = q
            mujoco.mj_step(m, d)
            if h >= self.horizon // 2:
                cop = foot_contacts(m, d, self.robot.frame, self.floor, self.soles).cop()
                if cop is not None:
                    acc += cop
                    count += 1
        return acc / max(count, 1)


class _Observer:
    """One run of the loop: stores (q_a, J) every ``sample_dt`` (learning / Jacobian update) and,
    at each flagged step, the correction dq = alpha J# dp of the selected joints. With ``live``
    the correction is also commanded at the next step (the thesis' compensation run, Figure 4.5
    (c)-(d)); without it the run only records, and its corrections shape the next motion."""

    def __init__(self, source: _JacobianSource, robot: Robot, setup: JacobianSetup, cfg: CorrectionConfig,
                 *, alpha: float, table: "JacobianTable | None", learn: bool, live: bool, dt: float) -> None:
        self.source, self.robot, self.setup, self.cfg = source, robot, setup, cfg
        self.alpha, self.table, self.learn, self.live, self.dt = alpha, table, learn, live, dt
        self.every = max(1, int(round(cfg.sample_dt / dt)))
        self.keys: list[np.ndarray] = []
        self.jacs: list[np.ndarray] = []
        self.times: list[float] = []
        self.offsets: list[np.ndarray] = []
        self.raw: list[np.ndarray] = []  # the same dq before the max_step clip (for ``lean``)
        self.pending: np.ndarray | None = None
        self.leg_columns = np.array([k for k, name in enumerate(setup.joints) if BY_NAME[name].group.endswith("_leg")],
                                    dtype=int)
        # Columns of each leg's joints, left then right (for ``legs``).
        self.side_columns = tuple(np.array([k for k, name in enumerate(setup.joints)
                                            if BY_NAME[name].group == f"{side}_leg"], dtype=int)
                                  for side in ("left", "right"))

    def command(self, step, t, q_target):
        if self.pending is None:
            return q_target
        q = q_target.copy()
        q[self.setup.columns] += self.pending
        self.pending = None
        return q

    def observe(self, step, t, record, data):
        if self.learn and step % self.every == 0:
            self.keys.append(data.qpos[self.robot.qpos_index].copy())
            self.jacs.append(self.source(step, record, data))
        if not record.flag:
            return
        dp = np.array(record.correction)
        norm = float(np.hypot(*dp))
        if norm == 0.0:  # flagged for lack of load: there is no direction to correct in
            return
        if norm > self.cfg.max_dp:
            dp = dp * (self.cfg.max_dp / norm)
        if self.table is not None:
            j = self.table.lookup(data.qpos[self.robot.qpos_index])
        else:
            j = self.source(step, record, data)
        if self.leg_columns.size and min(record.foot_force) > 10.0:
            # Both feet loaded: the legs close a chain through the ground, and one leg joint alone
            # cannot sway the body without fighting the other leg (a held-foot column would say
            # it can: correcting exp2's hip rolls in double support threw the robot every time).
            j = j.copy()
            j[:, self.leg_columns] = 0.0
        elif self.leg_columns.size and self.cfg.legs != "both":
            loaded = 0 if record.foot_force[0] >= record.foot_force[1] else 1
            j = j.copy()
            j[:, self.side_columns[loaded if self.cfg.legs == "swing" else 1 - loaded]] = 0.0
        inv = pinv(j) if self.cfg.inverse == "pinv" else damped_pinv(j, self.cfg.damping)
        qdot = inv @ dp
        dq = qdot if norm < self.cfg.zeta else self.alpha * qdot
        self.raw.append(dq)
        dq = np.clip(dq, -self.cfg.max_step, self.cfg.max_step)
        if self.live:
            self.pending = dq
        self.times.append(t + self.dt)
        self.offsets.append(dq)

    def mean_correction(self) -> np.ndarray:
        """(k,) mean of the recorded per-step dq before the max_step clip (0 without any)."""
        k = len(self.setup.joints)
        return np.mean(self.raw, axis=0) if self.raw else np.zeros(k)

    def new_table(self) -> "JacobianTable":
        k = len(self.setup.joints)
        return JacobianTable(keys=np.array(self.keys).reshape(-1, 22),
                             jacobians=np.array(self.jacs).reshape(-1, 2, k))

    def corrections(self, minus_mean: bool = False) -> "Corrections":
        """The recorded correction points; with ``minus_mean``, each dq less the mean dq (the
        ``lean`` part), clipped to ``max_step``."""
        k = len(self.setup.joints)
        if minus_mean and self.raw:
            step = self.cfg.max_step
            offsets = np.clip(np.array(self.raw) - self.mean_correction(), -step, step)
            return Corrections(self.setup.joints, np.array(self.times), offsets.reshape(-1, k))
        return Corrections(self.setup.joints, np.array(self.times), np.array(self.offsets).reshape(-1, k))


@dataclass
class Corrections:
    """Correction via points of one compensation run: times (p,) [s], offsets (p, k) [rad]."""

    joints: tuple[str, ...]
    times: np.ndarray
    offsets: np.ndarray

    def pooled(self, spacing: float) -> "Corrections":
        """Pool the points into windows of ``spacing`` seconds (mean time, mean offset)."""
        if spacing <= 0 or len(self.times) == 0:
            return self
        groups = np.floor(self.times / spacing).astype(int)
        keys, start = np.unique(groups, return_index=True)
        ends = np.append(start[1:], len(self.times))
        t = np.array([self.times[a:b].mean() for a, b in zip(start, ends)])
        o = np.array([self.offsets[a:b].mean(axis=0) for a, b in zip(start, ends)])
        return Corrections(self.joints, t, o)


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
    """(k,) constant posture offset [rad] of each corrected joint that ``lean`` added to the
    whole motion (before the joint limits), beside the via-point ``corrections``; None = zeros."""

    @property
    def summary(self) -> Summary:
        return self.actual.summary

    def to_dict(self) -> dict:
        return {
            "joints": list(self.joints),
            "regular": self.regular.summary.to_dict(),
            "iterations": [dict(it.summary.to_dict(), iteration=it.index, alpha=it.alpha,
                                accepted=it.accepted, corrections=int(len(it.corrections.times)),
                                compensation=it.compensation.to_dict()) for it in self.iterations],
            "actual": self.actual.summary.to_dict(),
            "held_offset_rad": {name: float(v) for name, v in
                                zip(self.joints, self.held if self.held is not None else np.zeros(len(self.joints)))},
        }


def motion_trajectory(motion: Motion, interp: str = "simple") -> tuple[Trajectory, tuple]:
    """The whole-body trajectory of a motion from the initial pose, and its played spans."""
    keys = motion.keyframes(initial_pose())
    return Trajectory(keys.times, keys.q, method=interp), keys.spans


def _targets(traj: Trajectory, config: RunConfig, dt: float) -> tuple[np.ndarray, np.ndarray]:
    steps = int(round((traj.times[-1] + config.tail_s) / dt)) + 1
    t = np.arange(steps) * dt
    return t, traj.sample(t)


def _limits(q: np.ndarray) -> np.ndarray:
    lo = np.array([BY_NAME[n].lower for n in JOINT_NAMES])
    hi = np.array([BY_NAME[n].upper for n in JOINT_NAMES])
    return np.clip(q, lo, hi)


def merge(traj: Trajectory, corr: Corrections, width: float = 0.0, cap: float = math.inf) -> Trajectory:
    """MG -> MG': Figure B.3's adjustment with the correction via points, within joint limits.

    With ``width`` > 0 [s] each correction is also spread over the motion's own via points
    within ``width`` of it, by a raised-cosine weight (1 at the correction, 0 at ``width``): on a
    motion with via points every 40 ms a lone correction point is a 40 ms blip the servos barely
    follow, while the thesis' motions, with via points 0.5 s apart, turned it into a broad lean.
    ``width`` = 0 is Figure B.3 exactly. ``cap`` [rad] bounds the summed offset of overlapping
    spread corrections at any via point (``CorrectionConfig.max_total``; only with ``width``).
    """
    if len(corr.times) == 0:
        return traj
    cols = [JOINT_NAMES.index(j) for j in corr.joints]
    tc = corr.times
    keep = tc < traj.times[-1]
    tc, off = tc[keep], corr.offsets[keep]
    if len(tc) == 0:
        return traj
    base = traj
    if width > 0:
        # Spread first (on the motion's own via points), then merge the correction points on the
        # spread motion so they keep exactly their own offset on top of their neighbours' share.
        values = traj.values.copy()
        d = np.abs(traj.times[:, None] - tc[None, :])  # (m, p)
        w = np.where(d < width, 0.5 * (1 + np.cos(np.pi * d / width)), 0.0)
        values[:, cols] += np.clip(w @ off, -cap, cap)
        base = Trajectory(traj.times, _limits(values), method=traj.method)
        share = np.where(np.abs(tc[:, None] - tc[None, :]) < width,
                         0.5 * (1 + np.cos(np.pi * np.abs(tc[:, None] - tc[None, :]) / width)), 0.0)
        off = np.clip(share @ off, -cap, cap) - base.sample(tc)[:, cols] + traj.sample(tc)[:, cols]
    dq = np.zeros((len(tc), traj.values.shape[1]))
    dq[:, cols] = off
    adjusted = base.adjust(tc, dq)
    return Trajectory(adjusted.times, _limits(adjusted.values), method=traj.method)


def lean(traj: Trajectory, joints: tuple[str, ...], offset: np.ndarray) -> Trajectory:
    """``traj`` with a constant ``offset`` [rad] on ``joints`` at every via point (t = 0 too), within
    joint limits: a held posture change, see ``CorrectionConfig.lean``."""
    values = traj.values.copy()
    values[:, [JOINT_NAMES.index(j) for j in joints]] += offset
    return Trajectory(traj.times, _limits(values), method=traj.method)


def to_motion(traj: Trajectory, spans, template: Motion) -> Motion:
    """A Figure 4.1 motion of ``traj``: one SEQ per played SEQ instance, all 22 joints."""
    times, values = traj.times, traj.values
    seqs = []
    play_ids = []
    count: dict[str, int] = {}
    for span in spans:
        count[span.seq] = count.get(span.seq, 0) + 1
        sid = span.seq if count[span.seq] == 1 else f"{span.seq}_{count[span.seq]}"
        sel = (times > span.t_start + 1e-9) & (times <= span.t_end + 1e-9)
        rel = tuple(float(round(t - span.t_start, 9)) for t in times[sel])
        vals = {name: tuple(float(v) for v in values[sel, k]) for k, name in enumerate(JOINT_NAMES)}
        comment = template.sequence(span.seq).comment
        seqs.append(Sequence.explicit(sid, rel, vals, comment=comment))
        play_ids.append(sid)
    from sim.motion import PlayItem
    return Motion(joints=JOINT_NAMES, sequences=tuple(seqs), play=tuple(PlayItem(s) for s in play_ids))


ProgressFn = Callable[..., None]


def counterbalance(motion: Motion, config: RunConfig | None = None, settings: CorrectionConfig | None = None,
                   *, progress: ProgressFn | None = None, monitor: Monitor | None = None
                   ) -> CounterbalanceResult:
    """Figure 4.5 on ``motion``: regular, learning, iterations, actual.

    ``monitor`` (``sim.runner.Monitor``) watches every run the loop makes, in order."""
    config = config or RunConfig()
    settings = settings or CorrectionConfig()
    progress = progress or (lambda *a, **k: None)
    robot = Robot.load(config.slope)
    dt = float(robot.model.opt.timestep)
    setup = JacobianSetup.create(robot.model, settings.joints)
    traj, spans = motion_trajectory(motion, config.interp)
    total = 1 + (2 if settings.live else 1) * settings.iterations

    def play(trajectory, *, alpha, table, learn, live):
        t, q_t = _targets(trajectory, config, dt)
        obs = _Observer(_JacobianSource(robot, setup, settings, q_t, config), robot, setup, settings,
                        alpha=alpha, table=table, learn=learn, live=live, dt=dt)
        result = run(None, config, controller=obs, robot=robot, targets=(t, q_t), monitor=monitor)
        return result, obs

    # The regular run is also the learning run: the learner only watches, it commands nothing.
    regular, watch = play(traj, alpha=settings.alpha, table=None, learn=settings.table, live=False)
    progress(1 / total, iteration=0, fzmp_count=regular.summary.fzmp_episodes)
    table = watch.new_table() if settings.table else None
    none = Corrections(setup.joints, np.zeros(0), np.zeros((0, len(setup.joints))))
    best_traj, best, accepted = traj, regular, none  # the best motion so far (the output)
    cur_traj, cur, cur_corr, cur_obs = traj, regular, none, watch  # the last motion that did not fall
    cur_held = best_held = np.zeros(len(setup.joints))  # the leans they hold
    alpha = settings.alpha
    iterations: list[Iteration] = []
    for index in range(1, settings.iterations + 1):
        if cur.summary.fzmp_episodes == 0 and not cur.summary.fell:
            break
        if settings.live:
            comp_run, comp = play(cur_traj, alpha=alpha, table=table, learn=False, live=True)
            progress(min(1.0, (2 * index) / total), iteration=index, fzmp_count=comp_run.summary.fzmp_episodes)
        else:
            # Record-only: the compensation run of MG is the run of MG already made (the last
            # update run); its corrections are recomputed with the current alpha.
            comp_run, comp = cur, cur_obs
            if comp.alpha != alpha or (table is not None and comp.table is not table):
                comp_run, comp = play(cur_traj, alpha=alpha, table=table, learn=False, live=False)
        mode = settings.lean if settings.lean != "auto" else ("only" if cur.summary.fell else "off")
        corr = _shape(comp.corrections(minus_mean=mode == "split"), settings, dt)
        if settings.leg_double == "drop":
            corr = _single_support_legs(corr, comp_run.trace, comp.leg_columns, dt)
        if mode == "only":
            corr = Corrections(corr.joints, np.zeros(0), np.zeros((0, len(corr.joints))))
        new_traj = merge(cur_traj, corr, settings.width, settings.max_total)
        held = comp.mean_correction() if mode != "off" else np.zeros(len(setup.joints))
        if mode != "off":
            new_traj = lean(new_traj, setup.joints, held)
        update, obs = play(new_traj, alpha=alpha, table=table, learn=settings.table, live=False)
        progress(min(1.0, (1 + (2 if settings.live else 1) * index) / total), iteration=index,
                 fzmp_count=update.summary.fzmp_episodes)
        # Kept if it does not fall, or, when the motion it corrects fell, if it falls later.
        ok = not update.summary.fell or (cur.summary.fell and update.summary.steps > cur.summary.steps)
        iterations.append(Iteration(index, alpha, corr, comp_run.summary, update.summary, ok,
                                    update.trace.q_target))
        if ok:
            cur_traj, cur, cur_obs, cur_held = new_traj, update, obs, cur_held + held
            cur_corr = Corrections(setup.joints, np.concatenate((cur_corr.times, corr.times)),
                                   np.concatenate((cur_corr.offsets, corr.offsets)))
            if settings.table:
                table = obs.new_table()
            if _better(cur.summary, best.summary):
                best_traj, best, accepted, best_held = cur_traj, cur, cur_corr, cur_held
        else:
            alpha = alpha / 2  # back to the last motion that did not fall, gentler
    order = np.argsort(accepted.times, kind="stable")
    accepted = Corrections(setup.joints, accepted.times[order], accepted.offsets[order])
    corrected = to_motion(best_traj, spans, motion)
    progress(1.0, iteration=len(iterations), fzmp_count=best.summary.fzmp_episodes)
    return CounterbalanceResult(joints=setup.joints, regular=regular, iterations=iterations, actual=best,
                                trajectory=best_traj, corrected=corrected, corrections=accepted,
                                settings=settings, held=best_held)


def _single_support_legs(corr: "Corrections", trace, leg_columns: np.ndarray, dt: float) -> "Corrections":
    """Drop the leg joints' part of correction points that land in double support (both soles
    scheduled flat): there one leg joint alone cannot sway the body, see _Observer."""
    if not leg_columns.size or not len(corr.times):
        return corr
    idx = np.clip(np.round(corr.times / dt).astype(int), 0, len(trace.flat) - 1)
    both = trace.flat[idx].all(axis=1)
    offsets = corr.offsets.copy()
    offsets[np.ix_(both, leg_columns)] = 0.0
    return Corrections(corr.joints, corr.times, offsets)


def _shape(corr: "Corrections", settings: CorrectionConfig, dt: float) -> "Corrections":
    """Pool the correction points and move them ``lead`` earlier."""
    corr = corr.pooled(settings.spacing)
    if settings.lead > 0 and len(corr.times):
        corr = Corrections(corr.joints, np.maximum(corr.times - settings.lead, dt), corr.offsets).pooled(settings.spacing)
    return corr


def _better(a: Summary, b: Summary) -> bool:
    """Whether run ``a`` is better balanced than ``b``: no fall (or, both fallen, a later fall),
    then fewer episodes, then fewer flagged steps."""
    if a.fell != b.fell:
        return not a.fell
    if a.fell and a.steps != b.steps:
        return a.steps > b.steps
    return (a.fzmp_episodes, a.fzmp_steps) < (b.fzmp_episodes, b.fzmp_steps)


# Entry points of the API's job kinds (app/kinds.py): fn(motion, **kwargs).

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


def _settings(joints=None, alpha=None, zeta=None, iterations=None, jacobian=None) -> CorrectionConfig:
    base = CorrectionConfig()
    return replace(base, **{k: v for k, v in dict(joints=tuple(joints) if joints else None, alpha=alpha, zeta=zeta,
                                                   iterations=iterations, jacobian=jacobian).items()
                            if v is not None})


def pipeline(motion: Motion, config: RunConfig | None = None, *, joints=None, alpha=None, zeta=None,
             iterations=None, jacobian=None, progress=None, monitor=None) -> CounterbalanceResult:
    """Regular, learning, compensation iterations and actual run (Figure 4.5)."""
    return counterbalance(motion, config, _settings(joints, alpha, zeta, iterations, jacobian), progress=progress,
                          monitor=monitor)


def compensate(motion: Motion, config: RunConfig | None = None, *, joints=None, alpha=None, zeta=None,
               iterations=None, jacobian=None, progress=None, monitor=None) -> CounterbalanceResult:
    """The compensation iterations with their Jacobian updates; the same loop as :func:`pipeline`
    (whose actual run is the last update run, so nothing more is simulated)."""
    return pipeline(motion, config, joints=joints, alpha=alpha, zeta=zeta, iterations=iterations,
                    jacobian=jacobian, progress=progress, monitor=monitor)


def learn(motion: Motion, config: RunConfig | None = None, *, joints=None, jacobian=None,
          progress=None, monitor=None) -> LearnResult:
    """The learning run: play ``motion`` and store (q_a, J) every ``sample_dt``."""
    config = config or RunConfig()
    settings = _settings(joints=joints, jacobian=jacobian)
    robot = Robot.load(config.slope)
    dt = float(robot.model.opt.timestep)
    setup = JacobianSetup.create(robot.model, settings.joints)
    traj, _ = motion_trajectory(motion, config.interp)
    t, q_t = _targets(traj, config, dt)
    obs = _Observer(_JacobianSource(robot, setup, settings, q_t, config), robot, setup, settings,
                    alpha=settings.alpha, table=None, learn=True, live=False, dt=dt)
    result = run(None, config, controller=obs, robot=robot, targets=(t, q_t), monitor=monitor)
    if progress is not None:
        progress(1.0, iteration=0, fzmp_count=result.summary.fzmp_episodes)
    return LearnResult(run=result, table=obs.new_table())


def actual(motion: Motion, config: RunConfig | None = None, *, monitor=None) -> RunResult:
    """The actual run: play the (corrected) motion MG' as it is."""
    return run(motion, config or RunConfig(), monitor=monitor)
