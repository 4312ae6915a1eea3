"""What a running job tells the server: its progress (:class:`Reporter`, which also turns a cancel
request into :class:`JobCancelled`) and its live frames (:class:`FrameEmitter`), as the worker's
messages (``app.jobs.worker`` lists them)."""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from typing import Any

from sim.robots import DEFAULT_ROBOT
from sim.trace_io import row_json

PROGRESS_MIN_INTERVAL_S = 0.02
"""Least wall time between two progress messages with the same FZMP count: the physics runs
much faster than real time, and 50 messages a second are plenty for a progress bar."""
FRAME_HZ = 60
"""Most frame messages a second of wall time (the first step of each run is always sent)."""

class JobCancelled(Exception):
    """Raised inside a job when its cancellation was requested."""


class Reporter:
    """Sends a job's progress to the server and turns a cancel request into ``JobCancelled``.

    Args:
        emit: Sends one message (``queue.put`` in the worker; ``list.append`` in tests).
        cancelled: Returns True once the job is to stop.
        job_id: The job the messages belong to.
    """

    def __init__(self, emit: Callable[[dict], None], cancelled: Callable[[], bool], job_id: int,
                 *, min_interval_s: float = PROGRESS_MIN_INTERVAL_S) -> None:
        self.emit = emit
        self._cancelled = cancelled
        self.job_id = job_id
        self._min_interval = float(min_interval_s)
        self._last: tuple[float, int, int] | None = None  # (wall time, iteration, fzmp_count)
        self.iteration = 0
        """The iteration of the last report (sent or throttled); the frames carry it."""

    def should_stop(self) -> bool:
        return bool(self._cancelled())

    def __call__(self, fraction: float, iteration: int = 0, fzmp_count: int = 0) -> None:
        if self._cancelled():
            raise JobCancelled()
        self.iteration = int(iteration)
        now = time.monotonic()
        last = self._last
        if (last is not None and (last[1], last[2]) == (iteration, fzmp_count)
                and now - last[0] < self._min_interval):
            return
        self._last = (now, iteration, fzmp_count)
        self.emit({"type": "progress", "job": self.job_id,
                   "fraction": min(1.0, max(0.0, float(fraction))),
                   "iteration": int(iteration), "fzmp_count": int(fzmp_count)})


def _finite(values: Any) -> list:
    """Floats of ``values`` as a list, non-finite ones None."""
    return [v if math.isfinite(v) else None for v in map(float, values)]


class FrameEmitter:
    """A ``sim.runner.Monitor`` that sends the live state of a job's runs as ``frame`` messages.

    Every step costs one clock reading and a comparison; only when a frame is due (at most
    ``hz`` a second, and at the first step of every run) is the cancel request checked and the
    message built and sent.

    Args:
        emit: Sends one message (``queue.put`` in the worker; ``list.append`` in tests).
        job_id: The job the messages belong to.
        qpos_index: (n,) qpos address of each joint (``sim.robot.Robot.qpos_index``).
        wind: The environment's wind (3,) [N], sent with every frame.
        slope: The environment's ground slope [rad].
        reporter: The job's ``Reporter``: the frames carry its last iteration and the emitter
            stops the job through it (``JobCancelled``) once it is cancelled.
        hz: Most frames a second.
        clock: Wall clock [s] (``time.monotonic``; tests inject their own).
    """

    def __init__(self, emit: Callable[[dict], None], job_id: int, qpos_index: Any, *,
                 wind: Any = (0.0, 0.0, 0.0), slope: float = 0.0, reporter: Reporter | None = None,
                 hz: float = FRAME_HZ, clock: Callable[[], float] = time.monotonic) -> None:
        self._emit = emit
        self.job_id = job_id
        self._qpos_index = [int(k) for k in qpos_index]
        self._wind = _finite(wind)
        self._slope = float(slope)
        self._reporter = reporter
        self._period = 1.0 / float(hz)
        self._clock = clock
        self._next = -math.inf  # clock time from which the next frame is due
        self.seq = 0  # frames sent
        self.run = -1  # runs started, less one
        self._last_step = -1  # step of the last frame sent

    def __call__(self, step: int, t: float, record: Any, data: Any) -> None:
        now = self._clock()
        if step:
            if now < self._next:
                return
        else:
            self.run += 1
        self._next = now + self._period
        self._send(step, t, record, data)

    def end(self, step: int, t: float, record: Any, data: Any) -> None:
        """The run's last state (``sim.runner.Monitor.end``): sent unless it was the last frame."""
        if self._last_step != step:
            self._send(step, t, record, data)

    def _send(self, step: int, t: float, record: Any, data: Any) -> None:
        reporter = self._reporter
        if reporter is not None and reporter.should_stop():
            raise JobCancelled()
        self._emit(self.frame(step, t, record, data))
        self.seq += 1
        self._last_step = step

    def frame(self, step: int, t: float, record: Any, data: Any) -> dict:
        """The frame message of this state (``seq`` and ``run`` as they stand)."""
        qpos = data.qpos
        return {"type": "frame", "job": self.job_id, "seq": self.seq, "run": max(0, self.run),
                "iteration": self._reporter.iteration if self._reporter is not None else 0,
                "step": int(step), "t": _finite((t,))[0],
                "q": _finite(qpos[self._qpos_index]), "base": _finite(qpos[:7]), **row_json(record),
                "wind": list(self._wind), "slope": self._slope}


@functools.cache
def _qpos_index(robot: str) -> tuple[int, ...]:
    """The joints' qpos addresses of ``robot`` (the same on every slope), loaded once per worker."""
    from sim.robot import Robot

    return tuple(int(k) for k in Robot.load(0.0, robot).qpos_index)


def frame_emitter(spec: Any, report: Reporter) -> FrameEmitter:
    """The ``FrameEmitter`` of a job: its recorded environment (a preset's own, resolved when the
    job was submitted) and the robot's joint addresses."""
    env = spec.environment
    return FrameEmitter(report.emit, report.job_id, _qpos_index(getattr(spec, "robot", DEFAULT_ROBOT)),
                        wind=env.wind, slope=env.slope, reporter=report)
