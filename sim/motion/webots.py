"""Webots' own ``.motion`` files imported to a Motion (Figure 4.1 semantics). The text format
is ``sim.motion.webots_format``'s; export is ``sim.motion.webots_export``.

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

from sim.motion.errors import _error, _quote
from sim.motion.model import Motion
from sim.motion.safe_input import _read_bounded
from sim.motion.sequence import Sequence
from sim.motion.validation import MAX_DURATION_S
from sim.motion.webots_format import _fields, _lines, _parse_time, _read_header, _to_bytes
from sim.robots import ROBOT_NAMES, RobotSpec, robot_spec

__all__ = ["WEBOTS_SEQ_ID", "parse_webots_motion", "read_webots_motion"]

WEBOTS_SEQ_ID = "WEBOTS"
"""Id of the one SEQ an imported motion has."""

_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)\Z", re.IGNORECASE)
_XML_UNSAFE = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")
_SSCANF_SPACE = " \t\v\f"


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


def _fast_value(field: str, lower: float, upper: float) -> float | None:
    """A field (not ``*``) that is a number within [lower, upper] [rad], else None: then
    ``_parse_value`` checks and names it. The common case without building each field's error
    note (a 2 MB upload has 850,000 fields)."""
    text = field.strip(_SSCANF_SPACE)
    if _NUMBER.match(text):
        value = float(text)  # an overflow (1e999) is inf, outside any limits: the slow path names it
        if lower <= value <= upper:
            return value
    return None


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
    lower = [spec.by_name[j].lower for j in joints]
    upper = [spec.by_name[j].upper for j in joints]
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
        values = [None if f == "*" else v if (v := _fast_value(f, lo, hi)) is not None
                  else _parse_value(f, m, j, spec, source, number)
                  for f, m, j, lo, hi in zip(fields[2:], motors, joints, lower, upper)]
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
