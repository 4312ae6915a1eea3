"""ZMP from link dynamics (Eqs. 2.9-2.15) against contact forces, on the real model."""

import math

import mujoco
import numpy as np
import pytest

from sim.robot import initial_pose
from sim.robots.qrio.table import JOINT_INDEX
from sim.zmp import GroundFrame, MultibodyZmp, center_of_mass, foot_contacts, zmp, zmp_from_wrench

G = 9.81


def _settled(robot, seconds=1.0):
    d = mujoco.MjData(robot.model)
    robot.place(d, initial_pose())
    for _ in range(int(seconds / robot.model.opt.timestep)):
        mujoco.mj_step(robot.model, d)
    return d


def _contacts(robot, d):
    m = robot.model
    return foot_contacts(m, d, robot.frame, m.geom("floor").id, (m.geom("left_sole").id, m.geom("right_sole").id))


def test_zmp_matches_cop_during_flat_footed_torso_and_arm_sway(robot):
    """Newton-Euler with every term kept: the ZMP is the CoP. Measured: median 0.003 mm, max 0.02 mm."""
    m = robot.model
    d = _settled(robot)
    mz = MultibodyZmp(m)
    q0 = initial_pose()
    errors, simple_errors = [], []
    for i in range(3000):
        t = i * 0.001
        q = q0.copy()
        q[JOINT_INDEX["back_1"]] += 0.15 * math.sin(2 * math.pi * 0.5 * t)
        q[JOINT_INDEX["back_2"]] += 0.1 * math.sin(2 * math.pi * 0.5 * t)
        q[JOINT_INDEX["left_shoulder_1"]] += 0.6 * math.sin(2 * math.pi * 0.8 * t)
        d.ctrl[:] = q
        mujoco.mj_step(m, d)
        mujoco.mj_rnePostConstraint(m, d)
        state = mz.body_state(d, robot.frame)
        cop = _contacts(robot, d).cop()
        assert cop is not None and d.ncon == 8, "feet must stay flat in this motion"
        errors.append(math.dist(zmp(state), cop))
        simple_errors.append(math.dist(zmp(state, rotational=False), cop))
    assert np.median(errors) < 1e-5
    assert max(errors) < 1e-4
    # The thesis' simplified ZMP (no link inertia terms) is visibly off during the same sway.
    assert max(simple_errors) > 3 * max(errors)


@pytest.mark.parametrize("force", [2.0, -2.0])
def test_constant_horizontal_push_moves_zmp_by_f_h_over_mg(robot, force):
    m = robot.model
    mz = MultibodyZmp(m)
    d0 = _settled(robot)
    mujoco.mj_rnePostConstraint(m, d0)
    x0 = zmp(mz.body_state(d0, robot.frame))[0]
    com0 = center_of_mass(d0, robot.frame)[0]
    d = _settled(robot)
    d.xfrc_applied[robot.trunk, 0] = force
    for _ in range(1500):
        mujoco.mj_step(m, d)
    mujoco.mj_rnePostConstraint(m, d)
    point = d.xipos[robot.trunk].copy()
    push = np.array([force, 0.0, 0.0])
    state = mz.body_state(d, robot.frame)
    x = zmp(state, external=((point, push),))[0]
    mass = float(m.body_mass.sum())
    expected = force * point[2] / (mass * G)
    lean = center_of_mass(d, robot.frame)[0] - com0
    # The push at trunk height h moves the ZMP by about F h / (m g), the same way as the push;
    # the servos' compliance lets the robot lean into it too, which adds the CoM's shift
    # (measured: 14.4 mm in all, 2.2 mm of it lean, for 12.3 mm of F h / (m g) at 2 N).
    assert math.copysign(1, x - x0) == math.copysign(1, force)
    assert x - x0 == pytest.approx(expected, rel=0.25)
    assert (x - x0) - lean == pytest.approx(expected, rel=0.06)  # residual sway: measured 3.6%
    # ... and that ZMP (Eq. 2.14 with the applied force) is where the contact forces act.
    assert math.dist(zmp(state, external=((point, push),)), _contacts(robot, d).cop()) < 5e-4


def test_standing_zmp_is_under_the_centre_of_mass(robot):
    d = _settled(robot)
    mujoco.mj_rnePostConstraint(robot.model, d)
    state = MultibodyZmp(robot.model).body_state(d, robot.frame)
    com = center_of_mass(d, robot.frame)
    assert math.dist(zmp(state), com[:2]) < 5e-4
    assert float(state.mass @ state.pos[:, 2]) / float(state.mass.sum()) == pytest.approx(com[2], abs=1e-9)


def test_zmp_from_wrench_known_answer_and_free_fall():
    # 10 N straight down through (0.1, -0.2): the ZMP is that point.
    force = np.array([0.0, 0.0, 10.0])
    moment = np.cross(np.array([0.1, -0.2, 0.0]), force)
    assert zmp_from_wrench(moment, force) == pytest.approx((0.1, -0.2))
    assert all(math.isnan(v) for v in zmp_from_wrench(moment, np.zeros(3)))


def test_ground_frame_on_a_slope():
    frame = GroundFrame.from_slope(0.063)
    down = frame.to_ground(np.array([0.0, 0.0, -G]))
    # Gravity has a downhill (+x) component in the plane's frame.
    assert down[0] == pytest.approx(G * math.sin(0.063))
    assert frame.to_world(frame.to_ground(np.array([1.0, 2.0, 3.0]))) == pytest.approx([1, 2, 3])
    with pytest.raises(ValueError, match="slope"):
        GroundFrame.from_slope(float("nan"))


def _contact_wrench_zmp(model, data, floor, soles):
    """The point of zero horizontal moment of the floor-sole contact forces' own wrench [m]."""
    force, moment = np.zeros(3), np.zeros(3)
    f6 = np.zeros(6)
    for i in range(data.ncon):
        con = data.contact[i]
        if {int(con.geom1), int(con.geom2)} not in ({floor, soles[0]}, {floor, soles[1]}):
            continue
        mujoco.mj_contactForce(model, data, i, f6)
        frame = con.frame.reshape(3, 3)  # rows: the contact frame's axes, world
        f = frame.T @ f6[:3]
        if int(con.geom1) != floor:  # the force on geom2 by geom1: on the sole by the floor
            f = -f
        force += f
        moment += np.cross(con.pos, f)
    return zmp_from_wrench(moment, force)


@pytest.mark.parametrize("rne_after_step", [False, True])
def test_the_walks_zmp_is_the_contact_forces_own_point_when_all_terms_are_the_steps_start(
        robot, motions_dir, rne_after_step):
    from sim.motion import read_motion
    from sim.runner import RunConfig, motion_targets

    model = robot.model
    _, q = motion_targets(read_motion(motions_dir / "walk.xml"), RunConfig(), 0.001)
    data = mujoco.MjData(model)
    robot.place(data, q[0])
    for _ in range(1000):
        mujoco.mj_step(model, data)
    zm = MultibodyZmp(model)
    floor = model.geom("floor").id
    soles = (model.geom("left_sole").id, model.geom("right_sole").id)
    worst = 0.0
    for row in q[:4000]:  # 4 s: the first steps of the walk, heel strikes and toe-offs
        data.ctrl[:] = row
        mujoco.mj_step(model, data)
        if rne_after_step:  # what the runner did before: the step's end velocity mixed in
            mujoco.mj_rnePostConstraint(model, data)
        force, moment, _, _ = zm.wrench_sums(data)
        if force[2] < 1.0:
            continue
        a = zmp_from_wrench(np.array(moment), np.array(force))
        b = _contact_wrench_zmp(model, data, floor, soles)
        worst = max(worst, math.hypot(a[0] - b[0], a[1] - b[1]))
    if rne_after_step:
        assert worst > 1e-4  # measured 0.8 mm over the whole walk
    else:
        assert worst < 5e-6  # measured 2.3 um over the whole walk
