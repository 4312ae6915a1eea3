"""The MJCF of HOAP-2 against the Webots model's data (/work/shared/notes/hoap2.md, from Hoap2.proto)."""

import math

import mujoco
import numpy as np
import pytest

from sim.robots import robot_spec
from sim.robots.hoap2 import INITIAL_POSE, ROBOT, builder
from sim.robots.hoap2.table import JOINTS, WEBOTS_MOTORS

# The note's joint table, typed in again [deg] so a slip in sim/robots/hoap2/table.py cannot pass unseen.
# (lower, upper, world axis at the zero pose); the right side's axes are written as the left's in
# the proto; its yaw, hip roll and shoulder-2 limits mirror.
X, Y, Z = (1, 0, 0), (0, 1, 0), (0, 0, 1)
NOTE_TABLE = {
    "back_1": (-1, 90, Y),  # the proto's pelvis-from-torso axis 0 -1 0, seen from the pelvis
    "left_hip_1": (-31, 91, Z), "left_hip_3": (-82, 71, Y), "left_hip_2": (-21, 31, X),
    "left_knee": (-1, 130, Y), "left_ankle_1": (-61, 61, Y), "left_ankle_2": (-25, 25, X),
    "right_hip_1": (-91, 31, Z), "right_hip_3": (-82, 71, Y), "right_hip_2": (-31, 21, X),
    "right_knee": (-1, 130, Y), "right_ankle_1": (-61, 61, Y), "right_ankle_2": (-25, 25, X),
    "left_shoulder_1": (-91, 151, Y), "left_shoulder_2": (-1, 96, Z), "left_shoulder_3": (-91, 91, X),
    "left_elbow": (-115, 1, Y), "left_hand_1": (-60, 60, X),
    "right_shoulder_1": (-91, 151, Y), "right_shoulder_2": (-96, 1, Z), "right_shoulder_3": (-91, 91, X),
    "right_elbow": (-115, 1, Y), "right_hand_1": (-60, 60, X),
    "neck": (-60, 60, Z), "neck_tilt": (-15, 60, Y),
}
# The proto's radians are these degrees rounded to 4 decimals (at most 5e-5 off).
LIMIT_TOL = 1e-4

# Joint positions in the waist (pelvis) frame at the zero pose, from the note's offsets.
ANCHORS = {
    "back_1": (0, 0, 0), "left_hip_1": (-0.034, 0.039, -0.055), "left_knee": (-0.034, 0.039, -0.155),
    "left_ankle_2": (-0.034, 0.039, -0.255), "right_ankle_1": (-0.034, -0.039, -0.255),
    "left_shoulder_1": (-0.034, 0.0995, 0.09), "right_shoulder_3": (-0.034, -0.0995, 0.09),
    "left_elbow": (0.067, 0.0995, 0.09), "right_hand_1": (0.167, -0.0995, 0.09),
    "neck": (-0.034, 0, 0.09), "neck_tilt": (-0.026, 0, 0.171),
}
LIMB_MASSES = {  # the note's headline [kg]: subtree root -> mass
    "left_hip_yaw_link": 1.264, "right_hip_yaw_link": 1.264,
    "left_shoulder_pitch_link": 0.834, "right_shoulder_pitch_link": 0.836, "neck_link": 0.088,
}
NAMES = [j.name for j in JOINTS]


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(builder.MODEL_PATH))


def _qadr(m):
    return np.array([m.jnt_qposadr[m.joint(n).id] for n in NAMES])


def _pose(m, d, angles: dict) -> None:
    """Zero pose except ``angles``, base at its default (level, at the standing height)."""
    mujoco.mj_resetData(m, d)
    for name, value in angles.items():
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
    mujoco.mj_kinematics(m, d)


def _place_initial(m, d) -> np.ndarray:
    """The initial pose on the floor: lowest sole site at z = 0, at rest, ctrl held."""
    q = ROBOT.pose()
    mujoco.mj_resetData(m, d)
    d.qpos[_qadr(m)] = q
    mujoco.mj_kinematics(m, d)
    d.qpos[2] -= min(d.site_xpos[m.site(f"{s}_sole_site").id][2] for s in ("left", "right"))
    d.ctrl[:] = q
    mujoco.mj_forward(m, d)
    return q


def test_generator_reproduces_committed_file():
    text = builder.build_mjcf()
    assert builder.MODEL_PATH.read_text() == text
    assert mujoco.MjModel.from_xml_string(text).nu == 25


def test_robot_spec_is_registered_and_maps_the_webots_motors():
    assert robot_spec("hoap2") is ROBOT
    assert ROBOT.model_path == builder.MODEL_PATH and ROBOT.timestep == builder.TIMESTEP == 0.001
    assert WEBOTS_MOTORS["left_hip_3"] == "lleg_joint_3" and WEBOTS_MOTORS["left_hip_2"] == "lleg_joint_2"
    assert WEBOTS_MOTORS["right_ankle_2"] == "rleg_joint_6" and WEBOTS_MOTORS["right_hand_1"] == "rarm_joint_5"
    assert WEBOTS_MOTORS["back_1"] == "body_joint_1" and WEBOTS_MOTORS["neck_tilt"] == "head_joint_2"
    assert set(WEBOTS_MOTORS) == set(NAMES) and len(set(WEBOTS_MOTORS.values())) == 25


def test_joint_names_order_and_limits_equal_the_note(model):
    m = model
    assert NAMES == list(NOTE_TABLE)
    assert m.njnt == 26 and m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m.joint(0).name == "root"
    hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert sorted(m.joint(j).name for j in hinges) == sorted(NOTE_TABLE)
    for k, (name, (lo, hi, _)) in enumerate(NOTE_TABLE.items()):
        expected = (math.radians(lo), math.radians(hi))
        assert tuple(m.joint(name).range) == pytest.approx(expected, abs=LIMIT_TOL), name
        assert (JOINTS[k].lower, JOINTS[k].upper) == pytest.approx(expected, abs=LIMIT_TOL), name
        assert m.actuator(k).name == name and m.actuator_trnid[k, 0] == m.joint(name).id
        # widened by maxVelocity / P = 0.5 rad, the servo reference's reach (sim.motors)
        lo, hi = m.joint(name).range
        assert tuple(m.actuator_ctrlrange[k]) == pytest.approx((lo - 0.5, hi + 0.5), abs=1e-5)
        assert tuple(m.actuator_forcerange[k]) == (-9.0, 9.0)


def test_world_axes_and_anchors_at_the_zero_pose_equal_the_note(model):
    m = model
    d = mujoco.MjData(m)
    _pose(m, d, {})
    waist = d.xpos[m.body("waist").id]
    for name, (_, _, axis) in NOTE_TABLE.items():
        assert d.xaxis[m.joint(name).id] == pytest.approx(axis, abs=1e-12), name
    for name, pos in ANCHORS.items():
        assert d.xanchor[m.joint(name).id] - waist == pytest.approx(pos, abs=1e-9), name


def test_total_and_limb_masses_equal_the_note(model):
    m = model
    assert float(m.body_mass.sum()) == pytest.approx(7.160, rel=0.005)
    assert m.body("body").mass[0] == pytest.approx(2.376, rel=0.01)
    assert m.body("waist").mass[0] == pytest.approx(0.498, rel=0.01)
    for root, mass in LIMB_MASSES.items():
        assert m.body_subtreemass[m.body(root).id] == pytest.approx(mass, rel=0.01), root
    # The sole plate is merged into the foot: 0.136753 + 0.02 kg.
    assert m.body("left_foot").mass[0] == pytest.approx(0.156753, abs=1e-9)


def test_sole_plate_merge_by_parallel_axis():
    a = builder.Inertial(1.0, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0, 0.0, 0.0, 0.0))
    b = builder.Inertial(1.0, (2.0, 0.0, 0.0), (1.0, 1.0, 1.0, 0.0, 0.0, 0.0))
    c = builder.combine([a, b])
    assert c.mass == 2.0 and c.com == pytest.approx((1.0, 0.0, 0.0))
    assert c.inertia == pytest.approx((2.0, 4.0, 4.0, 0.0, 0.0, 0.0))  # 2 x (1 + 1 kg x 1 m^2) about y, z


def _site(m, d, name):
    return d.site_xpos[m.site(name).id].copy()


def test_joint_signs_are_the_webots_models(model):
    m = model
    d = mujoco.MjData(m)
    _pose(m, d, {})
    foot0 = {s: _site(m, d, f"{s}_sole_site") for s in ("left", "right")}
    head0 = d.xpos[m.body("head").id].copy()

    _pose(m, d, {"left_hip_3": 0.3})  # hip pitch + swings the leg back
    assert _site(m, d, "left_sole_site")[0] < foot0["left"][0] - 0.05
    _pose(m, d, {"left_knee": 0.5})  # knee + bends: the foot goes back and up
    foot = _site(m, d, "left_sole_site")
    assert foot[0] < foot0["left"][0] - 0.03 and foot[2] > foot0["left"][2] + 0.01
    _pose(m, d, {"left_ankle_1": 0.3})  # ankle pitch + tips the toe down
    assert d.geom_xmat[m.geom("left_sole").id].reshape(3, 3)[2, 0] < -0.25
    for side in ("left", "right"):  # hip roll + moves the foot toward +y, on either side
        _pose(m, d, {f"{side}_hip_2": 0.2})
        assert _site(m, d, f"{side}_sole_site")[1] > foot0[side][1] + 0.03
    _pose(m, d, {"left_shoulder_1": math.pi / 2})  # shoulder pitch +90: the arm hangs
    hanging = d.xpos[m.body("left_hand").id].copy()
    shoulder = d.xanchor[m.joint("left_shoulder_1").id].copy()
    assert hanging[2] < shoulder[2] - 0.19 and abs(hanging[0] - shoulder[0]) < 1e-9
    _pose(m, d, {"left_shoulder_1": math.pi / 2, "left_elbow": -0.5})  # elbow - bends (hand forward)
    hand = d.xpos[m.body("left_hand").id]
    assert hand[0] > hanging[0] + 0.04 and np.linalg.norm(hand - shoulder) < np.linalg.norm(hanging - shoulder)
    _pose(m, d, {"neck_tilt": 0.3})  # neck pitch + looks down
    assert d.xmat[m.body("head").id].reshape(3, 3)[2, 0] < -0.25
    _pose(m, d, {"back_1": 0.3})  # waist + bends the torso forward: the head moves +x
    assert d.xpos[m.body("head").id][0] > head0[0] + 0.04


def test_only_the_soles_collide_and_sit_0_0405_below_the_ankle(model):
    m = model
    colliding = {m.geom(g).name for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]}
    assert colliding == {"left_sole", "right_sole", "floor"}
    assert m.geom("floor").contype[0] == 0 and m.geom("floor").conaffinity[0] == 1
    d = mujoco.MjData(m)
    _pose(m, d, {})
    for side in ("left", "right"):
        g = m.geom(f"{side}_sole").id
        assert m.geom_contype[g] == 1 and m.geom_conaffinity[g] == 0
        bottom = d.geom_xpos[g] - d.geom_xmat[g].reshape(3, 3)[:, 2] * m.geom_size[g][2]
        ankle = d.xanchor[m.joint(f"{side}_ankle_2").id]
        assert ankle[2] - bottom[2] == pytest.approx(0.0405, abs=1e-9)
        assert _site(m, d, f"{side}_sole_site") == pytest.approx(bottom, abs=1e-9)
        assert tuple(2 * m.geom_size[g]) == pytest.approx((0.094, 0.062, 0.015))


def test_initial_pose_is_a_level_crouch_with_hanging_arms(model):
    m = model
    d = mujoco.MjData(m)
    q = _place_initial(m, d)
    assert np.all(q >= ROBOT.lower) and np.all(q <= ROBOT.upper)
    assert INITIAL_POSE["left_knee"] == pytest.approx(math.radians(40))
    waist = d.xmat[m.body("waist").id].reshape(3, 3)
    for side in ("left", "right"):
        sole_z = d.geom_xmat[m.geom(f"{side}_sole").id].reshape(3, 3)[:, 2]
        assert math.acos(min(1.0, sole_z @ waist[:, 2])) < 0.01, side
    # Waist axis over the soles: 0.055 + 2 x 0.1 cos 20 deg + 0.0405 = 0.28344 (the note: ~0.283).
    height = d.xpos[m.body("waist").id][2]
    assert height == pytest.approx(0.055 + 0.2 * math.cos(math.radians(20)) + 0.0405, abs=1e-6)
    assert height == pytest.approx(0.283, abs=0.01)
    for side, s in (("left", 1), ("right", -1)):  # hands below the shoulders, beside the torso
        hand = d.xpos[m.body(f"{side}_hand").id]
        shoulder = d.xanchor[m.joint(f"{side}_shoulder_1").id]
        assert hand[2] < shoulder[2] - 0.15 and s * hand[1] > 0.067 + 0.03


def test_stands_5_s_on_its_initial_pose_with_the_cop_under_the_com(model):
    m = model
    d = mujoco.MjData(m)
    _place_initial(m, d)
    waist = m.body("waist").id
    z0 = d.xpos[waist][2]
    heights = []
    for _ in range(5000):
        mujoco.mj_step(m, d)
        heights.append(d.xpos[waist][2])
    assert max(abs(h - z0) for h in heights) < 0.02
    mujoco.mj_forward(m, d)
    force, moment = np.zeros(3), np.zeros(3)
    f6 = np.zeros(6)
    floor = m.geom("floor").id
    for i in range(d.ncon):
        contact = d.contact[i]
        assert floor in contact.geom
        mujoco.mj_contactForce(m, d, i, f6)
        f = contact.frame.reshape(3, 3).T @ f6[:3]  # contact frame -> world (on the robot)
        if contact.geom[0] != floor:
            f = -f
        force += f
        moment += np.cross(contact.pos, f)
    assert force[2] == pytest.approx(7.16 * 9.81, rel=0.01)
    cop = np.array((-moment[1] / force[2], moment[0] / force[2]))
    assert np.linalg.norm(cop - d.subtree_com[waist][:2]) < 0.002
