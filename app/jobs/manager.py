"""Jobs: a bounded queue in the server, a dispatcher thread, one worker process.

States: ``queued`` -> ``running`` -> ``done`` | ``failed`` | ``cancelled`` (a queued job can be
cancelled before it runs). Every state change is written to the run history (SQLite); progress
is kept in memory while the job runs and written when it ends.

* At most ``max_queue`` jobs wait (the running one is not counted); one more is refused with
  ``QueueFull``.
* The dispatcher thread hands one job at a time to the worker (``app.jobs.worker``) and reads its
  messages. A worker that dies (a crash in the physics, a kill) ends its job as failed with the
  reason, and a fresh worker is started for the next job; the server keeps serving.
* Cancel: a running job's worker gets the shared cancel Event; if it has not stopped within
  ``cancel_grace_s`` it is terminated and replaced.
* Jobs left queued or running by a server that stopped are marked failed when the next server
  opens the workspace.
* Frames: the latest live frame of a job (``app.jobs.reporting.FrameEmitter``, at most 60 a second) is
  kept in memory, one per job, and kept after the job ends (with the job, ``KEEP_ENDED``); it is
  not part of the snapshot and does not bump the job's ``version`` (the progress SSE stream
  follows the version), so ``frame()`` is how it is read.
"""

from __future__ import annotations

import builtins
import logging
import os
import shutil
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from app.errors import Conflict, NotFound, QueueFull
from app.jobs.frames import FrameListeners
from app.jobs.listing import Listing
from app.jobs.pool import run_again
from app.jobs.records import Job, JobRequest, snapshot_of_row
from app.jobs.worker import STAGING, WorkerHandle
from app.store.names import atomic_write
from app.store.storage import ACTIVE_STATES, TERMINAL_STATES, Storage

LOG = logging.getLogger("counterbalance.jobs")
DEFAULT_MAX_QUEUE = 8
KEEP_ENDED = 100
"""Ended jobs kept in memory (older ones are read back from the history)."""
INTERRUPTED = "interrupted: the server stopped before the job finished"
"""The error of a job that a server shut down (or a crashed server left) queued or running."""


class JobManager:
    """Queue, dispatcher thread and worker process of one server.

    Args:
        storage: Where jobs are recorded and their files go.
        max_queue: Most jobs that may wait (default 8).
        cancel_grace_s: How long a cancelled job may take to stop before its worker is killed.
        worker_factory: Makes a started worker (``WorkerHandle``; tests may pass another).
    """

    def __init__(self, storage: Storage, *, max_queue: int = DEFAULT_MAX_QUEUE,
                 cancel_grace_s: float = 3.0,
                 worker_factory: Callable[[], WorkerHandle] = WorkerHandle,
                 retention: Any = None) -> None:
        self.storage = storage
        self.retention = retention  # an app.jobs.retention.Policy applied after each job, or None
        self.max_queue = int(max_queue)
        self.cancel_grace_s = float(cancel_grace_s)
        self._worker_factory = worker_factory
        self._worker: WorkerHandle | None = None
        self._jobs: dict[int, Job] = {}
        self._pending: deque[Job] = deque()
        self._running: Job | None = None
        self._cond = threading.Condition()
        self._closing = False
        self._frame_listeners = FrameListeners(self._cond)
        self._thread: threading.Thread | None = None
        self.worker_restarts = 0
        self._revision = 0  # bumped by every change a listing shows (a job's version, a new job)
        self._listing = Listing()

    # -- lifecycle ------------------------------------------------------------------------------

    def start(self, *, warm: bool = False) -> None:
        """Mark jobs interrupted by an earlier server and start the dispatcher."""
        if self._thread is not None:
            return
        self.storage.history.interrupt_active(INTERRUPTED)
        self._thread = threading.Thread(target=self._loop, name="counterbalance-jobs", daemon=True)
        self._thread.start()
        if warm:
            with self._cond:
                self._ensure_worker()

    def close(self) -> None:
        """Cancel what is queued or running, stop the worker and the dispatcher."""
        with self._cond:
            self._closing = True
            while self._pending:
                self._finish(self._pending.popleft(), "failed", error=INTERRUPTED)
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=self.cancel_grace_s + 3.0)
        with self._cond:
            if self._worker is not None:
                self._worker.stop()
                self._worker = None

    # -- requests -------------------------------------------------------------------------------

    def submit(self, request: JobRequest) -> dict[str, Any]:
        """Queue a job; returns its snapshot. Raises QueueFull when ``max_queue`` jobs wait."""
        with self._cond:
            if self._closing:
                raise QueueFull("the server is shutting down; no new jobs")
            if len(self._pending) >= self.max_queue:
                raise QueueFull(f"job queue is full ({self.max_queue} waiting jobs); try again "
                                "when one has finished")
            spec = request.spec
            record = spec.to_dict()  # the job's record is its run specification, as it will run
            if request.options:
                record["options"] = request.options
            job_id = self.storage.history.insert(kind=request.kind, motion=spec.motion,
                                                 preset=spec.preset, request=record)
            job = Job(job_id, request.kind, spec.motion, spec.preset, record, request.motion_xml)
            atomic_write(self.storage.job_dir(job_id) / "motion.xml", request.motion_xml)
            job.files = ["motion.xml"]
            self.storage.history.update(job_id, files=job.files)
            self._jobs[job_id] = job
            self._revision += 1
            self._listing.new_job()
            self._pending.append(job)
            self._cond.notify_all()
            return job.snapshot()

    def get(self, job_id: int) -> dict[str, Any]:
        """A job's snapshot (this server's or from the history). Raises NotFound."""
        with self._cond:
            job = self._jobs.get(job_id)
            if job is not None:
                return job.snapshot()
        row = self.storage.history.get(job_id)
        if row is None:
            raise NotFound(f"job {job_id} not found")
        return snapshot_of_row(row)

    def frame(self, job_id: int) -> dict[str, Any] | None:
        """The latest frame of a job (a worker ``frame`` message), None if it has none (not
        started yet, or not this server's job). Raises NotFound for an unknown job."""
        with self._cond:
            job = self._jobs.get(job_id)
            if job is not None:
                return dict(job.frame) if job.frame is not None else None
        self.get(job_id)  # NotFound for an unknown id
        return None

    def listen_frames(self, job_id: int, callback: Callable[[], object]) -> Callable[[], None]:
        """Call ``callback()`` (from the dispatcher thread; it must be quick and must not block)
        after each new frame of job ``job_id`` and when the job ends. Returns the function that
        stops it."""
        return self._frame_listeners.add(job_id, callback)

    def list(self, *, limit: int = 100, offset: int = 0) -> list[dict[str, Any]]:
        """Jobs, newest first (live state for this server's jobs)."""
        rows = self.storage.history.list(limit=limit, offset=offset)
        with self._cond:
            return [self._jobs[r["id"]].snapshot() if r["id"] in self._jobs else snapshot_of_row(r)
                    for r in rows]

    @property
    def revision(self) -> int:
        """Bumped by every change of what :meth:`list` answers (a job's state or progress, a new
        job): a listing encoded at one revision holds until the next."""
        return self._revision

    def listing(self, encode: Callable[[dict[str, Any]], bytes], *, limit: int = 100, offset: int = 0,
                cached_only: bool = False) -> bytes | None:
        """:meth:`list` as a JSON array, each job's snapshot encoded by ``encode`` (the API's
        model) once per version of it: while a job runs only its own element is encoded again,
        and a listing asked again at the same revision is the bytes already made.

        ``cached_only``: None instead of reading the history or encoding more than the jobs this
        server changed (the caller then asks again off its event loop)."""
        return self._listing.get(self, encode, limit, offset, cached_only)

    def _changed(self, job: Job) -> None:
        """A change of ``job`` that clients see (call with the lock held)."""
        job.version += 1
        self._revision += 1

    def cancel(self, job_id: int) -> dict[str, Any]:
        """Cancel a queued job now, or ask a running one to stop. Raises NotFound / Conflict."""
        with self._cond:
            job = self._jobs.get(job_id)
            if job is None:
                self.get(job_id)  # NotFound for an unknown id
                raise Conflict(f"job {job_id} has already ended")
            if job.state in TERMINAL_STATES:
                raise Conflict(f"job {job_id} has already ended ({job.state})")
            if job.state == "queued":
                self._pending.remove(job)
                self._finish(job, "cancelled")
            else:
                job.cancel_requested = True
                self._changed(job)
                self._cond.notify_all()
            return job.snapshot()

    def status(self) -> dict[str, Any]:
        """Queue and worker state for the health endpoint."""
        with self._cond:
            worker = self._worker
            return {"waiting": len(self._pending), "limit": self.max_queue,
                    "running": self._running.id if self._running else None,
                    "worker": {"alive": bool(worker and worker.alive()),
                               "pid": worker.pid if worker and worker.alive() else None,
                               "restarts": self.worker_restarts}}

    # -- dispatcher -----------------------------------------------------------------------------

    def _ensure_worker(self) -> WorkerHandle:
        if self._worker is None or not self._worker.alive():
            if self._worker is not None:
                self._worker.kill()
                self.worker_restarts += 1
            self._worker = self._worker_factory()
        return self._worker

    def _discard_worker(self) -> None:
        if self._worker is not None:
            self._worker.kill()
            self._worker = None
            self.worker_restarts += 1

    def _loop(self) -> None:
        while True:
            with self._cond:
                while not self._pending and not self._closing:
                    self._cond.wait()
                if self._closing:
                    return
                job = self._pending.popleft()
                job.state, job.started = "running", time.time()
                self._changed(job)
                self._running = job
                self.storage.history.update(job.id, state="running", started=job.started)
            try:
                with self._cond:
                    worker = self._ensure_worker()
                self._run(job, worker)
            except Exception as exc:  # never lose the dispatcher: end the job, go on
                with self._cond:
                    self._discard_worker()
                    self._finish(job, "failed", error=f"job dispatcher error: {type(exc).__name__}: {exc}")
            finally:
                with self._cond:
                    self._running = None
            self._retain()

    def _retain(self) -> None:
        """Apply the retention policy (the oldest jobs' files first), saying what went in the log."""
        if self.retention is None:
            return
        from app.jobs.retention import collect

        try:
            collect(self.storage, self.retention, say=lambda line: LOG.warning("retention: %s", line),
                    removed=self._files_removed)
        except OSError as exc:  # a full or failing disk must not stop the jobs
            LOG.warning("retention: %s", exc)

    # builtins.list: in the class, ``list`` is the method (JobManager.list)
    def _files_removed(self, job_id: int, left: builtins.list[str]) -> None:
        with self._cond:
            job = self._jobs.get(job_id)
            if job is not None:
                job.files = list(left)
                self._changed(job)

    def _task(self, job: Job) -> dict[str, Any]:
        return {"job_id": job.id, "kind": job.kind, "spec": job.request, "motion_xml": job.motion_xml,
                "out_dir": str(self.storage.job_dir(job.id) / STAGING)}

    def _run(self, job: Job, worker: WorkerHandle) -> None:
        job.attempts += 1
        worker.submit(self._task(job))
        cancel_deadline: float | None = None
        while True:
            # waits only while the queue is empty: a backlog (frames, progress) is read back to
            # back, one message a pass, so the dispatcher never falls behind the worker
            msg = worker.poll(0.05)
            if msg is not None:
                if msg.get("job") == job.id and self._handle(job, msg):
                    return
            elif not worker.alive():
                msg = self._drain(worker, job)
                if msg is not None and self._handle(job, msg):
                    return
                if run_again(job.attempts, job.started_by_worker, worker.exitcode, cancelled=job.cancel_requested):
                    # the pool's one rule: the worker died before it took the job up (killed
                    # while idle, say), or it crashed; the job starts over on a fresh worker
                    with self._cond:
                        self._discard_worker()
                        worker = self._ensure_worker()
                        shutil.rmtree(self.storage.job_dir(job.id) / STAGING, ignore_errors=True)
                    job.attempts += 1
                    job.started_by_worker = False
                    worker.submit(self._task(job))
                    continue
                with self._cond:
                    reason = f"the worker process {worker.exit_reason()} while running the job"
                    self._discard_worker()
                    self._finish(job, "cancelled" if job.cancel_requested else "failed",
                                 error=None if job.cancel_requested else reason)
                return
            # checked after every message too: a busy worker may never leave the queue empty
            with self._cond:
                wanted = job.cancel_requested or self._closing
            if wanted and cancel_deadline is None:
                worker.cancel()
                cancel_deadline = time.monotonic() + self.cancel_grace_s
            elif cancel_deadline is not None and time.monotonic() > cancel_deadline:
                with self._cond:
                    self._discard_worker()
                    self._end_stopped(job)
                return

    def _drain(self, worker: WorkerHandle, job: Job) -> dict | None:
        """The final message of ``job`` if the worker sent it just before it ended."""
        while True:
            msg = worker.poll(0.0)
            if msg is None:
                return None
            if msg.get("job") == job.id and msg.get("type") in TERMINAL_STATES:
                return msg

    def _handle(self, job: Job, msg: dict) -> bool:
        """Apply one message of the running job; True once the job has ended."""
        kind = msg.get("type")
        with self._cond:
            if kind == "started":
                job.started_by_worker = True
                return False
            if kind == "frame":
                job.frame = msg  # no version bump: the progress stream must not follow frames
                self._frame_listeners.tell(job.id)
                return False
            if kind == "progress":
                job.progress = {"fraction": msg["fraction"], "iteration": msg["iteration"],
                                "fzmp_count": msg["fzmp_count"]}
                self._changed(job)
                return False
            if kind == "done":
                job.summary = msg["summary"]
                self._promote(job, msg.get("files", []))
                job.files = list(dict.fromkeys(job.files + msg.get("files", [])))
                job.progress = msg.get("progress", job.progress)
                self._finish(job, "done")
                return True
            if kind == "failed":
                self._finish(job, "failed", error=msg.get("error") or "failed")
                return True
            if kind == "cancelled":
                self._end_stopped(job)
                return True
            return False

    def _promote(self, job: Job, names: builtins.list[str]) -> None:
        """Move a finished job's files from its staging folder into its folder."""
        folder = self.storage.job_dir(job.id)
        staging = folder / STAGING
        for name in names:
            src = staging / name
            if src.is_file():
                os.replace(src, folder / name)
        shutil.rmtree(staging, ignore_errors=True)

    def _end_stopped(self, job: Job) -> None:
        """End a job the worker stopped: cancelled if a client asked, else the server shut down."""
        if job.cancel_requested:
            self._finish(job, "cancelled")
        else:
            self._finish(job, "failed", error=INTERRUPTED)

    def _finish(self, job: Job, state: str, *, error: str | None = None) -> None:
        """End a job (call with the lock held) and record it."""
        assert state in TERMINAL_STATES and job.state in ACTIVE_STATES
        job.state, job.error, job.finished = state, error, time.time()
        if state != "done":  # what its worker wrote is not the output of a finished job
            shutil.rmtree(self.storage.jobs_dir / str(job.id) / STAGING, ignore_errors=True)
        self._changed(job)
        job.motion_xml = b""  # it is in the job's folder; keep memory bounded
        self.storage.history.update(job.id, state=state, error=error, finished=job.finished,
                                    summary=job.summary, progress=job.progress, files=job.files)
        ended = [i for i, j in self._jobs.items() if j.state in TERMINAL_STATES]
        for old in ended[: max(0, len(ended) - KEEP_ENDED)]:
            del self._jobs[old]  # the history has them
        self._frame_listeners.tell(job.id)
        self._cond.notify_all()
