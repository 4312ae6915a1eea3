"""sim.trace_io: a trace written from the record's columns and read back (CSV whole, or a few columns of
every stride-th row in chunks; Parquet), a step as column values, as JSON and as a live row."""

from __future__ import annotations

import numpy as np

from sim import trace_io as traces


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


# -- the file from the record's columns --------------------------------------------------------

import math  # noqa: E402

import pytest  # noqa: E402

from sim.record import COLUMNS, Row, Trace  # noqa: E402
from sim.robots import robot_spec  # noqa: E402


def _trace(steps: int = 5, robot: str = "hoap2") -> Trace:
    """A trace with distinct values in every cell, a nan, an empty polygon and both flag states."""
    joints = len(robot_spec(robot).joint_names)
    tr = Trace.allocate(steps, joints, robot)
    rng = np.random.default_rng(3)
    for c in COLUMNS:
        a = tr.columns[c.name]
        if c.polygon:
            for i in range(steps):
                n = i % 5  # 0 .. 4 vertices
                a.count[i] = n
                a.coords[i, :n] = rng.normal(scale=0.05, size=(n, 2))
        elif c.dtype is bool:
            a[...] = rng.random(a.shape) > 0.5
        else:
            a[...] = rng.normal(scale=0.3, size=a.shape) * 10.0 ** rng.integers(-9, 3, size=a.shape)
    tr.cop[1, 0] = math.nan
    tr.margin[2] = -math.inf
    return tr


def test_the_file_has_a_cell_for_every_column_part_in_the_tables_order(tmp_path):
    tr = _trace()
    path = tmp_path / "trace.csv"
    traces.write_trace_csv(tr, path)
    names = traces.header(path)
    joints = robot_spec("hoap2").joint_names
    assert names == traces.trace_columns("hoap2")
    assert names[:4] == ["t", "zmp_x", "zmp_y", "zmp_simple_x"] and "force_left" in names and "tilt_right" in names
    assert names[-2 * len(joints):] == [f"target_{j}" for j in joints] + [f"actual_{j}" for j in joints]
    assert not any(n.startswith("polygon") for n in names)  # the contact polygon is not in the file
    text = path.read_text().splitlines()
    flag = names.index("flag")
    assert {line.split(",")[flag] for line in text[1:]} <= {"0", "1"}  # 0/1 cells as integers
    back = traces.read_arrays(path)
    assert len(back["t"]) == len(tr)
    for name, values in traces.cells(tr).items():  # to 6 significant digits
        assert np.allclose(back[name], values, rtol=1e-5, atol=0, equal_nan=True), name
    # a polygon's cells are its extent, nan when it is empty
    i = 3
    p = np.array(tr.flat_polygon[i])
    assert back["flat_xmin"][i] == pytest.approx(p[:, 0].min(), rel=1e-5)
    assert back["flat_ymax"][i] == pytest.approx(p[:, 1].max(), rel=1e-5)
    assert np.isnan(back["flat_xmin"][0]) and np.isinf(back["margin"][2]) and np.isnan(back["cop_x"][1])


def test_the_cells_are_written_as_csv_writes_them_to_6_significant_digits(tmp_path, monkeypatch):
    import csv
    import io

    monkeypatch.setattr(traces, "CSV_BLOCK_ROWS", 4)  # a trace of several blocks and a part
    tr = _trace(steps=11)
    tr.zmp[:6, 0] = [-0.0, 1e300, 5e-324, 123456.5, 999999.5, -1.5e-7]
    tr.com[4, 2] = math.inf
    path = tmp_path / "trace.csv"
    traces.write_trace_csv(tr, path)
    table = traces.cells(tr)
    want = io.StringIO(newline="")
    writer = csv.writer(want)
    writer.writerow(list(table))
    for row in np.column_stack(list(table.values())).tolist():
        writer.writerow([format(v, ".0f" if n in traces.INT_COLUMNS else ".6g") for n, v in zip(table, row)])
    assert path.read_bytes() == want.getvalue().encode()
    assert path.read_text().splitlines()[1].split(",")[1] == "-0"


def test_parquet_keeps_every_cell_at_full_precision(tmp_path):
    tr = _trace()
    path = tmp_path / "trace.parquet"
    traces.write_trace_parquet(tr, path)
    back = traces.read_parquet(path)
    want = traces.cells(tr)
    assert list(back) == list(want)
    for name in want:
        assert np.array_equal(back[name], want[name], equal_nan=True), name


def test_a_step_of_a_read_trace_is_the_rows_values(tmp_path):
    tr = _trace()
    path = tmp_path / "trace.csv"
    traces.write_trace_csv(tr, path)
    arrays, cols = traces.read_arrays(path), traces.read_trace(path)  # floats; JSON values (None)
    for i in range(len(tr)):
        got, row = traces.values_at(arrays, i), tr.row(i)
        assert set(got) == {c.name for c in COLUMNS if c.cells and not c.polygon and c.parts != "joints"}
        for name, value in got.items():
            assert np.allclose(value, getattr(row, name), rtol=1e-5, atol=0, equal_nan=True), name
        assert type(got["flag"]) is bool and type(got["zmp"]) is tuple and type(got["margin"]) is float
        assert traces.values_at(cols, i)["flat"] == got["flat"]
    assert math.isnan(traces.values_at(cols, 2)["margin"])  # JSON's null for -inf
    joints = tuple(robot_spec("hoap2").joint_names)
    assert np.allclose(traces.column_array(cols, "q_actual", joints), tr.q_actual, rtol=1e-5)
    assert traces.column_array(cols, "q_actual") is None  # the joint cells need the joint names
    assert traces.column_array({"t": [0.0]}, "zmp") is None


def test_a_row_as_json_comes_back_as_its_values_and_as_the_files_cells():
    tr = _trace(robot="qrio")
    tr.margin[2] = 0.25  # JSON has no infinity: a finite value, to come back exactly
    file_cells = traces.cells(tr)
    for i in range(len(tr)):
        row = tr.row(i)
        msg = traces.row_json(row)
        assert set(msg) == {c.name for c in COLUMNS if c.live}
        assert (msg["cop"][0] is None) == (i == 1)  # nan as null
        back = traces.frame_values(msg)
        for c in COLUMNS:
            if c.live:
                want = getattr(row, c.name)
                assert np.array_equal(np.asarray(back[c.name], dtype=float), np.asarray(want, dtype=float),
                                      equal_nan=True), c.name
        live = traces.live_cells({"t": float(tr.t[i]), **msg})
        for name, value in zip(traces.LIVE_CELLS, live):
            assert value == file_cells[name][i] or (math.isnan(value) and math.isnan(file_cells[name][i])), name
    assert traces.frame_values({"type": "frame"}) == {}
    assert np.isnan(traces.live_cells({"t": 0.5})[1:]).all()
    assert Row.of(zmp=(1.0, 2.0), flag=True).zmp == (1.0, 2.0)
