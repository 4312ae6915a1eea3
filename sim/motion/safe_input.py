"""Untrusted motion input, read safely (both readers, XML and Webots' ``.motion``): the size
limit ``MAX_FILE_BYTES``, checked before any parsing, bounded file reads, and the locked-down
lxml parser that refuses any DTD or entity (no external data is ever read).
"""

from __future__ import annotations

import os
import re
import stat

from lxml import etree

from sim.motion.errors import _error

MAX_FILE_BYTES = 2_000_000
"""Largest motion input accepted [bytes], checked before any parsing."""

# Any DTD could declare entities, so the markers are refused in every common encoding before
# libxml2 sees them. The tree is checked again after parsing, in case another encoding was used.
_DTD_MARKERS: tuple[bytes, ...] = tuple(
    marker.encode(enc)
    for marker in ("<!DOCTYPE", "<!ENTITY")
    for enc in ("utf-8", "utf-16-le", "utf-16-be", "utf-32-le", "utf-32-be")
)
_DTD_REFUSED = "DTDs and entities are not allowed in motion files (<!DOCTYPE>/<!ENTITY>)"
_DECL_ENCODING = re.compile(r"""\A(\ufeff?<\?xml[^>]*?\bencoding\s*=\s*)(["'])[^"']*\2""")


def _check_size(size: int, source: str, what: str) -> None:
    """Refuse input over MAX_FILE_BYTES, before any parsing."""
    if size > MAX_FILE_BYTES:
        raise _error(source, f"{what} is {size} bytes, over the {MAX_FILE_BYTES}-byte limit "
                     "(MAX_FILE_BYTES)")


def _to_bytes(data: bytes | str, source: str, *, reader: str = "parse_motion", xml: bool = True) -> bytes:
    """The raw document bytes, within the size limit. A str is encoded as UTF-8 (an XML
    document's declared encoding is set to match); ``reader`` names the caller in a TypeError."""
    if isinstance(data, str):
        _check_size(len(data), source, "input")  # each char is at least one byte
        if xml:
            data = _DECL_ENCODING.sub(r"\1\2UTF-8\2", data, count=1)
        data = data.encode("utf-8", "surrogatepass")
    elif isinstance(data, (bytes, bytearray, memoryview)):
        data = bytes(data)
    else:
        raise TypeError(f"{reader} needs bytes or str, got {type(data).__name__}")
    _check_size(len(data), source, "input")
    return data


def _parse_xml(raw: bytes, source: str) -> etree._Element:
    """Parse with a locked-down lxml parser. DTDs/entities are refused before and after parsing."""
    if any(marker in raw for marker in _DTD_MARKERS):
        raise _error(source, _DTD_REFUSED)
    parser = etree.XMLParser(
        resolve_entities=False, no_network=True, load_dtd=False, dtd_validation=False,
        huge_tree=False, remove_comments=True, remove_pis=True,
    )
    try:
        root = etree.fromstring(raw, parser)
    except etree.XMLSyntaxError as exc:
        raise _error(source, f"malformed XML at line {exc.lineno}: {exc.msg}") from None
    except ValueError as exc:  # lxml refuses some inputs (e.g. bad encodings) this way
        raise _error(source, f"malformed XML: {exc}") from None
    docinfo = root.getroottree().docinfo
    if docinfo.doctype or docinfo.internalDTD is not None or docinfo.externalDTD is not None:
        raise _error(source, _DTD_REFUSED)
    if next(root.iter(etree.Entity), None) is not None:
        raise _error(source, _DTD_REFUSED)
    return root


def _read_bounded(path: str | os.PathLike[str], source: str) -> bytes:
    """A regular file's bytes, at most MAX_FILE_BYTES (checked with ``os.stat`` first, and on
    what was read); failures as MotionError naming ``source``. The motion readers share it."""
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):
            raise _error(source, "not a regular file")
        _check_size(info.st_size, source, "file")
        with open(path, "rb") as handle:
            raw = handle.read(MAX_FILE_BYTES + 1)  # bounded even if the file grew meanwhile
    except OSError as exc:
        raise _error(source, f"cannot read file: {exc.strerror or exc}") from None
    _check_size(len(raw), source, "file")
    return raw
