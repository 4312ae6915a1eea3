"""The thesis' QRIO-like humanoid (chapter 3): 22 joints of Table 3.3, 6.373 kg, 0.58 m.

Its joint table and motors are ``sim.robots.qrio.table``, its MJCF generator
``sim.robots.qrio.builder`` (which writes ``model.xml``); this module is its description.
"""

from __future__ import annotations

from sim.environment import Push
from sim.robots.description import PresetDisturbances, RobotSpec
from sim.robots.qrio import builder
from sim.robots.qrio.table import GROUPS, JOINTS, MOTORS

# The fixed initial pose every run starts from [rad]: a slight crouch (hip_2 = a, knee = 2a,
# ankle_1 = a keeps trunk and soles level) so the knees are not at their straight singularity,
# arms hanging slightly away from the trunk. Joints not listed are 0.
INITIAL_POSE: dict[str, float] = {
    "left_hip_2": 0.25, "right_hip_2": 0.25, "left_knee": 0.5, "right_knee": 0.5,
    "left_ankle_1": 0.25, "right_ankle_1": 0.25, "left_shoulder_2": 0.1, "right_shoulder_2": 0.1,
    "left_elbow": 0.3, "right_elbow": 0.3,
}

ROBOT = RobotSpec(
    name="qrio",
    title="QRIO-like (thesis chapter 3)",
    joints=JOINTS,
    groups=GROUPS,
    limits_source="Table 3.3",
    model_path=builder.MODEL_PATH,
    build_mjcf=builder.build_mjcf,
    initial_pose=INITIAL_POSE,
    timestep=builder.TIMESTEP,
    roles={"torso": ("back_1", "back_2"), "torso_pitch": ("back_1",),
           "hip_rolls": ("left_hip_3", "right_hip_3"), "head": ("neck", "neck_tilt")},
    # No Webots model of this robot exists: its .motion columns are the joint names themselves.
    webots_motors={j.name: j.name for j in JOINTS},
    motors=MOTORS,
    # The thesis' 0.2 N, and 2.2 N, a head wind that gives walk_tuned.xml at least as many
    # episodes as walk.xml has; a 5.94 N forward push for 0.2 s in the second step's single
    # support (the weakest that fells walk_tuned.xml then).
    presets=PresetDisturbances(0.2, 2.2, "27 -> 4-5 (at 0.2 N)",
                               Push(start_s=3.3, body="body", force=(5.94, 0.0, 0.0), duration_s=0.2)),
    motors_source="Webots' default maxVelocity 10 rad/s; the model's servo (kp 300, kv 3, 8 N m)",
)
