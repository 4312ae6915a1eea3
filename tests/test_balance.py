"""The FZMP flag (sim.balance) on the real model: silent when balanced, fires when the foot tips."""

import math

import mujoco
import numpy as np
import pytest

from sim.balance import BalanceConfig, BalanceMeter
from sim.joints import JOINT_INDEX
from sim.robot import initial_pose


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
    from sim import support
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

