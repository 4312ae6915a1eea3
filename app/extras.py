"""The optional packages (pyproject.toml's extras) and what the app does without them.

``pip install -e .`` installs what the app needs to run and be watched; the figures (matplotlib)
and Parquet tables (pyarrow) are extras, installed by ``pip install -e '.[figures,parquet]'`` (the
``test`` extra brings both). Without one, what needs it is skipped and the user told once, in one
line, how to get it.
"""

from __future__ import annotations

from importlib.util import find_spec

FIGURES = ("matplotlib", "figures")
"""(module, extra) of the PNG figures: an experiment's plots, a sweep's map (file and view)."""
PARQUET = ("pyarrow", "parquet")
"""(module, extra) of a sweep's results.parquet."""


def missing(modules) -> str | None:
    """The first of ``modules`` (top-level names, as their PyPI packages are named) that is not
    installed, or None."""
    for name in modules:
        if find_spec(name) is None:
            return name
    return None


def has(extra: tuple[str, str]) -> bool:
    """Whether ``extra``'s module can be imported (``FIGURES``, ``PARQUET``)."""
    return missing((extra[0],)) is None


def skipped(extra: tuple[str, str], what: str) -> str:
    """The line that says ``what`` was skipped and how to get it."""
    module, name = extra
    return f"counterbalance: {what} skipped: {module} is not installed (pip install -e '.[{name}]')"
