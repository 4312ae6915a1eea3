"""Retention: which job files a workspace lets go, oldest first, and saying which.

A job keeps its files in ``jobs/<id>/`` (a 120 s regular run 79 MB, a pipeline of it 243 MB), and
nothing else ever deletes them. A :class:`Policy` bounds them: the ended jobs' files together
at most ``max_bytes`` (the oldest jobs' go first, by when they ended), and files of jobs that
ended more than ``older_than_s`` ago go whatever the total. The newest ``keep_last`` ended jobs
keep theirs whatever the policy (the run one has just made is not taken from under its user),
and a queued or running job is never touched.

A job whose files went keeps its record (the history row: specification, state, summary) and
its ``motion.xml``, what it played, so it can be queued again; its ``files`` say what is left.
``counterbalance gc`` applies a policy to a workspace no server holds; ``counterbalance serve
--quota-mb N`` applies ``Policy(max_bytes=N MB)`` after every job that ends.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from app.store.storage import TERMINAL_STATES, Storage

KEPT = "motion.xml"
"""The file a job keeps whatever the policy: what it played (at most 2 MB)."""


@dataclass(frozen=True)
class Policy:
    """What a workspace keeps of its ended jobs' files.

    Attributes:
        max_bytes: The ended jobs' files together at most this [bytes] (None: no bound).
        older_than_s: Files of jobs that ended longer ago than this go [s] (None: no age limit).
        keep_last: The newest ended jobs that keep their files whatever the bounds.
    """

    max_bytes: int | None = None
    older_than_s: float | None = None
    keep_last: int = 1

    def __post_init__(self) -> None:
        if self.max_bytes is not None and self.max_bytes < 0:
            raise ValueError(f"max_bytes: must be >= 0, got {self.max_bytes}")
        if self.older_than_s is not None and self.older_than_s < 0:
            raise ValueError(f"older_than_s: must be >= 0, got {self.older_than_s}")
        if self.keep_last < 0:
            raise ValueError(f"keep_last: must be >= 0, got {self.keep_last}")


@dataclass(frozen=True)
class JobFiles:
    """One ended job's files on disk: its id, kind, when it ended, the bytes it could free."""

    id: int
    kind: str
    finished: float
    bytes: int


@dataclass(frozen=True)
class Plan:
    """What a policy removes (oldest first) and what the ended jobs' files total before and after [bytes]."""

    remove: tuple[JobFiles, ...]
    total_bytes: int
    left_bytes: int


def _size(folder: Path) -> int:
    """Bytes of the files under ``folder`` but the one a job keeps."""
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file() and p.name != KEPT)


def ended_jobs(storage: Storage) -> list[JobFiles]:
    """The ended jobs that hold files beyond their motion, oldest first (by when they ended)."""
    out = []
    for row in storage.history.ids_and_states():
        job_id, kind, state, finished = row
        folder = storage.jobs_dir / str(job_id)
        if state not in TERMINAL_STATES or not folder.is_dir():
            continue
        size = _size(folder)
        if size:
            out.append(JobFiles(job_id, kind, finished or 0.0, size))
    return sorted(out, key=lambda j: (j.finished, j.id))


def plan(storage: Storage, policy: Policy, *, now: float | None = None) -> Plan:
    """The jobs ``policy`` removes the files of, oldest first."""
    now = time.time() if now is None else now
    jobs = ended_jobs(storage)
    total = sum(j.bytes for j in jobs)
    newest = {j.id for j in jobs[len(jobs) - policy.keep_last:]} if policy.keep_last else set()
    left, remove = total, []
    for job in jobs:  # oldest first
        if job.id in newest:
            continue
        old = policy.older_than_s is not None and now - job.finished > policy.older_than_s
        over = policy.max_bytes is not None and left > policy.max_bytes
        if old or over:
            remove.append(job)
            left -= job.bytes
    return Plan(tuple(remove), total, left)


def collect(storage: Storage, policy: Policy, *, dry_run: bool = False,
            say: Callable[[str], None] = print, now: float | None = None,
            removed: Callable[[int, list[str]], None] | None = None) -> Plan:
    """Remove the files ``plan`` names (all but ``motion.xml``), record what each job has left
    (and tell ``removed(job_id, files_left)``), and say each removal and the total (``say``: one
    line each)."""
    found = plan(storage, policy, now=now)
    verb = "would remove" if dry_run else "removed"
    for job in found.remove:
        ended = time.strftime("%Y-%m-%d %H:%M", time.localtime(job.finished)) if job.finished else "?"
        if not dry_run:
            folder = storage.jobs_dir / str(job.id)
            for path in folder.iterdir():
                if path.name == KEPT:
                    continue
                if path.is_dir():
                    shutil.rmtree(path, ignore_errors=True)
                else:
                    path.unlink(missing_ok=True)
            left = [KEPT] if (folder / KEPT).is_file() else []
            storage.history.update(job.id, files=left)
            if removed is not None:
                removed(job.id, left)
        say(f"{verb} the files of job {job.id} ({job.kind}, ended {ended}): {job.bytes / 1e6:.1f} MB")
    say(f"job files: {found.total_bytes / 1e6:.1f} MB, {verb} {len(found.remove)} jobs' "
        f"({(found.total_bytes - found.left_bytes) / 1e6:.1f} MB), {found.left_bytes / 1e6:.1f} MB left")
    return found
