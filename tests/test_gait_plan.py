"""Footstep plan and ZMP preview control of the gait generator (pure computation, no physics)."""

import numpy as np
import pytest

from sim.gait.plan import GaitParams, plan_walk, static_com
from sim.gait.preview import G, preview_gains, track


def test_preview_control_tracks_a_zmp_step_and_moves_the_com_ahead_of_it():
    gains = preview_gains(0.01, 0.3)
    ref = np.concatenate([np.zeros(150), np.full(150, 0.05), np.zeros(300)])
    com, zmp = track(gains, ref, 0.0)
    # Away from the jumps the cart-table ZMP is on the reference (to 0.5 mm).
    for a, b in ((50, 140), (170, 290), (330, 590)):
        assert np.max(np.abs(zmp[a:b] - ref[a:b])) < 5e-4
    # The CoM starts moving before the reference does (that is what the preview is for) ...
    assert com[140] > 0.005
    # ... and the ZMP it produces is the cart-table one: c - z_c / g * c''.
    acc = np.gradient(np.gradient(com, 0.01), 0.01)
    assert np.max(np.abs(com[5:-5] - 0.3 / G * acc[5:-5] - zmp[5:-5])) < 2e-3


def test_preview_gains_refuse_bad_input():
    with pytest.raises(ValueError, match="z_c"):
        preview_gains(0.01, -0.3)


def test_plan_footprints_alternate_and_close_side_by_side():
    p = GaitParams(steps=4, step_length=0.05)
    plan = plan_walk(p)
    assert [s.swing for s in plan.steps] == ["right", "left", "right", "left", "right"]
    # Footprints at k * step_length; the closing step brings the right foot beside the left.
    assert plan.left[-1, 0] == pytest.approx(0.20) and plan.right[-1, 0] == pytest.approx(0.20)
    assert plan.left[:, 1] == pytest.approx(0.048) and plan.right[:, 1] == pytest.approx(-0.048)
    # Feet are on the ground outside their swing, and lift to step_height in it.
    first = plan.steps[0]
    i = int(round((first.t_start + (1 - p.double_support) * p.step_period / 2) / p.dt))
    assert plan.right[i, 2] == pytest.approx(p.step_height)
    assert plan.left[:, 2].max() == pytest.approx(p.step_height)
    assert plan.left[0, 2] == 0 and plan.right[-1, 2] == 0


def test_zmp_reference_sits_in_the_stance_sole_during_single_support():
    p = GaitParams(steps=4)
    plan = plan_walk(p)
    t_ss = (1 - p.double_support) * p.step_period
    for step in plan.steps[:-1]:
        k = int(round((step.t_start + t_ss / 2) / p.dt))
        stance = plan.left if step.swing == "right" else plan.right
        assert plan.zmp_ref[k, 0] == pytest.approx(stance[k, 0])
        assert plan.zmp_ref[k, 1] == pytest.approx(stance[k, 1] * p.sway)


def test_less_sway_keeps_the_planned_zmp_nearer_the_midline():
    full = plan_walk(GaitParams(steps=4, sway=1.0)).zmp_ref[:, 1]
    half = plan_walk(GaitParams(steps=4, sway=0.5)).zmp_ref[:, 1]
    assert np.max(np.abs(half)) == pytest.approx(0.5 * np.max(np.abs(full)))


def test_static_com_lags_the_reference():
    ref = np.zeros((100, 2))
    ref[10:, 0] = 0.04
    com = static_com(ref, 0.01)
    assert com[10, 0] < 0.01 and com[-1, 0] == pytest.approx(0.04, abs=1e-4)


@pytest.mark.parametrize("bad", [dict(step_period=0.1), dict(steps=1), dict(sway=2.0),
                                 dict(via_dt=0.015), dict(com_height=0.5)])
def test_bad_gait_parameters_name_themselves(bad):
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name if name != "via_dt" else "via_dt"):
        GaitParams(**bad)
