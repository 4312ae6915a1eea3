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

import multiprocessing as mp
import os
import queue
import time
from typing import Any

from app.jobs.execution import execute

PARENT_CHECK_S = 0.25
"""How often the worker looks whether the server that started it is still there [s]."""
FEEDER_JOIN_S = 1.0
"""Longest wait for a queue's feeder thread to end when the handle is spent [s]. It ends at
once: the worker is gone, so what is left to write fails rather than waits."""
STAGING = ".run"
"""The job's files are written into ``jobs/<id>/.run/``; the server moves them into ``jobs/<id>/``
when it records the job as done, so a job the server gave up (it crashed) leaves no file that
claims to be its output (``app.store.storage.Storage.acquire`` removes stale staging folders)."""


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
