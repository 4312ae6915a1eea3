"""Headless runs: play a motion on the robot and record the balance measures of every step.

Timing: the physics step is 1 ms (``sim.models.build_qrio.TIMESTEP``) and the control period is
one physics step: the servo targets are set and every balance measure is taken at each step.
A run starts from ``sim.robot.INITIAL_POSE`` with the soles on the ground, holds it for
``settle_s`` (not recorded) so the contacts settle, then plays the motion from t = 0.

A fall ends the run: the waist (the free-floating base) below ``fall_height`` of its starting
height above the ground, or tilted more than ``fall_tilt`` from the ground's normal. The waist,
not the trunk, because the torso joints may bend the trunk far on purpose.
A state that diverges (non-finite numbers, or MuJoCo's own instability warning) raises
:class:`Diverged`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from sim.balance import BalanceConfig, BalanceMeter, BalanceRecord
from sim.errors import SimError
from sim.interpolate import Trajectory
from sim.motion import Motion
from sim.robot import Robot, initial_pose
from sim.stance import flat_schedule


class Diverged(SimError):
    """The simulation became numerically unstable."""


@dataclass(frozen=True)
class RunConfig:
    """Environment and run settings.

    Attributes:
        wind: Constant force on the trunk's centre of mass, world frame (3,) [N].
        slope: Ground slope [rad], downhill positive along the walking direction (+x).
        interp: Interpolation method (``sim.interpolate.METHODS``).
        settle_s: Time [s] the initial pose is held before the motion starts (not recorded).
        tail_s: Time [s] the last pose is held after the motion ends (recorded).
        fall_height: Fraction of the waist's initial height below which the robot has fallen.
        fall_tilt: Waist tilt [rad] from the ground normal beyond which the robot has fallen.
        balance: FZMP flag settings.
    """

    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    slope: float = 0.0
    interp: str = "simple"
    settle_s: float = 1.0
    tail_s: float = 0.5
    fall_height: float = 0.6
    fall_tilt: float = 0.8
    balance: BalanceConfig = field(default_factory=BalanceConfig)

    def __post_init__(self) -> None:
        if len(self.wind) != 3 or not all(math.isfinite(float(w)) for w in self.wind):
            raise ValueError(f"wind must be 3 finite numbers [N], got {self.wind!r}")
        if not math.isfinite(self.slope) or abs(self.slope) > 0.3:
            raise ValueError(f"slope must be finite and within +-0.3 rad, got {self.slope!r}")


class Controller(Protocol):
    """Hook that may change the commanded pose at each step (the counterbalance uses it)."""

    def command(self, step: int, t: float, q_target: np.ndarray) -> np.ndarray:
        """The pose to command at step ``step`` (time ``t`` [s]) given the motion's (22,)."""

    def observe(self, step: int, t: float, record: BalanceRecord, data: mujoco.MjData) -> None:
        """Called after each step with its balance record."""


@dataclass(frozen=True)
class Summary:
    """Summary of a run (the keys of ``counterbalance run --json``).

    Attributes:
        fzmp_episodes: Maximal runs of consecutive FZMP-flagged steps.
        fzmp_steps: Flagged steps.
        fzmp_time_s: Flagged time [s].
        min_margin_m: Smallest signed distance of the FZMP to the flat-sole polygon [m]
            (negative: outside, the worst imbalance of the run).
        fell: Whether the run ended in a fall.
        distance_m: Forward travel of the trunk along the ground's x axis [m].
        duration_s: Recorded time [s].
        steps: Recorded control steps.
    """

    fzmp_episodes: int
    fzmp_steps: int
    fzmp_time_s: float
    min_margin_m: float
    fell: bool
    distance_m: float
    duration_s: float
    steps: int

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Trace:
    """Per-step data of a run; arrays have one row per recorded step (ground frame, SI units)."""

    t: np.ndarray
    q_target: np.ndarray
    q_actual: np.ndarray
    zmp: np.ndarray
    zmp_simple: np.ndarray
    com: np.ndarray
    cop: np.ndarray
    margin: np.ndarray
    fzmp: np.ndarray
    fzmp_margin: np.ndarray
    flag: np.ndarray
    correction: np.ndarray
    foot_force: np.ndarray
    flat: np.ndarray
    trunk: np.ndarray
    polygon: list
    flat_polygon: list

    def truncate(self, n: int) -> "Trace":
        """The first ``n`` steps."""
        kw = {k: (v[:n]) for k, v in self.__dict__.items()}
        return Trace(**kw)


@dataclass
class RunResult:
    """A run's trace and summary."""

    trace: Trace
    summary: Summary


def count_episodes(flag: np.ndarray) -> int:
    """Maximal runs of consecutive True values in a (steps,) bool array."""
    f = np.asarray(flag, dtype=bool)
    if f.size == 0:
        return 0
    return int(f[0]) + int(np.count_nonzero(f[1:] & ~f[:-1]))


def motion_targets(motion: Motion, config: RunConfig, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample a motion at every control step: times (steps,) [s] and targets (steps, 22) [rad]."""
    keys = motion.keyframes(initial_pose())
    traj = Trajectory(keys.times, keys.q, method=config.interp)
    steps = int(round((keys.times[-1] + config.tail_s) / dt)) + 1
    t = np.arange(steps) * dt
    return t, traj.sample(t)


def run(motion: Motion, config: RunConfig | None = None, *, controller: Controller | None = None,
        robot: Robot | None = None, targets: tuple[np.ndarray, np.ndarray] | None = None) -> RunResult:
    """Play ``motion`` on the robot and record every step.

    Args:
        motion: The motion to play.
        config: Environment and run settings.
        controller: Optional hook that changes the commanded pose step by step.
        robot: A loaded robot (its slope must match ``config.slope``); loaded if None.
        targets: Pre-sampled (times, targets) to play instead of sampling ``motion``.
    """
    config = config or RunConfig()
    robot = robot or Robot.load(config.slope)
    if abs(robot.frame.slope - config.slope) > 1e-12:
        raise ValueError(f"robot is on slope {robot.frame.slope!r} but config asks for {config.slope!r}")
    model = robot.model
    dt = float(model.opt.timestep)
    t, q_t = targets if targets is not None else motion_targets(motion, config, dt)
    flat = flat_schedule(model, q_t, robot.qpos_index, robot.sole_sites)
    data = mujoco.MjData(model)
    robot.place(data, q_t[0])
    wind = np.asarray(config.wind, dtype=float)
    for _ in range(int(round(config.settle_s / dt))):
        mujoco.mj_step(model, data)
    data.xfrc_applied[robot.trunk, :3] = wind
    meter = BalanceMeter(model, robot.frame, config.balance)
    rot = robot.frame.rotation
    wind_g = wind @ rot
    has_wind = bool(np.any(wind != 0.0))

    steps = len(t)
    tr = _empty_trace(t, steps)
    trunk0 = data.xipos[robot.trunk] @ rot
    waist0 = data.xpos[robot.base] @ rot
    fell = False
    n = 0
    for i in range(steps):
        q_cmd = q_t[i] if controller is None else controller.command(i, float(t[i]), q_t[i])
        data.ctrl[:] = q_cmd
        tr.q_actual[i] = data.qpos[robot.qpos_index]
        mujoco.mj_step(model, data)
        mujoco.mj_rnePostConstraint(model, data)
        if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0 or not np.isfinite(data.qacc).all():
            raise Diverged(f"simulation diverged at t = {t[i]:.3f} s (non-finite acceleration)")
        external = ((data.xipos[robot.trunk] @ rot, wind_g),) if has_wind else ()
        rec = meter.measure(data, (bool(flat[i, 0]), bool(flat[i, 1])), external)
        _store(tr, i, q_cmd, rec, data.xipos[robot.trunk] @ rot)
        if controller is not None:
            controller.observe(i, float(t[i]), rec, data)
        n = i + 1
        if _fallen(data, robot, waist0, config):
            fell = True
            break
    tr.flat[:] = flat
    trace = tr.truncate(n)
    return RunResult(trace=trace, summary=summarize(trace, fell, dt))


def summarize(trace: Trace, fell: bool, dt: float) -> Summary:
    """The run summary of a trace."""
    steps = len(trace.t)
    flagged = int(np.count_nonzero(trace.flag))
    return Summary(
        fzmp_episodes=count_episodes(trace.flag),
        fzmp_steps=flagged,
        fzmp_time_s=round(flagged * dt, 6),
        min_margin_m=float(np.min(trace.fzmp_margin)) if steps else 0.0,
        fell=bool(fell),
        distance_m=float(trace.trunk[-1, 0] - trace.trunk[0, 0]) if steps else 0.0,
        duration_s=round(steps * dt, 6),
        steps=steps,
    )


def _fallen(data: mujoco.MjData, robot: Robot, waist0: np.ndarray, config: RunConfig) -> bool:
    rot = robot.frame.rotation
    height = float(data.xpos[robot.base] @ rot[:, 2])
    if height < config.fall_height * float(waist0[2]):
        return True
    up = data.xmat[robot.base].reshape(3, 3)[:, 2] @ rot[:, 2]
    return math.acos(max(-1.0, min(1.0, float(up)))) > config.fall_tilt


def _empty_trace(t: np.ndarray, steps: int) -> Trace:
    z = np.zeros
    return Trace(
        t=t.copy(), q_target=z((steps, 22)), q_actual=z((steps, 22)), zmp=z((steps, 2)),
        zmp_simple=z((steps, 2)), com=z((steps, 3)), cop=z((steps, 2)), margin=z(steps),
        fzmp=z((steps, 2)), fzmp_margin=z(steps), flag=np.zeros(steps, dtype=bool),
        correction=z((steps, 2)), foot_force=z((steps, 2)), flat=np.zeros((steps, 2), dtype=bool),
        trunk=z((steps, 3)), polygon=[None] * steps, flat_polygon=[None] * steps,
    )


def _store(tr: Trace, i: int, q_cmd: np.ndarray, rec: BalanceRecord, trunk: np.ndarray) -> None:
    tr.q_target[i] = q_cmd
    tr.zmp[i] = rec.zmp
    tr.zmp_simple[i] = rec.zmp_simple
    tr.com[i] = rec.com
    tr.cop[i] = rec.cop
    tr.margin[i] = rec.margin
    tr.fzmp[i] = rec.fzmp
    tr.fzmp_margin[i] = rec.fzmp_margin
    tr.flag[i] = rec.flag
    tr.correction[i] = rec.correction
    tr.foot_force[i] = rec.foot_force
    tr.trunk[i] = trunk
    tr.polygon[i] = rec.polygon
    tr.flat_polygon[i] = rec.flat_polygon
