"""Reading a job's trace CSV (``sim.trace_io.write_trace_csv``) back as columns."""

from __future__ import annotations

import csv
import math
import os
import threading
from collections import OrderedDict
from pathlib import Path

import numpy as np

INT_COLUMNS = frozenset({"flag", "flat_left", "flat_right", "edge"})
"""Columns written as integers (0/1)."""

_CACHE: OrderedDict[tuple[str, int, int], dict[str, np.ndarray]] = OrderedDict()
_CACHE_SIZE = 4
_LOCK = threading.Lock()


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan  # an empty cell (adjustments.csv after a run fell)


def _parse(p: Path) -> dict[str, np.ndarray]:
    with open(p, newline="") as handle:
        header = next(csv.reader(handle), [])
    if not header:
        return {}
    try:
        # numpy's C reader: about 4x the csv module's speed on a 13.5 s walk's trace (0.06 s
        # against 0.25 s), which matters because the view loads a trace while it serves requests
        table = np.loadtxt(p, delimiter=",", skiprows=1, dtype=float, ndmin=2)
    except ValueError:  # empty cells: the csv module, cell by cell
        with open(p, newline="") as handle:
            rows = csv.reader(handle)
            next(rows, None)
            table = np.array([[_number(c) for c in row] for row in rows], dtype=float).reshape(-1, len(header))
    if table.shape[0] == 0:
        table = np.zeros((0, len(header)))
    return {name: np.ascontiguousarray(table[:, k]) for k, name in enumerate(header)}


def read_arrays(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Column name -> values (n,) as floats, nan where a value is missing, in file order.

    The last few traces read are cached (keyed by path, size and modification time); the arrays
    are shared, so callers must not write into them.
    """
    p = Path(path)
    info = p.stat()
    key = (str(p), info.st_mtime_ns, info.st_size)
    with _LOCK:
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    data = _parse(p)
    for column in data.values():
        column.flags.writeable = False
    with _LOCK:
        _CACHE[key] = data
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return data


def json_column(name: str, values: np.ndarray) -> list:
    """A column as JSON-ready values: ints for the 0/1 columns, None for a missing value."""
    if name in INT_COLUMNS:
        return [None if not math.isfinite(v) else int(v) for v in values.tolist()]
    out = values.tolist()
    if not np.isfinite(values).all():
        out = [v if math.isfinite(v) else None for v in out]
    return out


def read_trace(path: str | os.PathLike[str]) -> dict[str, list]:
    """Column name -> values (floats; ints for the 0/1 columns; None for a missing or non-finite
    value: JSON has no NaN), in file order."""
    return {name: json_column(name, values) for name, values in read_arrays(path).items()}
