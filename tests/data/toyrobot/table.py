"""The toy biped's joint table and motors: 14 joints (a trunk pitch, two 6-joint legs, a neck).

The data the model generator (``toyrobot.model``) and the description (``toyrobot``) both read:
kept in a module of its own so neither imports the other's module while it loads.
"""

from __future__ import annotations

from sim.joints import JointSpec
from sim.motors import Motor

JOINTS: tuple[JointSpec, ...] = (
    JointSpec("trunk_pitch", "torso", "Trunk pitch", -0.5, 1.0),
    *(spec for side in ("left", "right") for spec in (
        JointSpec(f"{side}_hip_yaw", f"{side}_leg", f"{side.title()} hip yaw", -0.8, 0.8),
        JointSpec(f"{side}_hip_roll", f"{side}_leg", f"{side.title()} hip roll", -0.6, 0.6),
        JointSpec(f"{side}_hip_pitch", f"{side}_leg", f"{side.title()} hip pitch", -0.8, 1.6),
        JointSpec(f"{side}_knee", f"{side}_leg", f"{side.title()} knee pitch", -0.1, 2.4),
        JointSpec(f"{side}_ankle_pitch", f"{side}_leg", f"{side.title()} ankle pitch", -0.9, 0.9),
        JointSpec(f"{side}_ankle_roll", f"{side}_leg", f"{side.title()} ankle roll", -0.6, 0.6),
    )),
    JointSpec("neck_yaw", "head", "Neck yaw", -1.5, 1.5),
)
GROUPS: tuple[str, ...] = ("torso", "left_leg", "right_leg", "head")

# One small servo for every joint: P 100 /s (a 10 ms lag), 10 rad/s, 4 N m (the 2 kg robot's
# static loads stay under 1 N m), kv 1.5 N m s/rad, so kp = P kv = 150 N m/rad.
MOTOR = Motor(p=100.0, max_velocity=10.0, max_torque=4.0, kv=1.5)
MOTORS: dict[str, Motor] = {j.name: MOTOR for j in JOINTS}
