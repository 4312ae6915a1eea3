"""The sensors a run records for its balance measures: what the model generator adds, and named
views of a recorded ``sensordata`` array.

MuJoCo evaluates sensors inside ``mj_forward``, i.e. at the start of each ``mj_step``: a row of
sensor data describes the same instant as that step's contacts and constraint forces. The
``force``/``torque`` pair on the waist also makes MuJoCo run ``mj_rnePostConstraint`` inside the
step, so ``cacc``/``cfrc_int``/``cfrc_ext`` are those of the step's start too (before, the runner
called it after ``mj_step``, which mixed the end-of-step velocity in: up to 0.8 mm of ZMP error
on walk.xml).

What each sensor carries, world frame:

- ``{side}_contacts``: the floor-sole contacts of one foot, up to ``CONTACT_SLOTS``, each slot
  (found, force in the contact frame (3), position (3), frame normal (3), frame tangent (3));
- ``root_force``/``root_torque``: the waist's ``cfrc_int`` in the frame of ``root_site`` (at the
  waist's origin, aligned with it): with the contact wrenches and the applied forces it gives
  the whole robot's Newton-Euler sums (``sim.zmp.MultibodyZmp.wrench_sums``);
- ``com``: the robot's centre of mass; ``base_pos``/``base_[xyz]axis``: the waist's origin and
  axes (the fall test; ``root_site``'s frame);
- ``{side}_foot_angvel``/``{side}_foot_angacc``: each foot's angular velocity and acceleration;
- ``{side}_sole_pos``/``_xaxis``/``_zaxis``: each sole's centre, length axis and normal;
  ``{side}_sole_site``: the sole site (``sim.gait_metrics``' foot positions);
- ``link_pos:{body}``/``link_acc:{body}``: each link's centre of mass and its acceleration
  less gravity (the simplified ZMP's terms; the trunk's position is where wind acts).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

CONTACT_SLOTS = 4
"""Contacts a sensor keeps per foot: a box sole on a plane touches at 4 corners at most."""

CONTACT_FIELDS = 13  # found, force (3), pos (3), normal (3), tangent (3)
FEET = ("left", "right")


def sensor_mjcf(links: list[str], *, base: str = "waist", floor: str = "floor") -> list[str]:
    """The ``<sensor>`` children the balance needs, as MJCF lines (the generator writes them).

    Args:
        links: Every body of the robot (their CoM positions and accelerations are recorded).
        base: The free-floating base; the model must have a site ``root_site`` at its origin.
        floor: The ground geom.
    """
    lines = []
    for side in FEET:
        lines.append(f'<contact name="{side}_contacts" geom1="{floor}" geom2="{side}_sole" '
                     f'num="{CONTACT_SLOTS}" data="found force pos normal tangent"/>')
    lines += ['<force name="root_force" site="root_site"/>',
              '<torque name="root_torque" site="root_site"/>',
              f'<subtreecom name="com" body="{base}"/>',
              f'<framepos name="base_pos" objtype="xbody" objname="{base}"/>',
              f'<framexaxis name="base_xaxis" objtype="xbody" objname="{base}"/>',
              f'<frameyaxis name="base_yaxis" objtype="xbody" objname="{base}"/>',
              f'<framezaxis name="base_zaxis" objtype="xbody" objname="{base}"/>']
    for side in FEET:
        lines += [f'<frameangvel name="{side}_foot_angvel" objtype="xbody" objname="{side}_foot"/>',
                  f'<frameangacc name="{side}_foot_angacc" objtype="xbody" objname="{side}_foot"/>']
        for axis in ("pos", "xaxis", "zaxis"):
            lines.append(f'<frame{axis} name="{side}_sole_{axis}" objtype="geom" objname="{side}_sole"/>')
        lines.append(f'<framepos name="{side}_sole_site" objtype="site" objname="{side}_sole_site"/>')
    for body in links:
        lines += [f'<framepos name="link_pos:{body}" objtype="body" objname="{body}"/>',
                  f'<framelinacc name="link_acc:{body}" objtype="body" objname="{body}"/>']
    return lines


@dataclass(frozen=True)
class SensorLayout:
    """Where each of the balance's sensors sits in a model's ``sensordata`` (by name).

    Attributes:
        columns: Sensor name -> slice of its columns.
        links: Body ids of the recorded links, in the order of ``link_pos`` / ``link_acc``.
    """

    columns: dict[str, slice]
    links: np.ndarray

    @classmethod
    def of(cls, model: mujoco.MjModel) -> SensorLayout:
        """The layout of ``model``'s sensors; raises ValueError if one the balance needs is missing."""
        columns = {}
        for i in range(model.nsensor):
            adr, dim = int(model.sensor_adr[i]), int(model.sensor_dim[i])
            columns[model.sensor(i).name] = slice(adr, adr + dim)
        need = ["root_force", "root_torque", "com", "base_pos", "base_xaxis", "base_yaxis", "base_zaxis"]
        for side in FEET:
            need += [f"{side}_contacts", f"{side}_foot_angvel", f"{side}_foot_angacc",
                     f"{side}_sole_pos", f"{side}_sole_xaxis", f"{side}_sole_zaxis", f"{side}_sole_site"]
        missing = [n for n in need if n not in columns]
        links = np.array([b for b in range(1, model.nbody) if f"link_pos:{model.body(b).name}" in columns])
        if missing or len(links) != model.nbody - 1:
            raise ValueError(f"the model lacks the balance sensors {missing or 'link_pos/link_acc'} "
                             "(sim.sensors.sensor_mjcf)")
        for side in FEET:
            if columns[f"{side}_contacts"].stop - columns[f"{side}_contacts"].start != CONTACT_SLOTS * CONTACT_FIELDS:
                raise ValueError(f"{side}_contacts must record {CONTACT_SLOTS} contacts "
                                 "with data='found force pos normal tangent'")
        return cls(columns=columns, links=links)

    def get(self, sensordata: np.ndarray, name: str) -> np.ndarray:
        """(n, dim) columns of sensor ``name`` in recorded rows (n, nsensordata)."""
        return sensordata[:, self.columns[name]]

    def contacts(self, sensordata: np.ndarray, foot: int) -> np.ndarray:
        """(n, CONTACT_SLOTS, CONTACT_FIELDS) one foot's contact slots."""
        block = self.get(sensordata, f"{FEET[foot]}_contacts")
        return block.reshape(len(sensordata), CONTACT_SLOTS, CONTACT_FIELDS)



_RNE_SENSORS = frozenset(int(t) for t in (
    mujoco.mjtSensor.mjSENS_FORCE, mujoco.mjtSensor.mjSENS_TORQUE, mujoco.mjtSensor.mjSENS_ACCELEROMETER,
    mujoco.mjtSensor.mjSENS_FRAMELINACC, mujoco.mjtSensor.mjSENS_FRAMEANGACC))


def rne_in_step(model: mujoco.MjModel) -> bool:
    """Whether ``mj_step`` runs ``mj_rnePostConstraint`` itself (a sensor needs it): then
    ``cacc``/``cfrc_int``/``cfrc_ext`` after the step are the step's start's, and calling it
    again would mix in the end-of-step velocity."""
    return any(int(t) in _RNE_SENSORS for t in model.sensor_type)


def has_balance_sensors(model: mujoco.MjModel) -> bool:
    """Whether ``model`` has every sensor :class:`SensorLayout` needs."""
    try:
        SensorLayout.of(model)
    except ValueError:
        return False
    return True
