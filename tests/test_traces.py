"""app.traces: the app's cache of parsed trace files."""

from __future__ import annotations

import os

import numpy as np
import pytest

from app import traces


def test_a_trace_read_twice_is_parsed_once_and_again_when_the_file_changes(tmp_path):
    path = tmp_path / "trace.csv"
    path.write_text("t,flag\n0,1\n0.001,0\n")
    first = traces.read_arrays(path)
    assert first["t"].tolist() == [0.0, 0.001] and first["flag"].tolist() == [1.0, 0.0]
    assert traces.read_arrays(path) is first  # cached: the same arrays
    with pytest.raises(ValueError):
        first["t"][0] = 1.0  # shared, so read-only
    path.write_text("t,flag\n0,1\n0.001,0\n0.002,1\n")
    os.utime(path, ns=(1, 1))  # a new modification time, whatever the clock's resolution
    again = traces.read_arrays(path)
    assert again is not first and np.array_equal(again["t"], [0.0, 0.001, 0.002])
