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

This module is stricter than Webots where Webots would silently do something else: a value
must be a whole decimal number (Webots' ``sscanf`` would drop trailing garbage), lines after the
first blank line must be blank too (Webots would ignore them), a motor may be named only once,
every motor must belong to the robot (Webots ignores unknown ones with a warning), and values
must be finite and within the joint's limits. Input is limited to ``MAX_FILE_BYTES``, as XML is.

Mapping onto Figure 4.1 (``parse_webots_motion``):

* The header's motors become joints through the robot's ``RobotSpec.webots_motors`` (inverted);
  DEFINE lists them in header order. Joints the header does not name are not in the motion.
* A pose at time 0 (``00:00:000``) becomes the START_POSE, for the joints it commands. Every
  later pose is a via point of one SEQ, ``WEBOTS_SEQ_ID`` (explicit times: the pose times in
  seconds, as counted in the file from 0). A first pose later than 0 is a via point too, reached
  from the start pose (the robot's initial pose) by the interpolator; Webots would instead hold
  it from t = 0 (``motion_compute_joint_pos``).
* A ``*`` holds the joint's previous value: the previous pose's, else the start pose's, else the
  robot's initial pose (``robot_spec(r).pose()``). Every header joint is named in the SEQ.
* Pose names are not kept (Figure 4.1 has no place for them): the SEQ comment names the file and
  the number of poses, and export names the poses ``Pose1``, ``Pose2``, ... in order, as
  Webots' own files do.

Export (``webots_motion_bytes``) flattens the motion with ``Motion.keyframes`` from the robot's
initial pose, repeats unrolled (Webots has no repeat): one line a keyframe, the first at
``00:00:000`` (the start pose), columns the DEFINEd joints in DEFINE order under their motor
names, values written with ``repr`` (so reading them back gives the same floats), times as
``mm:ss:mmm``. Every keyframe time must be a whole millisecond (within 1e-9 s) and at most
``99:59:999``. Reading an exported file gives back the same keyframes: values exactly, times as
the nearest float to each millisecond.

Errors are ``sim.errors.MotionError`` with one line naming the file and, when it comes from a
line of the file, ``(line N)``.
"""

from __future__ import annotations

import difflib
import math
import os
import re
from collections.abc import Mapping

from sim.files import atomic_write
from sim.motion.errors import _error, _quote
from sim.motion.model import Motion, Sequence
from sim.motion.validation import MAX_DURATION_S
from sim.motion.xml_io import _check_size, _read_bounded
from sim.robots import ROBOT_NAMES, RobotSpec, robot_spec

__all__ = [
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
    """The file's lines (without ``\\n``), checked: not empty, no NUL, UTF-8, Webots' line length."""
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
        try:
            lines.append(part.decode("utf-8"))
        except UnicodeDecodeError:
            raise _error(source, "not UTF-8 text", line=number) from None
    return lines


def _read_header(line: str, source: str) -> list[str]:
    """Header line -> motor names (at least one, each once)."""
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
    seen: set[str] = set()
    for motor in motors:
        if motor in seen:
            raise _error(source, f"motor {_quote(motor)} is named twice in the header", line=1)
        seen.add(motor)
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
    return _motion(poses, joints, spec, source)


def _motion(
    poses: list[tuple[int, int, list[float | None]]], joints: list[str], spec: RobotSpec,
    source: str,
) -> Motion:
    """Poses -> Motion: a pose at 0 ms is the START_POSE, the others one SEQ; ``*`` holds."""
    initial = spec.pose()
    held = [float(initial[spec.index[j]]) for j in joints]
    start_pose: dict[str, float] = {}
    via = poses
    if poses[0][1] == 0:
        for i, value in enumerate(poses[0][2]):
            if value is not None:
                start_pose[joints[i]] = held[i] = value
        via = poses[1:]
    if not via:
        raise _error(source, "has only the pose at 00:00:000; a motion needs at least one later "
                     "pose", line=poses[0][0])
    columns: list[list[float]] = [[] for _ in joints]
    for _line, _ms, values in via:
        for i, value in enumerate(values):
            if value is not None:
                held[i] = value
            columns[i].append(held[i])
    name = _XML_UNSAFE.sub("?", os.path.basename(source) or source)
    comment = (f"Imported from the Webots motion file {name}: {len(poses)} poses "
               "(pose names not kept)")
    seq = Sequence.explicit(WEBOTS_SEQ_ID, [ms / 1000 for _line, ms, _v in via],
                            dict(zip(joints, columns)), comment=comment)
    return Motion(tuple(joints), (seq,), None, source=source, start_pose=start_pose or None,
                  robot=spec.name)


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


def webots_motion_bytes(motion: Motion) -> bytes:
    """Serialize to a Webots ``.motion`` file (UTF-8, LF line ends); see the module docstring.

    Raises:
        MotionError: a DEFINEd joint without a Webots motor, a keyframe time that is not a whole
            millisecond or is after 99:59:999, or a line too long for Webots' reader.
    """
    if not isinstance(motion, Motion):
        raise TypeError(f"webots_motion_bytes needs a Motion, got {type(motion).__name__}")
    source = motion.source
    spec = robot_spec(motion.robot)
    motors: list[str] = []
    for joint in motion.joints:
        motor = spec.webots_motors.get(joint)
        if not motor:
            raise _error(source, f"has no Webots motor for robot {spec.name}", part="DEFINE",
                         joint=joint)
        if _MOTOR_UNSAFE.search(motor) or motor in motors:
            raise _error(source, f"Webots motor name {motor!r} cannot be written as a column",
                         part="DEFINE", joint=joint)
        motors.append(motor)
    keyframes = motion.keyframes(spec.pose())
    columns = [spec.index[j] for j in motion.joints]
    lines = [",".join([WEBOTS_HEADER, WEBOTS_VERSION, *motors])]
    for row, t in enumerate(keyframes.times.tolist()):
        ms = round(t * 1000)
        if abs(t - ms / 1000) > 1e-9 or ms > _MAX_MS:
            seq_id, point = _point_of_row(motion, row)
            problem = (f"via point {point} is at {t!r} s from the motion start, not a whole "
                       "millisecond (Webots .motion times have 1 ms resolution)"
                       if abs(t - ms / 1000) > 1e-9 else
                       f"via point {point} is at {t!r} s from the motion start, after the "
                       f"latest time a .motion file can write ({_format_ms(_MAX_MS)})")
            raise _error(source, problem, seq=seq_id)
        values = ",".join(repr(float(v)) for v in keyframes.q[row, columns].tolist())
        lines.append(f"{_format_ms(ms)},Pose{row + 1},{values}")
    for number, line in enumerate(lines, start=1):
        size = len(line.encode("utf-8"))
        if size > MAX_LINE_BYTES:
            raise _error(source, f"line {number} of the .motion file would be {size} bytes; "
                         f"Webots reads lines of at most {MAX_LINE_BYTES} bytes (fewer joints "
                         "would fit)")
    return ("\n".join(lines) + "\n").encode("utf-8")


def write_webots_motion(motion: Motion, path: str | os.PathLike[str]) -> None:
    """Write a Webots ``.motion`` file atomically (``sim.files.atomic_write``: temp file, fsync,
    ``os.replace``). On any error the previous file is untouched. OS errors are raised as
    MotionError naming the path."""
    target = os.fspath(path)
    data = webots_motion_bytes(motion)  # serialize first: a failure here touches no file at all
    try:
        atomic_write(target, data)
    except OSError as exc:
        raise _error(target, f"cannot write file: {exc.strerror or exc}") from None
