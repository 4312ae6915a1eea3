"""Generate ``model.xml``, the MJCF of the thesis' QRIO-like humanoid (section 3.4).

Run ``python -m sim.robots.qrio`` to rewrite the file; ``tests/test_model.py`` checks that
the committed file is exactly what this generator produces.

Sources: joint names and limits from Table 3.3 (``sim.robots.qrio.table``), masses from Table 3.1, link
lengths from Table 3.2. Figure 3.4, which placed the lengths on the body, is missing from the text,
so each length is read as follows (x forward, y left, z up, all in metres):

- LEG1 0.048: lateral offset of each hip-yaw axis from the waist centre.
- LEG2 0.024: drop from the waist origin to the hip-yaw link.
- LEG3 0.013: drop from the hip-yaw link to the intersecting hip roll/pitch axes.
- LEG4 0.116: thigh, hip pitch axis to knee axis.
- LEG5 0.104: shank, knee axis to ankle axes.
- LEG6 0.048: ankle axes to sole.
- WAIST1 0.032: waist origin to the torso pitch axis (back_1).
- WAIST2 0.013: torso pitch axis to the torso roll axis (back_2), above it.
- BACK1 0.081: torso pitch axis to the shoulder axes.
- ARM1 0.105: lateral offset of each shoulder from the trunk centre.
- ARM2 0.082: upper arm, shoulder to elbow.
- ARM3 0.012: forward offset of the elbow axis from the upper-arm line.
- ARM4 0.142: forearm with hand, elbow to fingertip.
- BODY1 0.048: shoulder axes to the neck-yaw axis.
- HEAD1 0.033: neck-yaw to neck-pitch axis.
- HEAD2 0.080: neck-pitch axis to the top of the head.
- BODY2 0.315: read as the height of the upper body from the hip axes to the top of the head.
  It is not a free length here: the chain above gives 0.311 m (1% short), and the whole robot
  stands 0.579 m tall, QRIO's published 0.58 m.

Links without a mass in Table 3.1 (the intermediate links of 2-DOF hips, ankles, shoulders, torso
and neck) are not bodies: their two hinges sit in one MuJoCo body, which is how MuJoCo models
intersecting axes, so the masses add up to exactly 6.373 kg.

Joint sign conventions (positive direction): back_1 bends the trunk forward; back_2 rolls it to
the robot's right; hip_2 swings the thigh forward (flexion); knee flexes; ankle_1 lifts the toes;
hip_3 moves the leg outward (abduction) on either side; hip_1 turns the toes outward; ankle_2
tilts the sole's outer edge up (mirrored like hip_3); shoulder_1 raises the arm forward; shoulder_2
raises it sideways (0 = hanging); elbow flexes forward; neck turns left; neck_tilt looks down.
A crouch with hip_2 = a, knee = 2a, ankle_1 = a keeps trunk and soles level.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from sim.models.mjcf import LIMB_RGBA, Writer, box_inertia, close_document, open_document
from sim.models.mjcf import fmt as _fmt
from sim.robots.qrio.table import BY_NAME, JOINTS, MOTORS

MODEL_PATH = Path(__file__).with_name("model.xml")

# Table 3.2 [m]
L = {
    "ARM1": 0.105, "ARM2": 0.082, "ARM3": 0.012, "ARM4": 0.142, "BACK1": 0.081,
    "BODY1": 0.048, "BODY2": 0.315, "HEAD1": 0.033, "HEAD2": 0.08, "LEG1": 0.048,
    "LEG2": 0.024, "LEG3": 0.013, "LEG4": 0.116, "LEG5": 0.104, "LEG6": 0.048,
    "WAIST1": 0.032, "WAIST2": 0.013,
}
# Table 3.1 [kg]
MASS = {
    "body": 3.05, "waist": 0.325, "hip": 0.009, "thigh": 0.325, "shank": 0.4, "foot": 0.115,
    "upper_arm": 0.2, "lower_arm": 0.25, "head": 0.4,
}
SOLE_LENGTH = 0.10  # [m] foot box, x
SOLE_WIDTH = 0.06  # [m] foot box, y
SOLE_THICKNESS = 0.02  # [m]

# The servo's kp, kv and torque limit, and why these: sim.robots.qrio.table.
ARMATURE = 0.005
DAMPING = 0.05

TIMESTEP = 0.001  # [s] physics step; the runner's control period is one step


@dataclass(frozen=True)
class Hinge:
    """A hinge joint placed in a body frame: name, axis (body frame) and anchor (body frame) [m]."""

    name: str
    axis: tuple[float, float, float]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _body_open(w: Writer, name: str, pos, mass: float, com, size, hinges=(), rgba="0.85 0.85 0.88 1"):
    """Open a body with an explicit inertial (a box of ``size`` centred at ``com``) and a visual box."""
    w.open(f'<body name="{name}" pos="{_fmt(pos)}">')
    w.bodies.append(name)
    inertia = box_inertia(mass, size)
    w.add(f'<inertial pos="{_fmt(com)}" mass="{mass:.6g}" diaginertia="{_fmt(inertia)}"/>')
    for h in hinges:
        spec = BY_NAME[h.name]
        w.add(
            f'<joint name="{h.name}" axis="{_fmt(h.axis)}" pos="{_fmt(h.pos)}" '
            f'range="{spec.lower:.6g} {spec.upper:.6g}"/>'
        )
    half = tuple(s / 2 for s in size)
    w.add(f'<geom name="{name}_vis" type="box" pos="{_fmt(com)}" size="{_fmt(half)}" rgba="{rgba}"/>')


def _leg(w: Writer, side: str) -> None:
    s = 1.0 if side == "left" else -1.0
    p = f"{side}_"
    rgba = LIMB_RGBA[f"{side}_leg"]
    _body_open(w, f"{p}hip", (0, s * L["LEG1"], -L["LEG2"]), MASS["hip"], (0, 0, -L["LEG3"] / 2),
               (0.02, 0.02, L["LEG3"]), [Hinge(f"{p}hip_1", (0, 0, s))], rgba=rgba)
    _body_open(w, f"{p}thigh", (0, 0, -L["LEG3"]), MASS["thigh"], (0, 0, -L["LEG4"] / 2),
               (0.05, 0.045, L["LEG4"]), [Hinge(f"{p}hip_3", (s, 0, 0)), Hinge(f"{p}hip_2", (0, -1, 0))], rgba=rgba)
    _body_open(w, f"{p}shank", (0, 0, -L["LEG4"]), MASS["shank"], (0, 0, -L["LEG5"] / 2),
               (0.05, 0.045, L["LEG5"]), [Hinge(f"{p}knee", (0, 1, 0))], rgba=rgba)
    foot_com = (0, 0, -L["LEG6"] + SOLE_THICKNESS / 2)
    _body_open(w, f"{p}foot", (0, 0, -L["LEG5"]), MASS["foot"], foot_com,
               (SOLE_LENGTH, SOLE_WIDTH, SOLE_THICKNESS),
               [Hinge(f"{p}ankle_1", (0, -1, 0)), Hinge(f"{p}ankle_2", (s, 0, 0))], rgba="0.3 0.3 0.35 1")
    half = (SOLE_LENGTH / 2, SOLE_WIDTH / 2, SOLE_THICKNESS / 2)
    # The only colliding geoms of the robot: a box sole gives a contact at each touching corner.
    w.add(f'<geom name="{p}sole" class="sole" type="box" pos="{_fmt(foot_com)}" size="{_fmt(half)}"/>')
    w.add(f'<site name="{p}sole_site" pos="0 0 {-L["LEG6"]:.6g}" size="0.005"/>')
    for _ in range(4):
        w.close("body")


def _arm(w: Writer, side: str) -> None:
    s = 1.0 if side == "left" else -1.0
    p = f"{side}_"
    rgba = LIMB_RGBA[f"{side}_arm"]
    _body_open(w, f"{p}upper_arm", (0, s * L["ARM1"], L["BACK1"]), MASS["upper_arm"],
               (0, 0, -L["ARM2"] / 2), (0.04, 0.04, L["ARM2"]),
               [Hinge(f"{p}shoulder_1", (0, -1, 0)), Hinge(f"{p}shoulder_2", (s, 0, 0))], rgba=rgba)
    _body_open(w, f"{p}lower_arm", (L["ARM3"], 0, -L["ARM2"]), MASS["lower_arm"],
               (0, 0, -L["ARM4"] / 2), (0.04, 0.04, L["ARM4"]), [Hinge(f"{p}elbow", (0, -1, 0))], rgba=rgba)
    w.close("body")
    w.close("body")


def standing_height() -> float:
    """Height [m] of the waist origin above the soles with every joint at zero."""
    return L["LEG2"] + L["LEG3"] + L["LEG4"] + L["LEG5"] + L["LEG6"]


def build_mjcf() -> str:
    """Return the MJCF text of the robot on a ground plane (the floor geom is named ``floor``)."""
    w = Writer()
    open_document(w, "qrio_like", "sim/robots/qrio/builder.py", timestep=TIMESTEP, armature=ARMATURE,
                  damping=DAMPING)
    _body_open(w, "waist", (0, 0, standing_height()), MASS["waist"], (0, 0, 0), (0.08, 0.12, 0.04))
    w.add('<freejoint name="root"/>')
    w.add('<site name="root_site" size="0.005"/>')  # the waist's cfrc_int sensors (sim.sensors)
    _leg(w, "left")
    _leg(w, "right")
    trunk_size = (0.10, 0.16, 0.12)
    _body_open(w, "body", (0, 0, L["WAIST1"]), MASS["body"], (0, 0, 0.055), trunk_size,
               [Hinge("back_1", (0, 1, 0)), Hinge("back_2", (1, 0, 0), (0, 0, L["WAIST2"]))],
               rgba="0.9 0.9 0.92 1")
    w.add('<site name="trunk_site" pos="0 0 0.055" size="0.005"/>')
    _arm(w, "left")
    _arm(w, "right")
    _body_open(w, "head", (0, 0, L["BACK1"] + L["BODY1"]), MASS["head"], (0, 0, L["HEAD1"] + 0.04),
               (0.09, 0.09, 0.08), [Hinge("neck", (0, 0, 1)), Hinge("neck_tilt", (0, 1, 0), (0, 0, L["HEAD1"]))])
    w.close("body")  # head
    w.close("body")  # body
    w.close("body")  # waist
    return close_document(w, JOINTS, MOTORS)


def main() -> None:
    MODEL_PATH.write_text(build_mjcf())
    print(f"wrote {MODEL_PATH}")


if __name__ == "__main__":
    main()
