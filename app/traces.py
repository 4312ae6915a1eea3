"""Reading a job's trace CSV (``sim.trace_io.write_trace_csv``) back as columns."""

from __future__ import annotations

import csv
import itertools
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
    # numpy's C reader (about 4x the csv module's speed), a chunk of rows at a time: the view
    # loads traces in the server's process, and one call over a whole long trace held the
    # interpreter (and so every request) for as long as it took
    names = header(p)
    return read_columns(p, names) if names else {}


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


CHUNK_ROWS = 500
"""Rows parsed at a time by :func:`read_columns` (about 0.3 MB of a QRIO trace's text: each chunk
is a few milliseconds of work in one call that holds the interpreter, so the event loop and
other threads get it between chunks)."""


def count_rows(path: str | os.PathLike[str]) -> int:
    """Rows of a trace CSV after its header (its line count less one), read in 1 MB blocks."""
    lines = 0
    last = b"\n"
    with open(path, "rb") as handle:
        while block := handle.read(1 << 20):
            lines += block.count(b"\n")
            last = block[-1:]
    if last != b"\n":
        lines += 1  # a last line without its end
    return max(0, lines - 1)


def header(path: str | os.PathLike[str]) -> list[str]:
    """A trace CSV's column names."""
    with open(path, newline="") as handle:
        return next(csv.reader(handle), [])


def read_columns(path: str | os.PathLike[str], names: list[str], stride: int = 1) -> dict[str, np.ndarray]:
    """Columns ``names`` (of :func:`header`) of every ``stride``-th row (0, stride, ...) as floats
    (nan where a value is missing), parsed ``CHUNK_ROWS`` rows at a time: memory is what is
    returned plus one chunk, never the whole table (a 120 s run's trace is 79 MB of floats)."""
    columns = header(path)
    index = [columns.index(n) for n in names]
    parts: list[np.ndarray] = []
    with open(path, newline="") as handle:
        next(handle, None)
        start = 0
        while True:
            lines = list(itertools.islice(handle, CHUNK_ROWS))
            if not lines:
                break
            first = (-start) % stride  # the first row of this chunk on the global stride
            keep = lines[first::stride]
            start += len(lines)
            if not keep:
                continue
            try:
                table = np.loadtxt(keep, delimiter=",", dtype=float, ndmin=2, usecols=index)
            except ValueError:  # empty cells: the csv module, cell by cell
                rows = csv.reader(keep)
                table = np.array([[_number(row[k]) for k in index] for row in rows], dtype=float)
            parts.append(table.reshape(-1, len(index)))
    table = np.concatenate(parts) if parts else np.zeros((0, len(index)))
    return {name: np.ascontiguousarray(table[:, k]) for k, name in enumerate(names)}


def read_trace(path: str | os.PathLike[str]) -> dict[str, list]:
    """Column name -> values (floats; ints for the 0/1 columns; None for a missing or non-finite
    value: JSON has no NaN), in file order."""
    return {name: json_column(name, values) for name, values in read_arrays(path).items()}
