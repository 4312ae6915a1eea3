"""The presets of chapter 5 resolve into run specifications, and each preset's saved corrected
motion, played again in the preset's environment, is its actual run (real physics)."""

from __future__ import annotations

import pytest

from sim.counterbalance import CorrectionConfig
from sim.environment import Environment
from sim.experiments import PRESETS, preset, run_experiment
from sim.motion import motion_to_bytes, parse_motion
from sim.runner import run


def test_a_preset_resolves_into_its_spec_on_the_given_settings():
    spec = PRESETS["exp3"].spec(CorrectionConfig(alpha=0.25, joints=("neck",), iterations=2))
    assert spec.preset == "exp3" and spec.motion == "walk"
    assert spec.environment == Environment(slope=0.063)
    assert spec.settings.joints == ("back_1", "back_2") and spec.settings.alpha == 0.25
    assert spec.settings.iterations == 2
    assert spec.run_config().slope == 0.063
    with pytest.raises(ValueError, match="unknown experiment 'exp9'"):
        preset("exp9")


@pytest.mark.parametrize("name", list(PRESETS))
def test_the_saved_corrected_motion_reproduces_the_actual_run(name, tmp_path):
    exp = run_experiment(name)
    path = tmp_path / "corrected.xml"
    path.write_bytes(motion_to_bytes(exp.result.corrected))
    again = run(parse_motion(path.read_bytes(), source=str(path)), exp.spec.run_config())
    assert again.summary == exp.summary  # every field, exactly
    assert (again.trace.q_actual == exp.trace.q_actual).all()
    held = exp.result.held
    if held is not None and abs(held).max() > 0:  # exp3's lean is in the file from t = 0
        start = exp.result.corrected.start_pose
        for joint, offset in zip(exp.result.joints, held):
            assert start[joint] == pytest.approx(offset, abs=1e-12)


def test_the_push_recovery_preset_learns_a_walk_that_takes_the_push_it_fell_to():
    spec = preset("push-recovery").spec()
    (push,) = spec.environment.pushes
    assert (push.body, push.start_s, push.duration_s) == ("body", 3.3, 0.2)
    d = run_experiment(spec).to_dict()
    assert d["regular"]["fell"] and not d["actual"]["fell"]
    assert 1 <= len(d["iterations"]) <= 5
    assert d["actual"]["fzmp_episodes"] <= 0.1 * d["regular"]["fzmp_episodes"]
    assert d["actual"]["steps_taken"] >= 10  # it still walks the whole way
