"""Reading a job's trace CSV (``sim.trace_io.write_trace_csv``) back as columns."""

from __future__ import annotations

import csv
import math
import os
import threading
from collections import OrderedDict
from pathlib import Path

_CACHE: OrderedDict[tuple[str, int, int], dict[str, list]] = OrderedDict()
_CACHE_SIZE = 4
_LOCK = threading.Lock()


def _number(text: str) -> float | int | None:
    try:
        value = float(text)
    except ValueError:
        return None
    if not math.isfinite(value):
        return None  # JSON has no NaN: a missing value (e.g. the CoP without contact) is null
    return int(value) if value.is_integer() and "." not in text and "e" not in text else value


def read_trace(path: str | os.PathLike[str]) -> dict[str, list]:
    """Column name -> values (floats; ints for flags; None for non-finite), in file order.

    The last few traces read are cached (keyed by path, size and modification time).
    """
    p = Path(path)
    info = p.stat()
    key = (str(p), info.st_mtime_ns, info.st_size)
    with _LOCK:
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    with open(p, newline="") as handle:
        rows = csv.reader(handle)
        header = next(rows, [])
        columns: list[list] = [[] for _ in header]
        for row in rows:
            for col, text in zip(columns, row):
                col.append(_number(text))
    data = dict(zip(header, columns))
    with _LOCK:
        _CACHE[key] = data
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return data
