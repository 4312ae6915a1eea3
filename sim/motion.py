"""Motion files (thesis Figure 4.1): read, validate, write, and flatten to absolute via points.

File format (XML, UTF-8)::

    <GLOBAL_DEF>
      <DEFINE>
        <JOINT_DEF number="0"> back_1 </JOINT_DEF> ...
      </DEFINE>
      <MOTION_DEF>
        <SEQ id="FIRST_STEP" comment="Start from standing; right leg forward">
          <JOINT id="left_knee"> 0.2 0.15 0 </JOINT> ...
          <TIME_DEF type="interval"> 0.512 </TIME_DEF>
        </SEQ> ...
      </MOTION_DEF>
      <PLAY> <ITEM seq="FIRST_STEP" repeat="1"/> ... </PLAY>     (optional)
    </GLOBAL_DEF>

Semantics (the reference for users of this module):

* Units: times in seconds [s], joint values in radians [rad].
* DEFINE lists the joints the file uses: Table 3.3 names (``sim.joints.JOINT_NAMES``), each with
  a unique non-negative integer ``number``. ``Motion.joints`` keeps them in ``number`` order.
* A JOINT ``id`` names a DEFINEd joint, either by name or by its DEFINE number. Files are always
  written with names, and with numbers 0..n-1.
* A SEQ has k >= 1 via points. Each of its JOINTs holds exactly k values. TIME_DEF gives their
  times, counted from the start of the SEQ:
  - ``type="explicit"``: k times, strictly increasing, the first > 0;
  - ``type="interval"``: one value d (times d, 2d, ..., kd) or k durations, each > 0 (the times
    are their running sums).
* Values must be finite and within the joint's Table 3.3 limits (``BY_NAME[name].lower/upper``,
  inclusive).
* Playing: the first played SEQ starts at t = 0 from the initial pose, which is itself a via point
  at t = 0. Each later SEQ starts at the last via point of the one before it. A joint that a SEQ
  does not name holds the value it had at the end of the previous played SEQ (the initial pose for
  the first one).
* PLAY (optional; a plain Figure 4.1 reader ignores it) lists ITEMs, each with ``seq`` (a SEQ id)
  and ``repeat`` (an integer >= 1, default 1). They are played in order, and repeats are played
  back to back. Without PLAY, each SEQ is played once in document order.
* Via points are numbered from 0, in messages and in ``Motion.with_point``.
* Refused: unknown elements, attributes or stray text; any DTD, ``<!DOCTYPE>`` or entity (no
  external data is ever read); input over ``MAX_FILE_BYTES``; motions that play more than
  ``MAX_PLAYED_POINTS`` via points in all.
* Errors are ``sim.errors.MotionError`` with one line,
  ``<source>: [DEFINE|PLAY: ][SEQ '<id>': ][JOINT '<name>': ]<problem>[ (line N)]``.
  The line number is given when the error comes from a file element. Failures to read or write a
  file are reported as MotionError too.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import stat
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from lxml import etree

from sim.errors import MotionError
from sim.files import atomic_write
from sim.joints import BY_NAME, JOINT_INDEX, JOINT_NAMES

MAX_FILE_BYTES = 2_000_000
"""Largest motion input accepted [bytes], checked before any parsing."""

MAX_PLAYED_POINTS = 200_000
"""Largest number of via points a motion may play, repeats included. This bounds the memory that
``Motion.keyframes`` uses, so a tiny file cannot ask for 10**9 repeats."""

TIME_TYPES: tuple[str, ...] = ("explicit", "interval")

# Any DTD could declare entities, so the markers are refused in every common encoding before
# libxml2 sees them. The tree is checked again after parsing, in case another encoding was used.
_DTD_MARKERS: tuple[bytes, ...] = tuple(
    marker.encode(enc)
    for marker in ("<!DOCTYPE", "<!ENTITY")
    for enc in ("utf-8", "utf-16-le", "utf-16-be", "utf-32-le", "utf-32-be")
)
_DTD_REFUSED = "DTDs and entities are not allowed in motion files (<!DOCTYPE>/<!ENTITY>)"
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)\Z", re.IGNORECASE)
_UINT = re.compile(r"[0-9]+\Z")
_XML_UNSAFE = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")
_DECL_ENCODING = re.compile(r"""\A(\ufeff?<\?xml[^>]*?\bencoding\s*=\s*)(["'])[^"']*\2""")
_XML_DECLARATION = b'<?xml version="1.0" encoding="UTF-8"?>\n'


# --------------------------------------------------------------------------------------------
# Errors


def _quote(text: object, limit: int = 48) -> str:
    """Quote a file-supplied string for a message: repr (escapes newlines), truncated."""
    shown = repr(str(text))
    return shown if len(shown) <= limit else shown[: limit - 4] + "...'"


def _error(
    source: str,
    problem: str,
    *,
    part: str | None = None,
    seq: str | None = None,
    joint: str | None = None,
    line: int | None = None,
) -> MotionError:
    """Build the one-line MotionError ``source: [part: ][SEQ 'id': ][JOINT 'n': ]problem``."""
    pieces = [str(source)]
    if part is not None:
        pieces.append(part)
    if seq is not None:
        pieces.append(f"SEQ {_quote(seq)}")
    if joint is not None:
        pieces.append(f"JOINT {_quote(joint)}")
    pieces.append(problem)
    message = ": ".join(pieces) + (f" (line {line})" if line is not None else "")
    return MotionError(message.replace("\r", " ").replace("\n", " "))


@contextmanager
def _at_line(line: int | None) -> Iterator[None]:
    """Append ``(line N)`` to a MotionError raised by a model-level check run while parsing."""
    try:
        yield
    except MotionError as exc:
        if line is None:
            raise
        raise MotionError(f"{exc} (line {line})") from None


def _unknown_joint(name: object) -> str:
    """Problem text for a name that is not in Table 3.3, with a spelling hint."""
    close = difflib.get_close_matches(str(name), JOINT_NAMES, n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    return (
        f"unknown joint {_quote(name)} ({hint}valid names are those of Table 3.3: "
        f"{', '.join(JOINT_NAMES[:4])}, ...)"
    )


# --------------------------------------------------------------------------------------------
# Data model


class JointValues(Mapping[str, tuple[float, ...]]):
    """Read-only mapping from joint name to that joint's via-point values [rad], shape (k,).

    It keeps insertion (file) order for writing. Equality ignores order, as dict equality does.
    It is hashable and can be pickled.
    """

    __slots__ = ("_items",)

    def __init__(
        self,
        items: Mapping[str, Iterable[float]] | Iterable[tuple[str, Iterable[float]]] = (),
    ) -> None:
        pairs = items.items() if isinstance(items, Mapping) else items
        self._items: dict[str, tuple[float, ...]] = {
            name: tuple(float(v) for v in values) for name, values in pairs
        }

    def __getitem__(self, name: str) -> tuple[float, ...]:
        return self._items[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(frozenset(self._items.items()))

    def __repr__(self) -> str:
        return f"JointValues({self._items!r})"


def _interval_times(intervals: tuple[float, ...], k: int) -> tuple[float, ...]:
    """Times [s] from the SEQ start, shape (k,), for an interval TIME_DEF.

    One value d gives d, 2d, ..., kd; computed as i*d rather than as a running sum, so the error
    does not grow. Several values are durations, and their running sums are returned (``k`` is
    then ignored, and the count check reports any mismatch).
    """
    if len(intervals) == 1:
        return tuple((i + 1) * intervals[0] for i in range(k))
    times: list[float] = []
    t = 0.0
    for d in intervals:
        t += d
        times.append(t)
    return tuple(times)


@dataclass(frozen=True)
class Sequence:
    """One SEQ: k via points for each joint it names.

    Attributes:
        id: SEQ id (unique within a motion).
        comment: Free text, from the ``comment`` attribute ("" if absent).
        times: Via-point times [s] from the SEQ start, shape (k,). These are always the resolved
            times, whatever the TIME_DEF type.
        values: Joint name -> via-point values [rad], each of shape (k,). Stored as a read-only
            ``JointValues``.
        time_type: How TIME_DEF is written: ``"explicit"`` or ``"interval"``.
        intervals: For ``"interval"``, the TIME_DEF values as written [s], shape (1,) or (k,).
            ``None`` for explicit.
    """

    id: str
    comment: str
    times: tuple[float, ...]
    values: Mapping[str, tuple[float, ...]]
    time_type: str = "explicit"
    intervals: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "times", tuple(float(t) for t in self.times))
            object.__setattr__(self, "values", JointValues(self.values))
            if self.intervals is not None:
                object.__setattr__(self, "intervals", tuple(float(d) for d in self.intervals))
        except (TypeError, ValueError) as exc:
            raise _error("<motion>", f"times, values and intervals must be numbers ({exc})",
                         seq=str(self.id)) from None

    @classmethod
    def explicit(
        cls, id: str, times: Iterable[float], values: Mapping[str, Iterable[float]],
        comment: str = "",
    ) -> Sequence:
        """SEQ with an explicit TIME_DEF: ``times`` [s] from the SEQ start, shape (k,)."""
        return cls(id, comment, tuple(times), values, "explicit", None)

    @classmethod
    def interval(
        cls, id: str, intervals: Iterable[float], values: Mapping[str, Iterable[float]],
        comment: str = "",
    ) -> Sequence:
        """SEQ with an interval TIME_DEF: one period d [s] or k durations [s]."""
        steps = tuple(float(d) for d in intervals)
        joint_values = JointValues(values)
        k = len(next(iter(joint_values.values()), ())) if len(steps) == 1 else len(steps)
        return cls(id, comment, _interval_times(steps, k), joint_values, "interval", steps)

    @property
    def n_points(self) -> int:
        """Number of via points k."""
        return len(self.times)

    @property
    def duration(self) -> float:
        """Time of the last via point from the SEQ start [s] (0.0 if there are none)."""
        return self.times[-1] if self.times else 0.0


@dataclass(frozen=True)
class PlayItem:
    """One PLAY ITEM: play SEQ ``seq`` ``repeat`` times (an integer >= 1) back to back."""

    seq: str
    repeat: int = 1


@dataclass(frozen=True)
class Span:
    """Where one played SEQ sits in absolute time.

    Attributes:
        seq: SEQ id.
        repeat_index: 0-based repeat number within its PLAY item.
        t_start: Absolute start [s]: the end of the previous span, or 0.0 for the first.
        t_end: Absolute time of its last via point [s].
    """

    seq: str
    repeat_index: int
    t_start: float
    t_end: float


@dataclass(frozen=True, eq=False)
class Keyframes:
    """The played motion flattened to absolute via points for all 22 joints.

    Attributes:
        times: Absolute via-point times [s], shape (m,), strictly increasing. ``times[0] == 0``
            is the initial pose.
        q: Joint values [rad], shape (m, 22), columns in ``JOINT_NAMES`` order. Row 0 is the
            initial pose. A joint not named in a SEQ repeats its held value.
        spans: One Span per played SEQ (repeats unrolled), in play order.

    The arrays are read-only. Equality is identity (arrays have no single truth value).
    """

    times: np.ndarray
    q: np.ndarray
    spans: tuple[Span, ...]

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=float)
        q = np.array(self.q, dtype=float)
        if times.ndim != 1 or q.shape != (times.shape[0], len(JOINT_NAMES)):
            raise ValueError("Keyframes needs times (m,) and q (m, 22); "
                             f"got {times.shape} and {q.shape}")
        times.setflags(write=False)
        q.setflags(write=False)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "spans", tuple(self.spans))


@dataclass(frozen=True)
class Motion:
    """A whole motion file: DEFINEd joints, SEQs and optional PLAY order. Validated on creation.

    Attributes:
        joints: DEFINEd joint names (Table 3.3), in DEFINE number order.
        sequences: The SEQs in document order.
        play: PLAY items in order, or ``None`` if the file has no PLAY (each SEQ plays once).
        source: Where the motion came from, used in error messages (not part of equality).
    """

    joints: tuple[str, ...]
    sequences: tuple[Sequence, ...]
    play: tuple[PlayItem, ...] | None = None
    source: str = field(default="<motion>", compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "sequences", tuple(self.sequences))
        if self.play is not None:
            object.__setattr__(self, "play", tuple(self.play))
        validate(self, source=self.source)

    def play_order(self) -> list[PlayItem]:
        """The PLAY items, or one item per SEQ in document order if there is no PLAY."""
        if self.play is not None:
            return list(self.play)
        return [PlayItem(s.id, 1) for s in self.sequences]

    def sequence(self, id: str) -> Sequence:
        """The SEQ with this id. Raises MotionError if there is none."""
        for seq in self.sequences:
            if seq.id == id:
                return seq
        raise _error(self.source, f"no such SEQ (known: {_known_ids(self.sequences)})", seq=id)

    def _timeline(self) -> Iterator[tuple[Sequence, int, float, float]]:
        """Yield (SEQ, repeat index, t_start [s], t_end [s]) for every played SEQ."""
        by_id = {s.id: s for s in self.sequences}
        t0 = 0.0
        for item in self.play_order():
            seq = by_id[item.seq]
            for r in range(item.repeat):
                t_end = t0 + seq.times[-1]
                yield seq, r, t0, t_end
                t0 = t_end

    def duration(self, initial: Any = None) -> float:
        """Total played time [s]: the absolute time of the last via point (0.0 if none plays).

        ``initial`` is accepted for symmetry with ``keyframes`` and is ignored, since the timing
        does not depend on the pose. The result equals ``keyframes(q0).times[-1]`` exactly.
        """
        t_end = 0.0
        for _seq, _r, _t0, t_end in self._timeline():
            pass
        return t_end

    def keyframes(self, initial: Any) -> Keyframes:
        """Flatten the played motion to absolute via points (the interpolator's input).

        Args:
            initial: Initial pose [rad], shape (22,), in ``JOINT_NAMES`` order, finite. It is not
                checked against the limits, because a simulated pose may sit slightly outside them.

        Returns:
            Keyframes of m = 1 + (played via points) rows.
        """
        q0 = _initial_pose(initial, self.source)
        timeline = list(self._timeline())
        m = 1 + sum(seq.n_points for seq, *_ in timeline)
        times = np.zeros(m)
        q = np.empty((m, len(JOINT_NAMES)))
        q[0] = q0
        spans: list[Span] = []
        row = 1
        for seq, r, t0, t_end in timeline:
            k = seq.n_points
            cols = [JOINT_INDEX[name] for name in seq.values]
            q[row : row + k] = q[row - 1]  # unnamed joints hold the previous value
            q[row : row + k, cols] = np.array(list(seq.values.values())).T
            times[row : row + k] = t0 + np.asarray(seq.times)
            spans.append(Span(seq.id, r, t0, t_end))
            row += k
        return Keyframes(times, q, tuple(spans))

    def with_sequence(self, seq: Sequence) -> Motion:
        """A new Motion with ``seq`` replacing the SEQ of the same id, or appended if new.

        An appended SEQ is not added to an explicit PLAY.
        """
        if not isinstance(seq, Sequence):
            raise TypeError(f"with_sequence needs a Sequence, got {type(seq).__name__}")
        seqs = list(self.sequences)
        for i, old in enumerate(seqs):
            if old.id == seq.id:
                seqs[i] = seq
                break
        else:
            seqs.append(seq)
        return Motion(self.joints, tuple(seqs), self.play, source=self.source)

    def with_point(
        self,
        seq: str,
        joint: str | None,
        index: int,
        *,
        value: float | None = None,
        time: float | None = None,
    ) -> Motion:
        """A new, validated Motion with one via point changed.

        Args:
            seq: SEQ id.
            joint: Joint whose value changes. It must be named in the SEQ. It may be ``None``
                when only ``time`` is given.
            index: 0-based via point index.
            value: New value [rad] for ``joint`` at via point ``index``.
            time: New time [s] from the SEQ start for via point ``index``. The times are shared
                by all the SEQ's joints, and the SEQ becomes ``explicit``.

        Raises:
            MotionError: unknown SEQ or joint, bad index, or a result that fails validation
                (the same messages as reading, e.g. a value outside the limits or times that are
                not increasing).
        """
        old = self.sequence(seq)
        if value is None and time is None:
            raise _error(self.source, "with_point needs a value or a time to change", seq=seq)
        if joint is not None and joint not in old.values:
            problem = "is not named in this SEQ" if joint in BY_NAME else _unknown_joint(joint)
            raise _error(self.source, problem, seq=seq, joint=joint)
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < old.n_points:
            raise _error(self.source, f"via point {index!r} does not exist (the SEQ has "
                         f"{old.n_points} via points, numbered from 0)", seq=seq, joint=joint)
        values = dict(old.values)
        if value is not None:
            if joint is None:
                raise _error(self.source, "changing a value needs a joint", seq=seq)
            values[joint] = _replaced(values[joint], index, value, "value", self.source, seq, joint)
        if time is None:
            new = Sequence(old.id, old.comment, old.times, values, old.time_type, old.intervals)
        else:
            times = _replaced(old.times, index, time, "time", self.source, seq, joint)
            new = Sequence(old.id, old.comment, times, values, "explicit", None)
        return self.with_sequence(new)

    def with_point_added(self, seq: str, time: float) -> Motion:
        """A new, validated Motion with a via point inserted into SEQ ``seq`` at ``time``.

        Args:
            seq: SEQ id.
            time: Time of the new via point from the SEQ start [s]; > 0 and not equal to an
                existing via point's time. Each joint's value there is linear between the
                neighbouring via points (held before the first and after the last), so the
                edit starts from the curve the points draw; the values are then edited as usual.

        Raises:
            MotionError: unknown SEQ, a time that is not a finite number > 0, or one that
                coincides with an existing via point.
        """
        old = self.sequence(seq)
        try:
            t = float(time)
        except (TypeError, ValueError):
            raise _error(self.source, f"new via point time {_quote(time)} is not a number",
                         seq=seq) from None
        if not math.isfinite(t) or t <= 0.0:
            raise _error(self.source, f"a new via point needs a finite time > 0 s from the SEQ "
                         f"start, got {time!r}", seq=seq)
        times = np.asarray(old.times)
        if np.any(np.abs(times - t) < 1e-9):
            raise _error(self.source, f"a via point at {t!r} s exists already", seq=seq)
        at = int(np.searchsorted(times, t))
        values = {name: v[:at] + (float(np.interp(t, times, v)),) + v[at:]
                  for name, v in old.values.items()}
        new = Sequence(old.id, old.comment, old.times[:at] + (t,) + old.times[at:], values,
                       "explicit", None)
        return self.with_sequence(new)

    def without_point(self, seq: str, index: int) -> Motion:
        """A new, validated Motion with via point ``index`` (0-based) of SEQ ``seq`` removed
        from every joint of the SEQ.

        Raises:
            MotionError: unknown SEQ, a bad index, or the SEQ's last via point (a SEQ needs one).
        """
        old = self.sequence(seq)
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < old.n_points:
            raise _error(self.source, f"via point {index!r} does not exist (the SEQ has "
                         f"{old.n_points} via points, numbered from 0)", seq=seq)
        if old.n_points == 1:
            raise _error(self.source, "cannot remove the only via point of a SEQ", seq=seq)
        values = {name: v[:index] + v[index + 1:] for name, v in old.values.items()}
        new = Sequence(old.id, old.comment, old.times[:index] + old.times[index + 1:], values,
                       "explicit", None)
        return self.with_sequence(new)


def _replaced(
    items: tuple[float, ...], index: int, new: object, what: str, source: str, seq: str,
    joint: str | None,
) -> tuple[float, ...]:
    """``items`` with ``items[index]`` set to ``float(new)``, or a MotionError if not a number."""
    try:
        number = float(new)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise _error(source, f"new {what} {_quote(new)} is not a number", seq=seq,
                     joint=joint) from None
    return items[:index] + (number,) + items[index + 1 :]


def _initial_pose(initial: Any, source: str) -> np.ndarray:
    """The initial pose as a float array of shape (22,), checked for shape and finiteness."""
    try:
        q0 = np.array(initial, dtype=float)
    except (TypeError, ValueError):
        raise _error(source, "initial pose must be 22 numbers [rad] in JOINT_NAMES order") from None
    if q0.shape != (len(JOINT_NAMES),):
        raise _error(source, f"initial pose must have shape ({len(JOINT_NAMES)},) in JOINT_NAMES "
                     f"order, got {q0.shape}")
    if not np.all(np.isfinite(q0)):
        raise _error(source, "initial pose has non-finite values")
    return q0


def _known_ids(sequences: Iterable[Sequence]) -> str:
    """Up to five SEQ ids for a message."""
    ids = [s.id for s in sequences]
    shown = ", ".join(_quote(i, 32) for i in ids[:5])
    return (shown + (", ..." if len(ids) > 5 else "")) or "none"


# --------------------------------------------------------------------------------------------
# Validation (model level; the parser runs the same checks with line numbers)


def validate(motion: Motion, *, source: str = "<motion>") -> None:
    """Check a Motion against the semantics in the module docstring.

    Raises:
        MotionError: the first problem found, as one line naming ``source``, the SEQ and the joint.
    """
    if not isinstance(motion, Motion):
        raise TypeError(f"validate needs a Motion, got {type(motion).__name__}")
    _check_define(motion.joints, source)
    define = frozenset(motion.joints)
    ids: set[str] = set()
    for seq in motion.sequences:
        if not isinstance(seq, Sequence):
            raise _error(source, f"sequences must hold Sequence objects, got {type(seq).__name__}")
        _check_seq_header(seq.id, seq.comment, ids, source)
        ids.add(seq.id)
        _check_sequence_body(seq, define, source)
    by_id = {s.id: s for s in motion.sequences}
    if motion.play is not None:
        for item in motion.play:
            _check_play_item(item, by_id, source)
    _check_played_points(motion.play_order(), by_id, source)


def _check_define(joints: tuple[str, ...], source: str) -> None:
    """DEFINE joints: Table 3.3 names, each listed once."""
    seen: set[str] = set()
    for name in joints:
        if not isinstance(name, str) or name not in BY_NAME:
            raise _error(source, _unknown_joint(name), part="DEFINE")
        if name in seen:
            raise _error(source, f"duplicate JOINT_DEF for joint {name!r}", part="DEFINE")
        seen.add(name)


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


def _check_sequence_body(seq: Sequence, define: frozenset[str], source: str) -> None:
    """Via points of one SEQ: times, then every joint's values."""
    if not seq.values:
        raise _error(source, "has no via points (no JOINT elements)", seq=seq.id)
    _check_times(seq, source)
    for name, values in seq.values.items():
        _check_joint_values(seq.id, name, values, seq.n_points, define, source)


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
    seq_id: str, name: str, values: tuple[float, ...], k: int, define: frozenset[str],
    source: str,
) -> None:
    """One JOINT of a SEQ: DEFINEd, k values, finite, within Table 3.3 limits (inclusive)."""
    if not isinstance(name, str) or name not in BY_NAME:
        raise _error(source, _unknown_joint(name), seq=seq_id)
    if name not in define:
        raise _error(source, "is not in DEFINE (add a JOINT_DEF for it)", seq=seq_id, joint=name)
    if len(values) != k:
        raise _error(source, f"has {len(values)} values but TIME_DEF gives {k} via points",
                     seq=seq_id, joint=name)
    spec = BY_NAME[name]
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise _error(source, f"non-finite value {v!r} at via point {i}", seq=seq_id, joint=name)
        if not spec.lower <= v <= spec.upper:
            raise _error(source, f"value {v!r} at via point {i} is outside the limits "
                         f"[{spec.lower}, {spec.upper}] rad (Table 3.3)", seq=seq_id, joint=name)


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
    """Total played via points stays within MAX_PLAYED_POINTS (bounds keyframes' memory)."""
    total = 0
    for item in order:
        total += item.repeat * by_id[item.seq].n_points
        if total > MAX_PLAYED_POINTS:
            raise _error(source, f"plays more than MAX_PLAYED_POINTS = {MAX_PLAYED_POINTS} via "
                         "points (lower the repeats)", part="PLAY", seq=item.seq)


# --------------------------------------------------------------------------------------------
# Reading


def _check_size(size: int, source: str, what: str) -> None:
    """Refuse input over MAX_FILE_BYTES, before any parsing."""
    if size > MAX_FILE_BYTES:
        raise _error(source, f"{what} is {size} bytes, over the {MAX_FILE_BYTES}-byte limit "
                     "(MAX_FILE_BYTES)")


def _to_bytes(data: bytes | str, source: str) -> bytes:
    """The raw document bytes. A str is encoded as UTF-8 (its declared encoding is set to match)."""
    if isinstance(data, str):
        _check_size(len(data), source, "input")  # each char is at least one byte
        data = _DECL_ENCODING.sub(r"\1\2UTF-8\2", data, count=1).encode("utf-8", "surrogatepass")
    elif isinstance(data, (bytes, bytearray, memoryview)):
        data = bytes(data)
    else:
        raise TypeError(f"parse_motion needs bytes or str, got {type(data).__name__}")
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


def parse_motion(data: bytes | str, *, source: str = "<string>") -> Motion:
    """Parse and validate a motion document (Figure 4.1 format, plus the optional PLAY).

    Args:
        data: The XML document, as bytes, or as str (then encoded as UTF-8).
        source: Name used in error messages (e.g. the file name).

    Raises:
        MotionError: malformed, refused or invalid input (see the module docstring).
    """
    root = _parse_xml(_to_bytes(data, source), source)
    return _motion_from_root(root, source)


def read_motion(path: str | os.PathLike[str]) -> Motion:
    """Read and validate a motion file. Its path is the ``source`` in error messages.

    The size is checked with ``os.stat`` before reading. Read errors are raised as MotionError.
    """
    source = os.fspath(path)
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
    return parse_motion(raw, source=source)


def _children(
    el: etree._Element, allowed: tuple[str, ...], source: str, *, part: str | None = None,
    seq: str | None = None,
) -> list[etree._Element]:
    """Child elements of a container. Unknown tags and non-blank text are errors."""
    _check_blank(el.text, el, source, part=part, seq=seq)
    out: list[etree._Element] = []
    for child in el:
        _check_blank(child.tail, el, source, part=part, seq=seq)
        if not isinstance(child.tag, str):
            continue  # comments / PIs are removed by the parser; skip anything else of the kind
        if child.tag not in allowed:
            expected = ", ".join(f"<{t}>" for t in allowed) or "nothing"
            raise _error(source, f"unexpected element <{_quote(child.tag, 40)[1:-1]}> in "
                         f"<{el.tag}> (expected {expected})", part=part, seq=seq,
                         line=child.sourceline)
        out.append(child)
    return out


def _check_blank(text: str | None, el: etree._Element, source: str, **where: Any) -> None:
    """Refuse stray text in a container element (it would otherwise be silently ignored)."""
    if text is not None and text.strip():
        raise _error(source, f"unexpected text {_quote(text.strip(), 32)} in <{el.tag}>",
                     line=el.sourceline, **where)


def _leaf_text(el: etree._Element, source: str, **where: Any) -> str:
    """Text of an element that must have no children."""
    if len(el):
        raise _error(source, f"unexpected element inside <{el.tag}>", line=el.sourceline, **where)
    return el.text or ""


def _attrs(
    el: etree._Element, required: tuple[str, ...], optional: tuple[str, ...], source: str,
    **where: Any,
) -> dict[str, str]:
    """Attributes of ``el``. Missing required or unknown ones are errors."""
    attrs = {str(k): str(v) for k, v in el.attrib.items()}
    for name in attrs:
        if name not in required and name not in optional:
            raise _error(source, f"unexpected attribute {_quote(name, 32)} on <{el.tag}>",
                         line=el.sourceline, **where)
    for name in required:
        if name not in attrs:
            raise _error(source, f"<{el.tag}> has no {name!r} attribute", line=el.sourceline,
                         **where)
    return attrs


def _uint(text: str) -> int | None:
    """A non-negative decimal integer, or None."""
    text = text.strip()
    if not _UINT.match(text):
        return None
    try:
        return int(text)
    except ValueError:  # beyond Python's int-parsing digit limit
        return None


def _parse_floats(
    text: str, what: str, source: str, line: int | None, **where: Any,
) -> tuple[float, ...]:
    """Whitespace-separated decimal numbers. Non-numeric and non-finite tokens are errors."""
    out: list[float] = []
    for i, token in enumerate(text.split()):
        if _NON_FINITE.match(token):
            raise _error(source, f"non-finite {what} {_quote(token)} at position {i}; numbers "
                         "must be finite", line=line, **where)
        if not _NUMBER.match(token):
            raise _error(source, f"non-numeric {what} {_quote(token)} at position {i}", line=line,
                         **where)
        number = float(token)
        if not math.isfinite(number):
            raise _error(source, f"non-finite {what} {_quote(token)} at position {i} (overflows)",
                         line=line, **where)
        out.append(number)
    return tuple(out)


def _motion_from_root(root: etree._Element, source: str) -> Motion:
    """Build a Motion from a parsed <GLOBAL_DEF> tree."""
    if root.tag != "GLOBAL_DEF":
        raise _error(source, f"root element is <{_quote(root.tag, 40)[1:-1]}>; expected "
                     "<GLOBAL_DEF>", line=root.sourceline)
    _attrs(root, (), (), source)
    parts: dict[str, etree._Element] = {}
    for child in _children(root, ("DEFINE", "MOTION_DEF", "PLAY"), source):
        if child.tag in parts:
            raise _error(source, f"more than one <{child.tag}> element", line=child.sourceline)
        parts[child.tag] = child
    for tag in ("DEFINE", "MOTION_DEF"):
        if tag not in parts:
            raise _error(source, f"missing <{tag}> element in <GLOBAL_DEF>", line=root.sourceline)
    numbers = _read_define(parts["DEFINE"], source)
    joints = tuple(numbers[n] for n in sorted(numbers))
    sequences = _read_sequences(parts["MOTION_DEF"], numbers, source)
    play = _read_play(parts["PLAY"], sequences, source) if "PLAY" in parts else None
    return Motion(joints, sequences, play, source=source)


def _read_define(el: etree._Element, source: str) -> dict[int, str]:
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
        if name not in BY_NAME:
            raise _error(source, _unknown_joint(name), part="DEFINE", line=jd.sourceline)
        if number in numbers:
            raise _error(source, f"duplicate JOINT_DEF number {number} (used by "
                         f"{numbers[number]!r} and {name!r})", part="DEFINE", line=jd.sourceline)
        if name in numbers.values():
            raise _error(source, f"duplicate JOINT_DEF name {name!r}", part="DEFINE",
                         line=jd.sourceline)
        numbers[number] = name
    return numbers


def _read_sequences(
    el: etree._Element, numbers: dict[int, str], source: str,
) -> tuple[Sequence, ...]:
    """All SEQs of MOTION_DEF, in document order."""
    _attrs(el, (), (), source)
    ids: set[str] = set()
    seqs: list[Sequence] = []
    for seq_el in _children(el, ("SEQ",), source):
        seq = _read_seq(seq_el, numbers, ids, source)
        ids.add(seq.id)
        seqs.append(seq)
    return tuple(seqs)


def _read_seq(el: etree._Element, numbers: dict[int, str], ids: set[str], source: str) -> Sequence:
    """One SEQ: its JOINTs and TIME_DEF, checked with line numbers."""
    attrs = _attrs(el, ("id",), ("comment",), source)
    seq_id, comment = attrs["id"], attrs.get("comment", "")
    with _at_line(el.sourceline):
        _check_seq_header(seq_id, comment, ids, source)
    joints: dict[str, tuple[float, ...]] = {}
    lines: dict[str, int | None] = {}
    time_el: etree._Element | None = None
    for child in _children(el, ("JOINT", "TIME_DEF"), source, seq=seq_id):
        if child.tag == "TIME_DEF":
            if time_el is not None:
                raise _error(source, "more than one <TIME_DEF>", seq=seq_id, line=child.sourceline)
            time_el = child
            continue
        name, values = _read_joint(child, numbers, seq_id, source)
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
            _check_joint_values(seq_id, name, values, seq.n_points, define, source)
    return seq


def _build_sequence(
    seq_id: str, comment: str, time_type: str, numbers: tuple[float, ...],
    joints: dict[str, tuple[float, ...]],
) -> Sequence:
    """Resolve TIME_DEF numbers to times. For one interval value, the first JOINT gives k."""
    if time_type == "explicit":
        return Sequence(seq_id, comment, numbers, joints, "explicit", None)
    k = len(next(iter(joints.values()))) if len(numbers) == 1 else len(numbers)
    return Sequence(seq_id, comment, _interval_times(numbers, k), joints, "interval", numbers)


def _read_joint(
    el: etree._Element, numbers: dict[int, str], seq_id: str, source: str,
) -> tuple[str, tuple[float, ...]]:
    """One JOINT -> (joint name, values [rad]). The id may be a DEFINE name or number."""
    attrs = _attrs(el, ("id",), (), source, seq=seq_id)
    name = _resolve_joint_id(attrs["id"].strip(), numbers, seq_id, source, el.sourceline)
    text = _leaf_text(el, source, seq=seq_id, joint=name)
    return name, _parse_floats(text, "value", source, el.sourceline, seq=seq_id, joint=name)


def _resolve_joint_id(
    joint_id: str, numbers: dict[int, str], seq_id: str, source: str, line: int | None,
) -> str:
    """Map a JOINT id (a DEFINEd name or DEFINE number) to a joint name."""
    if joint_id in numbers.values():
        return joint_id
    number = _uint(joint_id)
    if number is not None:
        if number in numbers:
            return numbers[number]
        raise _error(source, "is not a DEFINE number", seq=seq_id,
                     joint=joint_id, line=line)
    if joint_id in BY_NAME:
        raise _error(source, "is not in DEFINE (add a JOINT_DEF for it)", seq=seq_id,
                     joint=joint_id, line=line)
    raise _error(source, f"JOINT id: {_unknown_joint(joint_id)}", seq=seq_id, line=line)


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


def _numbers_text(numbers: Iterable[float]) -> str:
    """Space-separated ``repr`` floats (round-trip exact), padded as in Figure 4.1."""
    return " " + " ".join(repr(float(x)) for x in numbers) + " "


def motion_to_bytes(motion: Motion) -> bytes:
    """Serialize to pretty-printed UTF-8 XML with a declaration.

    Joints are written by name, DEFINE numbers are 0..n-1, and TIME_DEF is written as it was read
    (explicit times or the interval values). PLAY is written only if the motion has one.
    """
    root = etree.Element("GLOBAL_DEF")
    define = etree.SubElement(root, "DEFINE")
    for number, name in enumerate(motion.joints):
        etree.SubElement(define, "JOINT_DEF", {"number": str(number)}).text = f" {name} "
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


