"""The robustness map of a sweep (PNG): over two swept axes, heat maps of FZMP episodes and edge
time before and after correction, the cells where the walk fell marked and their boundary drawn;
over one axis, the same as lines and the largest disturbance survived before and after."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from app import extras
from sim import sweep as sw


def survived(values: Sequence[float], fell: np.ndarray) -> float | None:
    """The value of largest magnitude whose cell did not fall, among those no larger than the
    first that fell (the disturbance survived), None if the smallest already fell."""
    order = np.argsort(np.abs(np.asarray(values, dtype=float)))
    best = None
    for i in order:
        if fell[i] != 0.0:  # nan (no row) or a fall ends the run of survived values
            break
        best = float(values[i])
    return best


def robustness_map(sweep: sw.Sweep, rows: Sequence[Mapping[str, Any]], path) -> Any:
    """Write the sweep's map to ``path`` (a file name, or a binary file object); returns it, or
    None without the figures extra (``app.extras``)."""
    if not extras.has(extras.FIGURES):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    varied = [k for k, a in enumerate(sweep.axes) if len(a.values) > 1]
    parts = ["regular", "actual"] if sweep.kind == "experiment" else ["regular"]
    fixed = {a.name: a.values[0] for a in sweep.axes if len(a.values) == 1}
    title = f"{sweep.base.motion}, {sweep.kind}" + (f" ({', '.join(f'{k}={v}' for k, v in fixed.items())})"
                                                   if fixed else "")

    def grid(column):
        g = sw.summary_grid(rows, sweep, column)
        # down to the varied axes (the others have one value each)
        return g.reshape([len(sweep.axes[k].values) for k in varied])

    if len(varied) == 2:
        fig = _heat_maps(plt, grid, [sweep.axes[k] for k in varied], parts)
    elif len(varied) == 1:
        fig = _lines(plt, grid, sweep.axes[varied[0]], parts)
    else:
        raise ValueError("a robustness map needs one or two axes with several values")
    fig.suptitle(title)
    fig.tight_layout()
    if hasattr(path, "write"):  # a file object (the view draws into memory)
        fig.savefig(path, dpi=80, format="png")
    else:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _heat_maps(plt: Any, grid: Any, varied: list, parts: list[str]) -> Any:
    """Two varied axes (rows, columns): per run part, heat maps of FZMP episodes and edge time,
    falls crossed out and their boundary drawn."""
    ya, xa = varied
    fig, axes = plt.subplots(2, len(parts), figsize=(5.2 * len(parts), 8.4), squeeze=False)
    for col, part in enumerate(parts):
        fell = grid(f"{part}_fell")
        for r, (metric, label) in enumerate((("fzmp_episodes", "FZMP episodes"), ("edge_time_s", "edge time [s]"))):
            ax = axes[r][col]
            data = grid(f"{part}_{metric}")
            im = ax.imshow(data, origin="lower", aspect="auto", cmap="viridis",
                           extent=_extent(xa.values, ya.values))
            fig.colorbar(im, ax=ax, label=label)
            xs, ys = np.meshgrid(_centres(xa.values), _centres(ya.values))
            down = fell == 1.0
            ax.scatter(xs[down], ys[down], marker="x", color="red", s=40, label="fell")
            if down.any() and (~down).any() and min(fell.shape) > 1:
                ax.contour(xs, ys, np.nan_to_num(fell, nan=1.0), levels=[0.5], colors="red", linewidths=1.5)
            for (i, j), v in np.ndenumerate(data):
                if np.isfinite(v) and metric == "fzmp_episodes":
                    ax.text(xs[i, j], ys[i, j], f"{v:.0f}", ha="center", va="center", fontsize=7, color="white")
            ax.set_xticks(_centres(xa.values), [tick(v) for v in xa.values], rotation=45, fontsize=7)
            ax.set_yticks(_centres(ya.values), [tick(v) for v in ya.values], fontsize=7)
            ax.set_xlabel(_label(xa.name))
            ax.set_ylabel(_label(ya.name))
            ax.set_title(f"{part}: {label}")
            if down.any():
                ax.legend(loc="upper right", fontsize=7)
    return fig


def _lines(plt: Any, grid: Any, xa: Any, parts: list[str]) -> Any:
    """One varied axis: per run part, FZMP episodes and edge time along it, falls crossed out,
    the largest disturbance survived in the legend."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), squeeze=False)
    numeric = all(isinstance(v, (int, float)) for v in xa.values)
    values = [float(v) for v in xa.values] if numeric else list(range(len(xa.values)))
    for part, style in zip(parts, ("o-", "s-")):
        fell = grid(f"{part}_fell")
        best = survived(values, fell) if numeric else None
        axes[0][0].plot(values, grid(f"{part}_fzmp_episodes"), style,
                        label=f"{part} (survives up to {best if best is not None else 'none'})")
        axes[0][1].plot(values, grid(f"{part}_edge_time_s"), style, label=part)
        down = fell == 1.0
        axes[0][0].scatter(np.array(values)[down], grid(f"{part}_fzmp_episodes")[down], marker="x",
                           color="red", s=60, zorder=3)
    axes[0][0].set_ylabel("FZMP episodes (x: fell)")
    axes[0][1].set_ylabel("edge time [s]")
    for ax in axes[0]:
        if not numeric:
            ax.set_xticks(values, [tick(v) for v in xa.values], fontsize=8)
        ax.set_xlabel(_label(xa.name))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def _centres(values) -> np.ndarray:
    return np.arange(len(values), dtype=float)


def tick(v) -> str:
    """An axis value as a label: a joint set joined by commas, a name as it is, a number short."""
    if isinstance(v, tuple):
        return ",".join(v)
    return v if isinstance(v, str) else f"{v:g}"


def _extent(xv, yv):
    return (-0.5, len(xv) - 0.5, -0.5, len(yv) - 0.5)


def _label(name: str) -> str:
    return {"slope": "slope [rad]", "wind_x": "wind along x [N] (head wind < 0)", "wind_y": "wind along y [N]",
            "alpha": "alpha", "iterations": "iterations"}.get(name, name)
