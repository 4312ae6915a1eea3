"""Gait quality figures of a run: touch-downs, heading drift and stance-foot slip.

Computed after the run from the trace (the waist's pose and the joint angles give the feet by
forward kinematics every ``stride`` steps), so the 1 ms loop pays nothing for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

LOAD_N = 10.0  # [N] a foot carrying this much is standing
LIFT_N = 1.0  # [N] below this a foot is off the ground
LIFT_S = 0.1  # [s] off the ground at least this long before a touch-down counts (not a bounce)


@dataclass(frozen=True)
class GaitFigures:
    """Attributes:
        steps_taken: Foot touch-downs (a foot off the ground for 100 ms, then loaded).
        heading_drift_deg: The larger of the waist's yaw change and the angle of the trunk's
            travel from the walking direction (+x, when it travelled more than 5 cm) [deg].
        foot_slip_m: Largest horizontal slide of a sole centre while its foot stood loaded [m].
    """

    steps_taken: int
    heading_drift_deg: float
    foot_slip_m: float


def touchdowns(force: np.ndarray, dt: float) -> int:
    """Touch-downs in a (steps,) normal-force series [N]."""
    need = max(1, int(round(LIFT_S / dt)))
    count = 0
    off = 0
    for f in force.tolist():
        if f < LIFT_N:
            off += 1
        elif f > LOAD_N:
            if off >= need:
                count += 1
            off = 0
    return count


def _yaw(quat: np.ndarray) -> float:
    w, x, y, z = quat
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def gait_figures(model: mujoco.MjModel, trace, qpos_index: np.ndarray, sole_sites: tuple[int, int],
                 rotation: np.ndarray, dt: float, stride: int = 5,
                 feet: np.ndarray | None = None) -> GaitFigures:
    """The figures of ``trace`` (needs its ``base`` (n, 7), ``q_actual`` and ``foot_force``).

    ``feet``: (n, 2, 3) the sole sites' world positions at every step, if recorded (the rollout
    engine's sensors: the same numbers the forward kinematics of the trace's states give)."""
    n = len(trace.t)
    if n == 0:
        return GaitFigures(0, 0.0, 0.0)
    steps = touchdowns(trace.foot_force[:, 0], dt) + touchdowns(trace.foot_force[:, 1], dt)
    drift = abs(math.degrees(math.remainder(_yaw(trace.base[-1, 3:]) - _yaw(trace.base[0, 3:]), 2 * math.pi)))
    travel = trace.trunk[-1, :2] - trace.trunk[0, :2]
    if float(np.hypot(*travel)) > 0.05:
        drift = max(drift, abs(math.degrees(math.atan2(travel[1], travel[0]))))
    rows = np.arange(0, n, max(1, stride))
    if feet is not None:
        feet = (feet[rows] @ rotation)[..., :2]
    else:
        feet = _feet(model, trace, qpos_index, sole_sites, rotation, rows)
    slip = 0.0
    for f in range(2):
        loaded = trace.foot_force[rows, f] > LOAD_N
        start = None
        for k in range(len(rows)):
            if loaded[k]:
                if start is None:
                    start = k
                slip = max(slip, float(np.hypot(*(feet[k, f] - feet[start, f]))))
            else:
                start = None
    return GaitFigures(steps_taken=steps, heading_drift_deg=round(drift, 6), foot_slip_m=slip)


def _feet(model, trace, qpos_index, sole_sites, rotation, rows) -> np.ndarray:
    """(len(rows), 2, 2) the sole sites on the ground plane by forward kinematics."""
    data = mujoco.MjData(model)
    feet = np.empty((len(rows), 2, 2))
    for k, i in enumerate(rows):
        data.qpos[:7] = trace.base[i]
        data.qpos[qpos_index] = trace.q_actual[i]
        mujoco.mj_kinematics(model, data)
        for f, site in enumerate(sole_sites):
            feet[k, f] = (data.site_xpos[site] @ rotation)[:2]
    return feet
