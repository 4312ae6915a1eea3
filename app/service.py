"""The application service: every use case the API's routers, the browser view and the command
line share, on one session, its workspace and its jobs.

An adapter (``app.api``, ``web``) calls only this: it never reaches into the storage or the job
manager. A job comes back as a frozen :class:`JobRecord`; a motion as the store's frozen
``StoredMotion``; the session's values as sim's frozen ``Environment`` and ``CorrectionConfig``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from app.errors import Conflict, InvalidInput, NotFound
from app.jobs import kinds
from app.jobs.manager import JobManager
from app.jobs.worker import STAGING
from app.session import Session, body_names
from app.store.storage import TERMINAL_STATES, MotionInfo, Storage, StoredMotion
from sim.counterbalance import CorrectionConfig
from sim.environment import Environment
from sim.motion import Motion

CORRECTING_KINDS = tuple(name for name, k in kinds.KINDS.items() if k.corrects)
"""Job kinds whose folder holds a corrected motion (corrected.xml) for the actual run."""


@dataclass(frozen=True)
class SweepProgress:
    """A sweep job's cells so far: its definition (the folder's sweep.json; None until the job
    has written it) and the rows its journal holds, in the order the cells ended."""

    definition: dict[str, Any] | None
    rows: tuple[dict[str, Any], ...]


def _frozen(value: Any) -> Any:
    """``value`` read-only all the way down: mappings as MappingProxyType, lists as tuples."""
    if isinstance(value, Mapping):
        return MappingProxyType({k: _frozen(v) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return tuple(_frozen(v) for v in value)
    return value


def _plain(value: Any) -> Any:
    """A :func:`_frozen` value as JSON-ready dicts and lists again."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


@dataclass(frozen=True)
class JobRecord:
    """One job as the service reports it (a copy: later changes of the job make new records).

    ``spec`` holds what it runs (motion, preset, robot, environment, settings), ``progress``
    its fraction done [0, 1], iteration and FZMP count; ``created``/``started``/``finished`` are
    Unix times [s]; ``version`` grows with every change of the job (0 for a job read back from the
    history)."""

    id: int
    kind: str
    state: str
    spec: Mapping[str, Any]
    files: tuple[str, ...]
    summary: Mapping[str, Any] | None
    progress: Mapping[str, Any]
    error: str | None
    created: float
    started: float | None
    finished: float | None
    cancel_requested: bool
    version: int

    @classmethod
    def of(cls, snapshot: Mapping[str, Any]) -> JobRecord:
        """The record of a job manager's snapshot (a deep copy, read-only: a change to it raises)."""
        return cls(id=snapshot["id"], kind=snapshot["kind"], state=snapshot["state"],
                   spec=_frozen({k: snapshot[k] for k in ("motion", "preset", "robot", "environment", "settings")}),
                   files=tuple(snapshot["files"]), summary=_frozen(snapshot["summary"]),
                   progress=_frozen(snapshot["progress"]),
                   error=snapshot["error"], created=snapshot["created"], started=snapshot["started"],
                   finished=snapshot["finished"], cancel_requested=snapshot["cancel_requested"],
                   version=snapshot["version"])

    @property
    def ended(self) -> bool:
        return self.state in TERMINAL_STATES

    def to_dict(self) -> dict[str, Any]:
        """The job as the API answers it (the snapshot's keys, in its order)."""
        return {"id": self.id, "kind": self.kind, "motion": self.spec["motion"], "preset": self.spec["preset"],
                "robot": self.spec["robot"], "state": self.state, "progress": _plain(self.progress),
                "summary": _plain(self.summary), "error": self.error, "files": list(self.files),
                "environment": _plain(self.spec["environment"]), "settings": _plain(self.spec["settings"]),
                "created": self.created, "started": self.started, "finished": self.finished,
                "cancel_requested": self.cancel_requested, "version": self.version}


class Service:
    """The use cases on one session (its motion, environment and settings), its workspace and its
    jobs.

    Args:
        session: The working state; its storage and job manager are the service's.
    """

    def __init__(self, session: Session) -> None:
        self.session = session
        self._storage: Storage = session.storage
        self._jobs: JobManager = session.jobs

    @classmethod
    def on(cls, storage: Storage, jobs: JobManager | None = None) -> Service:
        """A service on a new session of ``storage`` (and ``jobs``, made on it if None)."""
        return cls(Session(storage, jobs))

    # -- lifecycle ------------------------------------------------------------------------------

    def start(self, *, warm: bool = False) -> None:
        """Claim the workspace and start the job manager (``warm``: start the worker now)."""
        self.session.start(warm=warm)

    def close(self) -> None:
        self.session.close()

    def health(self) -> dict[str, Any]:
        """Liveness: the workspace, the queue and worker's status, the job kinds (name ->
        description)."""
        return {"status": "ok", "workspace": str(self._storage.root), **self._jobs.status(),
                "kinds": {name: k.description for name, k in kinds.KINDS.items()}}

    # -- the session's state ----------------------------------------------------------------------

    @property
    def revision(self) -> int:
        """Bumped by every change of :meth:`state`."""
        return self.session.revision

    def state(self) -> dict[str, Any]:
        """The loaded robot and motion, the environment and the settings."""
        return self.session.to_dict()

    def to_dict(self) -> dict[str, Any]:
        """:meth:`state` (the name the session's own answer has)."""
        return self.session.to_dict()

    @property
    def motion(self) -> str:
        """The name of the session's motion."""
        return self.session.motion

    @property
    def robot(self) -> str:
        """The robot of the session's motion (``sim.robots``)."""
        return self.session.robot

    @property
    def environment(self) -> Environment:
        return self.session.environment

    @property
    def settings(self) -> CorrectionConfig:
        return self.session.settings

    def set_environment(self, changes: Mapping[str, Any]) -> Environment:
        """A partial update of the environment (InvalidInput naming a refused field)."""
        return self.session.set_environment(changes)

    def set_settings(self, changes: Mapping[str, Any]) -> CorrectionConfig:
        """A partial update of the correction settings (InvalidInput naming a refused field)."""
        return self.session.set_settings(changes)

    def load_motion(self, name: str) -> str:
        """Make ``name`` the session's motion (InvalidInput, NotFound)."""
        return self.session.load_motion(name)

    def set_robot(self, robot: str) -> str:
        """Switch to ``robot``'s stand (InvalidInput naming the robots)."""
        return self.session.set_robot(robot)

    def saved_state(self) -> dict[str, Any]:
        """The session's state as the workspace last saved it ({} if never)."""
        return self._storage.load_session_state()

    def load(self, motion: str | None = None, robot: str | None = None) -> dict[str, Any]:
        """Load ``motion`` (checked to be ``robot``'s when both are given) or ``robot``'s stand;
        returns :meth:`state`. Raises InvalidInput, NotFound."""
        if motion is None and robot is None:
            raise InvalidInput("give a motion or a robot to load", field="motion")
        if motion is not None:
            if robot is not None and self._storage.exists(motion):
                found = self._storage.read_motion(motion).motion.robot
                if found != robot:
                    raise InvalidInput(f"robot: motion {motion!r} is for robot {found}, not {robot}",
                                       field="robot")
            self.session.load_motion(motion)
        else:
            assert robot is not None  # one of the two is given (checked above)
            self.session.set_robot(robot)
        return self.state()

    # -- motions ----------------------------------------------------------------------------------

    def motions(self) -> list[MotionInfo]:
        """Every motion: the workspace's and the shipped templates, each once."""
        return self._storage.list_motions()

    def motion_exists(self, name: str) -> bool:
        return self._storage.exists(name)

    def read_motion(self, name: str) -> StoredMotion:
        """A stored motion (NotFound; a file that cannot be read raises with its ETag)."""
        return self._storage.read_motion(name)

    def motion_etag(self, name: str) -> str | None:
        """The ETag of the file ``name`` is read from now (None if there is none)."""
        return self._storage.current_etag(name)

    def save_motion(self, name: str, motion: Motion, *, if_match: str | None = None,
                    if_none_match: str | None = None) -> tuple[StoredMotion, bool]:
        """Write a whole motion; (what is stored, whether it was created)."""
        return self._storage.save_motion(name, motion, if_match=if_match, if_none_match=if_none_match)

    def save_motion_xml(self, name: str, raw: bytes, *, if_match: str | None = None,
                        if_none_match: str | None = None) -> tuple[StoredMotion, bool]:
        """Write a motion's XML as given; (what is stored, whether it was created)."""
        return self._storage.save_motion_xml(name, raw, if_match=if_match, if_none_match=if_none_match)

    def update_motion(self, name: str, change: Callable[[Motion], Motion], *,
                      if_match: str | None = None) -> StoredMotion:
        """Read, change and write back a motion (one writer at a time)."""
        return self._storage.update_motion(name, change, if_match=if_match)

    def copy_motion(self, name: str, to: str) -> StoredMotion:
        return self._storage.copy_motion(name, to)

    def delete_motion(self, name: str, *, if_match: str | None = None) -> bool:
        """Remove the workspace's file; True if a template of that name is left."""
        return self._storage.delete_motion(name, if_match=if_match)

    # -- jobs -------------------------------------------------------------------------------------

    def submit(self, kind: str, *, motion: str | None = None, preset: str | None = None,
               environment: Mapping[str, Any] | None = None, settings: Mapping[str, Any] | None = None,
               options: Mapping[str, Any] | None = None) -> JobRecord:
        """Queue a job on the session's values with the overrides (``Session.submit``)."""
        return JobRecord.of(self.session.submit(kind, motion=motion, preset=preset, environment=environment,
                                                settings=settings, options=options))

    def job(self, job_id: int) -> JobRecord:
        """A job of this server or the history (NotFound)."""
        return JobRecord.of(self._jobs.get(job_id))

    def jobs(self, *, limit: int = 100, offset: int = 0) -> list[JobRecord]:
        """Jobs, newest first."""
        return [JobRecord.of(s) for s in self._jobs.list(limit=limit, offset=offset)]

    @property
    def jobs_revision(self) -> int:
        """Bumped by every change of a job of this server."""
        return self._jobs.revision

    def job_listing(self, encode: Callable[[dict[str, Any]], bytes], *, limit: int = 100, offset: int = 0,
                    cached_only: bool = False) -> bytes | None:
        """The jobs list as a JSON array of ``encode``'s answers, each job encoded once per change
        (None with ``cached_only`` if a job is not encoded yet)."""
        return self._jobs.listing(encode, limit=limit, offset=offset, cached_only=cached_only)

    def cancel(self, job_id: int) -> JobRecord:
        """Cancel a job (a queued one at once; Conflict if it has ended)."""
        return JobRecord.of(self._jobs.cancel(job_id))

    def frame(self, job_id: int) -> dict[str, Any] | None:
        """The latest live frame of a job (None if none yet)."""
        return self._jobs.frame(job_id)

    def listen_frames(self, job_id: int, callback: Callable[[], object]) -> Callable[[], None]:
        """Call ``callback`` after each new frame of the job; returns the un-listen function."""
        return self._jobs.listen_frames(job_id, callback)

    def job_file(self, job_id: int, name: str, files: list[str] | tuple[str, ...] | None = None) -> Path:
        """A file the job recorded (NotFound if it has none of that name); ``files``: the job's
        files as the caller last saw them (None: as the job has them now)."""
        recorded = list(self.job(job_id).files) if files is None else list(files)
        return self._storage.job_file(job_id, name, recorded)

    def running_job(self) -> int | None:
        """The id of the job the worker runs now, None if none."""
        return self._jobs.status().get("running")

    def trace(self, job_id: int) -> Path:
        """The job's per-step trace (``trace.csv``; NotFound if it has none)."""
        job = self.job(job_id)
        if "trace.csv" not in job.files:
            raise NotFound(f"job {job_id} has no trace (state: {job.state})")
        return self._storage.job_file(job_id, "trace.csv", list(job.files))

    def progress_folder(self, job_id: int, state: str) -> Path:
        """Where a job in ``state`` has its files as it runs (a sweep's journal, an optimiser's
        generations): the worker's staging folder while the job is active, its folder after (the
        manager moves the files there when the job ends)."""
        folder = self._storage.job_dir(job_id)
        staging = folder / STAGING
        return staging if state not in TERMINAL_STATES and staging.is_dir() else folder

    def sweep_progress(self, job_id: int, state: str) -> SweepProgress:
        """The cells a sweep job in ``state`` has run so far (read from its folder: the staging
        folder while it runs)."""
        folder = self.progress_folder(job_id, state)
        try:
            definition = json.loads((folder / "sweep.json").read_text())
        except (OSError, ValueError):
            return SweepProgress(None, ())
        rows = []
        try:
            for line in (folder / "journal.jsonl").read_text().splitlines():
                try:
                    rows.append(json.loads(line)["row"])
                except (ValueError, KeyError):
                    continue  # a line being written
        except OSError:
            pass
        return SweepProgress(definition, tuple(rows))

    def generations(self, job_id: int) -> str | None:
        """The text of an optimising job's generations journal (``kinds.GENERATIONS_JOURNAL``):
        the staged one while it runs, else its folder's; None if it has none."""
        folder = self._storage.job_dir(job_id)
        for where in (folder / STAGING, folder):
            try:
                return (where / kinds.GENERATIONS_JOURNAL).read_text(encoding="utf-8")
            except OSError:
                continue
        return None

    @staticmethod
    def presets() -> tuple[str, ...]:
        """The experiment preset names."""
        return kinds.presets()

    @staticmethod
    def body_names(robot: str) -> tuple[str, ...]:
        """The robot model's bodies (what a push may name)."""
        return body_names(robot)

    def play_corrected(self) -> tuple[str, JobRecord]:
        """Save the corrected motion of the newest correcting job that is done as
        ``<motion>_corrected`` and queue its actual run; (the motion's name, the job). Conflict
        if no job has made one."""
        for job in self._jobs.list(limit=200):
            files = job.get("files") or []
            if job["state"] == "done" and job["kind"] in CORRECTING_KINDS and "corrected.xml" in files:
                break
        else:
            raise Conflict("no corrected motion yet: run compensation iterations, the "
                           "pipeline or an experiment first")
        raw = self._storage.job_file(job["id"], "corrected.xml", files).read_bytes()
        name = f"{job['motion']}_corrected"[:60]
        self._storage.save_motion_xml(name, raw)
        return name, self.submit("actual", motion=name)
