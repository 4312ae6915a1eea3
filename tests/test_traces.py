"""sim.trace_io.cached_arrays: the cache of parsed trace files (what was app.traces)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from sim import trace_io


def test_a_trace_read_twice_is_parsed_once_and_again_when_the_file_changes(tmp_path):
    path = tmp_path / "trace.csv"
    path.write_text("t,flag\n0,1\n0.001,0\n")
    first = trace_io.cached_arrays(path)
    assert first["t"].tolist() == [0.0, 0.001] and first["flag"].tolist() == [1.0, 0.0]
    assert trace_io.cached_arrays(path) is first  # cached: the same arrays
    with pytest.raises(ValueError):
        first["t"][0] = 1.0  # shared, so read-only
    path.write_text("t,flag\n0,1\n0.001,0\n0.002,1\n")
    os.utime(path, ns=(1, 1))  # a new modification time, whatever the clock's resolution
    again = trace_io.cached_arrays(path)
    assert again is not first and np.array_equal(again["t"], [0.0, 0.001, 0.002])
