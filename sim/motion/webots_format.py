"""Webots' ``.motion`` text format: its lines, fields, header and times (reading and writing),
as Webots' reader accepts it (``cyberbotics/webots`` ``src/controller/c/motion.c``:
``motion_check_file``, ``str_to_time``, ``motion_load``; the shipped
``projects/robots/softbank/nao/motions/*.motion`` are examples)::

    #WEBOTS_MOTION,V1.0,<motor name>,<motor name>,...
    00:00:000,Pose1,0,0.027,-0.505,...
    00:00:040,Pose2,*,0,-0.524,...

* Lines end with ``\\n``; a line is split into fields at ``,`` and ``\\r`` (C ``strtok``), so empty
  fields are skipped, and a CRLF file reads like an LF one. Nothing else is trimmed: spaces are
  part of a motor name or a time (where they are an error).
* Line 1 is the header: the field ``#WEBOTS_MOTION``, the version ``V1.0`` (the only one), then
  one motor name a column (at least one; Webots' Motor device names).
* Each further line is one pose: a time, a pose name (any non-empty field), then exactly one
  field per motor: a number [rad], or ``*``, which means the motor is not commanded in this pose.
* A time is ``[[minutes:]seconds:]milliseconds``, digits only, and counts ``minutes * 60000 +
  seconds * 1000 + milliseconds`` ms (``00:01:040`` is 1.040 s; the fields are not range-checked,
  so ``1500`` is 1.5 s too). Times are integer milliseconds, strictly increasing, the first >= 0.
* The first blank line (no field at all) ends the poses: Webots ignores what follows. There
  are no comment lines (``#`` starts only the header).
* Webots reads a line with ``fgets`` into a 4096-byte buffer, so a line longer than
  ``MAX_LINE_BYTES`` would be split by it: such lines are refused here, on reading and writing.

Its mapping onto a Motion is ``sim.motion.webots`` (import) and ``sim.motion.webots_export``.
"""

from __future__ import annotations

import re

from sim.motion.errors import _error, _quote
from sim.motion.safe_input import _to_bytes as to_bytes

WEBOTS_HEADER = "#WEBOTS_MOTION"
"""First field of a .motion file (motion.c ``HEADER``)."""

WEBOTS_VERSION = "V1.0"
"""The only version Webots reads (motion.c ``VERSION``)."""

MAX_LINE_BYTES = 4094
"""Longest line [bytes, without its ``\\n``] that Webots reads whole: ``fgets`` into its
``MAX_LINE = 4096`` buffer keeps 4095 bytes, the ``\\n`` included."""

_MAX_MS = 99 * 60_000 + 59_999
"""Latest time ``mm:ss:mmm`` can write [ms]: 99:59:999."""

_FIELD_SPLIT = re.compile("[,\r]")
_TIME = re.compile(r"[0-9]{1,9}(?::[0-9]{1,9}){0,2}\Z")  # at most 9 digits: a C int each
_EXPECTED_HEADER = f"'{WEBOTS_HEADER},{WEBOTS_VERSION},<motor names...>'"


def _fields(line: str) -> list[str]:
    """The line's fields as Webots' ``strtok(buffer, ",\\n\\r")`` gives them (empty ones skipped)."""
    return [f for f in _FIELD_SPLIT.split(line) if f]


def _to_bytes(data: bytes | str, source: str) -> bytes:
    return to_bytes(data, source, reader="parse_webots_motion", xml=False)


def _lines(raw: bytes, source: str) -> list[str]:
    """The file's lines (without ``\n``), checked: not empty, no NUL, Webots' line length. Bytes
    that are not UTF-8 are kept as surrogate escapes (Webots compares bytes; see the module
    docstring)."""
    if not raw:
        raise _error(source, f"is empty (a Webots .motion file starts with {_EXPECTED_HEADER})")
    parts = raw.split(b"\n")
    if parts[-1] == b"":
        parts.pop()  # the final newline ends the last line; it does not start another
    lines: list[str] = []
    for number, part in enumerate(parts, start=1):
        if b"\x00" in part:
            raise _error(source, "NUL byte in the line", line=number)
        if len(part) > MAX_LINE_BYTES:
            raise _error(source, f"line is {len(part)} bytes long; Webots reads lines of at most "
                         f"{MAX_LINE_BYTES} bytes (MAX_LINE in motion.c)", line=number)
        lines.append(part.decode("utf-8", "surrogateescape"))
    return lines


def _read_header(line: str, source: str) -> list[str]:
    """Header line -> motor names (at least one; a name may repeat, as Webots allows)."""
    fields = _fields(line)
    if not fields:
        raise _error(source, f"missing header: the first line is blank (expected "
                     f"{_EXPECTED_HEADER})", line=1)
    if fields[0] != WEBOTS_HEADER:
        hint = " (the file starts with a byte order mark)" if fields[0].startswith("\ufeff") else ""
        raise _error(source, f"malformed header: expected {_EXPECTED_HEADER}, got "
                     f"{_quote(line)}{hint}", line=1)
    if len(fields) < 2:
        raise _error(source, f"malformed header: no version after {WEBOTS_HEADER} (expected "
                     f"{_EXPECTED_HEADER})", line=1)
    if fields[1] != WEBOTS_VERSION:
        raise _error(source, f"unsupported version {_quote(fields[1])} in the header (Webots reads "
                     f"{WEBOTS_VERSION} only)", line=1)
    motors = fields[2:]
    if not motors:
        raise _error(source, "the header names no motor (a .motion file needs at least one "
                     "column)", line=1)
    return motors


def _parse_time(field: str, source: str, line: int) -> int:
    """``[[minutes:]seconds:]milliseconds`` -> ms, as motion.c's ``str_to_time``."""
    if re.fullmatch(r"[0-9:]+", field) and any(len(p) > 9 for p in field.split(":")):
        raise _error(source, f"time field {_quote(field)} has more than 9 digits (Webots reads "
                     "each field as a C int, which overflows)", line=line)
    if not _TIME.match(field):
        raise _error(source, f"bad time {_quote(field)} (expected [[minutes:]seconds:]"
                     "milliseconds, digits only, e.g. 00:01:040)", line=line)
    parts = [int(p) for p in field.split(":")]
    parts = [0] * (3 - len(parts)) + parts
    return parts[0] * 60_000 + parts[1] * 1000 + parts[2]


def _format_ms(ms: int) -> str:
    """ms -> ``mm:ss:mmm``."""
    return f"{ms // 60_000:02d}:{ms // 1000 % 60:02d}:{ms % 1000:03d}"


def _check_line_length(line: str, number: int, source: str) -> None:
    """Refuse writing a line Webots' ``fgets`` would split (over ``MAX_LINE_BYTES``)."""
    size = len(line.encode("utf-8"))
    if size > MAX_LINE_BYTES:
        raise _error(source, f"line {number} of the .motion file would be {size} bytes; "
                     f"Webots reads lines of at most {MAX_LINE_BYTES} bytes")
