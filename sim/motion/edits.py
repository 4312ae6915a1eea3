"""Editing one SEQ's via points: the new ``Sequence`` for ``Motion.with_point``,
``with_point_added`` and ``without_point`` (which validate the Motion it makes).

Each function checks its arguments, with the one-line MotionError messages of the
``sim.motion`` package docstring, and returns the edited SEQ; an edited time makes the SEQ
``explicit``.
"""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np

from sim.motion.errors import _error, _quote, _unknown_joint
from sim.motion.sequence import Sequence
from sim.robots import robot_spec


def point_changed(
    old: Sequence, joint: str | None, index: int, *, value: float | None, time: float | None,
    uncommanded: bool, robot: str, source: str,
) -> Sequence:
    """SEQ ``old`` with via point ``index`` changed (``Motion.with_point``'s arguments; ``robot``
    names the joint table for an unknown joint's message, ``source`` the motion)."""
    seq = old.id
    if value is None and time is None and not uncommanded:
        raise _error(source, "with_point needs a value or a time to change", seq=seq)
    if uncommanded and value is not None:
        raise _error(source, "a via point's value is a number or '*', not both", seq=seq,
                     joint=joint)
    if joint is not None and joint not in old.values:
        known = joint in robot_spec(robot).by_name
        problem = "is not named in this SEQ" if known else _unknown_joint(joint, robot)
        raise _error(source, problem, seq=seq, joint=joint)
    _check_index(old, index, source, joint)
    values = dict(old.values)
    if value is not None or uncommanded:
        if joint is None:
            raise _error(source, "changing a value needs a joint", seq=seq)
        values[joint] = (values[joint][:index] + (None,) + values[joint][index + 1:] if uncommanded
                         else _replaced(values[joint], index, value, "value", source, seq, joint))
    if time is None:
        return Sequence(old.id, old.comment, old.times, values, old.time_type, old.intervals)
    times = _replaced(old.times, index, time, "time", source, seq, joint)
    return Sequence(old.id, old.comment, times, values, "explicit", None)


def point_added(old: Sequence, time: float, source: str) -> Sequence:
    """SEQ ``old`` with a via point inserted at ``time`` [s] (``Motion.with_point_added``)."""
    seq = old.id
    try:
        t = float(time)
    except (TypeError, ValueError):
        raise _error(source, f"new via point time {_quote(time)} is not a number",
                     seq=seq) from None
    if not math.isfinite(t) or t <= 0.0:
        raise _error(source, f"a new via point needs a finite time > 0 s from the SEQ "
                     f"start, got {time!r}", seq=seq)
    times = np.asarray(old.times)
    if np.any(np.abs(times - t) < 1e-9):
        raise _error(source, f"a via point at {t!r} s exists already", seq=seq)
    at = int(np.searchsorted(times, t))

    def inserted(v: tuple) -> float | None:
        near = v[max(at - 1, 0)], v[min(at, len(v) - 1)]
        return None if None in near else float(np.interp(t, times, v))

    values = {name: v[:at] + (inserted(v),) + v[at:] for name, v in old.values.items()}
    return Sequence(old.id, old.comment, old.times[:at] + (t,) + old.times[at:], values,
                    "explicit", None)


def point_removed(old: Sequence, index: int, source: str) -> Sequence:
    """SEQ ``old`` without via point ``index`` (``Motion.without_point``)."""
    _check_index(old, index, source, None)
    if old.n_points == 1:
        raise _error(source, "cannot remove the only via point of a SEQ", seq=old.id)
    values = {name: v[:index] + v[index + 1:] for name, v in old.values.items()}
    return Sequence(old.id, old.comment, old.times[:index] + old.times[index + 1:], values,
                    "explicit", None)


def _check_index(old: Sequence, index: int, source: str, joint: str | None) -> None:
    """A via point index of ``old``: an int in 0..k-1 (a bool is not one)."""
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < old.n_points:
        raise _error(source, f"via point {index!r} does not exist (the SEQ has "
                     f"{old.n_points} via points, numbered from 0)", seq=old.id, joint=joint)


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
