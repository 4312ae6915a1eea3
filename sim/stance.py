"""Which feet should be flat on the ground: the support schedule of a commanded motion.

A foot should be flat when, in the commanded posture, its sole lies in the plane of the other
sole (within ``tolerance``) or below it. Both soles in one plane is double support; a sole higher
than the other by more than the tolerance is swinging. The schedule depends on the leg joints'
commanded angles only, so it is computed once per run from the sampled targets.
"""

from __future__ import annotations

import mujoco
import numpy as np

DEFAULT_TOLERANCE = 0.005  # [m] a sole this far above the other's plane counts as lifted


def flat_schedule(model: mujoco.MjModel, targets: np.ndarray, qpos_index: np.ndarray,
                  sole_sites: tuple[int, int], *, tolerance: float = DEFAULT_TOLERANCE,
                  stride: int = 10) -> np.ndarray:
    """Support schedule of a sampled motion.

    Args:
        model: The robot model.
        targets: (steps, 22) commanded joint angles [rad], one row per control step.
        qpos_index: (22,) qpos address of each joint, in the targets' column order.
        sole_sites: Site ids of the left and right sole centres.
        tolerance: Height [m] above the other sole's plane beyond which a foot is lifted.
        stride: Evaluate every ``stride``-th row and hold the result in between (the legs'
            commanded height changes over tens of milliseconds, not one).

    Returns:
        (steps, 2) bool: whether the left and right foot should be flat at each step.
    """
    steps: int = targets.shape[0]
    data = mujoco.MjData(model)
    rows = np.arange(0, steps, max(1, int(stride)))
    left, right = sole_sites
    sites = [left, right]
    pos, mat = np.empty((len(rows), 2, 3)), np.empty((len(rows), 2, 9))
    qpos, xpos, xmat = data.qpos, data.site_xpos, data.site_xmat  # views, read once
    picked = targets[rows]
    # The kinematics per row, as little Python around it as may be (a population's threads
    # share the GIL: this loop is a tenth of a candidate's run); the heights in one pass.
    for k in range(len(rows)):
        qpos[qpos_index] = picked[k]
        mujoco.mj_kinematics(model, data)
        pos[k] = xpos[sites]
        mat[k] = xmat[sites]
    # Height of each sole above the other sole's plane (a sole's normal: column 2 of its frame).
    d = pos[:, 1] - pos[:, 0]
    h_right = (d * mat[:, 0, 2::3]).sum(axis=1)
    h_left = (-d * mat[:, 1, 2::3]).sum(axis=1)
    flat = np.stack((h_left <= tolerance, h_right <= tolerance), axis=1)
    return np.repeat(flat, np.diff(np.append(rows, steps)), axis=0)
