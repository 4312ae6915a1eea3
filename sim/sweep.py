"""Sweeps: many run specifications from a grid (or a random sample) over their fields, one row a
cell. Backend-agnostic: :func:`run_cell` is a plain function of plain data, so a process pool,
a thread or a Ray task runs it alike, and the same cell gives the same row on each.

A cell runs a regular run or a whole experiment (regular, iterations, actual). Its row holds the
cell's coordinates, its whole specification (JSON), both summaries (the regular run's and, for an
experiment, the actual run's), the iterations and the wall time.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from sim.checks import SpecError
from sim.robots import DEFAULT_ROBOT
from sim.spec import RunSpec

KINDS = ("regular", "experiment")

ENV_AXES = ("slope", "wind_x", "wind_y", "wind_z", "wind_mode")
SETTINGS_AXES = ("alpha", "iterations", "joints", "jacobian", "zeta", "interp", "method")
GAIT_AXES = ("step_length", "step_period", "sway", "zmp_offset", "double_support", "step_height")
AXES = ENV_AXES + SETTINGS_AXES + GAIT_AXES
"""The fields a sweep can vary: the environment's, the counterbalance settings', and for a
generated walk (``gait``) the gait parameters (``sim.gait.plan.GaitParams``)."""

SUMMARY_FIELDS = ("fzmp_episodes", "fzmp_steps", "fzmp_time_s", "min_margin_m", "fell", "distance_m",
                  "duration_s", "steps", "steps_taken", "heading_drift_deg", "foot_slip_m",
                  "edge_time_s", "edge_events", "max_sole_tilt_deg")


@dataclass(frozen=True)
class Axis:
    """One swept field and its values (joint sets as tuples of names)."""

    name: str
    values: tuple

    def __post_init__(self) -> None:
        if self.name not in AXES:
            raise SpecError(f"{self.name}: not a field a sweep can vary; the fields are {', '.join(AXES)}",
                            field=self.name)
        if not self.values:
            raise SpecError(f"{self.name}: no values to sweep", field=self.name)


@dataclass(frozen=True)
class Cell:
    """One point of a sweep: its index, its coordinates, and what it runs."""

    index: int
    values: dict
    spec: RunSpec
    gait: dict | None  # GaitParams fields of a generated walk, None for the sweep's motion

    def key(self, kind: str, motion_xml: str) -> str:
        """A digest of everything the cell's row depends on: cells with equal keys give equal rows."""
        doc = json.dumps({"kind": kind, "spec": self.spec.to_dict(), "gait": self.gait,
                          "motion": hashlib.sha256(motion_xml.encode()).hexdigest() if self.gait is None else None},
                         sort_keys=True)
        return hashlib.sha256(doc.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Sweep:
    """A sweep's definition.

    Attributes:
        kind: "regular" or "experiment" (``KINDS``).
        base: The specification every cell starts from (motion name, environment, settings).
        axes: The swept fields; the grid is their product (in the given order, the last fastest).
        motion_xml: The motion every cell plays (Figure 4.1 XML), unless ``gait`` is set.
        gait: GaitParams fields of a generated walk (the cells' gait axes override them), or None.
        sample: Run only this many cells drawn at random from the grid (None: all).
        seed: The random sample's seed.
    """

    kind: str
    base: RunSpec
    axes: tuple[Axis, ...]
    motion_xml: str = ""
    gait: dict | None = None
    sample: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise SpecError(f"kind: must be one of {', '.join(KINDS)}, got {self.kind!r}", field="kind")
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise SpecError(f"axes: a field is swept twice in {names}", field="axes")
        if self.gait is None and not self.motion_xml:
            raise SpecError("motion: a sweep needs a motion or gait parameters", field="motion")
        if self.gait is None and any(n in GAIT_AXES for n in names):
            raise SpecError("gait: gait parameters are swept only for a generated walk (gait)", field="gait")
        if self.sample is not None and self.sample < 1:
            raise SpecError(f"sample: must be at least 1, got {self.sample}", field="sample")

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a.values) for a in self.axes)

    @property
    def grid_size(self) -> int:
        """Cells in the whole grid: the product of the axes' lengths (nothing is built)."""
        return math.prod(self.shape)

    @property
    def size(self) -> int:
        """Cells this sweep runs (the sample's, or the whole grid's), known before any is built:
        what a limit on a sweep's work is checked against."""
        return self.grid_size if self.sample is None else min(self.sample, self.grid_size)

    def longest_s(self) -> float:
        """The longest motion a cell plays [s]: the sweep's motion, or the longest walk its gait
        axes make (``sim.gait.plan``: preparation, the steps and the closing one, the end)."""
        if self.gait is None:
            from sim.motion import parse_motion

            return parse_motion(self.motion_xml, source=self.base.motion, robot=self.base.robot).duration()
        from sim.gait.plan import GaitParams

        g = GaitParams(**self.gait)
        period = max((float(v) for a in self.axes if a.name == "step_period" for v in a.values),
                     default=g.step_period)
        return g.prep_s + (g.steps + 1) * period + g.end_s

    def cells(self) -> list[Cell]:
        """Every cell, in grid order (or the random sample's, sorted by grid index); each cell's
        coordinates come from its index, so a sample of a huge grid builds only its own cells."""
        total = self.grid_size
        index: Sequence[int] = range(total)
        if self.sample is not None and self.sample < total:
            index = sorted(np.random.default_rng(self.seed).choice(total, self.sample, replace=False).tolist())
        out = []
        for i in index:
            coords = np.unravel_index(i, self.shape) if self.axes else ()
            values = {a.name: a.values[int(k)] for a, k in zip(self.axes, coords)}
            spec, gait = _apply(self.base, self.gait, values)
            out.append(Cell(index=i, values=values, spec=spec, gait=gait))
        return out


_WIND = ("wind_x", "wind_y", "wind_z")
"""The wind's components as axes (the environment's ``wind`` vector, one axis each)."""


def _apply(base: RunSpec, gait: dict | None, values: Mapping[str, Any]) -> tuple[RunSpec, dict | None]:
    """The spec (and gait fields) of a cell: ``base`` with the swept ``values``.

    The one rule of what a cell inherits: every field of ``base`` that no axis sets, by
    construction. The environment and the settings are ``base``'s own values with only the
    swept fields replaced (``dataclasses.replace``, ``with_changes``), and the spec is ``base``
    with only those two replaced, so a field added to ``Environment``, ``CorrectionConfig`` or
    ``RunSpec`` (pushes, the preset, the robot, ...) reaches every cell without a line here."""
    env = base.environment
    env_changes: dict[str, Any] = {n: values[n] for n in ENV_AXES if n in values and n not in _WIND}
    if any(n in values for n in _WIND):
        env_changes["wind"] = tuple(float(values[n]) if n in values else w for n, w in zip(_WIND, env.wind))
    if "slope" in env_changes:
        env_changes["slope"] = float(env_changes["slope"])
    environment = replace(env, **env_changes) if env_changes else env
    changes = {}
    for name in SETTINGS_AXES:
        if name in values:
            changes[name] = list(values[name]) if name == "joints" else values[name]
    settings = base.settings.with_changes(changes) if changes else base.settings
    spec = replace(base, environment=environment, settings=settings)
    if gait is None:
        return spec, None
    g = dict(gait)
    g.update({k: float(v) for k, v in values.items() if k in GAIT_AXES})
    return spec, g


def motion_of(cell: Cell, motion_xml: str):
    """The motion a cell plays: the sweep's, or its generated walk."""
    if cell.gait is None:
        from sim.motion import parse_motion

        return parse_motion(motion_xml, source=cell.spec.motion, robot=cell.spec.robot)
    return _walk(json.dumps(cell.gait, sort_keys=True), cell.spec.robot)


def _walk(gait_json: str, robot: str = DEFAULT_ROBOT):
    from sim.gait.generator import make_walk
    from sim.gait.plan import GaitParams
    from sim.robots import robot_spec

    # the robot's own gait defaults (HOAP-2's foot spacing, CoM height, linear playback) under
    # the cell's parameters
    return make_walk(GaitParams(**{**robot_spec(robot).gait, **json.loads(gait_json)}), robot).motion


def run_cell(kind: str, spec: dict, gait: dict | None, motion_xml: str) -> dict:
    """Run one cell and return its row's results (plain JSON types): the regular run's summary,
    for an experiment the actual run's and the iterations, and the wall time [s].

    Plain arguments (``RunSpec.to_dict()``), so any backend can ship them."""
    from sim.runner import run

    start = time.perf_counter()
    rspec = RunSpec.from_dict(spec)
    cell = Cell(index=-1, values={}, spec=rspec, gait=gait)
    motion = motion_of(cell, motion_xml)
    out: dict[str, Any] = {}
    if kind == "regular":
        res = run(motion, rspec.run_config())
        out["regular"] = res.summary.to_dict()
        out["actual"] = None
        out["iterations"] = 0
    else:
        from sim.experiments import run_experiment

        exp = run_experiment(rspec, motion)
        d = exp.to_dict()
        out["regular"] = d["regular"]
        out["actual"] = d["actual"]
        out["iterations"] = len(d.get("generations") or d["iterations"])  # the optimiser's: generations
    out["wall_s"] = round(time.perf_counter() - start, 3)
    return out


def row(cell: Cell, kind: str, result: Mapping[str, Any] | None, error: str | None = None) -> dict:
    """The flat row of a cell: coordinates, specification, status, summaries, iterations, wall time."""
    r: dict[str, Any] = {"cell": cell.index}
    for name, value in cell.values.items():
        r[name] = ",".join(value) if name == "joints" else value
    r["status"] = "failed" if error else "done"
    r["error"] = error or ""
    r["kind"] = kind
    r["spec"] = json.dumps(cell.spec.to_dict(), sort_keys=True, allow_nan=False)
    r["gait"] = json.dumps(cell.gait, sort_keys=True, allow_nan=False) if cell.gait is not None else ""
    for part in ("regular", "actual"):  # None where there is no such run (an empty CSV field)
        summary = (result or {}).get(part) or {}
        for f in SUMMARY_FIELDS:
            r[f"{part}_{f}"] = summary.get(f)
    r["iterations"] = (result or {}).get("iterations", 0)
    r["wall_s"] = (result or {}).get("wall_s")
    return r


def parse_values(text: str, kind: type = float) -> tuple:
    """A swept flag's values: a comma list (``0,0.02``) or ``start:stop:count`` (``0:0.06:4``,
    both ends included). Raises ValueError naming the problem."""
    text = text.strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"{text!r}: a range is start:stop:count")
        start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        if count < 1:
            raise ValueError(f"{text!r}: count must be at least 1")
        values = np.linspace(start, stop, count).tolist() if count > 1 else [start]
        values = [round(v, 12) for v in values]
    else:
        values = [float(v) for v in text.split(",") if v.strip()]
    if not values:
        raise ValueError(f"{text!r}: no values")
    if kind is int:
        if any(v != int(v) for v in values):
            raise ValueError(f"{text!r}: whole numbers only")
        values = [int(v) for v in values]
    if any(not math.isfinite(float(v)) for v in values):
        raise ValueError(f"{text!r}: values must be finite")
    return tuple(values)


def parse_joint_sets(text: str) -> tuple[tuple[str, ...], ...]:
    """``a,b;c`` -> (("a", "b"), ("c",))."""
    sets = tuple(tuple(j.strip() for j in part.split(",") if j.strip()) for part in text.split(";"))
    if not sets or any(not s for s in sets):
        raise ValueError(f"{text!r}: joint sets are comma lists separated by ';'")
    return sets


def summary_grid(rows: Sequence[Mapping[str, Any]], sweep: Sweep, column: str) -> np.ndarray:
    """The values of ``column`` over the sweep's grid (nan where a cell has no row)."""
    grid = np.full(sweep.shape, np.nan)
    for r in rows:
        if r.get("status") != "done":
            continue
        idx = np.unravel_index(int(r["cell"]), sweep.shape)
        v = r.get(column)
        grid[idx] = float(v) if v is not None else np.nan
    return grid
