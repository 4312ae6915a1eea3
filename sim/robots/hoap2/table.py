"""HOAP-2's joint table (thesis Table A.2's names; the Webots proto's limits, order and motors).

The data the model generator (``sim.robots.hoap2.builder``) and the description
(``sim.robots.hoap2``) both read, so neither imports the other.
"""

from __future__ import annotations

from sim.joints import JointSpec
from sim.motors import Motor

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

# Servo: [P]'s motors as Webots drives them (``MOTOR`` below, ``sim.motors``): speed
# = P x error with Webots' default P = 10 /s, capped at maxVelocity 5 rad/s, up to maxTorque
# 9 N m; in MuJoCo a position servo kp = P kv behind the reference of ``sim.motors.Servo``. kv
# must make the velocity loop stiff; it also sets the static sag, load / kp. Measured in single
# support (standing on the right leg in the initial crouch, hip and ankle rolls at +-0.261 rad,
# CoM over the stance sole, left foot lifted 16 mm, targets held, error after 2 s; stance loads:
# hip roll 2.8 N m, knee 1.5 N m) with the old target-following servo:
#   kp =  50, kv =  5 (the note's kp = 10 kv): hip roll 0.058 rad, knee 0.030, swing foot -6.7 mm
#   kp = 100, kv = 10:                         hip roll 0.028 rad, knee 0.015, swing foot -3.1 mm
#   kp = 300, kv =  3 (or 30):                 hip roll 0.0093 rad, knee 0.0049, swing foot -0.8 mm
#   kp = 600, kv =  6:                         hip roll 0.0046 rad, knee 0.0024, swing foot -0.2 mm
# SERVO_KV below and its step-response measurements: docs/webots.md.
SERVO_KV = 30.0  # [N m s/rad]; kp = 10 x 30 = 300 N m/rad

# Motors: every RotationalMotor of the proto has maxVelocity 5 rad/s and maxTorque 9 N m and no
# controlPID, so Webots' default P = 10 /s (cyberbotics/webots docs/reference/motor.md); kv is the MuJoCo servo's
# (SERVO_KV above).
MOTOR = Motor(p=10.0, max_velocity=5.0, max_torque=9.0, kv=SERVO_KV)
MOTORS: dict[str, Motor] = {j.name: MOTOR for j in JOINTS}
