"""The parts of a motion: a SEQ's via points (``Sequence``, its read-only ``JointValues``), the
START_POSE (``JointPose``) and PLAY items (``PlayItem``).

The semantics are those of the ``sim.motion`` package docstring. These are plain values: the
checks are ``sim.motion.validation``'s, run when a ``sim.motion.model.Motion`` is made of them.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from sim.motion.errors import _error, _quote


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


def play_order(sequences: Iterable[Sequence], play: Iterable[PlayItem] | None) -> list[PlayItem]:
    """The PLAY items, or one item per SEQ in document order if there is no PLAY."""
    if play is not None:
        return list(play)
    return [PlayItem(s.id, 1) for s in sequences]


def _known_ids(sequences: Iterable[Sequence]) -> str:
    """Up to five SEQ ids for a message."""
    ids = [s.id for s in sequences]
    shown = ", ".join(_quote(i, 32) for i in ids[:5])
    return (shown + (", ..." if len(ids) > 5 else "")) or "none"
