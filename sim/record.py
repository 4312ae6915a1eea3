"""The per-step record of a run: one table of columns, the Trace both engines fill, a Row of one step.

``COLUMNS`` is the only place a per-step quantity is named. From it come the Trace's arrays
(allocated once for a run, filled step by step by ``sim.engine.step`` or block by block by
``sim.engine.drive``), the :class:`Row` the per-step engine hands its controller and monitor, the
trace file's cells (``sim.trace_io``: CSV and Parquet), the worker's live frame message and its
OpenAPI model, and what the view replays. Adding a measure is its computation in each engine and
one line here.

Shapes are per step: ``()`` a number, ``(k,)`` a vector, ``(JOINTS,)`` one value a joint of the
run's robot (``sim.robots``), ``POLYGON`` a support polygon (a hull of ``sim.engine.geometry``:
counter-clockwise, held padded to ``MAX_POINTS`` vertices with its vertex count). Everything is in
the ground frame and SI units unless the column says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

MAX_POINTS = 8
"""Vertices a step's polygon may have: it is the hull of 4 contacts (or 4 sole corners) a foot."""

JOINTS = "joints"
"""A shape entry (and a cell-suffix marker): one value per joint of the run's robot."""

POLYGON = (MAX_POINTS, 2)

_XY, _XYZ, _LR = ("x", "y"), ("x", "y", "z"), ("left", "right")


@dataclass(frozen=True)
class Column:
    """One per-step quantity of a run.

    Attributes:
        name: Its name (the Trace's and the Row's attribute, the frame's key).
        shape: Its shape per step (module docstring).
        unit: Its unit ("-": none).
        dtype: ``float`` or ``bool`` (a polygon: its float coordinates).
        meaning: What it is, in one line.
        cells: The prefix of its trace-file cells (``{cells}_{part}``, or ``cells`` alone for a
            number); None: not in the trace file. A polygon's cells are its extent.
        parts: The suffixes of its cells: one per vector entry, ``JOINTS`` for the joint names.
        live: Its place in the worker's live frame message (1 first; 0: not sent; the frame
            carries its own time, pose and base).
    """

    name: str
    shape: tuple
    unit: str
    dtype: type
    meaning: str
    cells: str | None = None
    parts: tuple[str, ...] | str = ()
    live: int = 0

    @property
    def polygon(self) -> bool:
        return self.shape == POLYGON

    def cell_names(self, joints: tuple[str, ...] = ()) -> list[str]:
        """Its trace-file cells, in order (``joints``: the robot's joint names)."""
        if self.cells is None:
            return []
        parts = joints if self.parts == JOINTS else self.parts
        return [f"{self.cells}_{p}" for p in parts] if parts else [self.cells]


COLUMNS: tuple[Column, ...] = (
    Column("t", (), "s", float, "time of the step (its start)", "t"),
    Column("zmp", (2,), "m", float, "ZMP with every term of Eqs. 2.11-2.15", "zmp", _XY, live=1),
    Column("zmp_simple", (2,), "m", float, "the thesis' simplified ZMP, Eqs. 2.9-2.10 (no link inertia, "
           "no external force)", "zmp_simple", _XY, live=4),
    Column("com", (3,), "m", float, "centre of mass", "com", _XYZ, live=2),
    Column("cop", (2,), "m", float, "centre of pressure of the foot contact forces (nan without contact)",
           "cop", _XY, live=3),
    Column("margin", (), "m", float, "signed distance of the ZMP to polygon (positive inside; -inf: no "
           "contact)", "margin"),
    Column("fzmp", (2,), "m", float, "the fictitious ZMP (sim.balance)", "fzmp", _XY, live=5),
    Column("fzmp_margin", (), "m", float, "signed distance of the FZMP to flat_polygon (-inf: no sole to be "
           "flat)", "fzmp_margin"),
    Column("flag", (), "-", bool, "a fictitious-ZMP step: the FZMP outside flat_polygon, or no flat foot "
           "carries load", "flag", live=6),
    Column("correction", (2,), "m", float, "shortest vector from the FZMP to flat_polygon (0 inside)",
           "correction", _XY),
    Column("foot_force", (2,), "N", float, "normal force on the left and right foot", "force", _LR),
    Column("flat", (2,), "-", bool, "which soles should be flat (sim.stance)", "flat", _LR),
    Column("trunk", (3,), "m", float, "the trunk's centre of mass (the robot description's trunk)", "trunk",
           _XYZ),
    Column("base", (7,), "m, -", float, "the waist's position and quaternion (w, x, y, z), world frame",
           "base", ("x", "y", "z", "qw", "qx", "qy", "qz")),
    Column("flat_polygon", POLYGON, "m", float, "hull of the full soles that should be flat (file: its "
           "extent)", "flat", ("xmin", "xmax", "ymin", "ymax"), live=10),
    Column("edge", (), "-", bool, "on an edge: every bearing contact within line_tol of one line", "edge",
           live=7),
    Column("sole_tilt", (2,), "deg", float, "tilt of the left and right sole from the ground plane", "tilt",
           _LR, live=8),
    Column("q_target", (JOINTS,), "rad", float, "the commanded joint angles", "target", JOINTS),
    Column("q_actual", (JOINTS,), "rad", float, "the joint angles at the step's start", "actual", JOINTS),
    Column("polygon", POLYGON, "m", float, "support polygon: hull of the foot-ground contact points",
           live=9),
)

BY_NAME = {c.name: c for c in COLUMNS}


class Polygons:
    """A run's polygons, one a step, held as padded arrays; reads as a sequence of hull tuples
    (``((x, y), ...)``) without building a tuple a step.

    Args:
        coords: (n, MAX_POINTS, 2) vertices [m]; count: (n,) vertices of each polygon.
    """

    __slots__ = ("coords", "count")

    def __init__(self, coords: np.ndarray, count: np.ndarray) -> None:
        self.coords = coords
        self.count = count

    @classmethod
    def zeros(cls, n: int) -> Polygons:
        return cls(np.zeros((n, MAX_POINTS, 2)), np.zeros(n, dtype=np.int64))

    @classmethod
    def of(cls, hulls) -> Polygons:
        """From a sequence of hulls (each a sequence of (x, y), at most MAX_POINTS)."""
        out = cls.zeros(len(hulls))
        for i, hull in enumerate(hulls):
            if len(hull) > MAX_POINTS:
                raise ValueError(f"a polygon has at most {MAX_POINTS} vertices, got {len(hull)}")
            out.count[i] = len(hull)
            if len(hull):
                out.coords[i, :len(hull)] = hull
        return out

    def __len__(self) -> int:
        return len(self.count)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return Polygons(self.coords[i], self.count[i])
        c = int(self.count[i])
        return tuple(map(tuple, self.coords[i, :c].tolist()))

    def __iter__(self):
        for r, c in zip(self.coords.tolist(), self.count.tolist()):
            yield tuple(map(tuple, r[:c]))

    def __eq__(self, other) -> bool:
        try:
            return len(self) == len(other) and all(a == b for a, b in zip(self, other))
        except TypeError:
            return NotImplemented

    def copy(self) -> Polygons:
        return Polygons(self.coords.copy(), self.count.copy())

    def extent(self) -> np.ndarray:
        """(n, 4): x min, x max, y min, y max [m] of each polygon (nan where it is empty)."""
        inside = np.arange(self.coords.shape[1]) < self.count[:, None]
        out = np.full((len(self), 4), np.nan)
        has = self.count > 0
        for k in range(2):
            v = self.coords[has, :, k]
            out[has, 2 * k] = np.where(inside[has], v, np.inf).min(axis=1)
            out[has, 2 * k + 1] = np.where(inside[has], v, -np.inf).max(axis=1)
        return out

    def __repr__(self) -> str:
        return f"Polygons({len(self)} steps)"


def _empty(column: Column, steps: int, joints: int):
    if column.polygon:
        return Polygons.zeros(steps)
    shape = tuple(joints if s == JOINTS else s for s in column.shape)
    return np.zeros((steps, *shape), dtype=column.dtype)


class Trace:
    """A run's record: one array per column of ``COLUMNS`` (``trace.zmp`` is (steps, 2), a polygon
    column is ``Polygons``), a row per recorded step; ``robot`` names whose joints the joint
    columns hold (``sim.robots``).

    Args:
        columns: Column name -> its array, every column of ``COLUMNS``, all of one length.
        robot: The robot's name.
    """

    __slots__ = ("columns", "robot")

    def __init__(self, columns: dict[str, Any], robot: str) -> None:
        missing = [c.name for c in COLUMNS if c.name not in columns]
        if missing or len(columns) != len(COLUMNS):
            extra = sorted(set(columns) - set(BY_NAME))
            raise ValueError(f"a Trace holds the columns of sim.record.COLUMNS: missing {missing}, unknown {extra}")
        object.__setattr__(self, "columns", columns)
        object.__setattr__(self, "robot", robot)

    @classmethod
    def allocate(cls, steps: int, joints: int, robot: str) -> Trace:
        """A trace of ``steps`` zeroed steps for a robot of ``joints`` joints."""
        return cls({c.name: _empty(c, steps, joints) for c in COLUMNS}, robot)

    def __getattr__(self, name: str) -> Any:
        try:
            return self.columns[name]
        except KeyError:
            raise AttributeError(f"a Trace has no column {name!r}; its columns are sim.record.COLUMNS") from None

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "robot":
            object.__setattr__(self, name, value)
        elif name in BY_NAME:
            self.columns[name] = value
        else:
            raise AttributeError(f"a Trace has no column {name!r}; its columns are sim.record.COLUMNS")

    def __len__(self) -> int:
        return len(self.columns["t"])

    def row(self, i: int) -> Row:
        return Row(self, i)

    def truncate(self, n: int) -> Trace:
        """The first ``n`` steps (views; copies when shorter than the trace, so the rest is freed)."""
        if n >= len(self):
            return Trace(dict(self.columns), self.robot)
        return Trace({k: v[:n].copy() for k, v in self.columns.items()}, self.robot)


def _reader(column: Column):
    """How a Row reads ``column``'s value at a step: a float, a bool, a tuple (a vector) or a
    tuple of (x, y) (a polygon)."""
    if column.polygon:
        return lambda a, i: a[i]
    if column.shape == ():
        return (lambda a, i: bool(a[i])) if column.dtype is bool else (lambda a, i: float(a[i]))
    return lambda a, i: tuple(a[i].tolist())


_READERS = {c.name: _reader(c) for c in COLUMNS}


class Row:
    """One step of a Trace, read as plain Python values (``row.zmp`` a tuple of floats,
    ``row.flag`` a bool, ``row.polygon`` a tuple of (x, y)): what the per-step engine hands its
    controller and monitor after each step, and the rollout engine its monitor."""

    __slots__ = ("trace", "index")

    def __init__(self, trace: Trace, index: int) -> None:
        self.trace = trace
        self.index = index

    @classmethod
    def of(cls, robot: str = "", joints: int = 0, **values: Any) -> Row:
        """The row of a one-step trace holding ``values`` (column name -> value; the other
        columns zero)."""
        trace = Trace.allocate(1, joints, robot)
        for name, value in values.items():
            column = BY_NAME.get(name)
            if column is None:
                raise ValueError(f"no column {name!r}; the columns are sim.record.COLUMNS")
            if column.polygon:
                trace.columns[name] = Polygons.of([value])
            else:
                trace.columns[name][0] = value
        return trace.row(0)

    def __getattr__(self, name: str) -> Any:
        try:
            read = _READERS[name]
        except KeyError:
            raise AttributeError(f"a Row has no column {name!r}; its columns are sim.record.COLUMNS") from None
        return read(self.trace.columns[name], self.index)

    def to_dict(self) -> dict[str, Any]:
        return {c.name: getattr(self, c.name) for c in COLUMNS}

    def __eq__(self, other) -> bool:
        if not isinstance(other, Row):
            return NotImplemented
        return _same(self.to_dict(), other.to_dict())

    def __repr__(self) -> str:
        return f"Row({self.index} of {len(self.trace)} steps)"


def _same(a: dict, b: dict) -> bool:
    """Equal values, nan equal to nan."""
    def eq(x, y):
        if isinstance(x, float) and isinstance(y, float):
            return x == y or (x != x and y != y)
        if isinstance(x, tuple) and isinstance(y, tuple):
            return len(x) == len(y) and all(eq(u, v) for u, v in zip(x, y))
        return x == y
    return all(eq(a[k], b[k]) for k in a)
