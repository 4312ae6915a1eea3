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

Cancelling: the server sends a cancel (``app.jobs.pool``); the progress adapter checks it at
each report and the frame emitter before each frame it sends (so a counterbalance job, which
reports progress only between runs, stops within a frame period too); either raises
``JobCancelled``, and the worker answers ``cancelled`` and waits for the next job. If the worker
does not answer within a grace period (a job stuck in a long computation), the server ends the
process and starts a fresh one for the next job.

The worker is one of ``app.jobs.pool``'s processes, as a sweep's cells are, and a job whose
worker dies goes again or fails by the pool's one rule (``app.jobs.pool.run_again``).
"""

from __future__ import annotations

from app.jobs.pool import Worker

STAGING = ".run"
"""The job's files are written into ``jobs/<id>/.run/``; the server moves them into ``jobs/<id>/``
when it records the job as done, so a job the server gave up (it crashed) leaves no file that
claims to be its output (``app.store.storage.Storage.acquire`` removes stale staging folders)."""
TARGET = "app.jobs.execution:execute"
WARM = ("sim.runner", "sim.trace_io")
"""Imported by the worker before it says it is ready: the first job does not pay for them."""


class WorkerHandle:
    """The server's handle on the job worker: one ``app.jobs.pool.Worker`` running
    ``app.jobs.execution.execute``, its messages as the module docstring gives them.

    The process starts when the handle is made. After ``kill`` or ``stop`` the handle is spent:
    the job manager makes a new one for the next job.
    """

    def __init__(self) -> None:
        self._worker = Worker(TARGET, events=True, warm=WARM)
        self.pid: int | None = self._worker.pid

    @property
    def exitcode(self) -> int | None:
        return self._worker.exitcode

    def alive(self) -> bool:
        return self._worker.alive()

    def exit_reason(self) -> str:
        """How the process ended, for a job's error message."""
        return self._worker.exit_reason()

    def submit(self, task: dict) -> None:
        self._worker.hand((task["job_id"], (task,)))

    def poll(self, timeout: float) -> dict | None:
        """The worker's next message (a dict of the module docstring) within ``timeout`` s."""
        msg = self._worker.poll(timeout)
        if msg is None:
            return None
        kind, key = msg[0], msg[1]
        if kind == "ready":
            return {"type": "ready", "pid": key}
        if kind == "started":
            return {"type": "started", "job": key}
        if kind == "event":
            return msg[2]
        value, error = msg[2], msg[3]  # "result": execute's final message; an error: it raised
        return value if error is None else {"type": "failed", "job": key, "error": error}

    def cancel(self) -> None:
        self._worker.cancel()

    def stop(self, timeout: float = 0.5) -> None:
        """Ask the worker to finish, wait up to ``timeout`` s, then ``kill`` it."""
        if self.alive():
            self._worker.cancel()  # a job that sees it ends at once, and the worker leaves
        self._worker.stop(timeout, abandon=False)

    def kill(self) -> None:
        """End the process now (SIGTERM, then SIGKILL), reap it and close its pipes."""
        self._worker.kill()
