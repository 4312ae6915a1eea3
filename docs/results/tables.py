"""The presets' tables of docs/results.md, read from the result.json files under docs/results/.

    python docs/results/tables.py            # prints the markdown tables

Each row: the regular run, the thesis' loop (``--method thesis``, files in docs/results[/hoap2]/)
and the optimiser (``--method optimize``, docs/results/optimize/<robot>/), each as FZMP episodes /
edge time [s] / largest loaded-sole tilt [deg], and the case's outcome by the robustness suite's
rule (``sim.robustness.outcome``). A second table per robot: the optimiser's ``via`` form
(``--method optimize --set curve=via --set knots=4 --set add_joints=4``, files in
docs/results/optimize-via/<robot>/), on the presets it was run on. A third: optimiser runs in
stages (docs/results/optimize-pattern/<robot>/<preset>/1-..., 2-...: each corrects the one
before's corrected.xml), every stage's outcome against the preset's regular run.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from sim.robustness import outcome, summary_of  # noqa: E402

PRESETS = ("exp1", "exp2", "exp3", "exp4", "exp4-strong", "push-recovery")
ROBOTS = {"qrio": HERE, "hoap2": HERE / "hoap2"}


def _load(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _cell(s: dict) -> str:
    text = f"{s['fzmp_episodes']} / {s['edge_time_s']:.3f} / {s['max_sole_tilt_deg']:.2f}"
    return text + (" **fell**" if s["fell"] else "")


def _thesis_detail(d: dict) -> str:
    its = d.get("iterations") or []
    lean = {k: v for k, v in (d.get("held_offset_rad") or {}).items() if abs(v) > 1e-9}
    text = f"{len(its)} iteration{'' if len(its) == 1 else 's'}, {d['wall_time_s']:.0f} s"
    if lean:
        text += ", held " + ", ".join(f"{k} {v:+.3f}" for k, v in lean.items())
    return text


def _optimize_detail(d: dict) -> str:
    text = f"{d.get('runs')} runs, {d['wall_time_s']:.0f} s, stop: {d.get('stop')}"
    if d.get("added_joints"):
        text += ", added " + ", ".join(d["added_joints"])
    return text


def table(robot: str) -> str:
    rows = ["| preset | regular | thesis' loop | outcome | optimiser | outcome | thesis' loop ran | optimiser ran |",
            "|---|---|---|---|---|---|---|---|"]
    for name in PRESETS:
        th = _load(ROBOTS[robot] / name / "result.json")
        op = _load(HERE / "optimize" / robot / name / "result.json")
        if th is None or op is None:
            continue
        reg = summary_of(th["regular"])
        rows.append(" | ".join([
            f"| {name}", _cell(th["regular"]),
            _cell(th["actual"]), f"**{outcome(reg, summary_of(th['actual']))}**",
            _cell(op["actual"]), f"**{outcome(reg, summary_of(op['actual']))}**",
            _thesis_detail(th), _optimize_detail(op) + " |"]))
    return "\n".join(rows)


def via_table(robot: str) -> str | None:
    """The via form's rows (None if it was run on none of ``robot``'s presets)."""
    rows = ["| preset | regular | optimiser, curve via | outcome | ran | via points |", "|---|---|---|---|---|---|"]
    for name in PRESETS:
        op = _load(HERE / "optimize-via" / robot / name / "result.json")
        if op is None:
            continue
        reg = summary_of(op["regular"])
        rows.append(" | ".join([
            f"| {name}", _cell(op["regular"]), _cell(op["actual"]), f"**{outcome(reg, summary_of(op['actual']))}**",
            _optimize_detail(op), op["curve"].split("(")[-1].rstrip(")") + " |"]))
    return "\n".join(rows) if len(rows) > 2 else None


def stages_table(robot: str) -> str | None:
    """The staged runs' rows (None if there are none for ``robot``)."""
    rows = ["| preset | stage | regular | stage's actual run | outcome | ran |", "|---|---|---|---|---|---|"]
    for name in PRESETS:
        folder = HERE / "optimize-pattern" / robot / name
        stages = sorted(folder.glob("*/result.json")) if folder.is_dir() else []
        if not stages:
            continue
        first = _load(stages[0])
        assert first is not None  # globbed
        reg = summary_of(first["regular"])  # the preset's regular run: stage 1 corrects the preset
        for path in stages:
            d = _load(path)
            assert d is not None
            rows.append(" | ".join([
                f"| {name}", path.parent.name, _cell(first["regular"]), _cell(d["actual"]),
                f"**{outcome(reg, summary_of(d['actual']))}**", _optimize_detail(d) + " |"]))
    return "\n".join(rows) if len(rows) > 2 else None


if __name__ == "__main__":
    for robot in ROBOTS:
        print(f"### {robot}\n\n{table(robot)}\n")
        via = via_table(robot)
        if via:
            print(f"{robot}, the optimiser's via form:\n\n{via}\n")
        staged = stages_table(robot)
        if staged:
            print(f"{robot}, the optimiser in stages:\n\n{staged}\n")
