"""sim.suggest: the joint-set score on known Jacobians, and on a real run."""

from __future__ import annotations

import numpy as np
import pytest

from sim import suggest as sg
from sim.environment import Environment
from sim.motion import read_motion
from sim.robots.qrio.table import JOINT_NAMES
from sim.runner import RunConfig


def _demand(jac_cols: dict, dp, *, both=False, loaded=0, q=None):
    p = len(dp)
    jac = np.zeros((p, 2, 22))
    for name, col in jac_cols.items():
        jac[:, :, JOINT_NAMES.index(name)] = col
    return sg.Demand(dp=np.array(dp, dtype=float), jacobians=jac, q=np.zeros((p, 22)) if q is None else q,
                     both_loaded=np.full(p, both), loaded=np.full(p, loaded), run=None)


def test_a_set_that_spans_the_corrections_within_the_clip_delivers_them_all():
    need = _demand({"back_1": (1.0, 0.0), "back_2": (0.0, 1.0)}, [(0.01, 0.0), (0.0, -0.02)])
    full = sg.score(("back_1", "back_2"), need, max_step=0.05)
    assert full.score == pytest.approx(1.0) and full.residual == pytest.approx(0.0, abs=1e-12)
    assert full.conditioning == pytest.approx(1.0)
    one = sg.score(("back_1",), need, max_step=0.05)  # only x: the y correction is out of its span
    assert one.score == pytest.approx(0.01 / 0.03) and one.residual == pytest.approx(0.02 / 0.03)
    clipped = sg.score(("back_1", "back_2"), need, max_step=0.005)  # dq 0.01 and 0.02 rad, clipped
    assert clipped.score == pytest.approx((0.5 * 0.01 + 0.25 * 0.02) / 0.03)


def test_joint_limits_and_the_loops_leg_masks_bound_the_score():
    # back_1 at its upper limit can only move down: a correction asking up gets nothing
    q = np.zeros((1, 22))
    from sim.robots.qrio.table import BY_NAME

    q[0, JOINT_NAMES.index("back_1")] = BY_NAME["back_1"].upper
    assert sg.score(("back_1",), _demand({"back_1": (1.0, 0.0)}, [(0.01, 0.0)], q=q), 0.05).score == 0.0
    legs = {"left_hip_3": (0.0, 1.0)}
    assert sg.score(("left_hip_3",), _demand(legs, [(0.0, 0.01)], both=True), 0.05).score == 0.0
    # single support on the left: "swing" corrects the right leg only, so the left hip gives nothing
    assert sg.score(("left_hip_3",), _demand(legs, [(0.0, 0.01)], loaded=0), 0.05).score == 0.0
    assert sg.score(("left_hip_3",), _demand(legs, [(0.0, 0.01)], loaded=1), 0.05).score == pytest.approx(1.0)
    assert sg.score(("left_hip_3",), _demand(legs, [(0.0, 0.01)], loaded=0), 0.05, legs="both").score == pytest.approx(1.0)


def test_candidate_sets_and_bad_input():
    sets = sg.candidate_sets(("back_1", "back_2", "neck"), 2)
    assert sets == [("back_1",), ("back_2",), ("neck",), ("back_1", "back_2"), ("back_1", "neck"), ("back_2", "neck")]
    with pytest.raises(ValueError, match="unknown joint"):
        sg.candidate_sets(("back_1", "tail"), 1)
    with pytest.raises(ValueError, match="max_joints"):
        sg.candidate_sets(("back_1",), 2)
    assert "neck" not in sg.default_candidates() and len(sg.default_candidates()) == 20


def test_on_the_downhill_walk_the_torso_pair_scores_first(motions_dir):
    need = sg.demand(read_motion(motions_dir / "walk.xml"), RunConfig(environment=Environment(slope=0.063)))
    assert len(need.dp) > 100 and need.jacobians.shape == (len(need.dp), 2, 22)
    assert np.all(np.linalg.norm(need.dp, axis=1) <= 0.03 + 1e-12)  # capped at max_dp as the loop caps
    ranked = sg.rank(need, sg.candidate_sets(sg.default_candidates(), 2), 0.05)
    assert ranked[0].joints == ("back_1", "back_2")
    assert ranked[0].score > ranked[-1].score
