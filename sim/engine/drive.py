"""The rollout engine's run: chunks of ``mujoco.rollout`` (``sim.engine.rollout``), each chunk's
balance measures from its recorded arrays (``sim.engine.measures``) into the run's Trace, a fall
checked after each chunk.

Memory: the trace's arrays are allocated once for the whole run (~0.9 kB a step) and filled
block by block; what a block needs besides (its sensor rows, ~2 kB a step) lives only while it
is measured.
"""

from __future__ import annotations

from collections.abc import Iterable

import mujoco
import numpy as np

from sim.engine.fall import FallCheck, settle
from sim.engine.forces import external_forces, push_steps
from sim.engine.measures import ArrayMeter
from sim.engine.recording import Played, finish, start_trace
from sim.engine.rollout import CHUNK_STEPS, Chunk, chunks
from sim.robot import Robot
from sim.sensors import FEET, SensorLayout
from sim.summary import count_episodes


def play(config, robot: Robot, monitor, progress, t: np.ndarray, q_t: np.ndarray, controls: np.ndarray,
         flat: np.ndarray, data: mujoco.MjData, wind: np.ndarray, snapshots: Iterable[int]) -> Played:
    """``sim.runner.run`` on the open-loop engine.

    Args:
        config: The run's ``sim.runner.RunConfig``.
        robot: The loaded robot (with the balance sensors).
        monitor, progress: As ``sim.runner.run`` takes them: the monitor sees the first step and
            every chunk's last.
        t, q_t: The times (steps,) [s] and targets (steps, n) [rad].
        controls: (steps, nu) the servo references of the targets.
        flat: (steps, 2) which soles should be flat (``sim.stance``).
        data: The placed start state (changed: the settle steps it).
        wind: (3,) the force-mode wind on the trunk [N].
        snapshots: Steps after which to keep the full state and warm start (``Played.states``).
    """
    model = robot.model
    dt = float(model.opt.timestep)
    settle_fell = settle(config, robot, data)
    pushes = push_steps(model, config.environment, dt)

    def forces(start: int, n: int) -> np.ndarray:
        return external_forces(model, robot.trunk, wind, pushes, start, n)

    def xfrc(start: int, stop: int) -> np.ndarray:  # (k, nbody, 6) xfrc_applied rows: the forces, no torques
        rows = np.zeros((stop - start, model.nbody, 6))
        rows[..., :3] = forces(start, stop - start)
        return rows

    pushed = bool(np.any(wind != 0.0) or pushes)
    trace = start_trace(robot, t, q_t, flat)
    meter = ArrayMeter(model, robot.frame, config.balance, trace, trunk=robot.trunk,
                       forces=forces if pushed else None)
    chunk = CHUNK_STEPS if (monitor is not None or progress is not None) else 4 * CHUNK_STEPS
    wanted = {int(s) for s in snapshots}
    scratch = mujoco.MjData(model)
    parts = chunks(model, data, controls, xfrc=xfrc if pushed else None, chunk=chunk, scratch=scratch, times=t,
                   stops=wanted)
    states: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    run = _Blocks(model, robot, config, trace, meter, FallCheck(data, robot, config).min_height, settle_fell)
    for part in _merged(parts, chunk, wanted, states):
        down = run.block(part)
        if monitor is not None:
            run.show(monitor, part, scratch)
        if progress is not None:
            progress(run.n / len(t), count_episodes(trace.flag[:run.n]))
        if down:
            break
    end = getattr(monitor, "end", None)
    if end is not None and run.n:
        end(run.n - 1, float(t[run.n - 1]), trace.row(run.n - 1), scratch)
    n = run.n
    # set by the first block: sim.runner.run reads q_t[0] before, so there is a step and a block
    assert run.end_qpos is not None
    return Played(trace=finish(trace, n, run.qpos, robot.qpos_index), fell=run.fell, settle_fell=settle_fell,
                  end_qpos=run.end_qpos.copy(), foot_load_n=meter.foot_load_n, engine="rollout",
                  feet=run.feet[:n], states={k: v for k, v in states.items() if k < n})


class _Blocks:
    """The run's blocks in order: measured into the trace, the state log and the sole sites kept,
    the fall looked for."""

    def __init__(self, model, robot: Robot, config, trace, meter: ArrayMeter, min_height: float,
                 settle_fell: bool) -> None:
        self.model, self.config, self.trace, self.meter = model, config, trace, meter
        self.layout = SensorLayout.of(model)
        self.normal = robot.frame.rotation[:, 2]
        self.min_height, self.settle_fell = min_height, settle_fell
        steps = len(trace)
        self.qpos = np.zeros((steps, model.nq))
        self.feet = np.zeros((steps, 2, 3))
        self.n, self.fell = 0, False
        self.end_qpos: np.ndarray | None = None

    def block(self, part: Chunk) -> bool:
        """Measure one block and keep its steps up to a fall; whether the robot fell in it."""
        lay, k = self.layout, len(part.time)
        self.meter.measure(part.start, part.time, part.qpos, part.sensordata)
        height = lay.get(part.sensordata, "base_pos") @ self.normal
        up = np.clip(lay.get(part.sensordata, "base_zaxis") @ self.normal, -1.0, 1.0)
        down = np.flatnonzero((height < self.min_height) | (np.arccos(up) > self.config.fall_tilt))
        if self.settle_fell and part.start == 0:  # fallen before the motion: the run ends at its first step
            down = np.zeros(1, dtype=int)
        keep = k if not down.size else int(down[0]) + 1
        self.end_qpos = part.qpos_end if keep == k else part.qpos[keep]
        rows = slice(part.start, part.start + keep)
        self.qpos[rows] = part.qpos[:keep]
        self.feet[rows] = np.stack([lay.get(part.sensordata[:keep], f"{f}_sole_site") for f in FEET], axis=1)
        self.n = part.start + keep
        self.fell = bool(down.size)
        return self.fell

    def show(self, monitor, part: Chunk, scratch: mujoco.MjData) -> None:
        """The monitor's view of a block: the run's first step (the state after it, as the
        per-step engine shows it) and the block's last kept step (``scratch``: the state after
        the chunk)."""
        n = self.n
        if part.start == 0:
            view = mujoco.MjData(self.model)
            view.qpos[:] = part.qpos[1] if len(part.time) > 1 else part.qpos_end
            view.time = part.time[0]
            monitor(0, float(self.trace.t[0]), self.trace.row(0), view)
        monitor(n - 1, float(self.trace.t[n - 1]), self.trace.row(n - 1), scratch)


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
