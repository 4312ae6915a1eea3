"""The cost benchmark (sim.bench) runs, and the hot path's shortcuts agree with the reference code."""

import math
import random

import mujoco
import numpy as np
import pytest

from sim import bench
from sim.balance import BalanceMeter
from sim.record import Trace
from sim.robot import Robot, initial_pose
from sim.robots.qrio.table import JOINT_INDEX
from sim.zmp import MultibodyZmp, foot_contacts, ground_wrench
from tests import support_reference as support

KEYS = ["mj_step_us", "measure_us", "run_step_us", "regular_ratio"]


def test_measure_costs_in_a_short_run_gives_every_figure_positive():
    costs = bench.measure_costs(seconds=0.3)
    for key in KEYS + ["measure_fields_us", "controller_run_step_us", "controller_ratio"]:
        assert key in costs
        assert math.isfinite(costs[key]) and costs[key] > 0.0, (key, costs[key])


def _swaying_states(robot, steps=1500, every=25, push=(1.5, -0.5, 0.3)):
    """States of a torso-and-arm sway under a trunk push, after mj_rnePostConstraint."""
    m = robot.model
    d = mujoco.MjData(m)
    robot.place(d, initial_pose())
    for _ in range(500):
        mujoco.mj_step(m, d)
    d.xfrc_applied[robot.trunk, :3] = push
    q0 = initial_pose()
    for i in range(steps):
        t = i * 0.001
        q = q0.copy()
        q[JOINT_INDEX["back_1"]] += 0.3 * math.sin(2 * math.pi * 0.7 * t)
        q[JOINT_INDEX["left_shoulder_1"]] += 1.0 * math.sin(2 * math.pi * 1.3 * t)
        d.ctrl[:] = q
        mujoco.mj_step(m, d)
        mujoco.mj_rnePostConstraint(m, d)
        if i % every == 0:
            yield d


@pytest.mark.parametrize("slope", [0.0, 0.063])
def test_mujoco_link_wrench_sums_equal_the_per_link_equations(slope):
    robot = Robot.load(slope)
    mz = MultibodyZmp(robot.model)
    meter = BalanceMeter(robot.model, robot.frame)
    for d in _swaying_states(robot):
        state = mz.body_state(d, robot.frame)
        moment, force = ground_wrench(state)
        simple, _ = ground_wrench(state, rotational=False)
        f, n, s, com = (meter._to_ground(v) if slope else v for v in mz.wrench_sums(d))
        assert np.allclose(f, force, rtol=0, atol=1e-9)
        assert np.allclose(n, moment, rtol=0, atol=1e-9)
        assert np.allclose(s, simple, rtol=0, atol=1e-9)
        assert np.allclose(com, state.mass @ state.pos / mz.total_mass, rtol=0, atol=1e-12)


def test_contact_pass_reads_what_foot_contacts_reads(robot):
    m = robot.model
    meter = BalanceMeter(m, robot.frame)
    for d in _swaying_states(robot):
        ref = foot_contacts(m, d, robot.frame, meter.floor, meter.sole_geoms)
        forces, cop = meter._contact_pass(d)
        assert forces == pytest.approx((ref.foot_force(0), ref.foot_force(1)), abs=1e-12)
        assert cop == pytest.approx(ref.cop() or (math.nan, math.nan), abs=1e-12, nan_ok=True)
        k = int(meter._valid[0].sum())  # the stage's contact buffer: the points in contact order
        assert k == len(ref.points) and meter._valid[0, :k].all()
        assert np.array_equal(meter._pts[0, :k], ref.points)


def _sole_rectangle(meter, d, foot):
    """The sole's full rectangle on the ground plane, where the foot is now (the reference)."""
    g = meter.sole_geoms[foot]
    centre = d.geom_xpos[g] @ meter.frame.rotation
    axis = d.geom_xmat[g].reshape(3, 3)[:, 0] @ meter.frame.rotation
    return support.rectangle((float(centre[0]), float(centre[1])), math.atan2(axis[1], axis[0]), *meter.sole_half)


def test_flat_polygon_equals_the_hull_of_the_sole_rectangles(robot):
    meter = BalanceMeter(robot.model, robot.frame)
    for d in _swaying_states(robot, steps=500):
        for flat in ((True, True), (True, False), (False, True), (False, False)):
            corners = [c for k in (0, 1) if flat[k] for c in _sole_rectangle(meter, d, k)]
            assert meter.measure(d, flat).flat_polygon == support.convex_hull(corners)


def test_spans_area_is_whether_the_hull_has_more_than_two_vertices():
    rng = random.Random(7)
    sets = [[], [(0.0, 0.0)], [(0.0, 0.0), (1.0, 1.0)], [(0.0, 0.0)] * 4,
            [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (3.0, 0.0)],
            [(0.0, 0.0), (1.0, 0.0), (2.0, 1e-13)], [(0.0, 0.0), (1.0, 0.0), (2.0, 1e-8)]]
    for _ in range(3000):
        n = rng.randint(0, 9)
        base = rng.choice([0.0, 1e-13, 1e-9, 1.0])
        sets.append([(rng.choice([0.0, 0.1, rng.random()]), rng.choice([0.0, base * rng.random(), rng.random()]))
                     for _ in range(n)])
    for pts in sets:
        assert support.spans_area(pts) == (len(support.convex_hull(pts)) > 2), pts


def test_measure_gives_the_row_measure_into_writes_in_a_run(robot):
    one, run = BalanceMeter(robot.model, robot.frame), BalanceMeter(robot.model, robot.frame)
    states = 12
    trace = Trace.allocate(states, 0, "qrio")
    trace.flat[:] = True
    for k, d in enumerate(_swaying_states(robot, steps=300)):
        rec = one.measure(d, (True, True), ((d.xipos[robot.trunk].copy(), np.array([1.5, -0.5, 0.3])),))
        run.measure_into(trace, k, d, ((d.xipos[robot.trunk].copy(), (1.5, -0.5, 0.3)),))
        assert rec == trace.row(k)
    assert k == states - 1


def test_the_bearing_contacts_are_those_with_a_share_of_the_load(robot):
    m = robot.model
    meter = BalanceMeter(m, robot.frame)
    for d in _swaying_states(robot, steps=500):
        ref = foot_contacts(m, d, robot.frame, meter.floor, meter.sole_geoms)
        meter._contact_pass(d)
        bearing = meter._pts[0][meter._valid[0] & meter._bearing[0]]
        total = float(ref.normal.sum()) if len(ref.points) else 0.0
        want = [tuple(p) for p, n in zip(ref.points.tolist(), ref.normal.tolist()) if n >= 0.01 * total] \
            if total > 1e-9 else []
        assert np.allclose(bearing.reshape(-1, 2), np.array(want).reshape(-1, 2), atol=1e-12, rtol=0)
