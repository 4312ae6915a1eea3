"""sim.sweep: grids, cells and their rows (a cell on the real physics)."""

from __future__ import annotations

import pytest

from sim import sweep as sw
from sim.checks import SpecError
from sim.motion import parse_motion
from sim.runner import run
from sim.spec import RunSpec
from tests.test_api_support import hold_motion

HOLD = hold_motion(0.3)


def test_values_come_as_a_list_or_a_range_with_both_ends():
    assert sw.parse_values("0:0.06:4") == (0.0, 0.02, 0.04, 0.06)
    assert sw.parse_values("-1,0") == (-1.0, 0.0)
    assert sw.parse_values("2", int) == (2,)
    for bad, why in (("1:2", "start:stop:count"), ("0:1:0", "at least 1"), ("x", "could not convert"),
                     ("1.5", "whole numbers"), ("nan", "finite")):
        with pytest.raises(ValueError, match=why):
            sw.parse_values(bad, int if bad == "1.5" else float)
    assert sw.parse_joint_sets("back_1,back_2;back_1") == (("back_1", "back_2"), ("back_1",))
    with pytest.raises(ValueError, match="separated by ';'"):
        sw.parse_joint_sets("back_1;;")


def test_the_grid_runs_in_order_and_a_sample_is_a_seeded_subset():
    base = RunSpec(motion="hold")
    s = sw.Sweep("regular", base, (sw.Axis("slope", (0.0, 0.01, 0.02)), sw.Axis("wind_x", (-1.0, 0.0))),
                  motion_xml=HOLD)
    cells = s.cells()
    assert s.shape == (3, 2) and [c.index for c in cells] == list(range(6))
    assert [(c.spec.environment.slope, c.spec.environment.wind[0]) for c in cells] == [
        (0.0, -1.0), (0.0, 0.0), (0.01, -1.0), (0.01, 0.0), (0.02, -1.0), (0.02, 0.0)]
    keys = {c.key("regular", HOLD) for c in cells}
    assert len(keys) == 6 and cells[0].key("experiment", HOLD) != cells[0].key("regular", HOLD)
    a = sw.Sweep("regular", base, s.axes, motion_xml=HOLD, sample=3, seed=1).cells()
    b = sw.Sweep("regular", base, s.axes, motion_xml=HOLD, sample=3, seed=1).cells()
    assert [c.index for c in a] == [c.index for c in b] and len(a) == 3
    joints = sw.Sweep("experiment", base, (sw.Axis("joints", (("back_1",), ("back_1", "back_2"))),),
                      motion_xml=HOLD).cells()
    assert [c.spec.settings.joints for c in joints] == [("back_1",), ("back_1", "back_2")]
    methods = sw.Sweep("experiment", base, (sw.Axis("method", ("thesis", "optimize")),), motion_xml=HOLD).cells()
    assert [c.spec.settings.method for c in methods] == ["thesis", "optimize"]
    assert methods[0].key("experiment", HOLD) != methods[1].key("experiment", HOLD)


def test_a_bad_sweep_names_its_field():
    base = RunSpec(motion="hold")
    with pytest.raises(SpecError, match="height: not a field a sweep can vary"):
        sw.Axis("height", (1.0,))
    with pytest.raises(SpecError, match="gait parameters are swept only for a generated walk"):
        sw.Sweep("regular", base, (sw.Axis("step_length", (0.05,)),), motion_xml=HOLD)
    with pytest.raises(SpecError, match="kind: must be one of"):
        sw.Sweep("fast", base, (), motion_xml=HOLD)
    with pytest.raises(SpecError, match="slope"):
        sw.Sweep("regular", base, (sw.Axis("slope", (0.9,)),), motion_xml=HOLD).cells()


def test_a_regular_cell_is_the_run_itself():
    s = sw.Sweep("regular", RunSpec(motion="hold"), (sw.Axis("wind_x", (-2.0,)),), motion_xml=HOLD)
    cell = s.cells()[0]
    result = sw.run_cell("regular", cell.spec.to_dict(), None, HOLD)
    direct = run(parse_motion(HOLD, source="hold"), cell.spec.run_config())
    assert result["regular"] == direct.summary.to_dict() and result["actual"] is None
    r = sw.row(cell, "regular", result)
    assert r["status"] == "done" and r["wind_x"] == -2.0 and r["regular_steps"] == direct.summary.steps
    assert r["actual_fzmp_episodes"] is None
    failed = sw.row(cell, "regular", None, "ValueError: no")
    assert failed["status"] == "failed" and failed["error"] == "ValueError: no" and failed["regular_steps"] is None
