"""Who is told of a job's new live frames: per job, callbacks the job manager's dispatcher calls
after each frame its worker sends and when the job ends (the API's frame streams wait on them)."""

from __future__ import annotations

import threading
from collections.abc import Callable


class FrameListeners:
    """Callbacks per job id, guarded by the job manager's lock (``lock``)."""

    def __init__(self, lock: threading.Condition) -> None:
        self._lock = lock
        self._by_job: dict[int, set[Callable[[], object]]] = {}

    def add(self, job_id: int, callback: Callable[[], object]) -> Callable[[], None]:
        """Call ``callback()`` on each new frame of ``job_id``; returns the function that stops it."""
        with self._lock:
            self._by_job.setdefault(job_id, set()).add(callback)

        def stop() -> None:
            with self._lock:
                listeners = self._by_job.get(job_id)
                if listeners is not None:
                    listeners.discard(callback)
                    if not listeners:
                        del self._by_job[job_id]

        return stop

    def tell(self, job_id: int) -> None:
        """Call the job's callbacks (with the lock held, from the dispatcher thread)."""
        for callback in list(self._by_job.get(job_id, ())):
            try:
                callback()
            except Exception:  # a listener whose loop has closed
                pass
