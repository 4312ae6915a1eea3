"""app.traces: a trace CSV read back whole, or a few columns of every stride-th row in chunks."""

from __future__ import annotations

import numpy as np

from app import traces


def _csv(path, rows: int, empty_every: int = 0) -> None:
    """A trace-like CSV: t, a flag and a value that is empty every ``empty_every``-th row."""
    lines = ["t,flag,x"]
    for i in range(rows):
        x = "" if empty_every and i % empty_every == 0 else f"{0.5 * i:.6g}"
        lines.append(f"{i / 1000:.6g},{i % 2},{x}")
    path.write_text("\n".join(lines) + "\n")


def test_every_stride_th_row_across_chunks_equals_the_whole_table_sliced(tmp_path):
    path = tmp_path / "trace.csv"
    _csv(path, 2 * traces.CHUNK_ROWS + 777, empty_every=1001)
    import csv

    with open(path, newline="") as fh:  # the reference: the csv module, cell by cell
        rows = list(csv.DictReader(fh))
    whole = {k: np.array([float(r[k]) if r[k] else np.nan for r in rows]) for k in rows[0]}
    assert traces.count_rows(path) == len(whole["t"]) == 2 * traces.CHUNK_ROWS + 777
    read = traces.read_arrays(path)
    assert list(read) == ["t", "flag", "x"]
    for name in read:
        np.testing.assert_array_equal(read[name], whole[name])
    assert traces.header(path) == ["t", "flag", "x"]
    for stride in (1, 3, 7, 2000, 10_000):
        part = traces.read_columns(path, ["x", "t"], stride)
        assert list(part) == ["x", "t"]
        np.testing.assert_array_equal(part["t"], whole["t"][::stride])
        np.testing.assert_array_equal(part["x"], whole["x"][::stride])  # nan where a cell is empty
    assert np.isnan(traces.read_columns(path, ["x"], 1001)["x"]).all()


def test_a_trace_without_rows_or_a_last_line_end(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("t,flag\n")
    assert traces.count_rows(empty) == 0 and traces.read_columns(empty, ["t"])["t"].shape == (0,)
    torn = tmp_path / "torn.csv"
    torn.write_text("t\n0\n0.001")
    assert traces.count_rows(torn) == 2 and traces.read_columns(torn, ["t"], 1)["t"].tolist() == [0.0, 0.001]
