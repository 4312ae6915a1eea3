"""The worker process that runs jobs, and the server's handle on it.

One worker, started with the multiprocessing "spawn" context, runs one job at a time so the
physics never runs on the request path and a crash in it cannot take the server down.

Messages (plain dicts, worker -> server, on the ``events`` queue):

* ``{"type": "ready", "pid": ...}`` once the worker has imported the simulation;
* ``{"type": "started", "job": id}``;
* ``{"type": "progress", "job": id, "fraction": f, "iteration": i, "fzmp_count": n}``: checked
  after every chunk of a run (``sim.engine.rollout.CHUNK_STEPS``, 0.25 s of simulated time) and
  around each run of a pipeline, sent when the FZMP count changed or ``PROGRESS_MIN_INTERVAL_S``
  has passed since the last one;
* ``{"type": "frame", "job": id, "seq": n, "run": k, "iteration": i, "step": s, "t": t, "q": [n],
  "base": [7], <the step's live columns>, "wind": [fx, fy, fz], "slope": s}``:
  the live state of the running simulation (``FrameEmitter``), at most ``FRAME_HZ`` a second of
  wall time plus the first step of every run; interleaved with the progress messages. ``seq``
  counts the job's frames from 0, ``run`` its runs from 0 (a counterbalance job makes several),
  ``iteration`` is the last one reported as progress; ``q`` holds the joint angles [rad] in
  the job's robot's joint-table order (``sim.robots``), ``base`` the waist's world position and
  quaternion (w, x, y, z); the live columns (``sim.record.COLUMNS``: "zmp": [x, y], "flag": b,
  "polygon": [[x, y], ...], ...) are the step's row of the record (``sim.trace_io.row_json``),
  ground-frame, non-finite values None;
* a final ``{"type": "done" | "failed" | "cancelled", "job": id, ...}`` (done carries
  ``summary`` and ``files``; failed carries ``error``).

Cancelling: the server sets the shared ``cancel`` Event; the progress adapter checks it at each
report and the frame emitter before each frame it sends (so a counterbalance job, which reports
progress only between runs, stops within a frame period too); either raises ``JobCancelled``, and
the worker answers ``cancelled`` and waits for the next job. If the worker does not answer within
a grace period (a job stuck in a long computation), the server terminates the process and starts
a fresh one for the next job.
"""

from __future__ import annotations

import functools
import math
import multiprocessing as mp
import os
import queue
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sim.robots import DEFAULT_ROBOT
from sim.trace_io import row_json

PROGRESS_MIN_INTERVAL_S = 0.02
"""Least wall time between two progress messages with the same FZMP count: the physics runs
much faster than real time, and 50 messages a second are plenty for a progress bar."""
FRAME_HZ = 60
"""Most frame messages a second of wall time (the first step of each run is always sent)."""
PARENT_CHECK_S = 0.25
"""How often the worker looks whether the server that started it is still there [s]."""
FEEDER_JOIN_S = 1.0
"""Longest wait for a queue's feeder thread to end when the handle is spent [s]. It ends at
once: the worker is gone, so what is left to write fails rather than waits."""
STAGING = ".run"
"""The job's files are written into ``jobs/<id>/.run/``; the server moves them into ``jobs/<id>/``
when it records the job as done, so a job the server gave up (it crashed) leaves no file that
claims to be its output (``app.storage.Storage.acquire`` removes stale staging folders)."""


class JobCancelled(Exception):
    """Raised inside a job when its cancellation was requested."""


# --------------------------------------------------------------------------------------------
# Worker side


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


def _check_finite_trace(trace: Any) -> None:
    """A trace whose joint angles are not finite is a divergence the runner did not catch."""
    import numpy as np

    from sim.runner import Diverged

    q = getattr(trace, "q_actual", None)
    if q is not None and len(q) and not np.isfinite(q).all():
        raise Diverged("simulation diverged (non-finite joint angles in the trace)")


def execute(task: dict, emit: Callable[[dict], None], cancelled: Callable[[], bool], *,
            min_interval_s: float = PROGRESS_MIN_INTERVAL_S) -> dict:
    """Run one job and return its final message (done, failed or cancelled). Never raises.

    Args:
        task: ``job_id``, ``kind``, ``spec`` (``sim.spec.RunSpec.to_dict()``, as recorded),
            ``motion_xml`` (bytes), ``out_dir``.
        emit: Sends a progress message.
        cancelled: Returns True once the job is to stop.
        min_interval_s: Least wall time between progress messages (``Reporter``).
    """
    job_id = task["job_id"]
    try:
        from app.kinds import KINDS, JobContext
        from sim.errors import SimError
        from sim.motion import parse_motion
        from sim.runner import Diverged
        from sim.spec import RunSpec
        from sim.trace_io import write_trace_csv
    except Exception as exc:  # pragma: no cover - a broken install
        return _failed(job_id, f"the simulation cannot be imported: {type(exc).__name__}: {exc}")
    try:
        kind = KINDS.get(task["kind"])
        if kind is None:
            return _failed(job_id, f"unknown job kind {task['kind']!r}")
        report = Reporter(emit, cancelled, job_id, min_interval_s=min_interval_s)
        out = Path(task["out_dir"])
        out.mkdir(parents=True, exist_ok=True)
        record = dict(task["spec"])
        options = record.pop("options", None)
        spec = RunSpec.from_dict(record)
        motion = parse_motion(task["motion_xml"], source=spec.motion, robot=spec.robot)
        ctx = JobContext(out_dir=out, progress=report, monitor=frame_emitter(spec, report),
                         run_progress=lambda fraction, episodes: report(fraction, 0, episodes),
                         options=options or {}, should_stop=report.should_stop)
        outcome = kind.run(spec, motion, ctx)
        summary = outcome.summary.to_dict() if outcome.summary is not None else None
        files: list[str] = []  # motion.xml is the server's (written when the job was queued)
        if outcome.trace is not None:
            _check_finite_trace(outcome.trace)
            write_trace_csv(outcome.trace, out / "trace.csv")
            files.append("trace.csv")
        if outcome.result is not None:
            _write_json(out / "result.json", outcome.result)
            files.append("result.json")
        if summary is not None:
            _write_json(out / "summary.json", summary)
            files.append("summary.json")
        files += sorted(p.name for p in out.iterdir()
                        if p.is_file() and not p.name.startswith(".")
                        and p.name not in files and p.name != "motion.xml")
        return {"type": "done", "job": job_id, "summary": summary, "files": files,
                "progress": {"fraction": 1.0, "iteration": report.iteration,
                             "fzmp_count": int((summary or {}).get("fzmp_episodes", 0))}}
    except JobCancelled:
        return {"type": "cancelled", "job": job_id}
    except Diverged as exc:
        return _failed(job_id, f"diverged: {exc}")
    except (SimError, ValueError, LookupError) as exc:
        if str(exc):
            return _failed(job_id, str(exc).splitlines()[0])
        return _failed(job_id, _where(exc))
    except Exception as exc:  # every failure ends the job with its reason; the worker goes on
        return _failed(job_id, _where(exc))


def _where(exc: BaseException) -> str:
    last = traceback.extract_tb(exc.__traceback__)[-1:]
    where = f" at {Path(last[0].filename).name}:{last[0].lineno}" if last else ""
    return f"{type(exc).__name__}{where}: {str(exc).splitlines()[0] if str(exc) else ''}"


def _failed(job_id: int, error: str) -> dict:
    return {"type": "failed", "job": job_id, "error": error}


def _write_json(path: Path, obj: Any) -> None:
    from app.storage import atomic_write_json

    atomic_write_json(path, obj)


def _watch_parent(ppid: int) -> None:
    """End this process at once when the server that started it is gone (its parent changes)."""
    while True:
        time.sleep(PARENT_CHECK_S)
        if os.getppid() != ppid:
            # No flush, no clean-up: nobody reads the queues any more (a queue's feeder thread
            # would block on the full pipe for ever), and nothing of the job is worth keeping.
            os._exit(0)


def worker_main(tasks: Any, events: Any, cancel: Any) -> None:
    """The worker process: import the simulation, then run tasks until told to stop (None).

    It ends within ``PARENT_CHECK_S`` when its parent (the server) is gone, mid-job too.
    """
    import threading

    ppid = os.getppid()
    threading.Thread(target=_watch_parent, args=(ppid,), name="parent-watch", daemon=True).start()
    import sim.runner  # noqa: F401  (warm: the first job does not pay for the imports)
    import sim.trace_io  # noqa: F401

    events.put({"type": "ready", "pid": os.getpid()})
    while True:
        try:
            task = tasks.get(timeout=1.0)
        except queue.Empty:
            continue
        if task is None:
            return
        events.put({"type": "started", "job": task["job_id"]})
        events.put(execute(task, events.put, cancel.is_set))


# --------------------------------------------------------------------------------------------
# Server side


class WorkerHandle:
    """The server's handle on one worker process (its queues and cancel Event are its own).

    The process starts when the handle is made. After ``kill`` or ``stop`` the handle is spent:
    the job manager makes a new one for the next job.
    """

    def __init__(self) -> None:
        # The worker never renders. Without a GL backend, MuJoCo's import in the new process
        # starts no GLFW version probe (a `python -c` child): a worker killed while it imports
        # left that probe to print a BrokenPipeError traceback on the server's stderr (1 run in
        # 8 of tests/test_api_server.py's idle-worker kill on a busy machine). The spawned
        # process takes the environment as it is at start; a user's MUJOCO_GL is kept.
        os.environ.setdefault("MUJOCO_GL", "disable")
        ctx = mp.get_context("spawn")
        self.tasks = ctx.Queue()
        self.events = ctx.Queue()
        self.cancel_event = ctx.Event()
        self.process = ctx.Process(target=worker_main, args=(self.tasks, self.events, self.cancel_event),
                                   name="counterbalance-worker", daemon=True)
        self.process.start()
        self.pid: int | None = self.process.pid
        self.exitcode: int | None = None
        self._spent = False

    def alive(self) -> bool:
        return not self._spent and self.process.is_alive()

    def exit_reason(self) -> str:
        """How the process ended, for a job's error message."""
        code = self.exitcode if self._spent else self.process.exitcode
        if code is None:
            return "is still running"
        if code < 0:
            import signal

            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            return f"was killed by {name}"
        return f"exited with status {code}"

    def submit(self, task: dict) -> None:
        self.cancel_event.clear()
        self.tasks.put(task)

    def poll(self, timeout: float) -> dict | None:
        if self._spent:
            return None
        try:
            return self.events.get(timeout=timeout)
        except (queue.Empty, EOFError, OSError, ValueError):
            return None

    def cancel(self) -> None:
        self.cancel_event.set()

    def stop(self, timeout: float = 0.5) -> None:
        """Ask the worker to finish, wait up to ``timeout`` s, then ``kill`` it."""
        if self.alive():
            try:
                self.cancel_event.set()
                self.tasks.put(None)
            except (OSError, ValueError):
                pass
            self.process.join(timeout)
        self.kill()

    def kill(self) -> None:
        """End the process now (SIGTERM, then SIGKILL), reap it and release its queues."""
        if self._spent:
            return
        for end in (self.process.terminate, self.process.kill):
            if self.process.is_alive():
                end()
                self.process.join(1.0)
        self.exitcode = self.process.exitcode
        for q in (self.tasks, self.events):
            q.cancel_join_thread()  # no unbounded wait on data the dead worker will never read
            q.close()
            # ... but a bounded one for the queue's feeder thread (``Queue._thread``, started by a
            # put): it holds two of the queue's semaphores, and were it the last holder, their
            # clean-up (unlink, then tell the resource tracker) would run in that daemon thread,
            # possibly as the server exits: unlinked, never unregistered, the tracker then warns
            # of "1 leaked semaphore" and fails to unlink it (a server test, 1 run in 6 on a busy
            # machine). Joined here, they are released by whoever drops the handle.
            feeder = getattr(q, "_thread", None)
            if feeder is not None:
                feeder.join(FEEDER_JOIN_S)
        if self.exitcode is not None:
            self.process.close()
        self._spent = True
