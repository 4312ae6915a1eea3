"""Fujitsu HOAP-2 (thesis Appendix A): 25 joints, 7.160 kg, 0.50 m, as the Webots model has it.

Joint names are thesis Table A.2's, which are the DEF names of the Webots proto
(``cyberbotics/webots`` ``projects/robots/fujitsu/hoap2/protos/Hoap2.proto``) without ``_0``.
Limits, axes, zero pose and signs are the proto's, so an angle means the same here as on a
Webots motor (``WEBOTS_MOTORS``). The table is ``sim.robots.hoap2.table``, the MJCF is written
by ``sim.robots.hoap2.builder``.
"""

from __future__ import annotations

import math

from sim.environment import Push
from sim.robots.description import PresetDisturbances, RobotSpec
from sim.robots.hoap2 import builder
from sim.robots.hoap2.table import JOINTS, MOTORS, WEBOTS_MOTORS

_RAD_PER_DEG = math.pi / 180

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

# --- The description ---

ROBOT = RobotSpec(
    name="hoap2",
    title="Fujitsu HOAP-2 (thesis Appendix A)",
    joints=JOINTS,
    groups=("torso", "left_leg", "right_leg", "left_arm", "right_arm", "head"),
    limits_source="the Webots HOAP-2 model",
    model_path=builder.MODEL_PATH,
    build_mjcf=builder.build_mjcf,
    initial_pose=INITIAL_POSE,
    timestep=builder.TIMESTEP,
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
