"""A toy biped registered from outside the tree, as docs/how-to/add-a-robot.md says.

``COUNTERBALANCE_ROBOTS=toyrobot`` (with ``tests/data`` on the import path) makes ``toy`` a robot
of every command, the API and the view (tests/test_toy_robot.py).
"""

from __future__ import annotations

from pathlib import Path

from sim.robots import RobotSpec
from toyrobot import model
from toyrobot.table import GROUPS, JOINTS, MOTORS

# A slight crouch (hip = a, knee = 2a, ankle = a: soles level), off the knees' straight stop.
INITIAL_POSE: dict[str, float] = {
    f"{side}_{joint}": angle for side in ("left", "right")
    for joint, angle in (("hip_pitch", 0.3), ("knee", 0.6), ("ankle_pitch", 0.3))
}

ROBOT = RobotSpec(
    name="toy",
    title="Toy biped (tests)",
    joints=JOINTS,
    groups=GROUPS,
    limits_source="tests/data/toyrobot/table.py",
    model_path=model.MODEL_PATH,
    build_mjcf=model.build_mjcf,
    initial_pose=INITIAL_POSE,
    timestep=model.TIMESTEP,
    roles={"torso": ("trunk_pitch",), "torso_pitch": ("trunk_pitch",),
           "hip_rolls": ("left_hip_roll", "right_hip_roll"), "head": ("neck_yaw",)},
    gait={"foot_y": model.HIP_Y, "step_length": 0.03, "step_period": 0.8, "step_height": 0.015,
          "steps": 4, "prep_s": 0.6, "end_s": 0.6},
    motions_dir=Path(__file__).resolve().with_name("motions"),
    motors=MOTORS,
    motors_source="a small hobby servo (tests/data/toyrobot/table.py)",
)
