"""The files a counterbalance result is kept as, for pipeline and compensation jobs and for
experiments: the corrected motion, the corrections alone, per-step traces of the regular and
actual runs, and the accumulated adjustments per iteration (what the view plots)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

import sim.counterbalance as cb
from sim.robots import robot_spec
from sim.motion import write_motion
from sim.trace_io import atomic_write, write_trace_csv

ADJUSTMENT_DT = 0.01
"""Sampling period of adjustments.csv [s] (the runs record every 1 ms)."""

RESULT_FILES = ("corrected.xml", "corrections.csv", "regular.csv", "actual.csv", "adjustments.csv")


def adjustments(res: cb.CounterbalanceResult, every: float = ADJUSTMENT_DT
                ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Accumulated adjustment of each corrected joint after each iteration (Fig. 5.3).

    Returns:
        t: Sample times (n,) [s].
        columns: ``"it{k}_{joint}"`` -> MG' of iteration k minus the regular targets (n,) [rad];
            nan after the iteration's run fell.
    """
    t_all = res.regular.trace.t
    base = res.regular.trace.q_target
    stride = max(1, int(round(every / float(t_all[1] - t_all[0])))) if len(t_all) > 1 else 1
    pick = np.arange(0, len(t_all), stride)
    columns: dict[str, np.ndarray] = {}
    for it in res.iterations:
        if it.traj_targets is None:
            continue
        for name in res.joints:
            k = robot_spec(res.regular.trace.robot).index[name]
            col = np.full(len(pick), np.nan)
            ok = pick < len(it.traj_targets)
            col[ok] = it.traj_targets[pick[ok], k] - base[pick[ok], k]
            columns[f"it{it.index}_{name}"] = col
    return t_all[pick], columns


def write_result_files(res: cb.CounterbalanceResult, out: Path) -> list[str]:
    """Write :data:`RESULT_FILES` into ``out`` (each atomically); returns their names."""
    out.mkdir(parents=True, exist_ok=True)
    write_motion(res.corrected, out / "corrected.xml")
    rows = [["t"] + list(res.joints)]
    rows += [[f"{t:.6f}"] + [f"{v:.6g}" for v in row]
             for t, row in zip(res.corrections.times, res.corrections.offsets)]
    atomic_write(out / "corrections.csv", lambda fh: csv.writer(fh).writerows(rows))
    write_trace_csv(res.regular.trace, out / "regular.csv")
    write_trace_csv(res.actual.trace, out / "actual.csv")
    t, cols = adjustments(res)

    def adjust_rows(fh) -> None:
        w = csv.writer(fh)
        w.writerow(["t", *cols])
        for i in range(len(t)):
            w.writerow([f"{t[i]:.3f}", *("" if np.isnan(c[i]) else f"{c[i]:.6g}" for c in cols.values())])

    atomic_write(out / "adjustments.csv", adjust_rows)
    return list(RESULT_FILES)
