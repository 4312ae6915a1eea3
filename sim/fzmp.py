"""The fictitious ZMP of a tipping foot: the zero-moment point with its rotation taken out.

To first order at the onset of rotation (the support foot's angular velocity is
small then; the velocity-product terms of the rigid rotation are dropped): with the pivot c at the
support foot's CoP, the whole robot's inertia I_c about c, the foot's horizontal angular
acceleration alpha, and the ground wrench (N_c, F) of the actual motion,

    N_flat = N_c - I_c alpha,   FZMP = c + (-N_flat_y, N_flat_x) / F_z.

Both meters (``sim.balance.BalanceMeter`` per step, ``sim.engine.measures.ArrayMeter`` per
block) call it for the rare steps whose anchor foot tips on an edge.
"""

from __future__ import annotations

import numpy as np


def spin_inertia(ximat: np.ndarray, inertia: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """(..., 3, 3) sum of the links' own inertia tensors in the ground frame [kg m^2], from their
    orientations ``ximat`` (..., nb, 9) and principal inertias ``inertia`` (nb, 3)."""
    rmat = ximat.reshape(*ximat.shape[:-1], 3, 3)
    world = (rmat * inertia[:, None, :]) @ np.swapaxes(rmat, -1, -2)
    return rot.T @ world.sum(axis=-3) @ rot


def held_flat_point(c, alpha, omega, centre, moment, force, rot, roll_stop_s, links, mass
                    ) -> tuple[float, float]:
    """:func:`held_flat_points` of one step: (3,) vectors in, the FZMP (x, y) out; ``links()``
    -> the links' CoMs (nb, 3) world [m] and their spin inertia (3, 3) ground [kg m^2]."""
    def one(rows):
        xipos, spin = links()
        return xipos[None], spin[None]

    c, alpha, omega, centre, moment, force = (np.asarray(v, dtype=float)[None]
                                              for v in (c, alpha, omega, centre, moment, force))
    p = held_flat_points(c, alpha, omega, centre, moment, force, rot, roll_stop_s, one, mass)
    return (float(p[0, 0]), float(p[0, 1]))


def held_flat_points(c, alpha, omega, centre, moment, force, rot, roll_stop_s, links, mass) -> np.ndarray:
    """The FZMP of m steps whose anchor foot tips (module docstring), ground frame. One call for
    a block's rows: per row, a dozen small numpy calls held the GIL for most of an optimiser's
    candidate run (exp2: 0.58 of 1.58 s), and the threads of a population waited on it.

    Args:
        c: (m, 3) the pivot: the anchor foot's CoP on the plane [m].
        alpha, omega: (m, 3) world-frame angular acceleration [rad/s^2] and velocity [rad/s] of
            the anchor foot.
        centre: (m, 3) its sole's centre, ground frame [m].
        moment, force: (m, 3) the ground's wrench of the actual motion (about the origin) [N m, N].
        rot: (3, 3) the ground frame's rotation.
        roll_stop_s: ``BalanceConfig.roll_stop_s`` [s].
        links: ``links(rows)`` -> the links' CoMs (k, nb, 3) world [m] and their spin inertias
            (k, 3, 3) ground [kg m^2] at the steps ``rows`` (k indices into m): only the steps
            whose foot lifts its sole (it may cost a kinematics pass each).
        mass: (nb,) the links' masses [kg].

    Returns:
        (m, 2) the FZMP on the ground plane [m].
    """
    alpha = alpha @ rot
    alpha[:, 2] = 0.0
    omega = omega @ rot
    omega[:, 2] = 0.0
    r = centre - c
    # Only a rotation that lifts the sole off the ground is a tip: the sole's centre must
    # accelerate away from the plane. A foot rocking back down onto its sole (or braking a
    # rock) rotates the other way, and holding it flat would put the FZMP on the sole's own
    # side, hundreds of millimetres off (measured on walk.xml before this check).
    # A steady roll that lifts the sole is a tip as well (its acceleration may be nil): it
    # counts as the acceleration that would stop it within roll_stop_s.
    rolls = omega[:, 0] * r[:, 1] - omega[:, 1] * r[:, 0] > 0.0
    alpha[rolls] += omega[rolls] / roll_stop_s
    tips = alpha[:, 0] * r[:, 1] - alpha[:, 1] * r[:, 0] > 0.0
    fz = force[:, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.stack((-moment[:, 1] / fz, moment[:, 0] / fz), axis=1)
    rows = np.flatnonzero(tips)
    if len(rows) == 0:
        return out
    xipos, spin = links(rows)
    c, force, alpha = c[rows], force[rows], alpha[rows]
    rho = xipos @ rot - c[:, None, :]  # (k, nb, 3)
    # Whole-robot inertia about the pivot: sum of m (|rho|^2 E - rho rho^T) + link spin inertias.
    mrr = (np.swapaxes(rho, 1, 2) * mass) @ rho
    inertia = np.trace(mrr, axis1=1, axis2=2)[:, None, None] * np.eye(3) - mrr + spin
    n_flat = moment[rows] - np.cross(c, force) - (inertia @ alpha[:, :, None])[:, :, 0]
    # First order: the normal force of the actual motion. (Dividing by the held-flat normal
    # force instead sent the FZMP kilometres away whenever a jolt made it near zero.)
    fz = force[:, 2]
    loaded = fz > 1e-6
    with np.errstate(invalid="ignore", divide="ignore"):
        held = np.stack((c[:, 0] - n_flat[:, 1] / fz, c[:, 1] + n_flat[:, 0] / fz), axis=1)
    out[rows] = np.where(loaded[:, None], held, c[:, :2])
    return out
