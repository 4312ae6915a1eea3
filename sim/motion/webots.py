"""Webots' own ``.motion`` files: import to a Motion (Figure 4.1 semantics) and export from one.

The format, as Webots' reader accepts it (``cyberbotics/webots`` ``src/controller/c/motion.c``:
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

Where Webots accepts what this reader refuses, the refusal and its message (each a one-line
MotionError naming the file and line):

* a value that is not a whole decimal number, ``non-numeric value '0.5x' ... (expected a number
  or '*')``: Webots' ``sscanf`` would read 0.5 and drop the rest;
* lines after the first blank line, ``pose after the blank line N (Webots stops reading at the
  first blank line and would ignore it; ...)``: Webots ignores them;
* a motor the robot does not have, ``unknown Webots motor 'X' for robot hoap2 (...)``: Webots
  ignores its column with a warning;
* a value outside the joint's limits, ``value 3.0 (motor 'lleg_joint_4') is outside the limits
  [...]``: Webots clips the target to the motor's minPosition/maxPosition;
* non-finite values (``nan``, ``inf``): Webots would command them;
* a file with a single pose, at 00:00:000, ``has only the pose at 00:00:000; a motion needs at
  least one later pose``: Webots sets those targets once (a motion of length 0); a Figure 4.1
  motion needs a via point after t = 0;
* a time field of more than 9 digits, ``time field '1234567890' has more than 9 digits (Webots
  reads each field as a C int, which overflows)``, and a time over ``MAX_DURATION_S``;
* a line over ``MAX_LINE_BYTES`` (Webots' ``fgets`` would split it) and input over
  ``MAX_FILE_BYTES``, as XML is.

Where this reader does as Webots does: a motor named twice is read as Webots plays it (every
column sets the motor's target in header order, so at each step the last column that commands
it wins; ``*`` commands nothing): the columns are merged into one, each pose taking the last
numeric value, which plays exactly as Webots does whenever one column's segments decide each
segment; a file where they cannot be merged so is refused, naming the motor. Bytes that are not
UTF-8 are accepted (Webots compares bytes): in a pose name they do not matter (pose names are not
kept), in a motor name they make it an unknown motor, in a value a non-numeric one.

Mapping onto Figure 4.1 (``parse_webots_motion``); the motion records ``interp="linear"``, so
it plays as Webots plays it (``sim.interpolate``'s ``linear``: straight lines between poses, a
``*`` not commanded):

* The header's motors become joints through the robot's ``RobotSpec.webots_motors`` (inverted);
  DEFINE lists them in header order. Joints the header does not name are not in the motion (they
  hold the robot's initial pose; Webots holds them where the world puts them).
* A pose at time 0 (``00:00:000``) becomes the START_POSE, for every header joint (``*`` kept:
  not commanded). Every later pose is a via point of one SEQ, ``WEBOTS_SEQ_ID`` (explicit
  times: the pose times in seconds, as counted in the file from 0), its ``*`` kept. A first pose
  later than 0 is held from t = 0, as Webots holds it (``motion_compute_joint_pos``): it is the
  START_POSE and the first via point both.
* Before the first pose that commands it, a joint's target is the robot's initial pose (ours);
  in Webots it is the motor's position in the world file.
* Pose names are not kept (Figure 4.1 has no place for them): the SEQ comment names the file and
  the number of poses, and export names the poses ``Pose1``, ``Pose2``, ... in order, as
  Webots' own files do.

Export (``webots_motion_bytes``) flattens the motion with ``Motion.keyframes`` from the robot's
initial pose, repeats unrolled (Webots has no repeat): one line a keyframe, the first at
``00:00:000`` (the start pose; left out when the first via point repeats it exactly, since
Webots holds the first pose from 0 anyway), ``*`` where the motion has one. The columns are
every motor of the robot: the DEFINEd joints in DEFINE order under their motor names, then
the robot's other joints in joint-table order at the value we hold them at (the START_POSE's,
else the initial pose), so that Webots commands every motor as we do. Values are written with
``repr`` (so reading them back gives the same floats), times as ``mm:ss:mmm``. Every keyframe
time must be a whole millisecond (within 1e-9 s) and at most ``99:59:999``. Reading an exported
``.motion`` file and exporting it again gives the same poses, values and ``*`` in the file's own
columns (the columns added are the robot's other motors).

Errors are ``sim.errors.MotionError`` with one line naming the file and, when it comes from a
line of the file, ``(line N)``.
"""

from __future__ import annotations

import difflib
import math
import os
import re
from collections.abc import Mapping
from collections.abc import Sequence as Seq

import numpy as np

from sim.errors import ExportTooLarge
from sim.files import atomic_write
from sim.motion.errors import _error, _quote
from sim.motion.model import Motion, Sequence
from sim.motion.validation import MAX_DURATION_S
from sim.motion.xml_io import MAX_FILE_BYTES, _check_size, _read_bounded
from sim.robots import ROBOT_NAMES, RobotSpec, robot_spec

__all__ = [
    "EXPORT_TOLERANCE",
    "MAX_LINE_BYTES",
    "WEBOTS_HEADER",
    "WEBOTS_SEQ_ID",
    "WEBOTS_VERSION",
    "parse_webots_motion",
    "read_webots_motion",
    "webots_motion_bytes",
    "write_webots_motion",
]

WEBOTS_HEADER = "#WEBOTS_MOTION"
"""First field of a .motion file (motion.c ``HEADER``)."""

WEBOTS_VERSION = "V1.0"
"""The only version Webots reads (motion.c ``VERSION``)."""

WEBOTS_SEQ_ID = "WEBOTS"
"""Id of the one SEQ an imported motion has."""

MAX_LINE_BYTES = 4094
"""Longest line [bytes, without its ``\\n``] that Webots reads whole: ``fgets`` into its
``MAX_LINE = 4096`` buffer keeps 4095 bytes, the ``\\n`` included."""

_MAX_MS = 99 * 60_000 + 59_999
"""Latest time ``mm:ss:mmm`` can write [ms]: 99:59:999."""

_FIELD_SPLIT = re.compile("[,\r]")
_TIME = re.compile(r"[0-9]{1,9}(?::[0-9]{1,9}){0,2}\Z")  # at most 9 digits: a C int each
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)\Z", re.IGNORECASE)
_XML_UNSAFE = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")
_MOTOR_UNSAFE = re.compile("[,\r\n\x00]")
_SSCANF_SPACE = " \t\v\f"
_EXPECTED_HEADER = f"'{WEBOTS_HEADER},{WEBOTS_VERSION},<motor names...>'"


# --------------------------------------------------------------------------------------------
# Reading


def _fields(line: str) -> list[str]:
    """The line's fields as Webots' ``strtok(buffer, ",\\n\\r")`` gives them (empty ones skipped)."""
    return [f for f in _FIELD_SPLIT.split(line) if f]


def _to_bytes(data: bytes | str, source: str) -> bytes:
    if isinstance(data, str):
        _check_size(len(data), source, "input")
        data = data.encode("utf-8", "surrogatepass")
    elif isinstance(data, (bytes, bytearray, memoryview)):
        data = bytes(data)
    else:
        raise TypeError(f"parse_webots_motion needs bytes or str, got {type(data).__name__}")
    _check_size(len(data), source, "input")
    return data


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


def _motor_map(spec: RobotSpec, source: str) -> dict[str, str]:
    """The robot's Webots motor name -> joint name."""
    inverse: dict[str, str] = {}
    for joint, motor in spec.webots_motors.items():
        if motor in inverse:
            raise _error(source, f"robot {spec.name} maps two joints ({inverse[motor]!r} and "
                         f"{joint!r}) to the Webots motor {motor!r}")
        inverse[motor] = joint
    return inverse


def _unknown_motor(motor: str, spec: RobotSpec, inverse: Mapping[str, str]) -> str:
    known = sorted(inverse)
    close = difflib.get_close_matches(motor, known, n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    return (f"unknown Webots motor {_quote(motor)} for robot {spec.name} ({hint}its motors are "
            f"{', '.join(known[:4])}, ...)")


def _resolve_robot(
    motors: list[str], robot: str | None, source: str,
) -> tuple[RobotSpec, dict[str, str]]:
    """The robot and its motor -> joint map: the given one (every motor must be its), or the one
    robot whose map has every header motor."""
    if robot is not None:
        try:
            spec = robot_spec(robot)
        except ValueError as exc:
            raise _error(source, str(exc)) from None
        inverse = _motor_map(spec, source)
        for motor in motors:
            if motor not in inverse:
                raise _error(source, f"header: {_unknown_motor(motor, spec, inverse)}", line=1)
        return spec, inverse
    matches: list[tuple[RobotSpec, dict[str, str]]] = []
    misses: list[str] = []
    for name in ROBOT_NAMES:
        try:
            spec = robot_spec(name)
        except ImportError as exc:  # a description that cannot be loaded cannot match
            misses.append(f"{name} could not be loaded: {exc}")
            continue
        inverse = _motor_map(spec, source)
        missing = [m for m in motors if m not in inverse]
        if missing:
            more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
            misses.append(f"{name} has no motor {_quote(missing[0])}{more}")
        else:
            matches.append((spec, inverse))
    if len(matches) == 1:
        return matches[0]
    if not matches:
        raise _error(source, f"the header's motors match no robot ({'; '.join(misses)}); give "
                     "the robot", line=1)
    names = ", ".join(spec.name for spec, _ in matches)
    raise _error(source, f"the header's motors match several robots ({names}); give the robot",
                 line=1)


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


def _parse_value(field: str, motor: str, joint: str, spec: RobotSpec, source: str,
                 line: int) -> float | None:
    """One pose field -> value [rad], or None for ``*`` (not commanded)."""
    if field == "*":
        return None
    text = field.strip(_SSCANF_SPACE)
    where = _motor_note(motor, joint)
    if _NON_FINITE.match(text):
        raise _error(source, f"non-finite value {_quote(text)}{where}", joint=joint, line=line)
    if not _NUMBER.match(text):
        raise _error(source, f"non-numeric value {_quote(field)}{where} (expected a number or "
                     "'*')", joint=joint, line=line)
    value = float(text)
    if not math.isfinite(value):
        raise _error(source, f"non-finite value {_quote(text)}{where}", joint=joint, line=line)
    limits = spec.by_name[joint]
    if not limits.lower <= value <= limits.upper:
        raise _error(source, f"value {value!r}{where} is outside the limits [{limits.lower}, "
                     f"{limits.upper}] rad ({spec.limits_source})", joint=joint, line=line)
    return value


def _motor_note(motor: str, joint: str) -> str:
    return "" if motor == joint else f" (motor {_quote(motor)})"


def parse_webots_motion(
    data: bytes | str, *, robot: str | None = None, source: str = "<string>",
) -> Motion:
    """Parse and validate a Webots ``.motion`` document into a Motion (see the module docstring).

    Args:
        data: The file's content, as bytes (UTF-8) or str.
        robot: The robot (``sim.robots.ROBOT_NAMES``); None picks the one robot whose Webots
            motor names include every motor of the header.
        source: Name used in error messages (e.g. the file name).

    Raises:
        MotionError: one line naming ``source`` and, for a problem on a line, ``(line N)``.
    """
    lines = _lines(_to_bytes(data, source), source)
    motors = _read_header(lines[0], source)
    spec, inverse = _resolve_robot(motors, robot, source)
    joints = [inverse[m] for m in motors]
    n = len(motors)
    poses: list[tuple[int, int, list[float | None]]] = []  # (line, ms, values)
    blank: int | None = None
    for number, line in enumerate(lines[1:], start=2):
        fields = _fields(line)
        if not fields:
            blank = number if blank is None else blank
            continue
        if blank is not None:
            raise _error(source, f"pose after the blank line {blank} (Webots stops reading at "
                         "the first blank line and would ignore it; remove the blank line)",
                         line=number)
        ms = _parse_time(fields[0], source, number)
        if poses and ms <= poses[-1][1]:
            raise _error(source, f"time {fields[0]} ({ms} ms) is not after the previous pose's "
                         f"({poses[-1][1]} ms at line {poses[-1][0]}); times must be strictly "
                         "increasing", line=number)
        if ms > MAX_DURATION_S * 1000:
            raise _error(source, f"time {fields[0]} ({ms / 1000:g} s) is over the "
                         f"{MAX_DURATION_S:g} s a motion may last (MAX_DURATION_S)", line=number)
        if len(fields) != n + 2:
            raise _error(source, f"has {len(fields)} field{'s' if len(fields) != 1 else ''}; "
                         f"expected {n + 2} (time, pose name "
                         f"and one value for each of the header's {n} motors; empty fields are "
                         "skipped, as Webots does)", line=number)
        values = [_parse_value(f, m, j, spec, source, number)
                  for f, m, j in zip(fields[2:], motors, joints)]
        poses.append((number, ms, values))
    if not poses:
        raise _error(source, "has no poses (a .motion file needs at least one line after the "
                     "header)")
    joints, poses, merged = _merge_duplicates(joints, motors, poses, source)
    return _motion(poses, joints, spec, source, merged)


def _merge_duplicates(
    joints: list[str], motors: list[str], poses: list[tuple[int, int, list[float | None]]],
    source: str,
) -> tuple[list[str], list[tuple[int, int, list[float | None]]], list[str]]:
    """Columns of a motor named more than once merged into its first column, as Webots plays
    them (the module docstring); the joints, the poses and the merged motors' notes."""
    columns: dict[str, list[int]] = {}
    for c, joint in enumerate(joints):
        columns.setdefault(joint, []).append(c)
    if all(len(cs) == 1 for cs in columns.values()):
        return joints, poses, []
    rows = [values for _line, _ms, values in poses]
    merged_values: dict[str, list[float | None]] = {}
    notes: list[str] = []
    for joint, cs in columns.items():
        if len(cs) == 1:
            continue
        motor = motors[cs[0]]
        one = [next((r[c] for c in reversed(cs) if r[c] is not None), None) for r in rows]
        for a in range(len(rows) - 1):
            b = a + 1
            used = next((c for c in reversed(cs) if rows[a][c] is not None and rows[b][c] is not None), None)
            plays = (None, None) if used is None else (rows[a][used], rows[b][used])
            ours = (one[a], one[b]) if one[a] is not None and one[b] is not None else (None, None)
            if plays != ours:
                raise _error(source, f"motor {_quote(motor)} is named {len(cs)} times in the header "
                             f"and its columns' '*' differ so that one column cannot play what Webots "
                             f"plays between these poses (lines {poses[a][0]} and {poses[b][0]}); give "
                             "the motor one column", line=poses[b][0])
        merged_values[joint] = one
        notes.append(f"{motor} x{len(cs)}")
    keep = [cs[0] for cs in columns.values()]
    new_poses = [(line, ms, [merged_values[joints[c]][i] if joints[c] in merged_values else values[c]
                             for c in keep])
                 for i, (line, ms, values) in enumerate(poses)]
    return [joints[c] for c in keep], new_poses, notes


def _motion(
    poses: list[tuple[int, int, list[float | None]]], joints: list[str], spec: RobotSpec,
    source: str, merged: Seq[str] = (),
) -> Motion:
    """Poses -> Motion: the first pose is the START_POSE (held from t = 0 if it is later, as
    Webots holds it), the later ones (and a later first one) one SEQ; ``*`` is kept."""
    first_line, first_ms, first_values = poses[0]
    start_pose = dict(zip(joints, first_values))
    via = poses[1:] if first_ms == 0 else poses
    if not via:
        raise _error(source, "has only the pose at 00:00:000; a motion needs at least one later "
                     "pose", line=first_line)
    columns: list[list[float | None]] = [[] for _ in joints]
    for _line, _ms, values in via:
        for i, value in enumerate(values):
            columns[i].append(value)
    name = _XML_UNSAFE.sub("?", os.path.basename(source) or source)
    note = f"; motors named twice merged as Webots plays them: {', '.join(merged)}" if merged else ""
    comment = (f"Imported from the Webots motion file {name}: {len(poses)} poses "
               f"(pose names not kept{note})")
    seq = Sequence.explicit(WEBOTS_SEQ_ID, [ms / 1000 for _line, ms, _v in via],
                            dict(zip(joints, columns)), comment=comment)
    return Motion(tuple(joints), (seq,), None, source=source, start_pose=start_pose,
                  robot=spec.name, interp="linear")


def read_webots_motion(path: str | os.PathLike[str], *, robot: str | None = None) -> Motion:
    """Read a Webots ``.motion`` file (``parse_webots_motion``; its path is the ``source``).

    The size is checked with ``os.stat`` before reading. Read errors are raised as MotionError.
    """
    source = os.fspath(path)
    raw = _read_bounded(path, source)
    return parse_webots_motion(raw, robot=robot, source=source)


# --------------------------------------------------------------------------------------------
# Writing


def _point_of_row(motion: Motion, row: int) -> tuple[str, int]:
    """Keyframe row (>= 1) -> (SEQ id, via point index), repeats unrolled."""
    by_id = {s.id: s for s in motion.sequences}
    first = 1
    for item in motion.play_order():
        seq = by_id[item.seq]
        for _r in range(item.repeat):
            if row < first + seq.n_points:
                return seq.id, row - first
            first += seq.n_points
    raise IndexError(row)


EXPORT_TOLERANCE = 5e-4
"""How far [rad] Webots' linear playback of an exported motion may be from the motion's own
interpolation at any millisecond, when that interpolation is not ``linear`` (the export then
adds poses between the via points until it is within this)."""


SAMPLE_DECIMALS = 6
"""Decimals of a sampled pose's values [rad] (5e-7 rad, far inside ``EXPORT_TOLERANCE``; the
via points of a ``linear`` motion are written exactly)."""


def webots_motion_bytes(motion: Motion, *, interp: str | None = None,
                        tolerance: float = EXPORT_TOLERANCE) -> bytes:
    """Serialize to a Webots ``.motion`` file (UTF-8, LF line ends); see the module docstring.

    Args:
        motion: The motion.
        interp: The interpolation the motion plays with here (``sim.interpolate.METHODS``);
            None: the one it records, else ``simple``. Webots plays straight lines between
            poses, so for ``linear`` the poses are the via points (with their ``*``), and for any
            other the via points and, between them, the fewest whole-millisecond samples of
            that interpolation with which Webots' straight lines stay within ``tolerance``
            [rad] of it at every millisecond (every motor commanded: such a playback commands
            every joint at every step).

    Raises:
        MotionError: a joint without a Webots motor, a keyframe time that is not a whole
            millisecond or is after 99:59:999, or a line too long for Webots' reader.
    """
    if not isinstance(motion, Motion):
        raise TypeError(f"webots_motion_bytes needs a Motion, got {type(motion).__name__}")
    source = motion.source
    spec = robot_spec(motion.robot)
    method = interp or motion.interp or "simple"
    joints = list(motion.joints) + [j for j in spec.joint_names if j not in motion.joints]
    motors: list[str] = []
    for joint in joints:
        motor = spec.webots_motors.get(joint)
        if not motor:
            raise _error(source, f"has no Webots motor for robot {spec.name}",
                         part="DEFINE" if joint in motion.joints else None, joint=joint)
        if _MOTOR_UNSAFE.search(motor) or motor in motors:
            raise _error(source, f"Webots motor name {motor!r} cannot be written as a column",
                         part="DEFINE" if joint in motion.joints else None, joint=joint)
        motors.append(motor)
    keyframes = motion.keyframes(spec.pose())
    ms = _whole_milliseconds(motion, keyframes.times.tolist())
    columns = [spec.index[j] for j in joints]
    if method == "linear":
        assert keyframes.commanded is not None  # Keyframes.__post_init__ sets it
        q, commanded = keyframes.q[:, columns], keyframes.commanded[:, columns]
    else:
        ms, q = _sampled(keyframes.trajectory(method), ms, tolerance)
        q = np.round(q[:, columns], SAMPLE_DECIMALS) + 0.0  # ("+ 0.0": no "-0.0" written)
        commanded = np.ones(q.shape, dtype=bool)
    rows = list(range(len(ms)))
    if len(rows) > 1 and np.array_equal(q[0], q[1]) and np.array_equal(commanded[0], commanded[1]):
        rows = rows[1:]  # the start pose repeated by the first via point: Webots holds it from 0
    lines = [",".join([WEBOTS_HEADER, WEBOTS_VERSION, *motors])]
    for k, row in enumerate(rows, start=1):
        values = ",".join(repr(v) if c else "*" for v, c in zip(q[row].tolist(), commanded[row].tolist()))
        lines.append(f"{_format_ms(ms[row])},Pose{k},{values}")
    for number, line in enumerate(lines, start=1):
        size = len(line.encode("utf-8"))
        if size > MAX_LINE_BYTES:
            raise _error(source, f"line {number} of the .motion file would be {size} bytes; "
                         f"Webots reads lines of at most {MAX_LINE_BYTES} bytes")
    data = ("\n".join(lines) + "\n").encode("utf-8")
    if len(data) > MAX_FILE_BYTES:  # the readers' limit: what we write must read back
        raise ExportTooLarge(str(_error(
            source, f"the .motion file would be {len(data)} bytes ({len(rows)} poses of {method}), over "
            f"the {MAX_FILE_BYTES}-byte limit (MAX_FILE_BYTES); export it as linear (its via points "
            "alone) or a shorter motion")), len(data))
    return data


def _whole_milliseconds(motion: Motion, times: list[float]) -> list[int]:
    """The keyframe times [s] as whole milliseconds, or a MotionError naming the via point."""
    out = []
    for row, t in enumerate(times):
        ms = round(t * 1000)
        if abs(t - ms / 1000) > 1e-9 or ms > _MAX_MS:
            seq_id, point = _point_of_row(motion, row)
            problem = (f"via point {point} is at {t!r} s from the motion start, not a whole "
                       "millisecond (Webots .motion times have 1 ms resolution)"
                       if abs(t - ms / 1000) > 1e-9 else
                       f"via point {point} is at {t!r} s from the motion start, after the "
                       f"latest time a .motion file can write ({_format_ms(_MAX_MS)})")
            raise _error(motion.source, problem, seq=seq_id)
        out.append(ms)
    return out


def _sampled(traj, knots_ms: list[int], tolerance: float) -> tuple[list[int], np.ndarray]:
    """Poses (ms, values (k, n)) of ``traj`` at ``knots_ms`` and at as few more whole
    milliseconds as keep straight lines between them within ``tolerance`` [rad] of ``traj``
    at every millisecond: each round adds, in every interval still off by more, its worst
    millisecond."""
    grid = np.arange(knots_ms[-1] + 1)
    target = traj.sample(grid / 1000.0)
    knots = np.unique(np.asarray(knots_ms))
    for _ in range(64):
        if len(knots) == len(grid):
            break
        a = np.clip(np.searchsorted(knots, grid, side="right") - 1, 0, len(knots) - 2)
        k0, k1 = knots[a], knots[a + 1]
        w = ((grid - k0) / (k1 - k0))[:, None]
        line = target[k0] + w * (target[k1] - target[k0])
        err = np.abs(line - target).max(axis=1)
        worst = np.maximum.reduceat(err, knots[:-1])
        if not (worst > tolerance).any():
            break
        add = [int(knots[i] + np.argmax(err[knots[i]:knots[i + 1]])) for i in np.flatnonzero(worst > tolerance)]
        knots = np.union1d(knots, add)
    return knots.tolist(), target[knots]


def write_webots_motion(motion: Motion, path: str | os.PathLike[str], *, interp: str | None = None) -> None:
    """Write a Webots ``.motion`` file atomically (``sim.files.atomic_write``: temp file, fsync,
    ``os.replace``; ``interp`` as in ``webots_motion_bytes``). On any error the previous file is
    untouched. OS errors are raised as MotionError naming the path."""
    target = os.fspath(path)
    data = webots_motion_bytes(motion, interp=interp)  # serialize first: a failure here touches no file at all
    try:
        atomic_write(target, data)
    except OSError as exc:
        raise _error(target, f"cannot write file: {exc.strerror or exc}") from None
