"""The jobs list as the API sends it, encoded once per change: a job manager's listings keyed
by (limit, offset), each job's element by its version."""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from app.jobs.records import snapshot_of_row


class Listing:
    """Encoded listings of one job manager: per (limit, offset) the job ids (they change only when
    a job is queued) and the bytes at a revision; per (job id, version) each job's element."""

    PIECES = 5000
    # ``manager``: the JobManager whose listings these are (its lock, live jobs and history)

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._ids: dict[tuple[int, int], list[int]] = {}
        self._answers: dict[tuple[int, int, Any], tuple[int, bytes]] = {}
        self._pieces: OrderedDict[tuple[int, int, Any], bytes] = OrderedDict()

    def new_job(self) -> None:
        with self._lock:
            self._ids.clear()

    def get(self, manager: Any, encode: Callable[[dict[str, Any]], bytes], limit: int, offset: int,
            cached_only: bool) -> bytes | None:
        revision = manager.revision
        with self._lock:
            answer = self._answers.get((limit, offset, encode))
            if answer is not None and answer[0] == revision:
                return answer[1]
            ids = self._ids.get((limit, offset))
        if ids is None:
            if cached_only:
                return None
            ids = manager.storage.history.ids(limit=limit, offset=offset)
        with manager._cond:  # the live snapshots, and the revision they are at
            revision = manager.revision
            live = {i: manager._jobs[i] for i in ids if i in manager._jobs}
            snapshots = {i: (job.version, job.snapshot) for i, job in live.items()}
        with self._lock:
            # a history row's element is keyed apart (-1) from a live job's versions
            keys = [(i, snapshots[i][0] if i in snapshots else -1, encode) for i in ids]
            missing = [k for k in keys if k not in self._pieces]
        rows = [k[0] for k in missing if k[0] not in snapshots]
        if rows and cached_only:
            return None
        found = {r["id"]: r for r in manager.storage.history.get_many(rows)} if rows else {}
        made = {}
        for key in missing:
            i = key[0]
            if i in snapshots:
                made[key] = encode(snapshots[i][1]())
            elif i in found:
                made[key] = encode(snapshot_of_row(found[i]))
        with self._lock:
            for key, piece in made.items():
                self._pieces[key] = piece
            pieces = []
            for key in keys:
                if key in self._pieces:
                    self._pieces.move_to_end(key)
                    pieces.append(self._pieces[key])
            while len(self._pieces) > self.PIECES:
                self._pieces.popitem(last=False)
            body = b"[" + b",".join(pieces) + b"]"
            self._ids[(limit, offset)] = ids
            self._answers[(limit, offset, encode)] = (revision, body)
            if len(self._answers) > 16:
                self._answers.pop(next(iter(self._answers)))
        return body
