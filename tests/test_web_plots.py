"""The view's charts as data (web.plots), from small traces and a real motion file."""

from __future__ import annotations

import numpy as np
import pytest

from sim.interpolate import Trajectory
from sim.motion import read_motion
from sim.robot import initial_pose
from sim.robots.qrio.table import JOINT_INDEX
from web import plots


def _columns(n: int = 100, dt: float = 0.001) -> dict[str, list]:
    t = np.arange(n) * dt
    flag = np.zeros(n, dtype=int)
    flag[23] = 1           # one flagged step inside the bin [20, 30)
    flag[60:75] = 1        # a second episode over two bins
    cols = {"t": t, "zmp_x": 0.01 * np.sin(t), "zmp_y": t, "com_x": 0 * t, "com_y": 0 * t,
            "fzmp_x": 1.0 + t, "fzmp_y": t, "flag": flag,
            "flat_xmin": -0.05 + 0 * t, "flat_xmax": 0.05 + 0 * t,
            "flat_ymin": -0.07 + 0 * t, "flat_ymax": 0.07 + 0 * t,
            "target_back_1": 0.1 + 0 * t}
    return {k: list(v) for k, v in cols.items()}


def test_zmp_chart_bins_to_10_ms_and_keeps_every_flagged_step():
    chart = plots.zmp_chart(_columns(), "x")
    t, zmp, com, lo, hi, marked = chart.data
    assert len(t) == 10 and t[1] == pytest.approx(0.01)
    assert np.all(lo == -0.05) and np.all(hi == 0.05)
    assert np.flatnonzero(~np.isnan(marked)).tolist() == [2, 6, 7]
    assert marked[2] == pytest.approx(1.023)  # the FZMP at the flagged step, not the bin start
    assert "2 FZMP episodes" in chart.title
    assert chart.series[-1]["width"] == 0 and chart.series[-1]["points"]["show"]
    with pytest.raises(ValueError, match="axis must be 'x' or 'y'"):
        plots.zmp_chart(_columns(), "z")


def test_joints_chart_ends_where_a_corrected_run_that_fell_ends():
    regular = _columns(100)
    fell = _columns(45)
    fell["target_back_1"] = [0.2] * 45
    chart = plots.joints_chart(regular, fell, ["back_1"])
    t, reg, cor = chart.data
    assert np.all(reg == 0.1)
    assert np.all(cor[:5] == 0.2) and np.all(np.isnan(cor[5:]))
    with pytest.raises(ValueError, match="at least one joint"):
        plots.joints_chart(regular, fell, [])


def test_adjustments_and_iterations_charts():
    cols = {"t": [0.0, 0.01, 0.02], "it1_back_1": [0.0, 0.01, None], "it2_back_1": [0, 0.02, 0.03]}
    chart = plots.adjustments_chart(cols)
    assert [s["label"] for s in chart.series] == ["t [s]", "it1 back_1", "it2 back_1"]
    assert np.isnan(chart.data[1][2])
    first, last = chart.series[1], chart.series[2]
    assert first["stroke"] == last["stroke"] and "dash" in first and "dash" not in last
    with pytest.raises(ValueError, match="no iteration"):
        plots.adjustments_chart({"t": [0.0]})
    result = {"regular": {"fzmp_episodes": 12}, "actual": {"fzmp_episodes": 0},
              "iterations": [{"fzmp_episodes": 5, "fell": False}, {"fzmp_episodes": 9, "fell": True},
                             {"fzmp_episodes": 0, "fell": False}]}
    chart = plots.iterations_chart(result)
    assert chart.data[0].tolist() == [0, 1, 2, 3] and chart.data[1].tolist() == [12, 5, 9, 0]
    assert np.flatnonzero(~np.isnan(chart.data[2])).tolist() == [2]
    assert "actual: 0" in chart.title


def test_curve_chart_passes_through_the_via_points_of_the_chosen_seq(motions_dir):
    walk = read_motion(motions_dir / "walk.xml")
    chart = plots.curve_chart(walk, "WALK_LEFT", "back_1", index=2)
    x, curve, vias, selected = chart.data
    seq = walk.sequence("WALK_LEFT")
    repeats = sum(1 for span in walk.keyframes(initial_pose()).spans if span.seq == "WALK_LEFT")
    marked = np.flatnonzero(~np.isnan(vias))
    assert len(marked) == repeats * seq.n_points
    assert np.allclose(vias[marked], curve[marked], atol=1e-9)  # the simple cubic interpolates
    assert np.count_nonzero(~np.isnan(selected)) == repeats
    first = marked[: seq.n_points]
    assert np.allclose(vias[first], seq.values["back_1"])
    keys = walk.keyframes(initial_pose())
    expect = Trajectory(keys.times, keys.q).sample(x)[:, JOINT_INDEX["back_1"]]
    assert np.allclose(curve, expect)


def test_a_chart_with_mismatched_arrays_is_refused():
    with pytest.raises(ValueError, match="x array's length"):
        plots.Chart("bad", (np.zeros(3), np.zeros(2)), ({}, {}))
    with pytest.raises(ValueError, match="one option each"):
        plots.Chart("bad", (np.zeros(3),), ({},))


def test_charts_reach_uplot_without_nan_and_with_a_y_range_that_holds_every_value():
    chart = plots.zmp_chart(_columns(), "y")
    data, scales = chart.uplot()
    assert all(np.isfinite(d).all() for d in data)  # uPlot draws nothing once a nan is in
    lo, hi = scales["y"]["range"]
    finite = np.concatenate([d[np.isfinite(d)] for d in chart.data[1:]])
    assert lo < finite.min() and hi > finite.max() and scales["y"]["auto"] is False
    marked = data[-1]
    assert np.count_nonzero(marked < hi) == 3  # the three flagged bins, the rest off the chart
    assert np.all(marked[marked > hi] == plots.OFF_CHART)
    assert scales["x"]["time"] is False and scales["x"]["range"] == [0.0, pytest.approx(0.09)]


def test_the_three_zmps_and_their_gaps_to_the_cop():
    cols = _columns()
    t = np.asarray(cols["t"])
    cols["cop_x"] = list(0.01 * np.sin(t) + 2e-6)  # the full ZMP 2 um off the CoP
    cols["zmp_simple_x"] = list(0.01 * np.sin(t) + 0.004)  # the simplified one 4 mm off
    points, gaps = plots.three_zmps_chart(cols, "x")
    tb, zmp, cop, simple = points.data
    assert len(tb) == 10 and [s["label"] for s in points.series[1:]] == [
        "ZMP (all terms)", "CoP (contact forces)", "simplified ZMP (Eq. 2.9-2.10)"]
    _, full_gap, simple_gap = gaps.data
    assert np.allclose(full_gap, 0.002) and np.allclose(simple_gap, 3.998)
    assert "ZMP worst 0.002" in gaps.title and "simplified worst 4.0" in gaps.title
    with pytest.raises(ValueError, match="axis"):
        plots.three_zmps_chart(cols, "z")


def test_the_optimisers_cost_and_offset_charts():
    gens = [{"generation": k, "runs": 10 * k, "best_cost": c, "median_cost": 10 * c, "best_so_far": min(c, 4.0),
             "fzmp_episodes": e, "fell": False} for k, c, e in ((1, 4.0, 4), (2, 0.0, 0))]
    chart = plots.generations_chart(gens, regular_cost=40.0)
    x, best, median, so_far, regular = chart.data
    assert x.tolist() == [1.0, 2.0] and best[0] == pytest.approx(np.log10(4.0))
    assert best[1] == np.log10(plots.COST_FLOOR)  # a clean run's cost can be 0: drawn at the floor
    assert regular.tolist() == [pytest.approx(np.log10(40.0))] * 2 and "20 runs" in chart.title
    with pytest.raises(ValueError, match="no generation"):
        plots.generations_chart([])
    cols = {"t": [0.0, 0.01, 0.02], "best_back_1": [0.0, 0.01, 0.02], "best_left_hip_3": [0.0, -0.01, 0.0]}
    offsets = plots.offsets_chart(cols)
    assert [s["label"] for s in offsets.series] == ["t [s]", "back_1", "left_hip_3"]
    with pytest.raises(ValueError, match="best_"):
        plots.offsets_chart({"t": [0.0], "it1_back_1": [0.0]})
