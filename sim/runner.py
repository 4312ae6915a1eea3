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

import contextlib
import gc
import math
from dataclasses import asdict, dataclass, field
from collections.abc import Iterable
from typing import Callable, Protocol

import mujoco
import numpy as np

from sim.balance import BalanceConfig, BalanceMeter, BalanceRecord
from sim.checks import SpecError, choice
from sim.environment import Environment
from sim.errors import Diverged
from sim.gait_metrics import gait_figures
from sim.interpolate import METHODS, Trajectory
from sim.motion import Motion
from sim.motors import Servo, speed_peak
from sim.robot import Robot, initial_pose
from sim.engine.geometry import MAX_POINTS, Polygons
from sim.engine.measures import ArrayMeter, Block
from sim.engine.rollout import CHUNK_STEPS, Chunk, chunks
from sim.sensors import FEET, SensorLayout, has_balance_sensors, rne_in_step
from sim.stance import flat_schedule


AIR_DENSITY = 1.204
"""Density of air at 20 degrees C and sea level [kg/m^3] (MuJoCo's ``opt.density`` in "aero")."""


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
    """

    environment: Environment = field(default_factory=Environment)
    interp: str = "simple"
    settle_s: float = 1.0
    tail_s: float = 0.5
    fall_height: float = 0.6
    fall_tilt: float = 0.8
    balance: BalanceConfig = field(default_factory=BalanceConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.environment, Environment):
            raise TypeError(f"environment must be a sim.environment.Environment, got {self.environment!r}")
        choice(self.interp, METHODS, "interp")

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

    def observe(self, step: int, t: float, record: BalanceRecord, data: mujoco.MjData) -> None:
        """Called after each step with its balance record."""


class Monitor(Protocol):
    """Hook that watches a run (the app's live frames use it); it must not change ``data``.

    Called after each step's balance measures (after the controller's ``observe``, before the
    fall check) with the step index, its time [s], its record (ground frame) and the live
    MjData. It is called every 1 ms step: anything but a cheap check should be throttled.
    """

    def __call__(self, step: int, t: float, record: BalanceRecord, data: mujoco.MjData) -> None:
        ...

    # Optional: ``end(step, t, record, data)``, called once after the run's last step (after
    # a fall too) with that step's record, so a throttled monitor can show the final state.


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
        steps_taken: Foot touch-downs (``sim.gait_metrics``).
        heading_drift_deg: Heading change of the walk [deg] (``sim.gait_metrics``).
        foot_slip_m: Largest slide of a stance foot [m] (``sim.gait_metrics``).
        edge_time_s: Time the robot stood on an edge (``BalanceRecord.edge``) in events of at
            least ``EDGE_EVENT_S`` [s].
        edge_events: Those events.
        max_sole_tilt_deg: Largest tilt from the ground of a sole whose foot carries load
            (``BalanceConfig.foot_load``) [deg].
        outcome: ``"completed"`` (played to the end), ``"fell"`` (a fall ended the run) or
            ``"fell_in_settle"`` (the robot fell while holding the start pose before the
            motion: the motion never started; ``fell`` is true too).
        peak_speed_rad_s: The fastest the run's targets command a joint [rad/s], relative to
            its motor's maxVelocity (``sim.motors.speed_peak``).
        peak_speed_joint: That joint.
        peak_speed_t_s: When [s].
        over_speed_joints: How many joints the targets command faster than their motor turns
            (0: the motion is within the robot's limits; the motors then lag behind).
        notes: Field -> why it has no value (null in JSON): ``min_margin_m`` when some step had
            no finite margin.
    """

    fzmp_episodes: int
    fzmp_steps: int
    fzmp_time_s: float
    min_margin_m: float | None
    fell: bool
    distance_m: float
    duration_s: float
    steps: int
    steps_taken: int = 0
    heading_drift_deg: float = 0.0
    foot_slip_m: float = 0.0
    edge_time_s: float = 0.0
    edge_events: int = 0
    max_sole_tilt_deg: float = 0.0
    outcome: str = "completed"
    peak_speed_rad_s: float = 0.0
    peak_speed_joint: str = ""
    peak_speed_t_s: float = 0.0
    over_speed_joints: int = 0
    notes: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The summary as strict JSON data (no NaN or infinity: a value that has none is None,
        its reason in ``notes``)."""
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
    base: np.ndarray | None = None  # (n, 7) waist position and quaternion, world frame
    edge: np.ndarray | None = None  # (n,) bool: on an edge (BalanceRecord.edge)
    sole_tilt: np.ndarray | None = None  # (n, 2) each sole's tilt from the ground [deg]
    robot: str = "qrio"  # whose joints q_target / q_actual's columns are (sim.robots)

    def truncate(self, n: int) -> "Trace":
        """The first ``n`` steps."""
        kw = {k: (v[:n] if v is not None and not isinstance(v, str) else v) for k, v in self.__dict__.items()}
        return Trace(**kw)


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


def count_episodes(flag: np.ndarray) -> int:
    """Maximal runs of consecutive True values in a (steps,) bool array."""
    f = np.asarray(flag, dtype=bool)
    if f.size == 0:
        return 0
    return int(f[0]) + int(np.count_nonzero(f[1:] & ~f[:-1]))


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


def run(motion: Motion, config: RunConfig | None = None, *, controller: Controller | None = None,
        robot: Robot | None = None, targets: tuple[np.ndarray, np.ndarray] | None = None,
        monitor: Monitor | None = None, progress: Progress | None = None,
        engine: str = "auto", snapshots: Iterable[int] = ()) -> RunResult:
    """Play ``motion`` on the robot and record every step.

    Args:
        motion: The motion to play.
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
    robot = robot or Robot.load(config.slope, motion.robot)
    if motion is not None and robot.name != motion.robot:
        raise ValueError(f"the motion is for robot {motion.robot}, the loaded robot is {robot.name}")
    if abs(robot.frame.slope - config.slope) > 1e-12:
        raise ValueError(f"robot is on slope {robot.frame.slope!r} but config asks for {config.slope!r}")
    model = robot.model
    dt = float(model.opt.timestep)
    t, q_t = targets if targets is not None else motion_targets(motion, config, dt)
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
            result = _play_rollout(config, robot, monitor, progress, t, q_t, servo.references(q_t), flat,
                                   data, wind, snapshots)
        else:
            controls = servo.references(q_t) if controller is None else servo
            result = _play(config, robot, controller, monitor, progress, t, q_t, controls, flat, data, wind,
                           aero)
        result.trace.robot = robot.name
        return result
    finally:
        model.opt.wind[:] = old_wind
        model.opt.density = old_density


@dataclass(frozen=True)
class PushSteps:
    """A push resolved on a run: the body id, the steps ``first .. stop - 1`` it acts in, its
    world-frame force [N]."""

    body: int
    first: int
    stop: int
    force: np.ndarray


def push_steps(model: mujoco.MjModel, environment: Environment, dt: float) -> list[PushSteps]:
    """The environment's pushes on ``model``'s steps of ``dt`` [s] (step i is at t = i dt); a
    push acts in the steps whose time falls in [start, start + duration).

    Raises:
        SpecError: naming the push whose body the model lacks.
    """
    out = []
    for k, push in enumerate(environment.pushes):
        try:
            body = model.body(push.body).id
        except KeyError:
            names = ", ".join(model.body(b).name for b in range(1, model.nbody))
            raise SpecError(f"pushes[{k}].body: the model has no body {push.body!r}; its bodies are {names}",
                            field="pushes") from None
        first = math.ceil(push.start_s / dt - 1e-9)
        stop = math.ceil((push.start_s + push.duration_s) / dt - 1e-9)
        out.append(PushSteps(body, first, stop, np.asarray(push.force, dtype=float)))
    return out


def external_forces(model: mujoco.MjModel, trunk: int, wind: np.ndarray, pushes: list[PushSteps],
                    start: int, n: int) -> np.ndarray:
    """(n, nbody, 3) the world-frame forces [N] on each body's centre of mass in steps
    ``start .. start + n - 1``: a force-mode wind on the trunk and the pushes acting then."""
    out = np.zeros((n, model.nbody, 3))
    out[:, trunk] += wind
    for p in pushes:
        a, b = max(p.first, start), min(p.stop, start + n)
        if a < b:
            out[a - start:b - start, p.body] += p.force
    return out


def servo_of(robot: Robot, start: np.ndarray, dt: float) -> Servo:
    """The run's servo references (``sim.motors.Servo``) from ``start`` (n,) [rad], the pose
    the settle holds, with the robot's motors."""
    return Servo.of(robot.spec, start, dt)


def _settle(config: RunConfig, robot: Robot, data: mujoco.MjData) -> bool:
    """Hold the start pose for ``settle_s`` (not recorded); whether the robot fell meanwhile
    (the fall test against the placed pose's height)."""
    fallen = _FallCheck(data, robot, config)
    for _ in range(int(round(config.settle_s / float(robot.model.opt.timestep)))):
        mujoco.mj_step(robot.model, data)
    return fallen()


def _play_rollout(config, robot, monitor, progress, t, q_t, controls, flat, data, wind, snapshots) -> RunResult:
    """:func:`run` on the open-loop engine: chunks of ``mujoco.rollout`` stepping ``controls``
    (the servo references of the targets ``q_t``), each chunk's balance from its recorded arrays
    (``sim.engine.measures``), a fall checked after each chunk.

    Memory: the trace's arrays are allocated once for the whole run (~0.9 kB a step) and filled
    block by block; what a block needs besides (its sensor rows, ~2 kB a step) lives only while
    it is measured."""
    model = robot.model
    dt = float(model.opt.timestep)
    settle_fell = _settle(config, robot, data)
    pushes = push_steps(model, config.environment, dt)

    def forces(start: int, n: int) -> np.ndarray:
        return external_forces(model, robot.trunk, wind, pushes, start, n)

    layout = SensorLayout.of(model)
    fall = _FallCheck(data, robot, config)
    normal = robot.frame.rotation[:, 2]
    steps = len(t)
    out = _TraceBuffer(steps, model.nq)
    fell = False
    n = 0
    scratch = mujoco.MjData(model)
    record = None
    first = True
    chunk = CHUNK_STEPS if (monitor is not None or progress is not None) else 4 * CHUNK_STEPS
    wanted = set(int(s) for s in snapshots)
    states: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    def xfrc(start, stop):  # (k, nbody, 6) xfrc_applied rows: the forces, no torques
        rows = np.zeros((stop - start, model.nbody, 6))
        rows[..., :3] = forces(start, stop - start)
        return rows

    pushed = bool(np.any(wind != 0.0) or pushes)
    meter = ArrayMeter(model, robot.frame, config.balance, forces if pushed else None)
    parts = chunks(model, data, controls, xfrc=xfrc if pushed else None, chunk=chunk, scratch=scratch, times=t,
                   stops=wanted)
    for part in _merged(parts, chunk, wanted, states):
        block = meter.measure(part.time, part.qpos, part.sensordata, flat[part.start:part.start + len(part.time)],
                              part.start)
        height = layout.get(part.sensordata, "base_pos") @ normal
        up = np.clip(layout.get(part.sensordata, "base_zaxis") @ normal, -1.0, 1.0)
        down = np.flatnonzero((height < fall.min_height) | (np.arccos(up) > config.fall_tilt))
        if settle_fell and first:  # fallen before the motion: the run ends at its first step
            down = np.zeros(1, dtype=int)
        keep = len(part.time) if not down.size else int(down[0]) + 1
        end_qpos = part.qpos_end if keep == len(part.time) else part.qpos[keep]
        feet = np.stack([layout.get(part.sensordata[:keep], f"{f}_sole_site") for f in FEET], axis=1)
        out.put(part.start, keep, block, part.qpos, feet)
        n = part.start + keep
        if monitor is not None:
            if first:  # the state after step 0, as the per-step engine shows it
                view = mujoco.MjData(model)
                view.qpos[:] = part.qpos[1] if len(part.time) > 1 else part.qpos_end
                view.time = part.time[0]
                monitor(0, float(t[0]), _block_record(block, 0), view)
            record = _block_record(block, keep - 1)
            monitor(n - 1, float(t[n - 1]), record, scratch)
        first = False
        if progress is not None:
            progress(n / steps, count_episodes(out.arrays["flag"][:n]))
        if down.size:
            fell = True
            break
    end = getattr(monitor, "end", None)
    if end is not None and n:
        end(n - 1, float(t[n - 1]), record, scratch)
    trace, feet = out.trace(n, t, q_t, flat, robot.qpos_index)
    return RunResult(trace=trace, summary=summarize(trace, fell, dt, robot, meter.foot_load_n, feet,
                                                    settle_fell=settle_fell),
                     end_qpos=end_qpos.copy(), engine="rollout",
                     states={k: v for k, v in states.items() if k < n})


class _TraceBuffer:
    """A rollout run's trace arrays, allocated for all its steps and filled block by block."""

    COLUMNS = {"zmp": 2, "zmp_simple": 2, "com": 3, "cop": 2, "margin": (), "fzmp": 2, "fzmp_margin": (),
               "flag": (), "correction": 2, "foot_force": 2, "trunk": 3, "edge": (), "sole_tilt": 2}

    def __init__(self, steps: int, nq: int) -> None:
        def shape(c):
            return (steps,) if c == () else (steps, c)
        self.arrays = {k: np.zeros(shape(c), dtype=bool if k in ("flag", "edge") else float)
                       for k, c in self.COLUMNS.items()}
        self.qpos = np.zeros((steps, nq))
        self.feet = np.zeros((steps, 2, 3))
        self.polygon = Polygons(np.zeros((steps, MAX_POINTS, 2)), np.zeros(steps, dtype=np.int64))
        self.flat_polygon = Polygons(np.zeros((steps, MAX_POINTS, 2)), np.zeros(steps, dtype=np.int64))

    def put(self, start: int, keep: int, block: Block, qpos: np.ndarray, feet: np.ndarray) -> None:
        """Rows ``start .. start + keep - 1`` from a block (its first ``keep`` rows)."""
        rows = slice(start, start + keep)
        for k, arr in self.arrays.items():
            arr[rows] = getattr(block, k)[:keep]
        self.qpos[rows] = qpos[:keep]
        self.feet[rows] = feet
        for mine, theirs in ((self.polygon, block.polygon), (self.flat_polygon, block.flat_polygon)):
            mine.coords[rows] = theirs.coords[:keep]
            mine.count[rows] = theirs.count[:keep]

    def trace(self, n: int, t, q_t, flat, qpos_index) -> tuple[Trace, np.ndarray]:
        """The first ``n`` steps as a Trace, and the sole sites' positions (n, 2, 3)."""
        cut = (lambda a: a[:n]) if n == len(t) else (lambda a: a[:n].copy())  # a fall frees the rest
        qpos = self.qpos[:n]
        trace = Trace(t=t[:n].copy(), q_target=np.array(q_t[:n]), q_actual=np.ascontiguousarray(qpos[:, qpos_index]),
                      flat=np.array(flat[:n], dtype=bool), base=np.ascontiguousarray(qpos[:, :7]),
                      polygon=Polygons(cut(self.polygon.coords), cut(self.polygon.count)),
                      flat_polygon=Polygons(cut(self.flat_polygon.coords), cut(self.flat_polygon.count)),
                      **{k: cut(v) for k, v in self.arrays.items()})
        return trace, self.feet[:n]


def _merged(parts, rows: int, wanted: set[int], states: dict):
    """Chunks (cut short where a state is wanted) merged back into chunks of at least ``rows``
    steps, so the balance measures work on blocks of the usual size; the wanted states are put
    in ``states`` (step -> (state, warm start) after that step) on the way."""
    buf: list = []
    count = 0
    for part in parts:
        last = part.start + len(part.time) - 1
        if last in wanted:
            states[last] = (part.state_end, part.warmstart_end)
        buf.append(part)
        count += len(part.time)
        if count >= rows:
            yield _join(buf)
            buf, count = [], 0
    if buf:
        yield _join(buf)


def _join(parts: list) -> Chunk:
    if len(parts) == 1:
        return parts[0]
    return Chunk(start=parts[0].start, time=np.concatenate([p.time for p in parts]),
                 qpos=np.concatenate([p.qpos for p in parts]), qpos_end=parts[-1].qpos_end,
                 sensordata=np.concatenate([p.sensordata for p in parts]),
                 state_end=parts[-1].state_end, warmstart_end=parts[-1].warmstart_end)


def _block_record(block: Block, i: int) -> BalanceRecord:
    """Row ``i`` of a block as the per-step engine's record."""
    def pair(a):
        return tuple(a[i].tolist())
    return BalanceRecord(
        zmp=pair(block.zmp), zmp_simple=pair(block.zmp_simple), com=pair(block.com), cop=pair(block.cop),
        polygon=block.polygon[i], margin=float(block.margin[i]), flat_polygon=block.flat_polygon[i],
        fzmp=pair(block.fzmp), fzmp_margin=float(block.fzmp_margin[i]), flag=bool(block.flag[i]),
        correction=pair(block.correction), foot_force=pair(block.foot_force), edge=bool(block.edge[i]),
        sole_tilt=pair(block.sole_tilt))


def _play(config, robot, controller, monitor, progress, t, q_t, controls, flat, data, wind, aero) -> RunResult:
    """:func:`run` on the per-step engine: the settle and the recorded steps; ``controls`` is
    the servo references of ``q_t`` (steps, n), or with a controller the ``Servo`` that turns
    each commanded pose into its reference."""
    model = robot.model
    dt = float(model.opt.timestep)
    settle_fell = _settle(config, robot, data)
    if aero:  # from here on, as the force mode's wind: the settle is windless in both modes
        model.opt.wind[:] = wind
        model.opt.density = AIR_DENSITY
    else:
        data.xfrc_applied[robot.trunk, :3] = wind
    pushes = push_steps(model, config.environment, dt)
    changes = {i for p in pushes for i in (p.first, p.stop)}  # steps where the pushes change
    active: list[PushSteps] = []
    meter = BalanceMeter(model, robot.frame, config.balance)
    rot = robot.frame.rotation
    level = bool(np.array_equal(rot, np.eye(3)))
    wind_g = tuple((wind @ rot).tolist())
    has_wind = bool(np.any(wind != 0.0)) and not aero
    fluid = data.qfrc_fluid[:6]
    root_pos, root_mat = data.xpos[1], data.xmat[1].reshape(3, 3)

    # HOT LOOP (one pass per 1 ms step). MjData views are fetched once (each fetch costs
    # ~0.2-0.6 us a step), the balance measures come as plain tuples (meter.measure_fields) and
    # go into one preallocated row per step; the trace's arrays are cut from it at the end.
    steps = len(t)
    ctrl, qpos, qacc = data.ctrl, data.qpos, data.qacc
    trunk_pos = data.xipos[robot.trunk]
    bad_qacc = data.warning[mujoco.mjtWarning.mjWARN_BADQACC]  # a live view of the counter
    rne_after = not rne_in_step(model)  # a model without the balance sensors (sim.sensors)
    zero_v = np.zeros(model.nv)
    flat_rows = [tuple(r) for r in flat.tolist()]
    qpos_log = np.empty((steps, model.nq))
    q_cmd_log = np.empty((steps, q_t.shape[1])) if controller is not None else None
    rows = np.empty((steps, len(_ROW)))
    polygons = [None] * steps
    flat_polygons = [None] * steps
    fallen = _FallCheck(data, robot, config)
    hooked = controller is not None or monitor is not None  # they get a BalanceRecord a step
    times = t.tolist() if hooked else None  # float(t[i]) is ~0.15 us a step
    fell = False
    n = 0
    with _no_cyclic_gc():
        for i in range(steps):
            if controller is None:
                ctrl[:] = controls[i]
            else:
                q_cmd = q_cmd_log[i] = controller.command(i, float(t[i]), q_t[i])
                ctrl[:] = controls.step(q_cmd)
            if changes and i in changes:  # rare: a push starts or ends at this step
                active = [p for p in pushes if p.first <= i < p.stop]
                data.xfrc_applied[:, :3] = 0.0
                if not aero:
                    data.xfrc_applied[robot.trunk, :3] = wind
                for p in active:
                    data.xfrc_applied[p.body, :3] += p.force
            qpos_log[i] = qpos
            mujoco.mj_step(model, data)
            if rne_after:
                mujoco.mj_rnePostConstraint(model, data)
            # qacc . 0 is nan exactly when some entry is nan or inf (0.3 us; isfinite().all() ~0.9 us).
            if bad_qacc.number > 0 or not qacc.dot(zero_v) == 0.0:
                raise Diverged(f"simulation diverged at t = {t[i]:.3f} s (non-finite acceleration)")
            trunk = trunk_pos.tolist() if level else (trunk_pos @ rot).tolist()
            external = ((trunk, wind_g),) if has_wind else _fluid_wrench(fluid, root_pos, root_mat, rot) if aero else ()
            if active:  # each push at its body's centre of mass, as xfrc_applied acts
                external = external + tuple(((data.xipos[p.body] @ rot).tolist(), (p.force @ rot).tolist())
                                            for p in active)
            fields = meter.measure_fields(data, flat_rows[i], external)
            (zmp, zmp_simple, com, cop, polygon, margin, flat_polygon, fzmp, fzmp_margin, flag,
             correction, foot_force, edge, tilt) = fields
            rows[i] = (*zmp, *zmp_simple, *com, *cop, margin, *fzmp, fzmp_margin, flag, *correction,
                       *foot_force, *trunk, edge, *tilt)
            polygons[i] = polygon
            flat_polygons[i] = flat_polygon
            if hooked:
                record, t_i = _record(fields), times[i]
                if controller is not None:
                    controller.observe(i, t_i, record, data)
                if monitor is not None:
                    monitor(i, t_i, record, data)
            n = i + 1
            if progress is not None and n % CHUNK_STEPS == 0:
                progress(n / steps, count_episodes(rows[:n, _FLAG] != 0.0))
            if fallen() or settle_fell:
                fell = True
                break
    end = getattr(monitor, "end", None)
    if end is not None and n:  # the run's last state, whatever the monitor's throttle skipped
        end(n - 1, times[n - 1], record, data)
    q_target = q_cmd_log[:n] if controller is not None else q_t[:n]
    trace = _trace(t[:n], q_target, qpos_log[:n, robot.qpos_index], rows[:n], flat[:n],
                   polygons[:n], flat_polygons[:n])
    trace.base = np.ascontiguousarray(qpos_log[:n, :7])
    return RunResult(trace=trace, summary=summarize(trace, fell, dt, robot, meter.foot_load_n,
                                                    settle_fell=settle_fell),
                     end_qpos=data.qpos.copy())


def _record(fields: tuple, new=object.__new__, cls=BalanceRecord) -> BalanceRecord:
    """``BalanceRecord(*fields)``, built in ~0.4 us instead of ~1.4 us: the frozen dataclass's
    ``__init__`` makes one ``object.__setattr__`` call per field. The result is the same object
    (equal, immutable); tests/test_runner.py checks the field order against the dataclass."""
    rec = new(cls)
    d = rec.__dict__
    (d["zmp"], d["zmp_simple"], d["com"], d["cop"], d["polygon"], d["margin"], d["flat_polygon"],
     d["fzmp"], d["fzmp_margin"], d["flag"], d["correction"], d["foot_force"], d["edge"],
     d["sole_tilt"]) = fields
    return rec


def _fluid_wrench(fluid: np.ndarray, root_pos: np.ndarray, root_mat: np.ndarray,
                  rot: np.ndarray) -> tuple[tuple[list, list, list], ...]:
    """The air's total wrench on the robot as one external (point, force, torque) in the ground
    frame, for the ZMP's external terms (Eqs. 2.14-2.15).

    MuJoCo applies the fluid forces of every link as the passive force ``qfrc_fluid``; its free
    joint's rows are their sum: the force (world axes) and the torque about the waist's origin
    (waist axes)."""
    tau = root_mat @ fluid[3:6]
    return (((root_pos @ rot).tolist(), (fluid[:3] @ rot).tolist(), (tau @ rot).tolist()),)


# Columns of the runner's per-step row: Trace field -> its columns.
_ROW = ("zmp", "zmp", "zmp_simple", "zmp_simple", "com", "com", "com", "cop", "cop", "margin",
        "fzmp", "fzmp", "fzmp_margin", "flag", "correction", "correction", "foot_force",
        "foot_force", "trunk", "trunk", "trunk", "edge", "sole_tilt", "sole_tilt")


_FLAG = _ROW.index("flag")


def _trace(t, q_target, q_actual, rows, flat, polygon, flat_polygon) -> Trace:
    """The Trace of a run from its per-step rows (columns as in ``_ROW``)."""
    cols = {}
    for k, name in enumerate(_ROW):
        cols.setdefault(name, []).append(k)
    arrays = {}
    for name, ks in cols.items():
        block = rows[:, ks[0]:ks[-1] + 1]
        arrays[name] = np.ascontiguousarray(block if len(ks) > 1 else block[:, 0])
    arrays["flag"] = arrays["flag"] != 0.0
    arrays["edge"] = arrays["edge"] != 0.0
    return Trace(t=t.copy(), q_target=np.array(q_target), q_actual=np.ascontiguousarray(q_actual),
                 flat=np.array(flat, dtype=bool), polygon=list(polygon),
                 flat_polygon=list(flat_polygon), **arrays)


EDGE_EVENT_S = 0.005
"""Shortest time on an edge that counts as an event [s]: the issue's yardstick; shorter ones are
the contact solver settling a corner."""


def edge_events(edge: np.ndarray, dt: float) -> tuple[int, float]:
    """(events, time [s]) of maximal runs of ``edge`` (steps,) that last at least EDGE_EVENT_S."""
    e = np.asarray(edge, dtype=bool)
    if not e.size:
        return 0, 0.0
    change = np.flatnonzero(np.diff(np.concatenate(([False], e, [False])).astype(np.int8)))
    lengths = change[1::2] - change[::2]
    least = int(round(EDGE_EVENT_S / dt))
    kept = lengths[lengths >= least]
    return int(len(kept)), round(float(kept.sum()) * dt, 6)


def max_loaded_tilt(trace: Trace, foot_load_n: float) -> float:
    """Largest tilt [deg] of a sole whose foot carries more than ``foot_load_n`` [N]."""
    if trace.sole_tilt is None or not len(trace.t):
        return 0.0
    loaded = trace.foot_force > foot_load_n
    return round(float(np.max(np.where(loaded, trace.sole_tilt, 0.0))), 4)


OUTCOMES = ("completed", "fell", "fell_in_settle")
"""``Summary.outcome``'s values."""


def summarize(trace: Trace, fell: bool, dt: float, robot: Robot | None = None,
              foot_load_n: float = 0.0, feet: np.ndarray | None = None, *,
              settle_fell: bool = False) -> Summary:
    """The run summary of a trace (with the gait figures when ``robot`` and ``trace.base`` are
    given; ``foot_load_n`` [N]: a foot carrying more is loaded, for the sole tilt; ``feet``:
    the sole sites' recorded positions, ``sim.gait_metrics.gait_figures``; ``settle_fell``:
    the robot fell before the motion started)."""
    steps = len(trace.t)
    notes: dict[str, str] = {}
    margin: float | None = round(float(np.min(trace.fzmp_margin)), 12) if steps else 0.0
    if margin is not None and not math.isfinite(margin):
        unbounded = int(np.count_nonzero(~np.isfinite(trace.fzmp_margin)))
        notes["min_margin_m"] = (f"no finite value: at {unbounded} of {steps} steps no sole was to be flat "
                                 "(the motion had both feet off the ground), so the FZMP had no polygon to be "
                                 "measured against")
        margin = None
    if settle_fell:
        notes["outcome"] = ("the robot fell while holding the start pose for the settle before the motion; "
                            "the motion never started")
    speed = {}
    if robot is not None and steps:
        peak = speed_peak(trace.t, trace.q_target, robot.spec.joint_names, robot.spec.motor_array("max_velocity"))
        speed = dict(peak_speed_rad_s=peak.speed_rad_s, peak_speed_joint=peak.joint, peak_speed_t_s=peak.t_s,
                     over_speed_joints=peak.over_joints)
    flagged = int(np.count_nonzero(trace.flag))
    events, edge_time = edge_events(trace.edge, dt) if trace.edge is not None else (0, 0.0)
    gait = {}
    if robot is not None and trace.base is not None:
        fig = gait_figures(robot.model, trace, robot.qpos_index, robot.sole_sites, robot.frame.rotation, dt,
                           feet=feet)
        gait = dict(steps_taken=fig.steps_taken, heading_drift_deg=fig.heading_drift_deg,
                    foot_slip_m=fig.foot_slip_m)
    return Summary(
        fzmp_episodes=count_episodes(trace.flag),
        fzmp_steps=flagged,
        fzmp_time_s=round(flagged * dt, 6),
        # to 1e-12 m: the engines sum the wrenches in different orders (last-digit differences)
        min_margin_m=margin,
        fell=bool(fell or settle_fell),
        distance_m=float(trace.trunk[-1, 0] - trace.trunk[0, 0]) if steps else 0.0,
        duration_s=round(steps * dt, 6),
        steps=steps,
        **gait,
        edge_time_s=edge_time,
        edge_events=events,
        max_sole_tilt_deg=max_loaded_tilt(trace, foot_load_n),
        outcome="fell_in_settle" if settle_fell else "fell" if fell else "completed",
        **speed,
        notes=notes,
    )


@contextlib.contextmanager
def _no_cyclic_gc():
    """Pause Python's cyclic garbage collector (reference counting still frees everything).

    The loop allocates dozens of small lists and tuples a step and keeps the polygons, so the
    collector would run every ~50 steps and rescan what the trace keeps: measured 3-4 us a step
    (~230 collections in a sway run). Nothing the loop makes is cyclic; the collector resumes,
    if it was on, when the loop ends.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


class _FallCheck:
    """The fall test of the module docstring, on cached views and floats (the numpy version of
    these few dot products cost ~4 us a step)."""

    def __init__(self, data: mujoco.MjData, robot: Robot, config: RunConfig) -> None:
        self._xpos = data.xpos[robot.base]
        self._xmat = data.xmat[robot.base]
        self._normal = robot.frame.rotation[:, 2].tolist()  # the ground's normal, world frame
        self.min_height = config.fall_height * self._height()
        self._max_tilt = config.fall_tilt

    def _height(self) -> float:
        nx, ny, nz = self._normal
        x, y, z = self._xpos.tolist()
        return x * nx + y * ny + z * nz

    def __call__(self) -> bool:
        """Whether the waist is now below its minimum height or tilted too far."""
        if self._height() < self.min_height:
            return True
        nx, ny, nz = self._normal
        m = self._xmat.tolist()  # row-major 3x3: the waist's z axis is column 2
        up = m[2] * nx + m[5] * ny + m[8] * nz
        return math.acos(max(-1.0, min(1.0, up))) > self._max_tilt
