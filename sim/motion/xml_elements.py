"""The strict reading of a motion file's XML elements: allowed children and attributes only, no
stray text, and numbers as whole decimal tokens (each problem a one-line MotionError with the
element's line).
"""

from __future__ import annotations

import math
import re
from typing import Any, Literal, overload

from lxml import etree

from sim.motion.errors import _error, _quote

_NUMBER_RE = r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
_NUMBER = re.compile(_NUMBER_RE + r"\Z")
# A whole list at once, whitespace between the tokens: a valid list is checked in one match, not
# two per token. Measured with the joint check's fast path (sim.motion.validation): the API's
# 1.3 MB size-test motion (25,000 via points) parses in 380-390 ms, 600-690 ms before.
_NUMBERS = re.compile(rf"\s*(?:{_NUMBER_RE}(?:\s+{_NUMBER_RE})*)?\s*\Z")
_NUMBERS_STAR = re.compile(rf"\s*(?:(?:{_NUMBER_RE}|\*)(?:\s+(?:{_NUMBER_RE}|\*))*)?\s*\Z")
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)\Z", re.IGNORECASE)
_UINT = re.compile(r"[0-9]+\Z")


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


@overload
def _parse_floats(
    text: str, what: str, source: str, line: int | None, *, star: Literal[False] = ..., **where: Any,
) -> tuple[float, ...]: ...
@overload
def _parse_floats(
    text: str, what: str, source: str, line: int | None, *, star: Literal[True], **where: Any,
) -> tuple[float | None, ...]: ...
def _parse_floats(
    text: str, what: str, source: str, line: int | None, *, star: bool = False, **where: Any,
) -> tuple[float | None, ...]:
    """Whitespace-separated decimal numbers (and, with ``star``, ``*`` tokens, read as None: not
    commanded). Non-numeric and non-finite tokens are errors."""
    if (_NUMBERS_STAR if star else _NUMBERS).match(text):
        tokens = text.split()
        if star and "*" in text:
            fast: list[float | None] = [None if token == "*" else float(token) for token in tokens]
            numbers = [v for v in fast if v is not None]
        else:
            fast = numbers = list(map(float, tokens))  # type: ignore[assignment]  # all floats
        if math.inf not in map(abs, numbers):  # the syntax has no nan or inf: only an overflow
            return tuple(fast)
    out: list[float | None] = []  # a bad token (or an overflow): found and named one by one
    for i, token in enumerate(text.split()):
        if star and token == "*":
            out.append(None)
            continue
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
