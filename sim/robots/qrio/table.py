"""QRIO's joint table (thesis Table 3.3: names, limits, limb groups) and its motors.

The data the model generator (``sim.robots.qrio.builder``) and the description
(``sim.robots.qrio``) both read, so neither imports the other.
"""

from __future__ import annotations

from sim.joints import JointSpec
from sim.motors import Motor

JOINTS: tuple[JointSpec, ...] = (
    JointSpec("back_1", "torso", "Torso pitch", -1.0, 2.0),
    JointSpec("back_2", "torso", "Torso roll", -0.5, 0.5),
    JointSpec("left_hip_1", "left_leg", "Left hip yaw", -1.4, 1.7),
    JointSpec("left_hip_2", "left_leg", "Left hip pitch", -0.9, 1.6),
    JointSpec("left_hip_3", "left_leg", "Left hip roll", -0.5, 1.0),
    JointSpec("left_knee", "left_leg", "Left knee pitch", -0.2, 2.5),
    JointSpec("left_ankle_1", "left_leg", "Left ankle pitch", -0.7, 0.7),
    JointSpec("left_ankle_2", "left_leg", "Left ankle roll", -0.7, 0.7),
    JointSpec("right_hip_1", "right_leg", "Right hip yaw", -1.4, 1.7),
    JointSpec("right_hip_2", "right_leg", "Right hip pitch", -0.9, 1.6),
    JointSpec("right_hip_3", "right_leg", "Right hip roll", -0.5, 1.0),
    JointSpec("right_knee", "right_leg", "Right knee pitch", -0.2, 2.5),
    JointSpec("right_ankle_1", "right_leg", "Right ankle pitch", -0.7, 0.7),
    JointSpec("right_ankle_2", "right_leg", "Right ankle roll", -0.7, 0.7),
    JointSpec("left_shoulder_1", "left_arm", "Left shoulder pitch", -3.14, 3.14),
    JointSpec("left_shoulder_2", "left_arm", "Left shoulder roll", 0.0, 3.14),
    JointSpec("left_elbow", "left_arm", "Left elbow pitch", 0.0, 2.8),
    JointSpec("right_shoulder_1", "right_arm", "Right shoulder pitch", -3.14, 3.14),
    JointSpec("right_shoulder_2", "right_arm", "Right shoulder roll", 0.0, 3.14),
    JointSpec("right_elbow", "right_arm", "Right elbow pitch", 0.0, 2.8),
    JointSpec("neck", "head", "Neck yaw", -2.0, 2.0),
    JointSpec("neck_tilt", "head", "Neck pitch", -0.3, 1.1),
)

JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in JOINTS)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}
BY_NAME: dict[str, JointSpec] = {j.name: j for j in JOINTS}
GROUPS: tuple[str, ...] = ("torso", "left_leg", "right_leg", "left_arm", "right_arm", "head")

# Servo (``MOTOR`` below; its kp and kv are these). Static loads on
# this 6.4 kg robot peak near 3 N m (ankle pitch with the ZMP 5 cm from the ankle: 62.5 N x
# 0.05 m; stance hip roll in single support: 5.5 kg x g x 0.048 m = 2.6 N m). kp = 300 N m/rad
# keeps that load's error near 0.01 rad: at kp = 100 the stance hip roll sagged 0.04 rad in
# single support, which dropped the swing foot 8-10 mm and made it strike early. The 8 N m limit
# leaves 2.5x headroom for dynamics, as a small hobby-class servo would. kv = 3 N m s/rad (a
# 10 ms lag, kv/kp: P = 100 /s) damps a swinging leg (about 0.03 kg m^2 with armature,
# 2 sqrt(kp I) = 6) at half of critical and overdamps the light arms; implicitfast integrates
# both stably at 1 ms. Armature 0.005 kg m^2 is a geared rotor's reflected inertia (1e-7 kg m^2 x
# 220^2); damping 0.05 N m s/rad is gear-train friction.
KP = 300.0
KV = 3.0
TORQUE_LIMIT = 8.0

# Motors. The thesis ran this robot on Webots servos and gives no servo data; Webots' default
# maxVelocity is 10 rad/s (Webots' docs/reference/motor.md, cyberbotics/webots), the limit taken here. P and kv are the
# servo the reproduction was tuned on (above: kp 300 = P kv, kv 3, so P = kp / kv = 100 /s,
# a 10 ms lag) and +-8 N m its torque limit: where the targets never outrun 10 rad/s (by more
# than maxVelocity / P = 0.1 rad of lag) the servo is commanded exactly its targets, as before.
MOTOR = Motor(p=KP / KV, max_velocity=10.0, max_torque=TORQUE_LIMIT, kv=KV)
MOTORS: dict[str, Motor] = {j.name: MOTOR for j in JOINTS}
