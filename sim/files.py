"""Atomic file writes: a crash mid-write leaves the old file or the new one, never a broken one."""

from __future__ import annotations

import os
import stat
import tempfile


def atomic_write(path: str | os.PathLike[str], data: bytes, *, mode: int | None = None) -> None:
    """Write ``data`` to ``path``: temp file in the same directory, flush + fsync, ``os.replace``,
    then fsync the directory so the rename itself is durable.

    On any failure the previous file is untouched and the temp file is removed; the error is
    raised as it came. ``mode``: permission bits of the new file; None keeps those of the file it
    replaces (0o644 for a new one), where ``mkstemp`` alone would give 0o600.
    """
    target = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(target))
    if mode is None:
        try:
            mode = stat.S_IMODE(os.stat(target).st_mode)
        except OSError:
            mode = 0o644
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(target)}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    fsync_directory(directory)


def fsync_directory(directory: str | os.PathLike[str]) -> None:
    """Best effort: make a rename in ``directory`` durable (not every filesystem supports it)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
