"""A motion file from and to the browser: the session's motion downloaded as Figure 4.1 XML or as
Webots' ``.motion``, and a file of either kind uploaded into the workspace (validated by its
reader; the motion named after the file) and loaded."""

from __future__ import annotations

import re
from pathlib import PurePath

FORMATS = {"Figure 4.1 XML": ".xml", "Webots .motion": ".motion"}
"""What a download may be: its label -> the file's extension."""


def motion_download(storage, name: str, fmt: str, interp: str | None = None) -> tuple[str, bytes]:
    """(file name, bytes) of the stored motion ``name`` in format ``fmt`` (a key of ``FORMATS``);
    a ``.motion`` plays in Webots as the motion plays here with ``interp`` (None: the one it
    records, else simple; ``sim.motion.webots.webots_motion_bytes``)."""
    from sim.motion import webots_motion_bytes

    stored = storage.read_motion(name)
    if FORMATS[fmt] == ".motion":
        return f"{name}.motion", webots_motion_bytes(stored.motion, interp=interp)
    return f"{name}.xml", stored.raw


def upload_name(filename: str) -> str:
    """The motion name of an uploaded file: its stem, outside characters as '_' (64 at most)."""
    stem = re.sub(r"[^A-Za-z0-9_-]", "_", PurePath(filename).stem)[:64]
    return stem or "uploaded"


def store_upload(storage, filename: str, content: bytes) -> str:
    """Write an uploaded ``.xml`` or ``.motion`` file to the workspace as a motion; its name.

    Raises:
        MotionError: the reader's one-line message (nothing is written then).
        InvalidInput: a file that is neither.
    """
    from app.errors import InvalidInput
    from sim.motion import parse_webots_motion

    name = upload_name(filename)
    suffix = PurePath(filename).suffix.lower()
    if suffix == ".motion":
        storage.save_motion(name, parse_webots_motion(content, source=filename))
    elif suffix == ".xml":
        storage.save_motion_xml(name, content)
    else:
        raise InvalidInput(f"{filename}: upload a Figure 4.1 .xml or a Webots .motion file", field="file")
    return name
