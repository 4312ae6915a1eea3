"""Writing a run's per-step trace as CSV (one row per control step, SI units, ground frame)."""

from __future__ import annotations

import csv
import io
import os

import numpy as np

from sim import files
from sim.robots import robot_spec
from sim.runner import Trace


def trace_columns(robot: str | None = None) -> list[str]:
    """Column names of :func:`write_trace_csv`, in order, for ``robot``'s joints (QRIO if None);
    the joint columns name the robot's joints, so a trace says whose it is."""
    names = robot_spec(robot).joint_names
    cols = ["t", "zmp_x", "zmp_y", "zmp_simple_x", "zmp_simple_y", "com_x", "com_y", "com_z",
            "cop_x", "cop_y", "margin", "fzmp_x", "fzmp_y", "fzmp_margin", "flag",
            "correction_x", "correction_y", "force_left", "force_right", "flat_left", "flat_right",
            "trunk_x", "trunk_y", "trunk_z", "base_x", "base_y", "base_z", "base_qw", "base_qx",
            "base_qy", "base_qz", "flat_xmin", "flat_xmax", "flat_ymin", "flat_ymax",
            "edge", "tilt_left", "tilt_right"]
    cols += [f"target_{n}" for n in names] + [f"actual_{n}" for n in names]
    return cols


def atomic_write(path: str | os.PathLike, write) -> None:
    """Write a text file atomically: ``write(fh)`` fills an in-memory text buffer, which
    ``sim.files.atomic_write`` puts in place (the old file stays on any error)."""
    buf = io.StringIO(newline="")
    write(buf)
    files.atomic_write(path, buf.getvalue().encode("utf-8"), mode=0o644)


def write_trace_csv(trace: Trace, path: str | os.PathLike) -> None:
    """Write ``trace`` to ``path`` atomically (temp file in the same folder, then rename)."""

    # The waist's world pose (position, quaternion w x y z), so a replay can pose the robot exactly.
    base = trace.base if trace.base is not None else np.full((len(trace.t), 7), np.nan)

    extent = _extents(trace.flat_polygon, len(trace.t))
    n = len(trace.t)
    edge = trace.edge if trace.edge is not None else np.zeros(n, dtype=bool)
    tilt = trace.sole_tilt if trace.sole_tilt is not None else np.full((n, 2), np.nan)

    def rows(fh) -> None:
        w = csv.writer(fh)
        w.writerow(trace_columns(trace.robot))
        for i in range(len(trace.t)):
            row = [trace.t[i], *trace.zmp[i], *trace.zmp_simple[i], *trace.com[i], *trace.cop[i],
                   trace.margin[i], *trace.fzmp[i], trace.fzmp_margin[i], int(trace.flag[i]),
                   *trace.correction[i], *trace.foot_force[i], int(trace.flat[i, 0]),
                   int(trace.flat[i, 1]), *trace.trunk[i], *base[i], *extent[i], int(edge[i]), *tilt[i]]
            w.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in map(_py, row)]
                       + [f"{v:.6g}" for v in trace.q_target[i]] + [f"{v:.6g}" for v in trace.q_actual[i]])

    atomic_write(path, rows)


def _extents(polygons, n: int) -> np.ndarray:
    """(n, 4): x min, x max, y min, y max [m] of each step's flat-sole polygon (nan if empty);
    what a plot of Fig. 5.4 shades."""
    out = np.full((n, 4), np.nan)
    if polygons is None:
        return out
    for i, poly in enumerate(polygons[:n]):
        if poly:
            p = np.asarray(poly, dtype=float)
            out[i] = (p[:, 0].min(), p[:, 0].max(), p[:, 1].min(), p[:, 1].max())
    return out


def _py(v):
    return v.item() if hasattr(v, "item") else v
