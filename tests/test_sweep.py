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


# -- what a cell inherits: every field of the base that no axis sets ---------------------------------

from dataclasses import fields  # noqa: E402

from sim.counterbalance import CorrectionConfig  # noqa: E402
from sim.environment import Environment, Push  # noqa: E402

ENV_VALUES = {"wind": (1.0, -2.0, 0.5), "wind_mode": "aero", "slope": 0.05,
              "pushes": (Push(0.2, "body", (300.0, 0.0, 0.0), 0.2),)}
"""A value other than the default for every field of Environment (a new field must be added here)."""
SPEC_VALUES = {"motion": "other", "preset": "exp1", "robot": "hoap2"}
"""The same for RunSpec's own fields (its environment and settings are ``_base()``'s)."""


def _other(name: str, value):
    """A valid value of CorrectionConfig field ``name`` other than ``value`` (from its constraints)."""
    rule = CorrectionConfig.constraints()[name]
    if "enum" in rule:
        return next(v for v in rule["enum"] if v != value)
    if isinstance(value, bool):
        return not value
    if name == "joints":
        return ("back_1",) if tuple(value) != ("back_1",) else ("back_1", "neck")
    if isinstance(value, int):
        return value + 1 if value + 1 <= rule.get("maximum", value + 1) else value - 1
    hi = rule.get("maximum", 2 * value if value else 1.0)
    return hi if value != hi else hi / 2


def _base() -> RunSpec:
    """A spec with every field away from its default."""
    env = [f.name for f in fields(Environment)]
    assert sorted(env) == sorted(ENV_VALUES), f"give Environment's new field a value in ENV_VALUES: {env}"
    spec = [f.name for f in fields(RunSpec) if f.name not in ("environment", "settings")]
    assert sorted(spec) == sorted(SPEC_VALUES), f"give RunSpec's new field a value in SPEC_VALUES: {spec}"
    defaults = CorrectionConfig()
    settings = {f.name: _other(f.name, getattr(defaults, f.name)) for f in fields(CorrectionConfig)}
    return RunSpec(environment=Environment(**ENV_VALUES), settings=CorrectionConfig(**settings), **SPEC_VALUES)


def _flat(spec: RunSpec) -> dict:
    """Every field of a spec, its environment's and its settings' as ``environment.x``, ``settings.y``."""
    out = {f.name: getattr(spec, f.name) for f in fields(RunSpec) if f.name not in ("environment", "settings")}
    for part in ("environment", "settings"):
        value = getattr(spec, part)
        out.update({f"{part}.{f.name}": getattr(value, f.name) for f in fields(value)})
    return out


def _axis_value(name: str, base: RunSpec):
    if name in ("wind_x", "wind_y", "wind_z"):
        return base.environment.wind["xyz".index(name[-1])] + 1.0
    if name == "slope":
        return 0.01
    if name == "wind_mode":
        return "force"
    value = _other(name, getattr(base.settings, name))
    return tuple(value) if name == "joints" else value


@pytest.mark.parametrize("axis", [a for a in sw.ENV_AXES + sw.SETTINGS_AXES])
def test_a_cell_inherits_every_field_of_the_base_that_no_axis_sets(axis):
    base = _base()
    value = _axis_value(axis, base)
    cell = sw.Sweep("regular", base, (sw.Axis(axis, (value,)),), motion_xml=HOLD).cells()[0]
    before, after = _flat(base), _flat(cell.spec)
    changed = {k for k in before if before[k] != after[k]}
    field = "environment.wind" if axis.startswith("wind_") and axis != "wind_mode" else (
        f"environment.{axis}" if axis in sw.ENV_AXES else f"settings.{axis}")
    assert changed == {field}, changed
    assert after["environment.pushes"] == ENV_VALUES["pushes"] and after["preset"] == "exp1"
    # the cell's record (results.csv's spec column) is that spec too
    assert RunSpec.from_dict(__import__("json").loads(sw.row(cell, "regular", None)["spec"])) == cell.spec


def test_a_sweeps_size_is_known_before_a_cell_is_built():
    ten = tuple(float(k) / 1000 for k in range(10))
    axes = tuple(sw.Axis(n, ten) for n in ("slope", "wind_x", "wind_y", "wind_z", "alpha", "zeta"))
    s = sw.Sweep("regular", RunSpec(motion="hold"), axes[:4] + (sw.Axis("alpha", tuple(0.1 + k / 20 for k in range(10))),
                                                                sw.Axis("zeta", ten)), motion_xml=HOLD)
    assert s.grid_size == 10 ** 6 and s.size == 10 ** 6
    sample = sw.Sweep("regular", s.base, s.axes, motion_xml=HOLD, sample=5, seed=3)
    assert sample.size == 5
    cells = sample.cells()  # only the sample's five cells are built
    assert len(cells) == 5 and all(c.values == {a.name: a.values[k] for a, k in
                                                zip(s.axes, __import__("numpy").unravel_index(c.index, s.shape))}
                                   for c in cells)


def test_every_cell_of_a_sweep_with_a_push_plays_the_push():
    """The defect: cells rebuilt their environment without the pushes, so a push that fells the
    robot left every cell standing while the record showed it."""
    motion = hold_motion(1.0)
    push = Push(0.2, "body", (300.0, 0.0, 0.0), 0.2)
    base = RunSpec(motion="hold", environment=Environment(pushes=(push,)))
    cells = sw.Sweep("regular", base, (sw.Axis("slope", (0.0, 0.01)),), motion_xml=motion).cells()
    calm = run(parse_motion(motion, source="hold"), RunSpec(motion="hold").run_config()).summary
    assert not calm.fell
    for cell in cells:
        assert cell.spec.environment.pushes == (push,)
        result = sw.run_cell("regular", cell.spec.to_dict(), None, motion)
        assert result["regular"]["fell"] is True, cell.values
        assert result["regular"]["duration_s"] < calm.duration_s
