"""Pictures of an experiment, after the thesis' figures (PNG, matplotlib's Agg backend).

- ``joints.png`` (Fig. 5.2): the corrected joints' targets, regular run vs actual run.
- ``adjustments.png`` (Fig. 5.3): the accumulated correction of each joint after each iteration.
- ``zmp.png`` (Fig. 5.4): CoM and ZMP/FZMP x and y over time, the flat-sole polygon's extent
  shaded, the fictitious-ZMP steps marked, regular vs actual.

The optimiser's result (``sim.correct``) has no iterations: in place of ``adjustments.png`` it
gets ``cost.png`` (best and median cost per generation, log scale, the regular run's cost as a
line) and ``offsets.png`` (each joint's offset curve at the motion's via points, the range the
joint's limits left it).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sim.robots import robot_spec  # noqa: E402


def joints_figure(exp, path: Path) -> None:
    res = exp.result
    fig, axes = plt.subplots(len(res.joints), 1, figsize=(9, 2.2 * len(res.joints)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], res.joints):
        k = robot_spec(res.regular.trace.robot).index[name]
        ax.plot(res.regular.trace.t, res.regular.trace.q_target[:, k], lw=0.8, label="regular")
        ax.plot(res.actual.trace.t, res.actual.trace.q_target[:, k], lw=0.8, label="actual (corrected)")
        ax.set_ylabel(f"{name} [rad]")
        ax.legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{exp.name}: corrected joints, regular vs actual (Fig. 5.2)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def adjustments_figure(exp, path: Path) -> None:
    res = exp.result
    t = res.regular.trace.t
    base = res.regular.trace.q_target
    fig, axes = plt.subplots(len(res.joints), 1, figsize=(9, 2.2 * len(res.joints)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], res.joints):
        k = robot_spec(res.regular.trace.robot).index[name]
        for it in res.iterations:
            if it.traj_targets is None:
                continue
            n = min(len(t), len(it.traj_targets))
            ax.plot(t[:n], it.traj_targets[:n, k] - base[:n, k], lw=0.7,
                    label=f"it {it.index}{'' if it.accepted else ' (fell)'}")
        ax.set_ylabel(f"d{name} [rad]")
        if res.iterations:
            ax.legend(loc="upper right", fontsize=6, ncol=3)
        else:
            ax.text(0.5, 0.5, "no iteration: the regular run had no FZMP", transform=ax.transAxes, ha="center")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{exp.name}: accumulated adjustments per iteration (Fig. 5.3)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def zmp_figure(exp, path: Path) -> None:
    res = exp.result
    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    for col, (label, run) in enumerate((("regular", res.regular), ("actual", res.actual))):
        tr = run.trace
        for row, axis in enumerate(("x", "y")):
            ax = axes[row, col]
            lo, hi = tr.flat_polygon.extent()[:, 2 * row:2 * row + 2].T
            ax.fill_between(tr.t, lo, hi, color="c", alpha=0.2, lw=0, label="flat-sole polygon")
            ax.plot(tr.t, tr.com[:, row], "k", lw=0.8, label="CoM")
            ax.plot(tr.t, tr.zmp[:, row], color="purple", lw=0.6, label="ZMP")
            flagged = tr.flag
            ax.plot(tr.t[flagged], tr.fzmp[flagged, row], "r.", ms=2, label="FZMP (flagged)")
            ax.set_ylabel(f"{axis} [m]")
            ax.set_title(f"{label}: {run.summary.fzmp_episodes} FZMP episodes", fontsize=9)
            if row == 0 and col == 0:
                ax.legend(loc="upper left", fontsize=7)
            span = np.nanmax(hi) - np.nanmin(lo)
            ax.set_ylim(np.nanmin(lo) - 0.3 * span, np.nanmax(hi) + 0.3 * span)
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{exp.name}: CoM and ZMP, regular vs actual (Fig. 5.4)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


COST_FLOOR = 1e-12
"""Costs are drawn on a log scale from here (a clean run's cost is its tie term alone, ~1e-9)."""


def cost_figure(exp, path: Path) -> None:
    """Best and median cost of every generation, and the best so far (log scale)."""
    res = exp.result
    gens = res.generations
    fig, ax = plt.subplots(figsize=(9, 3.6))
    if gens:
        x = [g.index for g in gens]
        ax.semilogy(x, [max(g.best_cost, COST_FLOOR) for g in gens], "o-", ms=3, lw=1, label="generation's best")
        ax.semilogy(x, [max(g.median_cost, COST_FLOOR) for g in gens], lw=0.8, color="0.5", label="median")
        ax.semilogy(x, [max(g.best_so_far, COST_FLOOR) for g in gens], "k--", lw=0.8, label="best so far")
        for g0, g1 in zip(gens, gens[1:]):
            if g1.restart != g0.restart:
                ax.axvline(g1.index - 0.5, color="c", lw=0.8)
    else:
        ax.text(0.5, 0.5, f"no generation: {res.stop}", transform=ax.transAxes, ha="center")
    ax.axhline(max(res.regular_cost, COST_FLOOR), color="r", lw=0.8, label="regular run")
    ax.set_xlabel("generation")
    ax.set_ylabel("cost (falls from 3 M, tilt from M; M: run steps)", fontsize=8)
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(f"{exp.name}: cost per generation ({res.runs} runs; {res.stop})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def offsets_figure(exp, path: Path) -> None:
    """Each corrected joint's offset at the motion's via points [rad] (what corrected.xml adds)."""
    res = exp.result
    spec = robot_spec(res.regular.trace.robot)
    fig, axes = plt.subplots(len(res.joints), 1, figsize=(9, 2.0 * len(res.joints)), sharex=True, squeeze=False)
    for i, (ax, name) in enumerate(zip(axes[:, 0], res.joints)):
        ax.plot(res.corrections.times, res.offsets[:, i], lw=1.0)
        ax.axhline(0.0, color="0.6", lw=0.6)
        added = " (added)" if name in res.added else ""
        ax.set_ylabel(f"d{name}{added} [rad]", fontsize=8)
        j = spec.by_name[name]
        ax.set_title(f"{name}: range {j.lower:.3f}..{j.upper:.3f} rad", fontsize=7, loc="right")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{exp.name}: offset curves ({res.form})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def save_figures(exp, out: Path) -> list[Path]:
    """Write the figures into ``out``; returns their paths."""
    if getattr(exp.result, "method", "thesis") == "optimize":
        paths = [out / "joints.png", out / "cost.png", out / "offsets.png", out / "zmp.png"]
        joints_figure(exp, paths[0])
        cost_figure(exp, paths[1])
        offsets_figure(exp, paths[2])
        zmp_figure(exp, paths[3])
        return paths
    paths = [out / "joints.png", out / "adjustments.png", out / "zmp.png"]
    joints_figure(exp, paths[0])
    adjustments_figure(exp, paths[1])
    zmp_figure(exp, paths[2])
    return paths
