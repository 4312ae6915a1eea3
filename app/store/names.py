"""What the workspace accepts as names, and how it writes a file.

Motion names are file stems matching ``NAME_PATTERN``, so no name can leave the workspace; job
file names match ``FILE_NAME_REGEX`` (no path, no leading dot). Every write is atomic
(``sim.files.atomic_write``).
"""

from __future__ import annotations

import os
import re
from typing import Any

from app.errors import InvalidInput
from app.jsonsafe import dumps
from sim import files

NAME_PATTERN = r"[A-Za-z0-9_-]{1,64}"
NAME_REGEX = "^" + NAME_PATTERN + "$"
"""A motion name as an anchored pattern (JSON Schema's ``pattern`` is not anchored)."""
_NAME = re.compile(NAME_PATTERN + r"\Z")
FILE_NAME_REGEX = r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}$"
_FILE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}\Z")


def is_name(name: str) -> bool:
    """Whether ``name`` is an allowed motion name (a file stem matching ``NAME_PATTERN``)."""
    return _NAME.match(name) is not None


def check_name(name: object, *, field: str = "name", what: str = "motion name") -> str:
    """Return ``name`` if it is an allowed file stem, else raise InvalidInput naming the field."""
    if not isinstance(name, str) or not _NAME.match(name):
        shown = repr(name) if len(repr(name)) <= 70 else repr(name)[:66] + "...'"
        raise InvalidInput(f"{field}: {what} {shown} is not allowed (use 1 to 64 letters, "
                           "digits, '_' or '-')", field=field)
    return name


def check_file_name(name: object) -> str:
    """Return ``name`` if it is an allowed job file name (no path, no leading dot)."""
    if not isinstance(name, str) or not _FILE_NAME.match(name) or ".." in name:
        raise InvalidInput(f"name: file name {name!r} is not allowed (letters, digits, '_', '-' "
                           "and '.', not starting with '.')", field="name")
    return name


def atomic_write(path: str | os.PathLike[str], data: bytes, *, mode: int = 0o644) -> None:
    """Write ``data`` to ``path`` atomically (``sim.files.atomic_write``: temp file, fsync,
    ``os.replace``, directory fsync). On any failure the previous file is untouched."""
    files.atomic_write(path, data, mode=mode)


def atomic_write_json(path: str | os.PathLike[str], obj: Any) -> None:
    """``atomic_write`` of ``obj`` as JSON (non-finite numbers become null)."""
    atomic_write(path, dumps(obj, indent=2).encode("utf-8") + b"\n")
