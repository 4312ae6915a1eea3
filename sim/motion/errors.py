"""Motion errors: the one-line MotionError messages and their helpers.

Messages have the form
``<source>: [DEFINE|START_POSE|PLAY: ][SEQ '<id>': ][JOINT '<name>': ]<problem>[ (line N)]``
(see the ``sim.motion`` package docstring).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterator
from contextlib import contextmanager

from sim.errors import MotionError

__all__ = ["MotionError"]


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


def _unknown_joint(name: object, robot: str | None = None) -> str:
    """Problem text for a name that is not in the robot's joint table, with a spelling hint."""
    from sim.robots import robot_spec  # here: sim.robots imports sim.joints, not this package

    spec = robot_spec(robot)
    close = difflib.get_close_matches(str(name), spec.joint_names, n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    return (
        f"unknown joint {_quote(name)} for robot {spec.name} ({hint}valid names are those of "
        f"{spec.limits_source}: {', '.join(spec.joint_names[:4])}, ...)"
    )
