"""``JointSpec``, one row of a robot's joint table (name, limb group, motion, limits).

The tables themselves are the robots' (``sim.robots.qrio.table``, ``sim.robots.hoap2.table``);
code that works for any robot reads a robot's table from ``sim.robots.robot_spec(name)``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class JointSpec:
    """One hinge joint of a robot (QRIO's are Table 3.3's rows).

    Attributes:
        name: Joint name as the robot's table has it (e.g. Table 3.3's ``"back_1"``).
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
