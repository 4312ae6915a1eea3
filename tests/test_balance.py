"""The FZMP flag (sim.balance) on the real model: silent when balanced, fires when the foot tips."""

import math

import mujoco
import numpy as np
import pytest

from sim.balance import BalanceConfig, BalanceMeter
from sim.robot import initial_pose
from sim.robots.qrio.table import JOINT_INDEX


def _settled(robot):
    d = mujoco.MjData(robot.model)
    robot.place(d, initial_pose())
    for _ in range(1000):
        mujoco.mj_step(robot.model, d)
    return d


def _step(robot, d, meter, external=()):
    mujoco.mj_step(robot.model, d)
    mujoco.mj_rnePostConstraint(robot.model, d)
    return meter.measure(d, (True, True), external)


def test_flag_is_silent_during_a_slow_flat_footed_motion(robot):
    d = _settled(robot)
    meter = BalanceMeter(robot.model, robot.frame)
    q0 = initial_pose()
    worst = math.inf
    for i in range(4000):
        t = i * 0.001
        q = q0.copy()
        q[JOINT_INDEX["back_1"]] += 0.2 * math.sin(2 * math.pi * 0.4 * t)
        q[JOINT_INDEX["back_2"]] += 0.15 * math.sin(2 * math.pi * 0.3 * t)
        d.ctrl[:] = q
        rec = _step(robot, d, meter)
        assert not rec.flag, f"flagged at t = {t:.3f} s"
        worst = min(worst, rec.fzmp_margin)
        # Feet flat and still: the FZMP is the ZMP itself.
        assert math.dist(rec.fzmp, rec.zmp) < 1e-3
    assert worst > 0.01


def test_flag_fires_when_a_growing_push_tips_the_robot_before_it_falls(robot):
    d = _settled(robot)
    meter = BalanceMeter(robot.model, robot.frame)
    first_flag = None
    fell_at = None
    distances = []
    for i in range(4000):
        t = i * 0.001
        push = np.array([4.0 * t, 0.0, 0.0])  # grows by 4 N/s
        d.xfrc_applied[robot.trunk, :3] = push
        rec = _step(robot, d, meter, ((d.xipos[robot.trunk].copy(), push),))
        if rec.flag and first_flag is None:
            first_flag = t
            # Flagged while the sole is still almost flat: the toes carry the robot.
            assert len(rec.polygon) <= 4 and max(p[0] for p in rec.polygon) > 0.04
        if first_flag is not None and fell_at is None:
            distances.append(-rec.fzmp_margin)
        tilt = math.acos(d.xmat[robot.trunk].reshape(3, 3)[2, 2])
        if tilt > 0.8:
            fell_at = t
            break
    assert first_flag is not None and fell_at is not None
    assert fell_at - first_flag > 0.3  # a warning well before the fall
    # The imbalance distance grows with the push: compare its mean over successive tenths.
    tenths = [np.mean(chunk) for chunk in np.array_split(np.array(distances[:-60]), 6)]
    assert all(b > a for a, b in zip(tenths, tenths[1:])), tenths
    # While the ZMP of all terms stays on the toe edge, as Newton-Euler requires.
    assert rec.zmp[0] < 0.07


def test_correction_points_from_the_fzmp_to_the_flat_sole_polygon(robot):
    d = _settled(robot)
    meter = BalanceMeter(robot.model, robot.frame, BalanceConfig(tolerance=0.002))
    for i in range(2500):
        push = np.array([4.0 * i * 0.001, 0.0, 0.0])
        d.xfrc_applied[robot.trunk, :3] = push
        rec = _step(robot, d, meter, ((d.xipos[robot.trunk].copy(), push),))
        if rec.flag:
            break
    assert rec.flag
    dp = np.array(rec.correction)
    # Back towards the heel, ending on the boundary of the flat soles.
    assert dp[0] < 0
    assert np.linalg.norm(dp) == pytest.approx(-rec.fzmp_margin, rel=1e-9)
    end = (rec.fzmp[0] + dp[0], rec.fzmp[1] + dp[1])
    from tests import support_reference as support
    assert support.signed_distance(end, rec.flat_polygon) == pytest.approx(0.0, abs=1e-9)


def test_support_polygon_of_both_feet_and_of_one_foot(robot):
    d = _settled(robot)
    meter = BalanceMeter(robot.model, robot.frame)
    rec = _step(robot, d, meter)
    xs = [p[0] for p in rec.polygon]
    ys = [p[1] for p in rec.polygon]
    # Both soles flat: the hull of their 8 corners spans both feet (0.10 m x 0.156 m).
    assert len(rec.polygon) == 4
    assert max(xs) - min(xs) == pytest.approx(0.10, abs=0.002)
    assert max(ys) - min(ys) == pytest.approx(0.096 + 0.06, abs=0.002)
    flat_left = meter.measure(d, (True, False))
    ys = [p[1] for p in flat_left.flat_polygon]
    assert min(ys) == pytest.approx(0.018, abs=0.002) and max(ys) == pytest.approx(0.078, abs=0.002)



# -- the yardstick that sees every tip (load-bearing support, steady rolls, edge time, sole tilt) --


def _pushed(robot, meter, push_of_t, seconds):
    """Step a settled robot under a trunk push ``push_of_t(t, d)`` [N]; the records until a fall."""
    d = _settled(robot)
    records = []
    for i in range(int(seconds * 1000)):
        push = np.array([push_of_t(i * 0.001, d), 0.0, 0.0])
        d.xfrc_applied[robot.trunk, :3] = push
        records.append(_step(robot, d, meter, ((d.xipos[robot.trunk].copy(), push),)))
        if math.acos(d.xmat[robot.trunk].reshape(3, 3)[2, 2]) > 0.8:
            break
    return records, i * 0.001


def test_an_edge_with_a_lightly_touching_corner_is_an_edge_and_is_flagged(robot):
    # A growing push rolls both soles onto their toes while the heels still touch, lightly: all
    # the contacts span an area, the ones bearing load lie on the toe line.
    meter = BalanceMeter(robot.model, robot.frame)
    records, fell = _pushed(robot, meter, lambda t, d: 4.0 * t, 4.0)
    light = [k for k, r in enumerate(records) if r.edge and len(r.polygon) > 2]
    assert light, "never on an edge with a corner touching"
    flagged = [k for k in light if records[k].flag]
    assert flagged and flagged[0] * 0.001 < fell - 0.3
    assert all(max(p[0] for p in records[k].polygon) > 0.04 for k in flagged)  # on the toes


def test_a_steady_roll_onto_the_toes_is_flagged_before_the_fall(robot):
    # A push held so that the stance feet roll onto their toes at a steady 0.1-0.3 rad/s: the
    # foot hardly accelerates, so only its rolling counts.
    foot = robot.model.body("left_foot").id

    state = {"F": 0.0}

    def holding(t, d):
        if t < 1.0:
            state["F"] = 8.0 * t
        else:  # hold the toes' roll rate at 0.2 rad/s
            state["F"] = min(20.0, max(0.0, state["F"] + 2.0 * (0.2 - abs(d.cvel[foot, 1]))))
        return state["F"]

    for config, steady_flagged in ((BalanceConfig(), True), (BalanceConfig(roll_stop_s=math.inf), False)):
        records, fell = _pushed(robot, BalanceMeter(robot.model, robot.frame, config), holding, 4.0)
        steady = records[1200:1600]  # t = 1.2-1.6 s: on the toes, rolling steadily
        assert all(r.edge for r in steady)
        assert all(r.flag for r in steady) is steady_flagged
        assert fell > 1.9  # the fall comes after


def test_a_flat_footed_sway_has_no_edge_time_and_no_flag(motions_dir):
    from sim.motion import read_motion
    from sim.runner import run

    summary = run(read_motion(motions_dir / "sway.xml")).summary
    assert summary.edge_time_s == 0.0 and summary.edge_events == 0 and summary.fzmp_episodes == 0


@pytest.mark.parametrize("tilt_deg", [2.0, 5.0])
def test_the_sole_tilt_matches_a_posed_tilt(robot, tilt_deg):
    from sim.record import Trace
    from sim.summary import max_loaded_tilt

    # the whole robot rolled about x by tilt_deg, its right sole's outer edge touching the floor
    d = mujoco.MjData(robot.model)
    robot.place(d, initial_pose())
    half = math.radians(tilt_deg) / 2
    d.qpos[3:7] = (math.cos(half), math.sin(half), 0.0, 0.0)
    mujoco.mj_forward(robot.model, d)
    lowest = min(d.geom_xpos[g][2] - abs(d.geom_xmat[g].reshape(3, 3)[2, 1]) * robot.model.geom_size[g][1]
                 - abs(d.geom_xmat[g].reshape(3, 3)[2, 2]) * robot.model.geom_size[g][2]
                 for g in (robot.model.geom("left_sole").id, robot.model.geom("right_sole").id))
    d.qpos[2] -= lowest + 0.0005  # 0.5 mm into the floor: a contact that carries load
    mujoco.mj_forward(robot.model, d)
    mujoco.mj_rnePostConstraint(robot.model, d)
    rec = BalanceMeter(robot.model, robot.frame).measure(d, (True, True))
    assert rec.sole_tilt == pytest.approx((tilt_deg, tilt_deg), abs=0.1)
    assert max(rec.foot_force) > 1.25
    trace = Trace.allocate(1, 22, "qrio")
    trace.foot_force[0], trace.flat[0], trace.sole_tilt[0] = rec.foot_force, True, rec.sole_tilt
    assert max_loaded_tilt(trace, 1.25) == pytest.approx(tilt_deg, abs=0.1)


def test_hoap2_standing_on_both_heels_rear_edges_is_on_an_edge_in_both_engines():
    """HOAP-2 in exp4-strong's 6.5 N head wind rocks back onto both heels at the start of its walk
    (0.054-0.242 s on the Webots-like servo): both feet loaded, the soles tilted about half a
    degree, the bearing contacts within a fraction of a millimetre of one line across both heels.
    With ``line_tol`` that is an edge (the robot can rotate about it), in both engines alike; the
    exact test saw an area."""
    from dataclasses import replace

    from sim.experiments import preset
    from sim.motion import read_motion
    from sim.runner import run

    p = preset("exp4-strong", "hoap2")
    motion, config = read_motion(p.motion_path), p.spec().run_config()
    assert config.balance.line_tol == 0.001
    fast, ref = run(motion, config, engine="rollout"), run(motion, config, engine="step")
    assert np.array_equal(fast.trace.edge, ref.trace.edge) and fast.summary == ref.summary
    tr = fast.trace
    stand = (tr.t >= 0.06) & (tr.t <= 0.24)
    assert tr.edge[stand].mean() > 0.95
    assert (tr.foot_force[stand] > 10.0).all()  # both feet bear the robot
    assert tr.sole_tilt[stand].max() > 0.4  # rocked back onto the heels
    exact = run(motion, replace(config, balance=BalanceConfig(line_tol=0.0)))
    assert not exact.trace.edge[stand].any()
    assert fast.summary.edge_time_s > exact.summary.edge_time_s + 0.15
