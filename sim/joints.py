"""The 22 joints of the QRIO-like robot (thesis Table 3.3): names, limits and limb groups.

``JointSpec`` is every robot's joint-table row. This module holds QRIO's table, the data of its
description (``sim.robots.qrio``); code that works for any robot reads a robot's table from
``sim.robots.robot_spec(name)`` instead. ``JOINT_NAMES``, ``JOINT_INDEX`` and ``BY_NAME`` are
QRIO's.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class JointSpec:
    """One hinge joint of Table 3.3.

    Attributes:
        name: Joint name exactly as in Table 3.3 (e.g. ``"back_1"``).
        group: Limb the joint belongs to ("torso", "left_leg", "right_leg", "left_arm",
            "right_arm", "head").
        motion: Table 3.3's "Motion" column (e.g. ``"Torso pitch"``).
        lower: Lower limit in [rad].
        upper: Upper limit in [rad].
    """

    name: str
    group: str
    motion: str
    lower: float
    upper: float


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
