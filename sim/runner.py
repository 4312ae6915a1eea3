"""Headless runs: play a motion on the robot and record the balance measures of every step.

Timing: the physics step is 1 ms (``sim.robots.qrio.builder.TIMESTEP``) and the control period is
one physics step: the servo targets are set and every balance measure is taken at each step.
A run starts from ``sim.robot.INITIAL_POSE`` with the soles on the ground, holds it for
``settle_s`` (not recorded) so the contacts settle, then plays the motion from t = 0.

A fall ends the run (``sim.engine.fall``). A state that diverges (non-finite numbers, or MuJoCo's
own instability warning) raises :class:`Diverged`. The run is stepped by one of two engines
(``sim.engine``: per step, or by ``mujoco.rollout`` in chunks), which fill one record
(``sim.record.Trace``); its summary is ``sim.summary``'s.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from sim.balance import BalanceConfig
from sim.checks import choice
from sim.engine import drive, step
from sim.engine.forces import AIR_DENSITY
from sim.environment import Environment
from sim.errors import Diverged
from sim.interpolate import METHODS, Trajectory
from sim.motion import Motion
from sim.motors import Servo
from sim.record import Row, Trace
from sim.robot import Robot, initial_pose
from sim.robots import DEFAULT_ROBOT, robot_spec
from sim.sensors import has_balance_sensors
from sim.stance import flat_schedule
from sim.summary import Summary, count_episodes, summarize

__all__ = ["AIR_DENSITY", "ENGINES", "Controller", "Diverged", "Monitor", "Progress", "RunConfig", "RunResult",
           "Summary", "Trace", "count_episodes", "motion_targets", "run", "sample_targets", "servo_of",
           "summarize"]


@dataclass(frozen=True)
class RunConfig:
    """How one run is played: its environment and the engine's settings.

    Attributes:
        environment: Wind and slope (``sim.environment.Environment``). In "aero" wind mode the
            wind is the air's velocity [m/s] on every link through MuJoCo's own fluid model
            (``opt.wind``, ``opt.density`` = ``AIR_DENSITY``; the inertia-box drag of each body;
            measured on the standing robot: a 10 m/s head wind pushes with 4.1 N, 20 m/s with
            16.6 N); in "force" mode a constant force [N] on the trunk's centre of mass.
        interp: Interpolation method (``sim.interpolate.METHODS``; the run specification's
            ``CorrectionConfig.interp``).
        settle_s: Time [s] the initial pose is held before the motion starts (not recorded).
        tail_s: Time [s] the last pose is held after the motion ends (recorded).
        fall_height: Fraction of the waist's initial height below which the robot has fallen.
        fall_tilt: Waist tilt [rad] from the ground normal beyond which the robot has fallen.
        balance: FZMP flag settings.
        robot: The robot the run plays on (``RunSpec.robot``; ``sim.robots``): a motion for
            another robot is refused. None (runs made without a spec): the motion's robot.
    """

    environment: Environment = field(default_factory=Environment)
    interp: str = "simple"
    settle_s: float = 1.0
    tail_s: float = 0.5
    fall_height: float = 0.6
    fall_tilt: float = 0.8
    balance: BalanceConfig = field(default_factory=BalanceConfig)
    robot: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.environment, Environment):
            raise TypeError(f"environment must be a sim.environment.Environment, got {self.environment!r}")
        choice(self.interp, METHODS, "interp")
        if self.robot is not None:
            robot_spec(self.robot)  # ValueError naming the known robots

    def robot_of(self, motion: Motion | str | None = None) -> str:
        """The robot a run of ``motion`` (a motion, or its robot's name) plays on: ``robot`` if
        set (ValueError if the motion is another robot's), else the motion's (the default robot
        if neither is given)."""
        named = motion.robot if isinstance(motion, Motion) else motion
        if self.robot is None:
            return named or DEFAULT_ROBOT
        if named is not None and named != self.robot:
            raise ValueError(f"the motion is for robot {named}, the run for {self.robot}")
        return self.robot

    def world(self, motion: Motion | str | None = None) -> Robot:
        """The robot of ``robot_of(motion)`` loaded on this run's ground (its slope)."""
        return Robot.load(self.slope, self.robot_of(motion))

    @property
    def wind(self) -> tuple[float, float, float]:
        return self.environment.wind

    @property
    def wind_mode(self) -> str:
        return self.environment.wind_mode

    @property
    def slope(self) -> float:
        return self.environment.slope


class Controller(Protocol):
    """Hook that may change the commanded pose at each step (the counterbalance uses it)."""

    def command(self, step: int, t: float, q_target: np.ndarray) -> np.ndarray:
        """The pose to command at step ``step`` (time ``t`` [s]) given the motion's (n,)."""

    def observe(self, step: int, t: float, record: Row, data: mujoco.MjData) -> None:
        """Called after each step with its row of the record (``sim.record.Row``)."""


class Monitor(Protocol):
    """Hook that watches a run (the app's live frames use it); it must not change ``data``.

    Called after each step's balance measures (after the controller's ``observe``, before the
    fall check) with the step index, its time [s], its row of the record (ground frame) and the live
    MjData. It is called every 1 ms step: anything but a cheap check should be throttled.
    """

    def __call__(self, step: int, t: float, record: Row, data: mujoco.MjData) -> None:
        ...

    # Optional: ``end(step, t, record, data)``, called once after the run's last step (after
    # a fall too) with that step's record, so a throttled monitor can show the final state.


@dataclass
class RunResult:
    """A run's trace and summary; ``end_qpos`` (nq,) is the state after the last step (the
    trace's rows are each step's start); ``engine`` the one that stepped it (``ENGINES``);
    ``states``: step -> (``sim.engine.rollout.STATE`` (nstate,), warm start (nv,)) after it, for
    the steps ``run`` was asked to keep."""

    trace: Trace
    summary: Summary
    end_qpos: np.ndarray | None = None
    engine: str = "step"
    states: dict = field(default_factory=dict)


def sample_targets(traj: Trajectory, config: RunConfig, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Times (steps,) [s] and targets (steps, n) [rad] of every control step of ``traj``, its
    last pose held for ``config.tail_s``."""
    steps = int(round((traj.times[-1] + config.tail_s) / dt)) + 1
    t = np.arange(steps) * dt
    return t, traj.sample(t)


def motion_targets(motion: Motion, config: RunConfig, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample a motion at every control step: times (steps,) [s] and targets (steps, n) [rad]."""
    keys = motion.keyframes(initial_pose(motion.robot))
    return sample_targets(keys.trajectory(config.interp), config, dt)


ENGINES = ("auto", "step", "rollout")
"""How :func:`run` steps: "step" is the per-step Python loop (closed loop: a controller; the
reference), "rollout" the open-loop engine (``sim.engine``: ``mujoco.rollout`` in chunks, the
balance from the recorded arrays), "auto" the rollout wherever it applies."""

Progress = Callable[[float, int], None]
"""``progress(fraction, episodes)``: share of the run's steps done and FZMP episodes so far."""


def run(motion: Motion | None, config: RunConfig | None = None, *, controller: Controller | None = None,
        robot: Robot | None = None, targets: tuple[np.ndarray, np.ndarray] | None = None,
        monitor: Monitor | None = None, progress: Progress | None = None,
        engine: str = "auto", snapshots: Iterable[int] = ()) -> RunResult:
    """Play ``motion`` on the robot and record every step.

    Args:
        motion: The motion to play (None: play ``targets`` on ``robot``, both given).
        config: Environment and run settings (None: the defaults, with the interpolation the
            motion records, else ``simple``).
        controller: Optional hook that changes the commanded pose step by step (closed loop:
            the per-step engine).
        robot: A loaded robot (its slope must match ``config.slope``); loaded if None.
        targets: Pre-sampled (times, targets) to play instead of sampling ``motion``.
        monitor: Optional watcher (``Monitor``): every step in the per-step engine, at every
            chunk's last step (and the run's first) in the rollout engine.
        progress: Optional ``Progress`` callback, called a few times a second of simulated time.
        engine: One of ``ENGINES``. The rollout applies to open-loop runs (no controller) whose
            wind is not "aero" (its forces on the links are not recorded).
        snapshots: Steps after which the rollout engine keeps the full state and warm start
            (``RunResult.states``: what it takes to step on from there, bit for bit).
    """
    choice(engine, ENGINES, "engine")
    if config is None:  # the motion's own interpolation (a .motion file's: linear), else simple
        config = RunConfig(interp=getattr(motion, "interp", None) or "simple")
    robot = _robot_for(motion, config, robot)
    model = robot.model
    dt = float(model.opt.timestep)
    if targets is None:
        assert motion is not None, "a run without a motion plays the given targets"
        targets = motion_targets(motion, config, dt)
    t, q_t = targets
    servo = servo_of(robot, q_t[0], dt)
    flat = flat_schedule(model, q_t, robot.qpos_index, robot.sole_sites)
    data = mujoco.MjData(model)
    robot.place(data, q_t[0])
    wind = np.asarray(config.wind, dtype=float)
    aero = config.wind_mode == "aero" and bool(np.any(wind != 0.0))
    rollout_ok = controller is None and not aero and has_balance_sensors(model)
    if engine == "rollout" and not rollout_ok:
        raise ValueError("the rollout engine plays open-loop runs only (no controller, no aero "
                         "wind, a model with the balance sensors of sim.sensors)")
    # The model is cached and shared by runs: the air that "aero" switches on goes off again.
    old_wind, old_density = model.opt.wind.copy(), float(model.opt.density)
    try:
        if rollout_ok and engine != "step":
            played = drive.play(config, robot, monitor, progress, t, q_t, servo.references(q_t), flat, data, wind,
                                snapshots)
        else:
            controls = servo.references(q_t) if controller is None else servo
            played = step.play(config, robot, controller, monitor, progress, t, q_t, controls, flat, data, wind,
                               aero)
        summary = summarize(played.trace, played.fell, dt, robot, played.foot_load_n, played.feet,
                            settle_fell=played.settle_fell)
    finally:
        model.opt.wind[:] = old_wind
        model.opt.density = old_density
    return RunResult(trace=played.trace, summary=summary, end_qpos=played.end_qpos, engine=played.engine,
                     states=played.states)


def _robot_for(motion: Motion | None, config: RunConfig, robot: Robot | None) -> Robot:
    """The robot a run plays ``motion`` on: ``robot`` (checked against the motion and the
    slope), else loaded."""
    if robot is None:
        assert motion is not None, "a run without a motion is given its robot"
        robot = config.world(motion)
    if motion is not None and robot.name != motion.robot:
        raise ValueError(f"the motion is for robot {motion.robot}, the loaded robot is {robot.name}")
    if config.robot is not None and robot.name != config.robot:
        raise ValueError(f"the run is for robot {config.robot}, the loaded robot is {robot.name}")
    if abs(robot.frame.slope - config.slope) > 1e-12:
        raise ValueError(f"robot is on slope {robot.frame.slope!r} but config asks for {config.slope!r}")
    return robot


def servo_of(robot: Robot, start: np.ndarray, dt: float) -> Servo:
    """The run's servo references (``sim.motors.Servo``) from ``start`` (n,) [rad], the pose
    the settle holds, with the robot's motors."""
    return Servo.of(robot.spec, start, dt)
