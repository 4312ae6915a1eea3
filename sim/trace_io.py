"""A run's record in files and messages, derived from ``sim.record.COLUMNS``: the trace file's cells
(CSV, one row per control step, SI units, ground frame; Parquet), reading them back, a step of a
read trace as column values (the view's replay), and a step as JSON (the worker's live frames).

A column's cells are ``{prefix}_{part}`` (``zmp_x``, ``force_left``, ``target_back_1``), a number's
its prefix alone (``margin``); a polygon's cells are its extent (``flat_xmin`` ... ``flat_ymax``,
nan when empty; what a plot of Fig. 5.4 shades); a bool's cells are written 0/1.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import os
import threading
import time
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np

from sim import files
from sim.record import BY_NAME, COLUMNS, JOINTS, Column, Row, Trace
from sim.robots import robot_spec

Columns: TypeAlias = Mapping[str, Sequence[Any] | np.ndarray]
"""A read trace: cell -> its values, lists (:func:`read_trace`) or arrays (:func:`read_arrays`)."""

INT_COLUMNS = frozenset(name for c in COLUMNS if c.dtype is bool for name in c.cell_names())
"""Cells written as integers (0/1)."""

LIVE = tuple(sorted((c for c in COLUMNS if c.live), key=lambda c: c.live))
"""The columns a live frame carries, in its order (``sim.record.Column.live``)."""


def trace_columns(robot: str | None = None) -> list[str]:
    """The trace file's cells, in order, for ``robot``'s joints (QRIO if None); the joint cells
    name the robot's joints, so a trace says whose it is."""
    joints = tuple(robot_spec(robot).joint_names)
    return [name for c in COLUMNS for name in c.cell_names(joints)]


def _cells_of(column: Column, values) -> np.ndarray:
    """(n, k) the cells of one column's values (n, ...)."""
    if column.polygon:
        return values.extent()
    return np.asarray(values, dtype=float).reshape(len(values), -1)


def cells(trace: Trace) -> dict[str, np.ndarray]:
    """The trace's cells (``trace_columns``), each (n,) floats (bools as 0/1)."""
    joints = tuple(robot_spec(trace.robot).joint_names)
    out: dict[str, np.ndarray] = {}
    for c in COLUMNS:
        names = c.cell_names(joints)
        if names:
            block = _cells_of(c, trace.columns[c.name])
            out.update(zip(names, block.T))
    return out


def atomic_write(path: str | os.PathLike, write) -> None:
    """Write a text file atomically: ``write(fh)`` fills an in-memory text buffer, which
    ``sim.files.atomic_write`` puts in place (the old file stays on any error)."""
    buf = io.StringIO(newline="")
    write(buf)
    files.atomic_write(path, buf.getvalue().encode("utf-8"), mode=0o644)


CSV_BLOCK_ROWS = 1000
"""Rows formatted at a time by :func:`write_trace_csv` (bounds the tuple of cells it builds)."""


def write_trace_csv(trace: Trace, path: str | os.PathLike) -> None:
    """Write ``trace`` to ``path`` atomically (temp file in the same folder, then rename): its
    cells to 6 significant digits, the 0/1 cells as integers."""
    table = cells(trace)
    names = list(table)
    matrix = np.column_stack([table[n] for n in names]) if names else np.zeros((0, 0))
    # One %-format of a block of rows, not a format call a cell: the same bytes as csv.writer's
    # rows of "{:.6g}" cells (a number never needs quoting; its "\r\n" line ends) in less than
    # half the time (a 13,501-step walk: 0.83 -> 0.36 s). Measured in a test run, writing traces
    # was 37 of the 220 CPU-s its job workers spent, beside 59 in the physics.
    line = ",".join("%.0f" if n in INT_COLUMNS else "%.6g" for n in names) + "\r\n"

    def rows(fh) -> None:
        csv.writer(fh).writerow(names)
        for start in range(0, len(matrix), CSV_BLOCK_ROWS):
            block = matrix[start:start + CSV_BLOCK_ROWS]
            fh.write((line * len(block)) % tuple(block.ravel().tolist()))

    atomic_write(path, rows)


def _pyarrow():
    """(pyarrow, pyarrow.parquet), or an ImportError that says how to install them."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ImportError("Parquet needs pyarrow: pip install -e '.[parquet]'") from None
    return pa, pq


def write_trace_parquet(trace: Trace, path: str | os.PathLike) -> None:
    """Write ``trace``'s cells to a Parquet file at full precision (the 0/1 cells as booleans).
    Needs pyarrow (the parquet extra)."""
    pa, pq = _pyarrow()

    table = cells(trace)
    arrays = [pa.array(v.astype(bool) if k in INT_COLUMNS else v) for k, v in table.items()]
    buf = io.BytesIO()
    pq.write_table(pa.Table.from_arrays(arrays, names=list(table)).replace_schema_metadata(
        {"robot": trace.robot}), buf)
    files.atomic_write(path, buf.getvalue(), mode=0o644)


def read_parquet(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """A Parquet trace's cells, as :func:`read_arrays` gives a CSV's (floats, bools as 0/1)."""
    _, pq = _pyarrow()

    table = pq.read_table(path)
    return {name: table.column(name).to_numpy().astype(float) for name in table.column_names}


# --- reading a trace file back -------------------------------------------------------------------


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan  # an empty cell (adjustments.csv after a run fell)


CHUNK_ROWS = 100
"""Rows parsed at a time by :func:`read_columns` (about 70 kB of a QRIO trace's text, 1.7 ms of
work in one call that holds the interpreter; the reader hands it over after each chunk). The
view reads each ended job's traces in the server's process: with 500-row chunks (8.6 ms) and no
hand-over, 50 pollers of the session and the jobs list waited up to 200-250 ms at p99 behind it
(`python -m app.load --routes session,jobs --job experiment`; 7 ms without the view), 31-106 ms
with these, 28-86 ms with the view's 2 ms pause (``web.replay.READ_PAUSE_S``)."""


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


def read_columns(path: str | os.PathLike[str], names: list[str], stride: int = 1, *,
                 pause_s: float = 0.0) -> dict[str, np.ndarray]:
    """Columns ``names`` (of :func:`header`) of every ``stride``-th row (0, stride, ...) as floats
    (nan where a value is missing), parsed ``CHUNK_ROWS`` rows at a time with numpy's C reader:
    memory is what is returned plus one chunk, never the whole table (a 120 s run's trace is
    79 MB of floats), and a caller's other threads get the interpreter between chunks: the
    reader sleeps ``pause_s`` [s] after each (0: only a hand-over), so a reader beside a busy
    event loop can leave it most of the interpreter."""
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
            time.sleep(pause_s)  # hand the interpreter over now, not when the next chunk's call ends
    table = np.concatenate(parts) if parts else np.zeros((0, len(index)))
    return {name: np.ascontiguousarray(table[:, k]) for k, name in enumerate(names)}


def read_arrays(path: str | os.PathLike[str], *, pause_s: float = 0.0) -> dict[str, np.ndarray]:
    """Column name -> values (n,) as floats, nan where a value is missing, in file order
    (``pause_s``: :func:`read_columns`')."""
    names = header(path)
    return read_columns(path, names, pause_s=pause_s) if names else {}


_CACHE: OrderedDict[tuple[str, int, int], dict[str, np.ndarray]] = OrderedDict()
_CACHE_SIZE = 4
_LOCK = threading.Lock()


def cached_arrays(path: str | os.PathLike[str], *, pause_s: float = 0.0) -> dict[str, np.ndarray]:
    """:func:`read_arrays`, the last few traces read cached (keyed by path, size and modification
    time): the view reads the same trace again and again. The arrays are shared, so read-only."""
    p = Path(path)
    info = p.stat()
    key = (str(p), info.st_mtime_ns, info.st_size)
    with _LOCK:
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    data = read_arrays(p, pause_s=pause_s)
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
    return {name: json_column(name, values) for name, values in read_arrays(Path(path)).items()}


def column_array(columns: Columns, name: str, joints: tuple[str, ...] = ()) -> np.ndarray | None:
    """Column ``name`` of a read trace (cell -> values, as :func:`read_arrays` or
    :func:`read_trace` give them) as an (n, k) float array (n,) for a number; nan for a missing
    value; None if the trace lacks one of its cells (``joints``: the robot's joint names, for
    the joint columns)."""
    c = BY_NAME[name]
    names = c.cell_names(joints)
    if not names or any(n not in columns for n in names):
        return None

    def arr(values) -> np.ndarray:
        if isinstance(values, np.ndarray):
            return values.astype(float, copy=False)
        return np.array([math.nan if v is None else v for v in values], dtype=float)

    out = np.stack([arr(columns[n]) for n in names], axis=1)
    return out if c.shape else out[:, 0]


def values_at(columns: Columns, i: int) -> dict[str, Any]:
    """Step ``i`` of a read trace (cell -> values, as :func:`read_arrays` or :func:`read_trace`
    give them) as column values, as a ``sim.record.Row`` reads them (floats, bools, tuples), for
    the columns whose cells it has (not the polygons, whose file cells are only an extent, nor
    the joint columns)."""
    def get(name: str) -> float:
        v = columns[name][i]
        return math.nan if v is None else float(v)

    out: dict[str, Any] = {}
    for c in COLUMNS:
        names = c.cell_names()
        if c.polygon or c.parts == JOINTS or not names or any(n not in columns for n in names):
            continue
        vals: tuple[bool, ...] | tuple[float, ...]
        if c.dtype is bool:
            vals = tuple(bool(columns[n][i]) for n in names)
        else:
            vals = tuple(get(n) for n in names)
        out[c.name] = vals if c.shape else vals[0]
    return out


# --- a step as JSON (live frames) ----------------------------------------------------------------


def _finite(values) -> list:
    return [v if math.isfinite(v) else None for v in map(float, values)]


def _to_json(column: Column, value) -> Any:
    if column.polygon:
        return [_finite(p) for p in value]
    if column.dtype is bool:
        return [bool(v) for v in value] if column.shape else bool(value)
    return _finite(value) if column.shape else _finite((value,))[0]


def row_json(row: Row) -> dict[str, Any]:
    """The live columns of a step as strict JSON values (non-finite numbers None, a polygon a
    list of [x, y])."""
    return {c.name: _to_json(c, getattr(row, c.name)) for c in LIVE}


def frame_values(frame: Mapping[str, Any]) -> dict[str, Any]:
    """The live columns a frame message (:func:`row_json`) carries, back as column values (None
    is nan; a polygon a tuple of (x, y))."""
    def num(v) -> float:
        return math.nan if v is None else float(v)

    out: dict[str, Any] = {}
    for c in LIVE:
        v = frame.get(c.name)
        if v is None:
            continue
        if c.polygon:
            out[c.name] = tuple((num(p[0]), num(p[1])) for p in v)
        elif c.dtype is bool:
            out[c.name] = tuple(bool(x) for x in v) if c.shape else bool(v)
        else:
            out[c.name] = tuple(num(x) for x in v) if c.shape else num(v)
    return out


LIVE_CELLS: tuple[str, ...] = ("t", *(name for c in LIVE for name in c.cell_names()))
"""The cells of a live frame: its time and its live columns' cells (a polygon's: its extent)."""


def live_cells(frame: Mapping[str, Any]) -> np.ndarray:
    """(len(LIVE_CELLS),) a frame message's cells as floats, nan where it has none: the row a
    live chart draws, as the trace file would have it."""
    values = frame_values(frame)
    t = frame.get("t")
    out = [math.nan if t is None else float(t)]
    for c in LIVE:
        k = len(c.cell_names())
        v = values.get(c.name)
        if not k:
            continue
        if v is None:
            out += [math.nan] * k
        elif c.polygon:
            xs, ys = [p[0] for p in v], [p[1] for p in v]
            out += [min(xs), max(xs), min(ys), max(ys)] if v else [math.nan] * 4
        else:
            out += [float(x) for x in v] if c.shape else [float(v)]
    return np.array(out)
