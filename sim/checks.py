"""Checks of the run specification's values: one place for their rules and their messages.

Every check raises :class:`SpecError` whose message starts with the field's label and whose
``field`` is the bare field name, so the app can prefix its section (``settings.alpha: ...``)
and answer 422 naming the field.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any, TypeVar

from sim.errors import SimError


class SpecError(SimError, ValueError):
    """A field of a run specification is invalid.

    Attributes:
        field: The bare field name at fault (``"alpha"``, ``"wind"``).
    """

    def __init__(self, message: str, *, field: str) -> None:
        super().__init__(message)
        self.field = field


def bare(label: str) -> str:
    """``"wind[0]"`` -> ``"wind"``."""
    return label.split("[", 1)[0]


def number(value: Any, label: str) -> float:
    """A finite real number as float; bool is not a number here."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{label}: must be a number, got {value!r}", field=bare(label))
    out = float(value) + 0.0  # -0.0 is 0.0: one zero, stored and shown alike
    if not math.isfinite(out):
        raise SpecError(f"{label}: must be finite, got {value!r}", field=bare(label))
    return out


def non_negative(value: Any, label: str, unit: str = "") -> float:
    out = number(value, label)
    if out < 0.0:
        raise SpecError(f"{label}: must be >= 0{' [' + unit + ']' if unit else ''}, got {value!r}",
                        field=bare(label))
    return out


def integer(value: Any, label: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise SpecError(f"{label}: must be an integer {lo}..{hi}, got {value!r}", field=bare(label))
    return int(value)


def choice(value: Any, choices: tuple[str, ...], label: str) -> str:
    if not isinstance(value, str) or value not in choices:
        raise SpecError(f"{label}: unknown value {value!r}; {label} must be one of "
                        f"{', '.join(choices)}", field=bare(label))
    return value


def flag(value: Any, label: str) -> bool:
    if not isinstance(value, bool):
        raise SpecError(f"{label}: must be true or false, got {value!r}", field=bare(label))
    return value


T = TypeVar("T")


def with_changes(obj: T, changes: Mapping[str, Any]) -> T:
    """``obj`` (a frozen dataclass) with ``changes`` applied, validated by its ``__post_init__``.

    Raises SpecError naming an unknown field.
    """
    if not isinstance(changes, Mapping):
        raise SpecError(f"changes must be a mapping of field -> value, got {changes!r}", field="body")
    names = [f.name for f in fields(obj)]  # type: ignore[arg-type]
    unknown = sorted(set(changes) - set(names))
    if unknown:
        raise SpecError(f"{unknown[0]}: unknown field (known: {', '.join(sorted(names))})",
                        field=unknown[0])
    return replace(obj, **dict(changes))  # type: ignore[type-var]
