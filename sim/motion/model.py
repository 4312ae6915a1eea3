"""The motion data model: JointValues, Sequence, PlayItem, Span, Keyframes and Motion.

The semantics are those of the ``sim.motion`` package docstring. A ``Motion`` is validated on
creation (``sim.motion.validation.validate``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from sim.motion.errors import _error, _quote, _unknown_joint
from sim.robots import DEFAULT_ROBOT, robot_spec


class _ByJoint(Mapping[str, Any]):
    """A read-only mapping from joint name, in insertion (file) order for writing; equality
    ignores order, as dict equality does; hashable and picklable. Subclasses convert values."""

    __slots__ = ("_items",)
    _items: dict[str, Any]

    def __getitem__(self, name: str) -> Any:
        return self._items[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(frozenset(self._items.items()))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._items!r})"


UNCOMMANDED = None
"""A via point's (or START_POSE's) value that is Webots' ``*``: the joint is not commanded there
(see the ``sim.motion`` package docstring and ``sim.interpolate``'s ``linear``)."""


def _value(v: Any) -> float | None:
    """A via-point value: a float [rad], or None for ``*`` (not commanded)."""
    return None if v is None else float(v)


class JointValues(_ByJoint):
    """Joint name -> that joint's via-point values [rad], shape (k,); None is ``*``."""

    __slots__ = ()

    def __init__(
        self,
        items: Mapping[str, Iterable[float | None]] | Iterable[tuple[str, Iterable[float | None]]] = (),
    ) -> None:
        pairs = items.items() if isinstance(items, Mapping) else items
        self._items = {name: tuple(_value(v) for v in values) for name, values in pairs}


class JointPose(_ByJoint):
    """Joint name -> one value [rad] (None: ``*``, not commanded): a motion's START_POSE."""

    __slots__ = ()

    def __init__(self, items: Mapping[str, float | None] | Iterable[tuple[str, float | None]] = ()) -> None:
        pairs = items.items() if isinstance(items, Mapping) else items
        self._items = {name: _value(value) for name, value in pairs}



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
    values: Mapping[str, tuple[float | None, ...]]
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
        cls, id: str, times: Iterable[float], values: Mapping[str, Iterable[float | None]],
        comment: str = "",
    ) -> Sequence:
        """SEQ with an explicit TIME_DEF: ``times`` [s] from the SEQ start, shape (k,)."""
        return cls(id, comment, tuple(times), JointValues(values), "explicit", None)

    @classmethod
    def interval(
        cls, id: str, intervals: Iterable[float], values: Mapping[str, Iterable[float | None]],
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
    """The played motion flattened to absolute via points for all the robot's joints.

    Attributes:
        times: Absolute via-point times [s], shape (m,), strictly increasing. ``times[0] == 0``
            is the start pose.
        q: Joint values [rad], shape (m, n), columns in the robot's joint-table order. Row 0 is the
            start pose: the initial pose, with the joints of the motion's START_POSE (if any)
            set to its values. A joint not named in a SEQ repeats its held value, and so does a
            ``*`` (its value is the held one; ``commanded`` says it was a ``*``).
        spans: One Span per played SEQ (repeats unrolled), in play order.
        commanded: (m, n) bool: False where the motion has ``*`` (the joint is not commanded at
            that via point: Webots' rule, ``sim.interpolate``'s ``linear``); True elsewhere
            (None on input: everywhere).

    The arrays are read-only. Equality is identity (arrays have no single truth value).
    """

    times: np.ndarray
    q: np.ndarray
    spans: tuple[Span, ...]
    commanded: np.ndarray | None = None

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=float)
        q = np.array(self.q, dtype=float)
        if times.ndim != 1 or q.ndim != 2 or q.shape[0] != times.shape[0]:
            raise ValueError("Keyframes needs times (m,) and q (m, n joints); "
                             f"got {times.shape} and {q.shape}")
        mask = np.ones(q.shape, dtype=bool) if self.commanded is None else np.array(self.commanded, dtype=bool)
        if mask.shape != q.shape:
            raise ValueError(f"Keyframes' commanded must have q's shape {q.shape}, got {mask.shape}")
        for a in (times, q, mask):
            a.setflags(write=False)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "commanded", mask)
        object.__setattr__(self, "spans", tuple(self.spans))

    @property
    def uncommanded(self) -> bool:
        """Whether any via point has a ``*``."""
        assert self.commanded is not None  # __post_init__ sets it (all True when None on input)
        return not bool(self.commanded.all())

    def trajectory(self, method: str = "simple", **kwargs: Any):
        """The whole-body ``sim.interpolate.Trajectory`` of these via points (with the ``*``
        mask, which ``linear`` plays as Webots does)."""
        from sim.interpolate import Trajectory

        return Trajectory(self.times, self.q, method,
                          commanded=self.commanded if self.uncommanded else None, **kwargs)


@dataclass(frozen=True)
class Motion:
    """A whole motion file: DEFINEd joints, optional START_POSE, SEQs and optional PLAY order.
    Validated on creation.

    Attributes:
        joints: DEFINEd joint names (of the robot's joint table), in DEFINE number order.
        sequences: The SEQs in document order.
        play: PLAY items in order, or ``None`` if the file has no PLAY (each SEQ plays once).
        source: Where the motion came from, used in error messages (not part of equality).
        start_pose: Keyword only. The START_POSE: joint name -> value [rad], the pose at t = 0
            (and during the settle before the motion) for the joints it names; the others keep
            the initial pose. Stored as a read-only ``JointPose``, or ``None`` if the motion has
            no START_POSE (an empty mapping is stored as ``None``).
        robot: Keyword only. The robot the motion is for (``sim.robots``; GLOBAL_DEF's
            optional ``robot`` attribute; absent means ``"qrio"``). Joints and limits are
            checked against its joint table.
        interp: Keyword only. The interpolation the motion is meant to be played with
            (``sim.interpolate.METHODS``; GLOBAL_DEF's optional ``interp`` attribute), or None
            (the run's choice: ``simple`` by default). A motion read from a Webots ``.motion``
            file records ``"linear"``: it plays as Webots plays it.
    """

    joints: tuple[str, ...]
    sequences: tuple[Sequence, ...]
    play: tuple[PlayItem, ...] | None = None
    source: str = field(default="<motion>", compare=False, repr=False)
    start_pose: Mapping[str, float | None] | None = field(default=None, kw_only=True)
    robot: str = field(default=DEFAULT_ROBOT, kw_only=True)
    interp: str | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        try:
            robot_spec(self.robot)
        except ValueError as exc:
            raise _error(self.source, str(exc), part="GLOBAL_DEF") from None
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "sequences", tuple(self.sequences))
        if self.play is not None:
            object.__setattr__(self, "play", tuple(self.play))
        if self.start_pose is not None:
            object.__setattr__(self, "start_pose", _joint_pose(self.start_pose, self.source))
        from sim.motion.validation import validate  # here: validation imports this module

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

    def duration(self) -> float:
        """Total played time [s]: the absolute time of the last via point (0.0 if none plays).

        The timing does not depend on the pose, so the result equals ``keyframes(q0).times[-1]``
        exactly, for any initial pose ``q0``.
        """
        t_end = 0.0
        for _seq, _r, _t0, t_end in self._timeline():  # noqa: B007  (the last one's end)
            pass
        return t_end

    def keyframes(self, initial: Any) -> Keyframes:
        """Flatten the played motion to absolute via points (the interpolator's input).

        Args:
            initial: Initial pose [rad], shape (n,), in the robot's joint-table order, finite. It is not
                checked against the limits, because a simulated pose may sit slightly outside them.
                The joints of the START_POSE (if any) are set to its values in row 0.

        Returns:
            Keyframes of m = 1 + (played via points) rows.
        """
        index = robot_spec(self.robot).index
        q0 = _initial_pose(initial, self.source, len(index))
        timeline = list(self._timeline())
        m = 1 + sum(seq.n_points for seq, *_ in timeline)
        times = np.zeros(m)
        q = np.empty((m, len(index)))
        commanded = np.ones((m, len(index)), dtype=bool)
        q[0] = q0
        if self.start_pose:
            for name, value in self.start_pose.items():
                if value is None:  # '*': not commanded, the initial pose held
                    commanded[0, index[name]] = False
                else:
                    q[0, index[name]] = value
        spans: list[Span] = []
        row = 1
        arrays = {seq.id: _seq_arrays(seq) for seq in self.sequences}
        for seq, r, t0, t_end in timeline:
            k = seq.n_points
            cols = [index[name] for name in seq.values]
            block, star = arrays[seq.id]
            q[row : row + k] = q[row - 1]  # unnamed joints hold the previous value
            q[row : row + k, cols] = block
            if star is not None:  # '*' holds the previous value too, marked not commanded
                for i in range(k):
                    held = star[i]
                    q[row + i, np.asarray(cols)[held]] = q[row + i - 1, np.asarray(cols)[held]]
                commanded[row : row + k, cols] = ~star
            times[row : row + k] = t0 + np.asarray(seq.times)
            spans.append(Span(seq.id, r, t0, t_end))
            row += k
        return Keyframes(times, q, tuple(spans), commanded)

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
        return Motion(self.joints, tuple(seqs), self.play, source=self.source,
                      start_pose=self.start_pose, robot=self.robot, interp=self.interp)

    def with_point(
        self,
        seq: str,
        joint: str | None,
        index: int,
        *,
        value: float | None = None,
        time: float | None = None,
        uncommanded: bool = False,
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
            uncommanded: Make ``joint``'s value at via point ``index`` a ``*`` (not commanded;
                not with ``value``).

        Raises:
            MotionError: unknown SEQ or joint, bad index, or a result that fails validation
                (the same messages as reading, e.g. a value outside the limits or times that are
                not increasing).
        """
        old = self.sequence(seq)
        if value is None and time is None and not uncommanded:
            raise _error(self.source, "with_point needs a value or a time to change", seq=seq)
        if uncommanded and value is not None:
            raise _error(self.source, "a via point's value is a number or '*', not both", seq=seq,
                         joint=joint)
        if joint is not None and joint not in old.values:
            known = joint in robot_spec(self.robot).by_name
            problem = "is not named in this SEQ" if known else _unknown_joint(joint, self.robot)
            raise _error(self.source, problem, seq=seq, joint=joint)
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < old.n_points:
            raise _error(self.source, f"via point {index!r} does not exist (the SEQ has "
                         f"{old.n_points} via points, numbered from 0)", seq=seq, joint=joint)
        values = dict(old.values)
        if value is not None or uncommanded:
            if joint is None:
                raise _error(self.source, "changing a value needs a joint", seq=seq)
            values[joint] = (values[joint][:index] + (None,) + values[joint][index + 1:] if uncommanded
                             else _replaced(values[joint], index, value, "value", self.source, seq, joint))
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
                Next to a ``*`` the new value is a ``*`` too, which plays the same.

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

        def inserted(v: tuple) -> float | None:
            near = v[max(at - 1, 0)], v[min(at, len(v) - 1)]
            return None if None in near else float(np.interp(t, times, v))

        values = {name: v[:at] + (inserted(v),) + v[at:] for name, v in old.values.items()}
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


def _seq_arrays(seq: Sequence) -> tuple[np.ndarray, np.ndarray | None]:
    """A SEQ's values as a (k, joints) array (``*`` as 0.0) and its ``*`` mask (None if none)."""
    rows = list(seq.values.values())
    if not any(v is None for values in rows for v in values):
        return np.array(rows, dtype=float).T, None
    star = np.array([[v is None for v in values] for values in rows]).T
    block = np.array([[0.0 if v is None else v for v in values] for values in rows]).T
    return block, star


_V = TypeVar("_V", float, float | None)


def _replaced(
    items: tuple[_V, ...], index: int, new: object, what: str, source: str, seq: str,
    joint: str | None,
) -> tuple[_V | float, ...]:
    """``items`` with ``items[index]`` set to ``float(new)``, or a MotionError if not a number."""
    try:
        number = float(new)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise _error(source, f"new {what} {_quote(new)} is not a number", seq=seq,
                     joint=joint) from None
    return items[:index] + (number,) + items[index + 1 :]


def _joint_pose(pose: object, source: str) -> JointPose | None:
    """A START_POSE as a read-only JointPose (None if it names no joint). Values must be numbers;
    the joints and values are checked by ``validate``."""
    if not isinstance(pose, Mapping):
        raise _error(source, "start_pose must map joint names to values [rad], got "
                     f"{type(pose).__name__}", part="START_POSE")
    values: dict[Any, float | None] = {}
    for name, value in pose.items():
        try:
            values[name] = _value(value)
        except (TypeError, ValueError):
            raise _error(source, f"value {_quote(value)} is not a number", part="START_POSE",
                         joint=str(name)) from None
    return JointPose(values) if values else None


def _initial_pose(initial: Any, source: str, n: int) -> np.ndarray:
    """The initial pose as a float array of shape (n,), checked for shape and finiteness."""
    try:
        q0 = np.array(initial, dtype=float)
    except (TypeError, ValueError):
        raise _error(source, f"initial pose must be {n} numbers [rad] in JOINT_NAMES order") from None
    if q0.shape != (n,):
        raise _error(source, f"initial pose must have shape ({n},) in JOINT_NAMES "
                     f"order, got {q0.shape}")
    if not np.all(np.isfinite(q0)):
        raise _error(source, "initial pose has non-finite values")
    return q0


def _known_ids(sequences: Iterable[Sequence]) -> str:
    """Up to five SEQ ids for a message."""
    ids = [s.id for s in sequences]
    shown = ", ".join(_quote(i, 32) for i in ids[:5])
    return (shown + (", ..." if len(ids) > 5 else "")) or "none"
