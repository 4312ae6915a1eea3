"""Validation of a motion's parts (model level: ``sim.motion.model.validate`` runs
``check_motion``; the parser runs the same checks with line numbers)."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import cast

from sim.motion.errors import _error, _quote, _unknown_joint
from sim.motion.sequence import PlayItem, Sequence, _interval_times, _known_ids, play_order
from sim.robots import RobotSpec, robot_spec

MAX_PLAYED_POINTS = 200_000
"""Largest number of via points a motion may play, repeats included. This bounds the memory that
``Motion.keyframes`` uses, so a tiny file cannot ask for 10**9 repeats."""

MAX_DURATION_S = 120.0
"""Longest played motion [s], repeats included: about nine times the shipped 13.5 s walks. A run
keeps its whole trace (about 2.4 kB a 1 ms step, measured: 144 MB at the peak for a 60 s run), so
this bounds a run near 300 MB and a counterbalance job, which keeps three runs and a target
table per iteration, near 1 GB; a 10**7 s via point would ask for 74 GiB."""

TIME_TYPES: tuple[str, ...] = ("explicit", "interval")
_XML_UNSAFE = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


def check_motion(
    joints: tuple[str, ...], sequences: tuple[Sequence, ...], play: tuple[PlayItem, ...] | None,
    *, start_pose: Mapping[str, float | None] | None, robot: str, interp: str | None, source: str,
) -> None:
    """Check a motion's parts (those of ``sim.motion.model.Motion``, whose ``validate`` runs
    this) against the semantics in the ``sim.motion`` package docstring.

    Raises:
        MotionError: the first problem found, as one line naming ``source``, the SEQ and the joint.
    """
    spec = robot_spec(robot)
    _check_interp(interp, source)
    _check_define(joints, spec, source)
    define = frozenset(joints)
    _check_start_pose(start_pose, define, spec, source)
    ids: set[str] = set()
    for seq in sequences:
        if not isinstance(seq, Sequence):
            raise _error(source, f"sequences must hold Sequence objects, got {type(seq).__name__}")
        _check_seq_header(seq.id, seq.comment, ids, source)
        ids.add(seq.id)
        _check_sequence_body(seq, define, spec, source)
    by_id = {s.id: s for s in sequences}
    if play is not None:
        for item in play:
            _check_play_item(item, by_id, source)
    _check_played_points(play_order(sequences, play), by_id, source)


def _check_interp(interp: object, source: str) -> None:
    """GLOBAL_DEF's interp (if any): one of ``sim.interpolate.METHODS``."""
    from sim.interpolate import METHODS

    if interp is not None and interp not in METHODS:
        raise _error(source, f"unknown interp {_quote(interp, 32)} (interpolations are "
                     f"{', '.join(METHODS)})", part="GLOBAL_DEF")


def _check_define(joints: tuple[str, ...], robot: RobotSpec, source: str) -> None:
    """DEFINE joints: names of the robot's joint table, each listed once."""
    seen: set[str] = set()
    for name in joints:
        if not isinstance(name, str) or name not in robot.by_name:
            raise _error(source, _unknown_joint(name, robot.name), part="DEFINE")
        if name in seen:
            raise _error(source, f"duplicate JOINT_DEF for joint {name!r}", part="DEFINE")
        seen.add(name)


def _check_start_pose(
    pose: Mapping[str, float | None] | None, define: frozenset[str], robot: RobotSpec,
    source: str,
) -> None:
    """START_POSE (if any): each joint DEFINEd, with a finite value within its limits."""
    if pose is None:
        return
    for name, value in pose.items():
        _check_start_joint(name, value, define, robot, source)


def _check_start_joint(name: object, value: float | None, define: frozenset[str],
                       robot: RobotSpec, source: str) -> None:
    """One START_POSE JOINT: DEFINEd, its value finite and within the robot's limits (inclusive),
    or None (``*``: not commanded)."""
    if not isinstance(name, str) or name not in robot.by_name:
        raise _error(source, _unknown_joint(name, robot.name), part="START_POSE")
    if name not in define:
        raise _error(source, "is not in DEFINE (add a JOINT_DEF for it)", part="START_POSE",
                     joint=name)
    spec = robot.by_name[name]
    if value is None:
        return
    if not math.isfinite(value):
        raise _error(source, f"non-finite value {value!r}", part="START_POSE", joint=name)
    if not spec.lower <= value <= spec.upper:
        raise _error(source, f"value {value!r} is outside the limits [{spec.lower}, "
                     f"{spec.upper}] rad ({robot.limits_source})", part="START_POSE", joint=name)


def _check_seq_header(seq_id: object, comment: object, ids: set[str], source: str) -> None:
    """SEQ id: a non-empty, XML-safe string, not used before. Comment: an XML-safe string."""
    if not isinstance(seq_id, str) or not seq_id.strip():
        raise _error(source, f"SEQ id must be a non-empty string, got {_quote(seq_id)}")
    if _XML_UNSAFE.search(seq_id):
        raise _error(source, "SEQ id contains characters not allowed in XML", seq=seq_id)
    if seq_id in ids:
        raise _error(source, "duplicate SEQ id (SEQ ids must be unique)", seq=seq_id)
    if not isinstance(comment, str) or _XML_UNSAFE.search(comment):
        raise _error(source, "comment must be a string of XML-compatible characters", seq=seq_id)


def _check_sequence_body(seq: Sequence, define: frozenset[str], robot: RobotSpec,
                         source: str) -> None:
    """Via points of one SEQ: times, then every joint's values."""
    if not seq.values:
        raise _error(source, "has no via points (no JOINT elements)", seq=seq.id)
    _check_times(seq, source)
    for name, values in seq.values.items():
        _check_joint_values(seq.id, name, values, seq.n_points, define, robot, source)


def _check_times(seq: Sequence, source: str) -> None:
    """TIME_DEF: known type, positive finite intervals, times finite, > 0, strictly increasing."""
    if seq.time_type not in TIME_TYPES:
        raise _error(source, f"unknown TIME_DEF type {_quote(seq.time_type)} "
                     "(expected 'explicit' or 'interval')", seq=seq.id)
    if seq.time_type == "interval":
        _check_intervals(seq, source)
    elif seq.intervals is not None:
        raise _error(source, "an explicit TIME_DEF has no intervals (intervals must be None)",
                     seq=seq.id)
    if not seq.times:
        raise _error(source, "has no via points (TIME_DEF is empty)", seq=seq.id)
    for i, t in enumerate(seq.times):
        if not math.isfinite(t):
            raise _error(source, f"non-finite time {t!r} s at via point {i}", seq=seq.id)
    if seq.times[0] <= 0.0:
        raise _error(source, f"time of via point 0 is {seq.times[0]!r} s; the first time must be "
                     "> 0 (times count from the SEQ start)", seq=seq.id)
    for i in range(1, len(seq.times)):
        if seq.times[i] <= seq.times[i - 1]:
            raise _error(source, f"times must be strictly increasing: via point {i} at "
                         f"{seq.times[i]!r} s is not after via point {i - 1} at "
                         f"{seq.times[i - 1]!r} s", seq=seq.id)


def _check_intervals(seq: Sequence, source: str) -> None:
    """Interval TIME_DEF: finite durations > 0 that resolve to ``seq.times``."""
    if seq.intervals is None:
        raise _error(source, "an interval TIME_DEF needs its interval values", seq=seq.id)
    for i, d in enumerate(seq.intervals):
        if not math.isfinite(d):
            raise _error(source, f"non-finite interval {d!r} s at position {i}", seq=seq.id)
        if d <= 0.0:
            raise _error(source, f"interval {i} is {d!r} s; intervals must be > 0", seq=seq.id)
    if len(seq.intervals) not in (1, len(seq.times)):
        raise _error(source, f"TIME_DEF has {len(seq.intervals)} intervals but the SEQ has "
                     f"{len(seq.times)} via points", seq=seq.id)
    if seq.times != _interval_times(seq.intervals, len(seq.times)):
        raise _error(source, "times do not match the TIME_DEF intervals", seq=seq.id)


def _check_joint_values(
    seq_id: str, name: str, values: tuple[float | None, ...], k: int, define: frozenset[str],
    robot: RobotSpec, source: str,
) -> None:
    """One JOINT of a SEQ: DEFINEd, k values, each finite and within the robot's limits
    (inclusive) or None (``*``: not commanded)."""
    if not isinstance(name, str) or name not in robot.by_name:
        raise _error(source, _unknown_joint(name, robot.name), seq=seq_id)
    if name not in define:
        raise _error(source, "is not in DEFINE (add a JOINT_DEF for it)", seq=seq_id, joint=name)
    if len(values) != k:
        raise _error(source, f"has {len(values)} values but TIME_DEF gives {k} via points",
                     seq=seq_id, joint=name)
    spec = robot.by_name[name]
    numbers = [v for v in values if v is not None] if None in values else cast("tuple[float, ...]", values)
    if not numbers or (spec.lower <= min(numbers) and max(numbers) <= spec.upper
                       and not any(map(math.isnan, numbers))):
        return  # all good, checked in C (on a 1.3 MB motion the loop below took 0.4 s of a 1.7 s profile)
    for i, v in enumerate(values):  # the first bad value, named
        if v is None:
            continue
        if not math.isfinite(v):
            raise _error(source, f"non-finite value {v!r} at via point {i}", seq=seq_id, joint=name)
        if not spec.lower <= v <= spec.upper:
            raise _error(source, f"value {v!r} at via point {i} is outside the limits "
                         f"[{spec.lower}, {spec.upper}] rad ({robot.limits_source})",
                         seq=seq_id, joint=name)


def _check_play_item(item: object, by_id: Mapping[str, Sequence], source: str) -> None:
    """PLAY ITEM: names a known SEQ, with an integer repeat >= 1."""
    if not isinstance(item, PlayItem):
        raise _error(source, f"play must hold PlayItem objects, got {type(item).__name__}",
                     part="PLAY")
    if item.seq not in by_id:
        raise _error(source, f"ITEM names an unknown SEQ (known: {_known_ids(by_id.values())})",
                     part="PLAY", seq=item.seq)
    repeat = item.repeat
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise _error(source, f"repeat {_quote(repeat)} is not a positive integer (>= 1)",
                     part="PLAY", seq=item.seq)


def _check_played_points(
    order: list[PlayItem], by_id: Mapping[str, Sequence], source: str,
) -> None:
    """Total played via points within MAX_PLAYED_POINTS (bounds keyframes' memory), the played
    duration within MAX_DURATION_S (bounds a run's), and something to play."""
    total = 0
    duration = 0.0
    for item in order:
        seq = by_id[item.seq]
        total += item.repeat * seq.n_points
        if total > MAX_PLAYED_POINTS:
            raise _error(source, f"plays more than MAX_PLAYED_POINTS = {MAX_PLAYED_POINTS} via "
                         "points (lower the repeats)", part="PLAY", seq=item.seq)
        duration += item.repeat * seq.duration
        if duration > MAX_DURATION_S:
            raise _error(source, f"plays {duration:.6g} s by the end of this SEQ, over the "
                         f"{MAX_DURATION_S:g} s a motion may last (MAX_DURATION_S)", seq=item.seq)
    if total == 0:
        raise _error(source, "plays no via point (a motion needs at least one SEQ with via points)")
