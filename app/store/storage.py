"""Storage: shipped motion templates, the workspace of edits and results, and the run history.

Workspace layout (``counterbalance serve --workspace DIR``; the default is ``./workspace``, i.e.
``DEFAULT_WORKSPACE`` resolved against the directory the server is started from)::

    DIR/
      motions/<name>.xml        edited, copied and uploaded motions (they shadow a template)
      jobs/<id>/                one folder per job: motion.xml (what it played), trace.csv,
                                summary.json, and whatever else its kind writes
      history.sqlite3           run history: one row per job (settings, state, summary, files)
      session.json              the session's loaded motion, environment and correction settings
      .lock                     held (flock) by the one server working on this workspace

Rules:

* The shipped motions in ``motions/`` at the repository root are templates and are never
  written. Editing a template writes the edit to ``DIR/motions/<name>.xml``; a workspace motion
  shadows the template of the same name, and deleting it brings the template back.
* Motion names are file stems matching ``[A-Za-z0-9_-]{1,64}``, so no name can leave the
  workspace. Job file names match ``[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}`` and must be files the
  job recorded.
* Every write is atomic: a temp file in the same directory, flush + fsync, ``os.replace``, then
  an fsync of the directory. A crash mid-write leaves the old file or the new one, never a
  broken one (stray ``.*.tmp`` files are removed when a server opens the workspace).
* Motion versions are identified by an ETag: the SHA-256 of the file's bytes. A write given an
  ``If-Match`` that no longer matches is refused (``PreconditionFailed``) and changes nothing
  (``app.store.preconditions``; checked here, under the storage's lock, so no write slips between).

The run history is ``app.store.history``; JSON-safe numbers are ``app.jsonsafe``.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import stat
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.errors import Conflict, NotFound, TooLarge, WorkspaceBusy
from app.store.history import History
from app.store.limits import check_stored_size
from app.store.names import atomic_write, atomic_write_json, check_file_name, check_name, is_name
from app.store.preconditions import check_preconditions, etag_of, etag_of_digest
from sim import files
from sim.errors import MotionError
from sim.motion import MAX_FILE_BYTES, Motion, motion_to_bytes, parse_motion

TEMPLATES_DIR = Path(__file__).resolve().parents[2] / "motions"
"""The shipped motions (templates), never written."""

DEFAULT_WORKSPACE = Path("workspace")
"""Default workspace, relative to the current directory (CLI ``--workspace DIR``)."""

TERMINAL_STATES = ("done", "failed", "cancelled")
ACTIVE_STATES = ("queued", "running")


def robot_folders() -> dict[str, str | Path]:
    """Robot -> the folder of the templates holding its shipped motions (robots with one), or
    the absolute directory of a robot that ships its own (``RobotSpec.motions_dir``)."""
    from sim.robots import ROBOT_NAMES, robot_spec

    specs = [robot_spec(r) for r in ROBOT_NAMES]
    return {s.name: s.motions_dir or s.walk_files for s in specs if s.motions_dir or s.walk_files}


# --------------------------------------------------------------------------------------------
# Motions


@dataclass(frozen=True)
class StoredMotion:
    """One motion as stored.

    Attributes:
        name: File stem.
        origin: ``"workspace"`` (an edit or a motion of the workspace) or ``"template"``.
        has_template: Whether a shipped template of this name exists.
        motion: The parsed, validated motion.
        raw: The file's bytes.
        etag: ``etag_of(raw)``.
    """

    name: str
    origin: str
    has_template: bool
    motion: Motion
    raw: bytes
    etag: str


@dataclass(frozen=True)
class MotionInfo:
    """A motion in the listing: ``template`` (a shipped file exists), ``edited`` (a workspace
    file exists, shadowing the template if there is one)."""

    name: str
    template: bool
    edited: bool

    @property
    def origin(self) -> str:
        return "workspace" if self.edited else "template"


class Storage:
    """The templates directory, a workspace directory and its run history.

    Args:
        workspace: The workspace directory (created if missing).
        templates: Directory of the shipped motions (read only).
    """

    def __init__(self, workspace: str | os.PathLike[str] = DEFAULT_WORKSPACE, *,
                 templates: str | os.PathLike[str] = TEMPLATES_DIR) -> None:
        self.root = Path(workspace).resolve()
        self.templates = Path(templates).resolve()
        self.motions_dir = self.root / "motions"
        self.jobs_dir = self.root / "jobs"
        for d in (self.root, self.motions_dir, self.jobs_dir):
            d.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        self._lock_fd: int | None = None
        self.history = History(self.root / "history.sqlite3")

    # -- exclusive use ----------------------------------------------------------------------

    def acquire(self) -> None:
        """Claim the workspace for this server (flock on ``.lock``) and tidy stray temp files.

        Raises:
            WorkspaceBusy: another live server holds it.
        """
        if self._lock_fd is not None:
            return
        fd = os.open(self.root / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "?"
            os.close(fd)
            raise WorkspaceBusy(f"workspace {self.root} is in use by another server (pid {holder})") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self._lock_fd = fd
        for stray in self.motions_dir.glob(".*.tmp"):
            stray.unlink(missing_ok=True)
        # what a worker wrote for a job no server recorded as done (app.jobs.worker.STAGING)
        for staging in self.jobs_dir.glob("*/.run"):
            shutil.rmtree(staging, ignore_errors=True)

    def release(self) -> None:
        """Give the workspace up (closes the lock file)."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None
        self.history.close()

    # -- motions ----------------------------------------------------------------------------

    def _template_path(self, name: str) -> Path:
        # Another robot's shipped motions live in its directory (motions/hoap2/walk.xml) and are
        # served as "<robot>_<stem>" (hoap2_walk), so names stay flat and unique.
        for robot, folder in robot_folders().items():
            if name.startswith(f"{robot}_") and len(name) > len(robot) + 1:
                path = self.templates / folder / f"{name[len(robot) + 1:]}.xml"
                if path.is_file():
                    return path
        return self.templates / f"{name}.xml"

    def _workspace_path(self, name: str) -> Path:
        return self.motions_dir / f"{name}.xml"

    def list_motions(self) -> list[MotionInfo]:
        """Every motion name, sorted, with where it lives. Files with other names are ignored."""
        def stems(directory: Path, prefix: str = "") -> set[str]:
            return {prefix + p.stem for p in directory.glob("*.xml")
                    if is_name(prefix + p.stem) and p.is_file()}
        shipped, edited = stems(self.templates), stems(self.motions_dir)
        for robot, folder in robot_folders().items():
            shipped |= stems(self.templates / folder, f"{robot}_")
        return [MotionInfo(n, n in shipped, n in edited) for n in sorted(shipped | edited)]

    def exists(self, name: str) -> bool:
        check_name(name)
        return self._workspace_path(name).is_file() or self._template_path(name).is_file()

    def read_motion(self, name: str) -> StoredMotion:
        """The workspace motion ``name``, else the template.

        Raises:
            InvalidInput: a bad name. NotFound: no such motion. MotionError: an invalid file.
        """
        check_name(name)
        has_template = self._template_path(name).is_file()
        for origin, path in (("workspace", self._workspace_path(name)),
                             ("template", self._template_path(name))):
            try:
                raw = _read_bounded(path, name)
                if raw is None:
                    continue
                motion = parse_motion(raw, source=name)
            except MotionError as exc:
                # the file exists but cannot be served: its ETag still names it, so that a
                # client can overwrite or delete it with If-Match (``app.api.deps`` sends it)
                exc.etag = _file_etag(path)  # type: ignore[attr-defined]  # a dynamic attribute deps reads
                raise
            return StoredMotion(name, origin, has_template, motion, raw, etag_of(raw))
        raise NotFound(f"motion {name!r} not found")

    def current_etag(self, name: str) -> str | None:
        """ETag of the file served as ``name`` (workspace, else template), None if neither exists.

        The file is hashed, not parsed, and whatever its size, so even a motion no read accepts
        (too large, invalid) can be overwritten or deleted.
        """
        check_name(name)
        for path in (self._workspace_path(name), self._template_path(name)):
            etag = _file_etag(path)
            if etag is not None:
                return etag
        return None

    def save_motion(self, name: str, motion: Motion, *, if_match: str | None = None,
                    if_none_match: str | None = None) -> tuple[StoredMotion, bool]:
        """Write ``motion`` to the workspace as ``name`` (serialized as Figure 4.1 XML).

        Returns:
            The stored motion and whether the name is new (no template, no workspace file).
        """
        return self._write(name, motion_to_bytes(motion), motion, if_match, if_none_match)

    def save_motion_xml(self, name: str, raw: bytes, *, if_match: str | None = None,
                        if_none_match: str | None = None) -> tuple[StoredMotion, bool]:
        """Validate an uploaded XML document with the motion reader and store it as it is."""
        check_name(name)
        if len(raw) > MAX_FILE_BYTES:
            raise TooLarge(f"motion XML is {len(raw)} bytes, over the {MAX_FILE_BYTES}-byte limit")
        motion = parse_motion(raw, source=name)
        return self._write(name, bytes(raw), motion, if_match, if_none_match)

    def update_motion(self, name: str, change: Callable[[Motion], Motion], *,
                      if_match: str | None = None) -> StoredMotion:
        """Read, change and write ``name`` under the lock, so concurrent edits cannot interleave."""
        with self._lock:
            current = self.read_motion(name)
            # the change is checked first (a bad SEQ or index is 422 whatever the If-Match): RFC
            # 9110 evaluates preconditions after the request's own checks
            changed = change(current.motion)
            check_preconditions(current.etag, if_match=if_match, what=f"motion {name!r}")
            stored, _ = self._write(name, motion_to_bytes(changed), changed, None, None)
            return stored

    def copy_motion(self, name: str, to: str) -> StoredMotion:
        """Copy motion ``name`` (as served: edit or template) to the new workspace name ``to``."""
        check_name(to, field="to")
        with self._lock:
            source = self.read_motion(name)
            if self.exists(to):
                raise Conflict(f"to: motion {to!r} already exists")
            stored, _ = self._write(to, source.raw, source.motion, None, None)
            return stored

    def delete_motion(self, name: str, *, if_match: str | None = None) -> bool:
        """Remove the workspace file of ``name``. Returns whether a template remains under it.

        The file is hashed, not read as a motion, so any file there goes, whatever its size or
        content.

        Raises:
            NotFound: no workspace file (templates cannot be deleted).
        """
        check_name(name)
        with self._lock:
            has_template = self._template_path(name).is_file()
            etag = _file_etag(self._workspace_path(name))
            if etag is None:
                if has_template:
                    raise NotFound(f"motion {name!r} has no workspace file to delete (templates are "
                                   "never deleted)")
                raise NotFound(f"motion {name!r} not found")
            check_preconditions(etag, if_match=if_match, what=f"motion {name!r}")
            self._workspace_path(name).unlink()
            files.fsync_directory(self.motions_dir)
            return has_template

    def _write(self, name: str, raw: bytes, motion: Motion, if_match: str | None,
               if_none_match: str | None) -> tuple[StoredMotion, bool]:
        check_name(name)
        check_stored_size(name, raw, motion)  # before the lock and before anything is written
        with self._lock:
            current = self.current_etag(name)
            check_preconditions(current, if_match=if_match, if_none_match=if_none_match,
                                what=f"motion {name!r}")
            atomic_write(self._workspace_path(name), raw)
            stored = StoredMotion(name, "workspace", self._template_path(name).is_file(), motion,
                                  raw, etag_of(raw))
            return stored, current is None

    # -- session state ----------------------------------------------------------------------

    def load_session_state(self) -> dict[str, Any]:
        """The saved session state, or {} if none (or unreadable)."""
        try:
            data = json.loads((self.root / "session.json").read_text("utf-8"))
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) else {}

    def save_session_state(self, state: dict[str, Any]) -> None:
        atomic_write_json(self.root / "session.json", state)

    # -- job files --------------------------------------------------------------------------

    def job_dir(self, job_id: int) -> Path:
        """The folder of job ``job_id`` (created)."""
        path = self.jobs_dir / str(int(job_id))
        path.mkdir(parents=True, exist_ok=True)
        return path

    def job_file(self, job_id: int, name: str, recorded: list[str]) -> Path:
        """Path of a file of a job; only the files the job recorded are served.

        Raises:
            InvalidInput: a name with a path or other characters. NotFound: no such file.
        """
        check_file_name(name)
        path = self.jobs_dir / str(int(job_id)) / name
        if name not in recorded or not path.is_file():
            raise NotFound(f"job {job_id} has no file {name!r} (files: {', '.join(recorded) or 'none'})")
        return path


def _file_etag(path: Path) -> str | None:
    """``etag_of`` the bytes of a regular file, read in blocks (any size); None if there is none."""
    try:
        with open(path, "rb") as handle:
            if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):
                return None
            digest = hashlib.sha256()
            while block := handle.read(1 << 20):
                digest.update(block)
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
        return None
    except OSError as exc:
        raise MotionError(f"{path.stem}: cannot read file: {exc.strerror or exc}") from None
    return etag_of_digest(digest)


def _read_bounded(path: Path, name: str) -> bytes | None:
    """The bytes of a regular file (None if it does not exist), refusing oversized files."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise MotionError(f"{name}: cannot read file: {exc.strerror or exc}") from None
    if not stat.S_ISREG(info.st_mode):
        return None
    with open(path, "rb") as handle:
        raw = handle.read(MAX_FILE_BYTES + 1)
    if len(raw) > MAX_FILE_BYTES:
        raise MotionError(f"{name}: file is over the {MAX_FILE_BYTES}-byte limit (MAX_FILE_BYTES)")
    return raw
