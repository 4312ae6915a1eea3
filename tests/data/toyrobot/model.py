"""Generate ``model.xml``, the toy biped's MJCF: ``python -m toyrobot`` rewrites it.

A 2.1 kg, 0.42 m biped: a waist (the free base) carrying two legs (hip yaw, roll and pitch at
one point, a knee, ankle pitch and roll) and a trunk (pitch) with a head (yaw). x forward, y
left, z up. Signs as QRIO's: hip pitch and ankle pitch turn about -y, the knee about +y, so the
crouch hip = a, knee = 2a, ankle = a keeps the soles level.
"""

from __future__ import annotations

from pathlib import Path

from sim.models.mjcf import Writer, close_document, fmt, open_document
from toyrobot.table import JOINTS, MOTORS

MODEL_PATH = Path(__file__).with_name("model.xml")
TIMESTEP = 0.001  # [s]
HIP_Y, HIP_DROP, THIGH, SHANK, ANKLE = 0.04, 0.02, 0.09, 0.09, 0.03  # [m]
SOLE = (0.08, 0.05, 0.015)  # [m] length, width, thickness
MASS = {"waist": 0.3, "thigh": 0.15, "shank": 0.15, "foot": 0.08, "body": 0.8, "head": 0.2}  # [kg]
_LIMITS = {j.name: (j.lower, j.upper) for j in JOINTS}


def _body(w: Writer, name: str, pos, size, com=(0.0, 0.0, 0.0), hinges=()) -> None:
    """Open body ``name`` at ``pos`` [m]: a solid box of ``size`` [m] centred at ``com``, and its
    hinges (name, axis), with the table's ranges."""
    w.open(f'<body name="{name}" pos="{fmt(pos)}">')
    w.bodies.append(name)
    m, (x, y, z) = MASS[name.removeprefix("left_").removeprefix("right_")], size
    inertia = (m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12)
    w.add(f'<inertial pos="{fmt(com)}" mass="{m:.6g}" diaginertia="{fmt(inertia)}"/>')
    for joint, axis in hinges:
        lo, hi = _LIMITS[joint]
        w.add(f'<joint name="{joint}" axis="{fmt(axis)}" range="{lo:.6g} {hi:.6g}"/>')
    w.add(f'<geom name="{name}_vis" type="box" pos="{fmt(com)}" size="{fmt(s / 2 for s in size)}"/>')


def _leg(w: Writer, side: str) -> None:
    s = 1.0 if side == "left" else -1.0
    _body(w, f"{side}_thigh", (0, s * HIP_Y, -HIP_DROP), (0.04, 0.04, THIGH), (0, 0, -THIGH / 2),
          [(f"{side}_hip_yaw", (0, 0, s)), (f"{side}_hip_roll", (s, 0, 0)), (f"{side}_hip_pitch", (0, -1, 0))])
    _body(w, f"{side}_shank", (0, 0, -THIGH), (0.04, 0.04, SHANK), (0, 0, -SHANK / 2),
          [(f"{side}_knee", (0, 1, 0))])
    com = (0, 0, -ANKLE + SOLE[2] / 2)
    _body(w, f"{side}_foot", (0, 0, -SHANK), SOLE, com,
          [(f"{side}_ankle_pitch", (0, -1, 0)), (f"{side}_ankle_roll", (s, 0, 0))])
    w.add(f'<geom name="{side}_sole" class="sole" type="box" pos="{fmt(com)}" size="{fmt(v / 2 for v in SOLE)}"/>')
    w.add(f'<site name="{side}_sole_site" pos="0 0 {-ANKLE:.6g}" size="0.005"/>')
    for _ in range(3):
        w.close("body")


def build_mjcf() -> str:
    """The MJCF text of the toy biped on a floor."""
    w = Writer()
    open_document(w, "toy", "tests/data/toyrobot/model.py", timestep=TIMESTEP, armature=0.002, damping=0.03)
    _body(w, "waist", (0, 0, HIP_DROP + THIGH + SHANK + ANKLE), (0.06, 0.1, 0.03))
    w.add('<freejoint name="root"/>')
    w.add('<site name="root_site" size="0.005"/>')
    _leg(w, "left")
    _leg(w, "right")
    _body(w, "body", (0, 0, 0.02), (0.07, 0.11, 0.1), (0, 0, 0.05), [("trunk_pitch", (0, 1, 0))])
    _body(w, "head", (0, 0, 0.1), (0.06, 0.06, 0.06), (0, 0, 0.04), [("neck_yaw", (0, 0, 1))])
    w.close("body")  # head
    w.close("body")  # body
    w.close("body")  # waist
    return close_document(w, JOINTS, MOTORS)


def main() -> None:
    MODEL_PATH.write_text(build_mjcf())
    print(f"wrote {MODEL_PATH}")
