"""Fujitsu HOAP-2 (thesis Appendix A): 25 joints, 7.160 kg, 0.50 m, as the Webots model has it.

Joint names are thesis Table A.2's, which are the DEF names of the Webots proto
(``cyberbotics/webots`` ``projects/robots/fujitsu/hoap2/protos/Hoap2.proto``) without ``_0``.
Limits, axes, zero pose and signs are the proto's, so an angle means the same here as on a
Webots motor (``WEBOTS_MOTORS``). The MJCF is written by ``sim.models.build_hoap2``.
"""

from __future__ import annotations

import math

from sim.environment import Push
from sim.joints import JointSpec
from sim.models import build_hoap2
from sim.motors import Motor
from sim.robots import PresetDisturbances, RobotSpec

# --- Data (sim.models.build_hoap2.build_mjcf imports it when called, not at import time) ---

_RAD_PER_DEG = math.pi / 180

# Limits [rad] exactly as the proto's RotationalMotor min/maxPosition (the thesis' degree table
# rounded to 4-6 digits). Right side: the yaw, hip roll and shoulder-2 limits mirror, the rest
# are the left side's. Axes are the same on both sides (the proto writes them unmirrored).
JOINTS: tuple[JointSpec, ...] = (
    JointSpec("back_1", "torso", "Torso pitch", -0.017453, 1.5708),
    JointSpec("left_hip_1", "left_leg", "Left hip yaw", -0.541052, 1.58825),
    JointSpec("left_hip_3", "left_leg", "Left hip pitch", -1.43117, 1.23918),
    JointSpec("left_hip_2", "left_leg", "Left hip roll", -0.36652, 0.541052),
    JointSpec("left_knee", "left_leg", "Left knee pitch", -0.017453, 2.26893),
    JointSpec("left_ankle_1", "left_leg", "Left ankle pitch", -1.06465, 1.06465),
    JointSpec("left_ankle_2", "left_leg", "Left ankle roll", -0.43633, 0.43633),
    JointSpec("right_hip_1", "right_leg", "Right hip yaw", -1.58825, 0.541052),
    JointSpec("right_hip_3", "right_leg", "Right hip pitch", -1.43117, 1.23918),
    JointSpec("right_hip_2", "right_leg", "Right hip roll", -0.541052, 0.36652),
    JointSpec("right_knee", "right_leg", "Right knee pitch", -0.017453, 2.26893),
    JointSpec("right_ankle_1", "right_leg", "Right ankle pitch", -1.06465, 1.06465),
    JointSpec("right_ankle_2", "right_leg", "Right ankle roll", -0.43633, 0.43633),
    JointSpec("left_shoulder_1", "left_arm", "Left shoulder pitch", -1.5882, 2.6354),
    JointSpec("left_shoulder_2", "left_arm", "Left shoulder roll", -0.0175, 1.6755),
    JointSpec("left_shoulder_3", "left_arm", "Left arm yaw", -1.5882, 1.5882),
    JointSpec("left_elbow", "left_arm", "Left elbow pitch", -2.0071, 0.01745),
    JointSpec("left_hand_1", "left_arm", "Left hand roll (gripper)", -1.0472, 1.0472),
    JointSpec("right_shoulder_1", "right_arm", "Right shoulder pitch", -1.5882, 2.6354),
    JointSpec("right_shoulder_2", "right_arm", "Right shoulder roll", -1.6755, 0.0175),
    JointSpec("right_shoulder_3", "right_arm", "Right arm yaw", -1.5882, 1.5882),
    JointSpec("right_elbow", "right_arm", "Right elbow pitch", -2.0071, 0.01745),
    JointSpec("right_hand_1", "right_arm", "Right hand roll (gripper)", -1.0472, 1.0472),
    JointSpec("neck", "head", "Neck yaw", -1.0472, 1.0472),
    JointSpec("neck_tilt", "head", "Neck pitch", -0.2618, 1.0472),
)

# Joint -> Webots motor (the proto's RotationalMotor names; the leg chain is yaw j1, pitch j3,
# roll j2, so hip_3 is joint 3 and hip_2 joint 2, as in Table A.2).
WEBOTS_MOTORS: dict[str, str] = {"back_1": "body_joint_1", "neck": "head_joint_1", "neck_tilt": "head_joint_2"}
for _side, _w in (("left", "l"), ("right", "r")):
    WEBOTS_MOTORS.update({
        f"{_side}_hip_1": f"{_w}leg_joint_1", f"{_side}_hip_3": f"{_w}leg_joint_3",
        f"{_side}_hip_2": f"{_w}leg_joint_2", f"{_side}_knee": f"{_w}leg_joint_4",
        f"{_side}_ankle_1": f"{_w}leg_joint_5", f"{_side}_ankle_2": f"{_w}leg_joint_6",
        f"{_side}_shoulder_1": f"{_w}arm_joint_1", f"{_side}_shoulder_2": f"{_w}arm_joint_2",
        f"{_side}_shoulder_3": f"{_w}arm_joint_3", f"{_side}_elbow": f"{_w}arm_joint_4",
        f"{_side}_hand_1": f"{_w}arm_joint_5",
    })

# The start pose of the shipped Webots walk [deg]: a crouch with hip pitch -20, knee +40 and
# ankle pitch -20 (their sum is 0, so the soles stay parallel to the level pelvis), arms hanging
# (shoulder pitch +90 from the arms-forward zero), 10 deg outward (shoulder 2: + on the left,
# - on the right), arm yaw -10 / +10 and the elbows bent 25 deg forward. Joints not listed are 0.
_INITIAL_POSE_DEG: dict[str, float] = {}
for _side, _s in (("left", 1.0), ("right", -1.0)):
    _INITIAL_POSE_DEG.update({
        f"{_side}_hip_3": -20.0, f"{_side}_knee": 40.0, f"{_side}_ankle_1": -20.0,
        f"{_side}_shoulder_1": 90.0, f"{_side}_shoulder_2": 10.0 * _s,
        f"{_side}_shoulder_3": -10.0 * _s, f"{_side}_elbow": -25.0,
    })
INITIAL_POSE: dict[str, float] = {k: v * _RAD_PER_DEG for k, v in _INITIAL_POSE_DEG.items()}

# Motors: every RotationalMotor of the proto has maxVelocity 5 rad/s and maxTorque 9 N m and no
# controlPID, so Webots' default P = 10 /s (cyberbotics/webots docs/reference/motor.md); kv is the MuJoCo servo's
# (build_hoap2.SERVO_KV).
MOTOR = Motor(p=10.0, max_velocity=5.0, max_torque=9.0, kv=build_hoap2.SERVO_KV)
MOTORS: dict[str, Motor] = {j.name: MOTOR for j in JOINTS}

# --- The description ---

ROBOT = RobotSpec(
    name="hoap2",
    title="Fujitsu HOAP-2 (thesis Appendix A)",
    joints=JOINTS,
    groups=("torso", "left_leg", "right_leg", "left_arm", "right_arm", "head"),
    limits_source="the Webots HOAP-2 model",
    model_path=build_hoap2.MODEL_PATH,
    build_mjcf=build_hoap2.build_mjcf,
    initial_pose=INITIAL_POSE,
    timestep=build_hoap2.TIMESTEP,
    roles={"torso": ("back_1",), "torso_pitch": ("back_1",),
           "hip_rolls": ("left_hip_2", "right_hip_2"), "head": ("neck", "neck_tilt")},
    # linear: the walks play as Webots plays them (and their knee swing fits the 5 rad/s motors:
    # under the simple cubic's 1.5x peak it would not, docs/webots.md)
    gait={"foot_y": 0.039, "step_length": 0.10, "step_period": 1.0, "com_height": 0.25, "interp": "linear"},
    webots_motors=WEBOTS_MOTORS,
    walk_files="hoap2",
    # The thesis' 0.2 N, and 6.5 N, the wind that matters on its tuned walk: its first FZMP
    # episode comes at 6 N, 38 of them at 6.5 N, a fall at 7.5 N (docs/results.md). Its push:
    # 14.81 N backwards for 0.2 s in the second step (1.2 x 12.34 N, the weakest that fells it
    # then on the Webots-like servo, bisected 2026-12-18; before the servo it was 11.63 N, which
    # the walk now takes; its waist leans forward only, so a backward push is the one it can
    # answer).
    presets=PresetDisturbances(0.2, 6.5, "27 -> 4-5 (at 0.2 N)",
                               Push(start_s=3.28, body="body", force=(-14.81, 0.0, 0.0), duration_s=0.2)),
    motors=MOTORS,
    motors_source="Hoap2.proto: maxVelocity 5 rad/s, maxTorque 9 N m, no controlPID (P = 10 /s)",
)
