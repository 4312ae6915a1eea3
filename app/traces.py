"""The app's cache of parsed trace files (the reader is ``sim.trace_io``'s)."""

from __future__ import annotations

import os
import threading
from collections import OrderedDict
from pathlib import Path

import numpy as np

from sim import trace_io

_CACHE: OrderedDict[tuple[str, int, int], dict[str, np.ndarray]] = OrderedDict()
_CACHE_SIZE = 4
_LOCK = threading.Lock()


def read_arrays(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """``sim.trace_io.read_arrays``: column name -> values (n,) as floats, nan where a value is
    missing, in file order.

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
    data = trace_io.read_arrays(p)
    for column in data.values():
        column.flags.writeable = False
    with _LOCK:
        _CACHE[key] = data
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return data
