"""The files a counterbalance result is kept as, for pipeline and compensation jobs and for
experiments: the corrected motion, the corrections alone, per-step traces of the regular and
actual runs, and the accumulated adjustments per iteration (what the view plots).

The optimiser's result (``sim.correct``) has the same files: its corrections are the offsets at
the motion's via points, its adjustments one set of columns (``best_{joint}``: the correction
the search kept), and it adds generations.csv (per generation its best and median cost and its
best run's summary)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

import sim.counterbalance as cb
from sim.motion import write_motion
from sim.robots import robot_spec
from sim.trace_io import atomic_write, write_trace_csv

ADJUSTMENT_DT = 0.01
"""Sampling period of adjustments.csv [s] (the runs record every 1 ms)."""

RESULT_FILES = ("corrected.xml", "corrections.csv", "regular.csv", "actual.csv", "adjustments.csv")
OPTIMIZE_FILES = ("generations.csv",)
"""What an optimiser's result adds to ``RESULT_FILES``."""
GENERATION_COLUMNS = ("generation", "runs", "best_cost", "median_cost", "best_so_far", "best_tier", "sigma",
                      "restart", "population", "joints", "fzmp_episodes", "fzmp_steps", "edge_time_s",
                      "edge_events", "max_sole_tilt_deg", "fell", "steps", "distance_m")


def adjustments(res: cb.CounterbalanceResult, every: float = ADJUSTMENT_DT
                ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Accumulated adjustment of each corrected joint after each iteration (Fig. 5.3).

    Returns:
        t: Sample times (n,) [s].
        columns: ``"it{k}_{joint}"`` -> MG' of iteration k minus the regular targets (n,) [rad];
            nan after the iteration's run fell. For the optimiser's result ``"best_{joint}"``:
            the actual run's targets minus the regular's.
    """
    t_all = res.regular.trace.t
    base = res.regular.trace.q_target
    stride = max(1, int(round(every / float(t_all[1] - t_all[0])))) if len(t_all) > 1 else 1
    pick = np.arange(0, len(t_all), stride)
    columns: dict[str, np.ndarray] = {}
    if getattr(res, "method", "thesis") == "optimize":
        index = robot_spec(res.regular.trace.robot).index
        sampled = res.trajectory.sample(t_all[pick]) - res.regular.trace.q_target[pick]
        for name in res.joints:
            columns[f"best_{name}"] = sampled[:, index[name]]
        return t_all[pick], columns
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
    if getattr(res, "method", "thesis") != "optimize":
        return list(RESULT_FILES)

    def generation_rows(fh) -> None:
        w = csv.writer(fh)
        w.writerow(GENERATION_COLUMNS)
        for g in res.generations:
            d = g.to_dict()
            d["joints"] = ",".join(d["joints"])
            w.writerow([d[c] for c in GENERATION_COLUMNS])

    atomic_write(out / "generations.csv", generation_rows)
    return list(RESULT_FILES + OPTIMIZE_FILES)
