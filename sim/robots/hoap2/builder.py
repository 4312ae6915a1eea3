"""Generate ``model.xml``, the MJCF of Fujitsu's HOAP-2 humanoid (thesis Appendix A).

Run ``python -m sim.robots.hoap2`` to rewrite the file; ``tests/test_hoap2_model.py``
checks that the committed file is exactly what this generator produces.

Sources (all in ``cyberbotics/webots``; data collected in ``/work/shared/notes/hoap2.md``):
``projects/robots/fujitsu/hoap2/protos/Hoap2.proto`` [P] (Pascal Cominoli's model, the one the
thesis used) for every joint axis, anchor, limit, mass, centre of mass, inertia and box below;
``docs/reference/motor.md`` (in cyberbotics/webots) for its servo (``sim.motors``). Units m, kg, kg m^2, rad; x forward, y left, z up.

The joint table (names, order, limits) is ``sim.robots.hoap2.table.JOINTS``. Axes, anchors and zero
pose are [P]'s, so a joint angle means the same as on the Webots motor of the same joint: legs
straight, arms straight forward and horizontal. Signs (positive direction): back_1 bends the
torso forward; hip_3 (pitch) swings the leg back; hip_2 (roll) moves the foot toward +y on
either side; knee bends; ankle_1 tips the toe down; ankle_2 (roll) raises the sole's +y edge;
shoulder_1 lowers the forward arm (+90 deg = hanging); shoulder_2 turns it toward +y (outward
on the left); elbow bends at negative angles; neck turns left; neck_tilt looks down. The right
side's axes are written exactly as the left's in [P] (not mirrored); its anchors mirror y, and
the limits of hip yaw, hip roll and shoulder 2 mirror. Joint names are [P]'s DEF names without
``_0`` (thesis Table A.2's); the Webots motors are ``sim.robots.hoap2.table.WEBOTS_MOTORS``.

One change of structure: [P]'s root is the torso and the pelvis hangs from it by body_joint_1
(axis 0 -1 0, anchor at the torso origin). Here the pelvis is the free base (``waist``) and the
torso (``body``) its child through back_1 about +y at the same point, which is the same relative
rotation for the same angle: positive back_1 still bends the torso forward.

Where [P] gives masses without an inertia (it then uses a 1 mm box, a point mass at the joint),
each such link gets the inertia of a solid of its drawn shape, centre of mass at the joint
(ESTIMATES):

- hip yaw link, 0.039388 kg: sphere r 0.015 (3.5e-6 kg m^2);
- hip pitch link, 0.438537 kg (right 0.438575): box 0.043 x 0.054 x 0.03 (the block drawn at
  the hip), (139, 100, 174)e-6;
- shoulder 1 link, 0.199031 kg: cylinder r 0.014, length 0.08 along y, (116, 19.5, 116)e-6;
- neck link, 0.0208892 kg: sphere r 0.012 (1.2e-6).

The 0.02 kg sole plate (Webots' touch sensor, fixed to the foot) is merged into the foot body by
``combine`` (masses add, centre of mass averaged, inertias moved by the parallel-axis theorem).
Its inertia (7, 15, 21)e-6 in foot axes is [P]'s left plate (given in the sensor frame, turned
90 deg about y; it is the inertia of its bounding box); [P]'s right plate gives only the mass,
so Webots derives the same inertia from the same box. Where [P]'s right side repeats the left's
numbers (hip yaw link, shank, ankle link, foot and hand: the same physics nodes), they are kept
unmirrored, as Webots simulates them; the right thigh, shoulder 2, upper arm and forearm have
their own [P] values (the right upper arm's inertia is (57, 107, 118)e-6 and the right forearm's
Izz 119e-6 in [P], where the note rounds both sides to the left's). Total 7.160 kg.

Geometry: only the two sole plates collide: box 0.094 x 0.062 x 0.015 centred (0.0112, 0,
-0.033) from the ankle-roll axis, bottom 0.0405 below it (the collision box of [P]; its drawn
sole is 5 mm thick). The visual geoms are [P]'s bounding boxes and a few of its cylinders.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np

from sim.models.mjcf import LIMB_RGBA, Writer, box_inertia, close_document, open_document
from sim.models.mjcf import fmt as _fmt
from sim.robots.hoap2.table import JOINTS, MOTORS

MODEL_PATH = Path(__file__).with_name("model.xml")
TIMESTEP = 0.001  # [s] physics step; the runner's control period is one step

# The servo's kp and kv: sim.robots.hoap2.table (SERVO_KV, MOTOR).
ARMATURE = 0.005
DAMPING = 0.05
# Armature 0.005 kg m^2 is a geared rotor's reflected inertia (no HOAP-2 gear data: the note's
# guess, an ESTIMATE); damping 0.05 N m s/rad is gear-train friction (an ESTIMATE).

# [P] lengths [m]
HIP = (-0.034, 0.039, -0.055)  # hip yaw anchor in the pelvis (left; right mirrors y)
THIGH = 0.1  # hip pitch/roll axes to knee
SHANK = 0.1  # knee to ankle pitch/roll axes
SHOULDER = (-0.034, 0.0995, 0.09)  # shoulder anchor in the torso (left)
UPPER_ARM = 0.101  # shoulder to elbow, along x in the zero pose
FOREARM = 0.1  # elbow to hand joint
NECK = (-0.034, 0.0, 0.09)  # neck yaw anchor in the torso
HEAD = (0.008, 0.0, 0.081)  # neck pitch anchor in the neck link
SOLE_SIZE = (0.094, 0.062, 0.015)  # collision plate, full edges
SOLE_CENTRE = (0.0112, 0.0, -0.033)  # from the ankle-roll axis
SOLE_DEPTH = -SOLE_CENTRE[2] + SOLE_SIZE[2] / 2  # 0.0405: ankle-roll axis to the sole's bottom

GREY = "0.85 0.85 0.88 1"
DARK = "0.3 0.3 0.35 1"


@dataclass(frozen=True)
class Inertial:
    """Mass [kg], centre of mass [m] and inertia about it (Ixx Iyy Izz Ixy Ixz Iyz) [kg m^2]."""

    mass: float
    com: tuple[float, ...]  # (3,)
    inertia: tuple[float, ...]  # (6,)


def _diag(values) -> tuple[float, ...]:
    return (*values, 0.0, 0.0, 0.0)


def _e6(*values: float) -> tuple[float, ...]:
    return tuple(v * 1e-6 for v in values)


def sphere_inertia(mass: float, radius: float) -> tuple[float, ...]:
    return _diag((0.4 * mass * radius**2,) * 3)


def cylinder_y_inertia(mass: float, radius: float, length: float) -> tuple[float, ...]:
    """A solid cylinder along y."""
    side = mass * (3 * radius**2 + length**2) / 12
    return _diag((side, 0.5 * mass * radius**2, side))


def _matrix(i6) -> np.ndarray:
    xx, yy, zz, xy, xz, yz = i6
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def combine(parts: Sequence[Inertial]) -> Inertial:
    """One rigid body of ``parts`` (all in the same frame): the parallel-axis theorem."""
    mass = sum(p.mass for p in parts)
    com = cast(np.ndarray, sum(p.mass * np.array(p.com) for p in parts)) / mass  # sum: 0 + the arrays
    total = np.zeros((3, 3))
    for p in parts:
        d = np.array(p.com) - com
        total += _matrix(p.inertia) + p.mass * (d @ d * np.eye(3) - np.outer(d, d))
    i6 = (total[0, 0], total[1, 1], total[2, 2], total[0, 1], total[0, 2], total[1, 2])
    return Inertial(mass, tuple(float(c) for c in com), tuple(float(v) for v in i6))


# [P] inertial data. Per side: (left, right) where [P] differs.
TORSO = Inertial(2.37622, (-0.03, 0.000279815, 0.0671529), _e6(8602, 11272, 9781, -16, 478, -3))
PELVIS = Inertial(0.49768, (-0.025737, 0.000362732, 0.00556017), _e6(16, 345, 330, 5, 71, -1))
HIP_YAW_MASS = 0.039388
HIP_PITCH_MASS = {"left": 0.438537, "right": 0.438575}
THIGH_INERTIAL = {
    "left": Inertial(0.172696, (0.0035, 0.0006, -0.0033), _e6(532, 529, 112, 1, 69, -5)),
    "right": Inertial(0.172696, (0.0034717, -0.000501018, -0.00328966), _e6(532, 529, 112, -1, 69, 4)),
}
SHANK_INERTIAL = Inertial(0.285827, (0.0117225, 0.00297242, -0.0429459), _e6(532, 529, 112, 1, 69, -5))
ANKLE_INERTIAL = Inertial(0.171128, (0.00465209, 0.000781354, 0.0032429), _e6(2, 6, 4, 0, 0, 0))
FOOT_INERTIAL = Inertial(0.136753, (0.00382498, -7.8506e-05, -0.0248732), _e6(79, 139, 156, 0, -8, 0))
SOLE_INERTIAL = Inertial(0.02, SOLE_CENTRE, _e6(7, 15, 21, 0, 0, 0))
SHOULDER_1_MASS = 0.199031
SHOULDER_2_INERTIAL = {
    "left": Inertial(0.201439, (0.00991179, -0.00010261, -0.00228301), _e6(258, 278, 86, 0, -20, 0)),
    "right": Inertial(0.201439, (0.00991179, -1.0018e-05, -0.00228428), _e6(258, 278, 86, 0, -20, 0)),
}
UPPER_ARM_INERTIAL = {
    "left": Inertial(0.218287, (0.0683622, -0.00294852, -2.62609e-05), _e6(56, 105, 117, 2, 0, 0)),
    "right": Inertial(0.220645, (0.0686287, 0.00296507, 7.84781e-05), _e6(57, 107, 118, -2, 0, 0)),
}
FOREARM_INERTIAL = {
    "left": Inertial(0.167592, (0.0462509, -0.00506704, -0.00529933), _e6(43, 105, 120, 4, 9, -3)),
    "right": Inertial(0.167552, (0.0462381, 0.00506243, -0.00529577), _e6(43, 105, 119, -4, 9, 3)),
}
HAND_INERTIAL = Inertial(0.0472, (0.0, 0.0, 0.0), _e6(6, 27, 31, -7, 0, 0))
NECK_MASS = 0.0208892
HEAD_INERTIAL = Inertial(0.0669886, (0.0005, -0.0002, 0.0039), _e6(47, 47, 39, 0, 0, 0))

ORIGIN = (0.0, 0.0, 0.0)
# The estimates (see the docstring): CoM at the joint, a solid of the drawn shape.
HIP_YAW_INERTIAL = Inertial(HIP_YAW_MASS, ORIGIN, sphere_inertia(HIP_YAW_MASS, 0.015))
HIP_PITCH_INERTIAL = {s: Inertial(m, ORIGIN, _diag(box_inertia(m, (0.043, 0.054, 0.03))))
                      for s, m in HIP_PITCH_MASS.items()}
SHOULDER_1_INERTIAL = Inertial(SHOULDER_1_MASS, ORIGIN, cylinder_y_inertia(SHOULDER_1_MASS, 0.014, 0.08))
NECK_INERTIAL = Inertial(NECK_MASS, ORIGIN, sphere_inertia(NECK_MASS, 0.012))


def _box(name: str, pos, size, rgba: str) -> str:
    """A visual box of full edges ``size`` centred at ``pos``."""
    return f'<geom name="{name}" type="box" pos="{_fmt(pos)}" size="{_fmt(s / 2 for s in size)}" rgba="{rgba}"/>'


def _cylinder(name: str, start, end, radius: float, rgba: str) -> str:
    return (f'<geom name="{name}" type="cylinder" fromto="{_fmt((*start, *end))}" '
            f'size="{radius:.6g}" rgba="{rgba}"/>')


class _Writer(Writer):
    """The shared MJCF writer, with a body opened from its ``Inertial`` and its one joint."""

    def __init__(self, joints) -> None:
        super().__init__()
        self.joints = {j.name: j for j in joints}

    def body(self, name: str, pos, inertial: Inertial, joint: tuple[str, tuple] | None = None,
             geoms: Sequence[str] = ()) -> None:
        """Open a body at ``pos`` (its origin on its joint's axis) with its inertial and geoms."""
        self.open(f'<body name="{name}" pos="{_fmt(pos)}">')
        self.bodies.append(name)
        self.add(f'<inertial pos="{_fmt(inertial.com)}" mass="{inertial.mass:.6g}" '
                 f'fullinertia="{_fmt(inertial.inertia)}"/>')
        if joint is not None:
            spec = self.joints[joint[0]]
            self.add(f'<joint name="{spec.name}" axis="{_fmt(joint[1])}" '
                     f'range="{spec.lower:.6g} {spec.upper:.6g}"/>')
        for g in geoms:
            self.add(g)


X, Y, Z = (1, 0, 0), (0, 1, 0), (0, 0, 1)


def _leg(w: _Writer, side: str) -> None:
    s = 1.0 if side == "left" else -1.0
    p = f"{side}_"
    rgba = LIMB_RGBA[f"{side}_leg"]
    w.body(f"{p}hip_yaw_link", (HIP[0], s * HIP[1], HIP[2]), HIP_YAW_INERTIAL, (f"{p}hip_1", Z))
    w.body(f"{p}hip_pitch_link", ORIGIN, HIP_PITCH_INERTIAL[side], (f"{p}hip_3", Y))
    w.body(f"{p}thigh", ORIGIN, THIGH_INERTIAL[side], (f"{p}hip_2", X), [
        _box(f"{p}hip_block_vis", ORIGIN, (0.043, 0.054, 0.03), rgba),
        _box(f"{p}thigh_vis", (0.013, 0, -0.045), (0.052, 0.063, 0.11), rgba)])
    w.body(f"{p}shank", (0, 0, -THIGH), SHANK_INERTIAL, (f"{p}knee", Y), [
        _cylinder(f"{p}knee_vis", (0.0082, -0.03, 0), (0.0082, 0.03, 0), 0.022, rgba),
        _box(f"{p}shank_vis", (0.008, 0, -0.05), (0.055, 0.063, 0.1), rgba)])
    w.body(f"{p}ankle_link", (0, 0, -SHANK), ANKLE_INERTIAL, (f"{p}ankle_1", Y))
    w.body(f"{p}foot", ORIGIN, combine([FOOT_INERTIAL, SOLE_INERTIAL]), (f"{p}ankle_2", X), [
        _cylinder(f"{p}ankle_vis", (-0.0298, 0, 0), (0.0362, 0, 0), 0.008, DARK),
        _box(f"{p}foot_vis", (0.01, 0, -0.015), (0.095, 0.065, 0.039), DARK)])
    # The only colliding geoms of the robot: a box sole gives a contact at each touching corner.
    w.add(f'<geom name="{p}sole" class="sole" type="box" pos="{_fmt(SOLE_CENTRE)}" '
          f'size="{_fmt(s / 2 for s in SOLE_SIZE)}"/>')
    w.add(f'<site name="{p}sole_site" pos="{_fmt((SOLE_CENTRE[0], 0, -SOLE_DEPTH))}" size="0.005"/>')
    for _ in range(6):
        w.close("body")


def _arm(w: _Writer, side: str) -> None:
    s = 1.0 if side == "left" else -1.0
    p = f"{side}_"
    rgba = LIMB_RGBA[f"{side}_arm"]
    w.body(f"{p}shoulder_pitch_link", (SHOULDER[0], s * SHOULDER[1], SHOULDER[2]), SHOULDER_1_INERTIAL,
           (f"{p}shoulder_1", Y), [
               _cylinder(f"{p}shoulder_vis", (0, -s * 0.01, 0), (0, -s * 0.09, 0), 0.014, GREY),
               _cylinder(f"{p}shoulder_post_vis", (0, 0, -0.01), (0, 0, -0.07), 0.008, DARK)])
    w.body(f"{p}shoulder_roll_link", ORIGIN, SHOULDER_2_INERTIAL[side], (f"{p}shoulder_2", Z), [
        _box(f"{p}shoulder_roll_vis", (0.0045, 0, -0.021), (0.053, 0.044, 0.096), rgba)])
    w.body(f"{p}upper_arm", ORIGIN, UPPER_ARM_INERTIAL[side], (f"{p}shoulder_3", X), [
        _box(f"{p}upper_arm_vis", (0.066, 0, 0), (0.067, 0.042, 0.035), rgba)])
    w.body(f"{p}forearm", (UPPER_ARM, 0, 0), FOREARM_INERTIAL[side], (f"{p}elbow", Y), [
        _box(f"{p}elbow_vis", (0.008, 0, 0.003), (0.02, 0.041, 0.022), rgba),
        _box(f"{p}forearm_vis", (0.05, 0, -0.003), (0.06, 0.042, 0.03), rgba)])
    w.body(f"{p}hand", (FOREARM, 0, 0), HAND_INERTIAL, (f"{p}hand_1", X), [
        _box(f"{p}hand_vis", (0.015, s * 0.01, 0), (0.0622, 0.005, 0.02), rgba)])
    for _ in range(5):
        w.close("body")


def _torso(w: _Writer) -> None:
    w.body("body", ORIGIN, TORSO, ("back_1", Y), [
        _box("chest_vis", (-0.021, 0, 0.056), (0.1, 0.134, 0.135), GREY),
        _box("battery_vis", (-0.099, 0, 0.09), (0.063, 0.134, 0.133), GREY),
        _box("lower_back_vis", (-0.089, 0, -0.005), (0.043, 0.134, 0.053), GREY),
        _cylinder("neck_base_vis", (-0.044, 0, 0.105), (-0.044, 0, 0.135), 0.02, GREY)])
    w.add(f'<site name="trunk_site" pos="{_fmt(TORSO.com)}" size="0.005"/>')  # where wind acts
    _arm(w, "left")
    _arm(w, "right")
    # neck_cylinder_2 of [P]: r 0.012, length 0.06, centred 0.063 up, tilted 0.3 rad about y.
    tilt = 0.03 * np.array((np.sin(0.3), 0.0, np.cos(0.3)))
    w.body("neck_link", NECK, NECK_INERTIAL, ("neck", Z), [
        _cylinder("neck_vis", (-tilt[0], 0, 0.063 - tilt[2]), (tilt[0], 0, 0.063 + tilt[2]), 0.012, GREY)])
    w.body("head", HEAD, HEAD_INERTIAL, ("neck_tilt", Y), [
        f'<geom name="head_vis" type="sphere" pos="0 0 -0.007" size="0.038" rgba="{GREY}"/>'])
    w.close("body")  # head
    w.close("body")  # neck_link
    w.close("body")  # body


def standing_height() -> float:
    """Height [m] of the waist (pelvis) origin above the soles with every joint at zero: 0.2955."""
    return -HIP[2] + THIGH + SHANK + SOLE_DEPTH


def build_mjcf() -> str:
    """Return the MJCF text of the robot on a ground plane (the floor geom is named ``floor``)."""
    w = _Writer(JOINTS)
    open_document(w, "hoap2", "sim/robots/hoap2/builder.py", timestep=TIMESTEP, armature=ARMATURE,
                  damping=DAMPING)
    w.body("waist", (0, 0, standing_height()), PELVIS, None, [
        _box("waist_vis", (-0.034, 0, 0), (0.037, 0.1335, 0.0465), GREY),
        _box("left_hip_housing_vis", (-0.034, 0.039, -0.0235), (0.035, 0.025, 0.08), GREY),
        _box("right_hip_housing_vis", (-0.034, -0.039, -0.0235), (0.035, 0.025, 0.08), GREY)])
    w.add('<freejoint name="root"/>')
    w.add('<site name="root_site" size="0.005"/>')  # the waist's cfrc_int sensors (sim.sensors)
    _leg(w, "left")
    _leg(w, "right")
    _torso(w)
    w.close("body")  # waist
    return close_document(w, JOINTS, MOTORS)


def main() -> None:
    MODEL_PATH.write_text(build_mjcf())
    print(f"wrote {MODEL_PATH}")


if __name__ == "__main__":
    main()
