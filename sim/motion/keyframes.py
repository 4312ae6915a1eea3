"""A played motion flattened to absolute via points: ``Keyframes`` (the interpolator's input),
its ``Span`` per played SEQ, and the flattening rule of the ``sim.motion`` package docstring
(``Motion.keyframes``: each SEQ starts at the last via point of the one before; a joint a SEQ
does not name, or a ``*``, holds the previous value).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.motion.errors import _error
from sim.motion.sequence import PlayItem, Sequence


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


Played = tuple[Sequence, int, float, float]
"""One played SEQ: (SEQ, repeat index, t_start [s], t_end [s])."""


def timeline(sequences: Iterable[Sequence], order: Iterable[PlayItem]) -> Iterator[Played]:
    """Yield (SEQ, repeat index, t_start [s], t_end [s]) for every SEQ ``order`` plays."""
    by_id = {s.id: s for s in sequences}
    t0 = 0.0
    for item in order:
        seq = by_id[item.seq]
        for r in range(item.repeat):
            t_end = t0 + seq.times[-1]
            yield seq, r, t0, t_end
            t0 = t_end


def flatten(
    played: list[Played], sequences: Iterable[Sequence],
    start_pose: Mapping[str, float | None] | None, index: Mapping[str, int], q0: np.ndarray,
) -> Keyframes:
    """The Keyframes of the SEQs ``played`` (``timeline``), from the pose ``q0`` [rad], shape
    (n,), with the START_POSE (if any) set in row 0; ``index``: joint name -> column."""
    m = 1 + sum(seq.n_points for seq, *_ in played)
    times = np.zeros(m)
    q = np.empty((m, len(index)))
    commanded = np.ones((m, len(index)), dtype=bool)
    q[0] = q0
    if start_pose:
        for name, value in start_pose.items():
            if value is None:  # '*': not commanded, the initial pose held
                commanded[0, index[name]] = False
            else:
                q[0, index[name]] = value
    spans: list[Span] = []
    row = 1
    arrays = {seq.id: _seq_arrays(seq) for seq in sequences}
    for seq, r, t0, t_end in played:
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


def _seq_arrays(seq: Sequence) -> tuple[np.ndarray, np.ndarray | None]:
    """A SEQ's values as a (k, joints) array (``*`` as 0.0) and its ``*`` mask (None if none)."""
    rows = list(seq.values.values())
    if not any(v is None for values in rows for v in values):
        return np.array(rows, dtype=float).T, None
    star = np.array([[v is None for v in values] for values in rows]).T
    block = np.array([[0.0 if v is None else v for v in values] for values in rows]).T
    return block, star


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
