"""Motion files as XML: reading (``sim.motion.safe_input``'s hardened parsing, then
``sim.motion.xml_elements``' strict elements) and writing.

The format and its semantics are described in the ``sim.motion`` package docstring.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

from lxml import etree

from sim.files import atomic_write
from sim.motion.errors import _at_line, _error, _quote, _unknown_joint
from sim.motion.model import Motion
from sim.motion.safe_input import _parse_xml, _read_bounded, _to_bytes
from sim.motion.sequence import PlayItem, Sequence, _interval_times
from sim.motion.validation import (
    TIME_TYPES,
    _check_interp,
    _check_joint_values,
    _check_play_item,
    _check_seq_header,
    _check_start_joint,
    _check_times,
)
from sim.motion.xml_elements import _attrs, _check_blank, _children, _leaf_text, _parse_floats, _uint
from sim.robots import DEFAULT_ROBOT, ROBOT_NAMES, RobotSpec, robot_spec

_XML_DECLARATION = b'<?xml version="1.0" encoding="UTF-8"?>\n'


# --------------------------------------------------------------------------------------------
# Reading


def parse_motion(data: bytes | str, *, source: str = "<string>", robot: str | None = None) -> Motion:
    """Parse and validate a motion document (Figure 4.1 format, plus the optional START_POSE,
    PLAY and GLOBAL_DEF ``robot`` attribute).

    Args:
        data: The XML document, as bytes, or as str (then encoded as UTF-8).
        source: Name used in error messages (e.g. the file name).
        robot: Read the motion for this robot: a file that names none is validated against
            its joint table (so a QRIO file given to HOAP-2 is refused naming the joint); a
            file naming another robot is refused. None: the file's robot (absent: QRIO).

    Raises:
        MotionError: malformed, refused or invalid input (see the ``sim.motion`` package
            docstring).
    """
    root = _parse_xml(_to_bytes(data, source), source)
    return _motion_from_root(root, source, robot)


def read_motion(path: str | os.PathLike[str], *, robot: str | None = None) -> Motion:
    """Read and validate a motion file. Its path is the ``source`` in error messages.

    The size is checked with ``os.stat`` before reading. Read errors are raised as MotionError.
    """
    source = os.fspath(path)
    return parse_motion(_read_bounded(path, source), source=source, robot=robot)


def _motion_from_root(root: etree._Element, source: str, wanted: str | None = None) -> Motion:
    """Build a Motion from a parsed <GLOBAL_DEF> tree (for robot ``wanted``, see parse_motion)."""
    if root.tag != "GLOBAL_DEF":
        raise _error(source, f"root element is <{_quote(root.tag, 40)[1:-1]}>; expected "
                     "<GLOBAL_DEF>", line=root.sourceline)
    attrs = _attrs(root, (), ("robot", "interp"), source)
    named = attrs.get("robot")
    interp = attrs["interp"].strip() if "interp" in attrs else None
    with _at_line(root.sourceline):
        _check_interp(interp, source)
    robot_name = (named.strip() if named is not None else wanted) or DEFAULT_ROBOT
    for name in (robot_name, wanted):
        if name is not None and name not in ROBOT_NAMES:
            raise _error(source, f"unknown robot {_quote(name, 32)} (robots are "
                         f"{', '.join(ROBOT_NAMES)})", part="GLOBAL_DEF", line=root.sourceline)
    if wanted is not None and robot_name != wanted:
        raise _error(source, f"the motion is for robot {robot_name}, not {wanted}",
                     part="GLOBAL_DEF", line=root.sourceline)
    robot = robot_spec(robot_name)
    parts: dict[str, etree._Element] = {}
    for child in _children(root, ("DEFINE", "START_POSE", "MOTION_DEF", "PLAY"), source):
        if child.tag in parts:
            raise _error(source, f"more than one <{child.tag}> element", line=child.sourceline)
        parts[child.tag] = child
    for tag in ("DEFINE", "MOTION_DEF"):
        if tag not in parts:
            raise _error(source, f"missing <{tag}> element in <GLOBAL_DEF>", line=root.sourceline)
    numbers = _read_define(parts["DEFINE"], robot, source)
    joints = tuple(numbers[n] for n in sorted(numbers))
    start_pose = (_read_start_pose(parts["START_POSE"], numbers, robot, source)
                  if "START_POSE" in parts else None)
    sequences = _read_sequences(parts["MOTION_DEF"], numbers, robot, source)
    play = _read_play(parts["PLAY"], sequences, source) if "PLAY" in parts else None
    return Motion(joints, sequences, play, source=source, start_pose=start_pose, robot=robot.name,
                  interp=interp)


def _read_define(el: etree._Element, robot: RobotSpec, source: str) -> dict[int, str]:
    """DEFINE -> {number: joint name}. Unknown names and duplicate numbers or names are errors."""
    _attrs(el, (), (), source, part="DEFINE")
    numbers: dict[int, str] = {}
    for jd in _children(el, ("JOINT_DEF",), source, part="DEFINE"):
        attrs = _attrs(jd, ("number",), (), source, part="DEFINE")
        number = _uint(attrs["number"])
        if number is None:
            raise _error(source, f"JOINT_DEF number {_quote(attrs['number'])} is not a "
                         "non-negative integer", part="DEFINE", line=jd.sourceline)
        name = _leaf_text(jd, source, part="DEFINE").strip()
        if name not in robot.by_name:
            raise _error(source, _unknown_joint(name, robot.name), part="DEFINE", line=jd.sourceline)
        if number in numbers:
            raise _error(source, f"duplicate JOINT_DEF number {number} (used by "
                         f"{numbers[number]!r} and {name!r})", part="DEFINE", line=jd.sourceline)
        if name in numbers.values():
            raise _error(source, f"duplicate JOINT_DEF name {name!r}", part="DEFINE",
                         line=jd.sourceline)
        numbers[number] = name
    return numbers


def _read_start_pose(
    el: etree._Element, numbers: dict[int, str], robot: RobotSpec, source: str,
) -> dict[str, float | None]:
    """START_POSE -> {joint name: value [rad]}, in file order, each JOINT checked with its line.

    A JOINT id may be a DEFINE name or number; each joint appears at most once, with one value.
    """
    _attrs(el, (), (), source, part="START_POSE")
    define = frozenset(numbers.values())
    pose: dict[str, float | None] = {}
    lines: dict[str, int | None] = {}
    for joint_el in _children(el, ("JOINT",), source, part="START_POSE"):
        line = joint_el.sourceline
        attrs = _attrs(joint_el, ("id",), (), source, part="START_POSE")
        name = _resolve_joint_id(attrs["id"].strip(), numbers, robot, None, source, line,
                                 part="START_POSE")
        if name in pose:
            raise _error(source, f"duplicate JOINT in START_POSE (first at line {lines[name]})",
                         part="START_POSE", joint=name, line=line)
        text = _leaf_text(joint_el, source, part="START_POSE", joint=name)
        values = _parse_floats(text, "value", source, line, star=True, part="START_POSE", joint=name)
        if len(values) != 1:
            raise _error(source, f"has {len(values)} values; a START_POSE JOINT holds exactly "
                         "one", part="START_POSE", joint=name, line=line)
        with _at_line(line):
            _check_start_joint(name, values[0], define, robot, source)
        pose[name], lines[name] = values[0], line
    if not pose:
        raise _error(source, "has no JOINT elements (leave START_POSE out for no start pose)",
                     part="START_POSE", line=el.sourceline)
    return pose


def _read_sequences(
    el: etree._Element, numbers: dict[int, str], robot: RobotSpec, source: str,
) -> tuple[Sequence, ...]:
    """All SEQs of MOTION_DEF, in document order."""
    _attrs(el, (), (), source)
    ids: set[str] = set()
    seqs: list[Sequence] = []
    for seq_el in _children(el, ("SEQ",), source):
        seq = _read_seq(seq_el, numbers, robot, ids, source)
        ids.add(seq.id)
        seqs.append(seq)
    return tuple(seqs)


def _read_seq(el: etree._Element, numbers: dict[int, str], robot: RobotSpec, ids: set[str],
              source: str) -> Sequence:
    """One SEQ: its JOINTs and TIME_DEF, checked with line numbers."""
    attrs = _attrs(el, ("id",), ("comment",), source)
    seq_id, comment = attrs["id"], attrs.get("comment", "")
    with _at_line(el.sourceline):
        _check_seq_header(seq_id, comment, ids, source)
    joints: dict[str, tuple[float | None, ...]] = {}
    lines: dict[str, int | None] = {}
    time_el: etree._Element | None = None
    for child in _children(el, ("JOINT", "TIME_DEF"), source, seq=seq_id):
        if child.tag == "TIME_DEF":
            if time_el is not None:
                raise _error(source, "more than one <TIME_DEF>", seq=seq_id, line=child.sourceline)
            time_el = child
            continue
        name, values = _read_joint(child, numbers, robot, seq_id, source)
        if name in joints:
            raise _error(source, f"duplicate JOINT in SEQ (first at line {lines[name]})",
                         seq=seq_id, joint=name, line=child.sourceline)
        joints[name], lines[name] = values, child.sourceline
    if time_el is None:
        raise _error(source, "missing <TIME_DEF>", seq=seq_id, line=el.sourceline)
    time_type, numbers_read = _read_time_def(time_el, seq_id, source)
    if not joints:
        raise _error(source, "has no via points (no JOINT elements)", seq=seq_id,
                     line=el.sourceline)
    seq = _build_sequence(seq_id, comment, time_type, numbers_read, joints)
    with _at_line(time_el.sourceline):
        _check_times(seq, source)
    define = frozenset(numbers.values())
    for name, values in seq.values.items():
        with _at_line(lines[name]):
            _check_joint_values(seq_id, name, values, seq.n_points, define, robot, source)
    return seq


def _build_sequence(
    seq_id: str, comment: str, time_type: str, numbers: tuple[float, ...],
    joints: dict[str, tuple[float | None, ...]],
) -> Sequence:
    """Resolve TIME_DEF numbers to times. For one interval value, the first JOINT gives k."""
    if time_type == "explicit":
        return Sequence(seq_id, comment, numbers, joints, "explicit", None)
    k = len(next(iter(joints.values()))) if len(numbers) == 1 else len(numbers)
    return Sequence(seq_id, comment, _interval_times(numbers, k), joints, "interval", numbers)


def _read_joint(
    el: etree._Element, numbers: dict[int, str], robot: RobotSpec, seq_id: str, source: str,
) -> tuple[str, tuple[float | None, ...]]:
    """One JOINT -> (joint name, values [rad]). The id may be a DEFINE name or number."""
    attrs = _attrs(el, ("id",), (), source, seq=seq_id)
    name = _resolve_joint_id(attrs["id"].strip(), numbers, robot, seq_id, source, el.sourceline)
    text = _leaf_text(el, source, seq=seq_id, joint=name)
    return name, _parse_floats(text, "value", source, el.sourceline, star=True, seq=seq_id, joint=name)


def _resolve_joint_id(
    joint_id: str, numbers: dict[int, str], robot: RobotSpec, seq_id: str | None, source: str,
    line: int | None,
    *, part: str | None = None,
) -> str:
    """Map a JOINT id (a DEFINEd name or DEFINE number) to a joint name."""
    if joint_id in numbers.values():
        return joint_id
    number = _uint(joint_id)
    if number is not None:
        if number in numbers:
            return numbers[number]
        raise _error(source, "is not a DEFINE number", part=part, seq=seq_id,
                     joint=joint_id, line=line)
    if joint_id in robot.by_name:
        raise _error(source, "is not in DEFINE (add a JOINT_DEF for it)", part=part, seq=seq_id,
                     joint=joint_id, line=line)
    raise _error(source, f"JOINT id: {_unknown_joint(joint_id, robot.name)}", part=part, seq=seq_id,
                 line=line)


def _read_time_def(el: etree._Element, seq_id: str, source: str) -> tuple[str, tuple[float, ...]]:
    """TIME_DEF -> (type, its numbers [s] as written)."""
    attrs = _attrs(el, ("type",), (), source, seq=seq_id)
    time_type = attrs["type"].strip()
    if time_type not in TIME_TYPES:
        raise _error(source, f"unknown TIME_DEF type {_quote(time_type)} (expected 'explicit' or "
                     "'interval')", seq=seq_id, line=el.sourceline)
    what = "time" if time_type == "explicit" else "interval"
    text = _leaf_text(el, source, seq=seq_id)
    return time_type, _parse_floats(text, what, source, el.sourceline, seq=seq_id)


def _read_play(
    el: etree._Element, sequences: tuple[Sequence, ...], source: str,
) -> tuple[PlayItem, ...]:
    """PLAY -> items, each checked (known SEQ, positive integer repeat) with its line."""
    _attrs(el, (), (), source, part="PLAY")
    by_id = {s.id: s for s in sequences}
    items: list[PlayItem] = []
    for item_el in _children(el, ("ITEM",), source, part="PLAY"):
        attrs = _attrs(item_el, ("seq",), ("repeat",), source, part="PLAY")
        seq_id = attrs["seq"]
        _leaf_text(item_el, source, part="PLAY", seq=seq_id)
        _check_blank(item_el.text, item_el, source, part="PLAY", seq=seq_id)
        raw_repeat = attrs.get("repeat", "1")
        repeat = _uint(raw_repeat)
        # a bad repeat is kept as written so the shared check can quote it
        item = PlayItem(seq_id, raw_repeat if repeat is None else repeat)  # type: ignore[arg-type]
        with _at_line(item_el.sourceline):
            _check_play_item(item, by_id, source)
        items.append(item)
    return tuple(items)


# --------------------------------------------------------------------------------------------
# Writing


def _numbers_text(numbers: Iterable[float | None]) -> str:
    """Space-separated ``repr`` floats (round-trip exact; None as ``*``), padded as in Figure 4.1."""
    return " " + " ".join("*" if x is None else repr(float(x)) for x in numbers) + " "


def motion_to_bytes(motion: Motion) -> bytes:
    """Serialize to pretty-printed UTF-8 XML with a declaration.

    Joints are written by name, DEFINE numbers are 0..n-1, and TIME_DEF is written as it was read
    (explicit times or the interval values). START_POSE (after DEFINE) and PLAY are written only
    if the motion has them.
    """
    # The robot is written only when it is not the default, so QRIO files stay plain Figure 4.1.
    attrs = {} if motion.robot == DEFAULT_ROBOT else {"robot": motion.robot}
    if motion.interp is not None:
        attrs["interp"] = motion.interp
    root = etree.Element("GLOBAL_DEF", attrs)
    define = etree.SubElement(root, "DEFINE")
    for number, name in enumerate(motion.joints):
        etree.SubElement(define, "JOINT_DEF", {"number": str(number)}).text = f" {name} "
    if motion.start_pose:
        start_pose = etree.SubElement(root, "START_POSE")
        for name, value in motion.start_pose.items():
            etree.SubElement(start_pose, "JOINT", {"id": name}).text = _numbers_text((value,))
    motion_def = etree.SubElement(root, "MOTION_DEF")
    for seq in motion.sequences:
        _seq_element(motion_def, seq)
    if motion.play is not None:
        play = etree.SubElement(root, "PLAY")
        for item in motion.play:
            etree.SubElement(play, "ITEM", {"seq": item.seq, "repeat": str(item.repeat)})
    return _XML_DECLARATION + etree.tostring(root, pretty_print=True, encoding="UTF-8")


def _seq_element(parent: etree._Element, seq: Sequence) -> None:
    """Append one <SEQ> (JOINTs in stored order, then TIME_DEF) to ``parent``."""
    attrib = {"id": seq.id, "comment": seq.comment} if seq.comment else {"id": seq.id}
    el = etree.SubElement(parent, "SEQ", attrib)
    for name, values in seq.values.items():
        etree.SubElement(el, "JOINT", {"id": name}).text = _numbers_text(values)
    numbers = seq.intervals if seq.time_type == "interval" and seq.intervals else seq.times
    etree.SubElement(el, "TIME_DEF", {"type": seq.time_type}).text = _numbers_text(numbers)


def write_motion(motion: Motion, path: str | os.PathLike[str]) -> None:
    """Write atomically (``sim.files.atomic_write``: temp file, fsync, ``os.replace``).

    On any error the previous file is untouched and the temp file is removed. OS errors are
    raised as MotionError naming the path. A new file gets mode 0o644; a replaced file keeps
    its mode.
    """
    target = os.fspath(path)
    data = motion_to_bytes(motion)  # serialize first: a failure here touches no file at all
    try:
        atomic_write(target, data)
    except OSError as exc:
        raise _error(target, f"cannot write file: {exc.strerror or exc}") from None
