"""The MJCF of the QRIO-like robot against Tables 3.1-3.3."""

import mujoco
import numpy as np
import pytest

from sim.robot import Robot, initial_pose
from sim.robots.qrio import builder, table
from sim.robots.qrio.table import JOINT_NAMES, JOINTS

# Table 3.3, typed in again from the thesis so a slip in sim/robots/qrio/table.py cannot pass unseen.
TABLE_3_3 = {
    "back_1": (-1.0, 2.0), "back_2": (-0.5, 0.5),
    "left_hip_1": (-1.4, 1.7), "left_hip_2": (-0.9, 1.6), "left_hip_3": (-0.5, 1.0),
    "left_knee": (-0.2, 2.5), "left_ankle_1": (-0.7, 0.7), "left_ankle_2": (-0.7, 0.7),
    "right_hip_1": (-1.4, 1.7), "right_hip_2": (-0.9, 1.6), "right_hip_3": (-0.5, 1.0),
    "right_knee": (-0.2, 2.5), "right_ankle_1": (-0.7, 0.7), "right_ankle_2": (-0.7, 0.7),
    "left_shoulder_1": (-3.14, 3.14), "left_shoulder_2": (0.0, 3.14), "left_elbow": (0.0, 2.8),
    "right_shoulder_1": (-3.14, 3.14), "right_shoulder_2": (0.0, 3.14), "right_elbow": (0.0, 2.8),
    "neck": (-2.0, 2.0), "neck_tilt": (-0.3, 1.1),
}


def test_joint_names_and_limits_equal_table_3_3(robot):
    m = robot.model
    hinges = {m.joint(j).name: tuple(m.jnt_range[j]) for j in range(m.njnt)
              if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE}
    assert set(hinges) == set(TABLE_3_3)
    assert len(hinges) == 22
    for name, (lo, hi) in TABLE_3_3.items():
        assert hinges[name] == pytest.approx((lo, hi), abs=1e-12), name
    assert [j.name for j in JOINTS] == list(TABLE_3_3)


def test_total_mass_is_table_3_1(robot):
    assert float(robot.model.body_mass.sum()) == pytest.approx(6.373, rel=0.005)
    assert robot.model.body("body").mass[0] == pytest.approx(3.05)
    assert robot.model.body("head").mass[0] == pytest.approx(0.4)


def test_free_base_and_one_servo_per_joint(robot):
    m = robot.model
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert m.nu == 22
    for k, name in enumerate(JOINT_NAMES):
        assert m.actuator(k).name == name
        lo, hi = m.actuator_ctrlrange[k]
        band = 0.1  # maxVelocity / P = 10 / 100: the servo reference's reach beyond the range
        assert (lo + band, hi - band) == pytest.approx(TABLE_3_3[name])
        assert tuple(m.jnt_range[m.joint(name).id]) == pytest.approx(TABLE_3_3[name])
        assert m.actuator_forcerange[k] == pytest.approx((-table.TORQUE_LIMIT, table.TORQUE_LIMIT))


def test_generator_reproduces_committed_file():
    assert builder.MODEL_PATH.read_text() == builder.build_mjcf()


def test_robot_stands_0_58_m_tall_with_four_contacts_per_sole(robot):
    m = robot.model
    d = mujoco.MjData(m)
    robot.place(d, np.zeros(22))
    top = d.geom_xpos[m.geom("head_vis").id][2] + m.geom_size[m.geom("head_vis").id][2]
    assert top == pytest.approx(0.579, abs=0.005)
    robot.place(d, initial_pose())
    for _ in range(200):
        mujoco.mj_step(m, d)
    soles = [m.geom("left_sole").id, m.geom("right_sole").id]
    per_sole = [sum(1 for i in range(d.ncon) if s in (d.contact.geom[i][0], d.contact.geom[i][1])) for s in soles]
    assert per_sole == [4, 4]


def test_slope_tilts_the_floor_and_the_robot_stands_on_it():
    robot = Robot.load(slope=0.063)
    m = robot.model
    d = mujoco.MjData(m)
    robot.place(d, initial_pose())
    normal = d.geom_xmat[m.geom("floor").id].reshape(3, 3)[:, 2]
    # Downhill along +x: the normal leans forward by the slope.
    assert normal[0] == pytest.approx(np.sin(0.063), abs=1e-9)
    for _ in range(300):
        mujoco.mj_step(m, d)
    assert d.ncon == 8


def test_the_limbs_are_coloured_so_a_leg_is_told_from_an_arm_and_left_from_right(robot):
    m = robot.model
    rgba = {name: tuple(m.geom(f"{name}_vis").rgba) for name in
            ("left_thigh", "left_shank", "right_thigh", "left_upper_arm", "right_lower_arm", "body", "head")}
    assert rgba["left_thigh"] == rgba["left_shank"]  # one colour a limb
    assert len({rgba["left_thigh"], rgba["right_thigh"], rgba["left_upper_arm"], rgba["right_lower_arm"],
                rgba["body"]}) == 5
    for name in ("body", "head"):  # the torso and head stay light grey
        r, g, b, _ = rgba[name]
        assert min(r, g, b) > 0.8 and max(r, g, b) - min(r, g, b) < 0.05
    # colours only: no visual geom collides
    assert all(m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
               for g in range(m.ngeom) if m.geom(g).name.endswith("_vis"))
