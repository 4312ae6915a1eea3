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

from sim.zmp import cross3


def spin_inertia(ximat: np.ndarray, inertia: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """(3, 3) sum of the links' own inertia tensors in the ground frame [kg m^2], from their
    orientations ``ximat`` (nb, 9) and principal inertias ``inertia`` (nb, 3)."""
    rmat = ximat.reshape(-1, 3, 3)
    world = (rmat * inertia[:, None, :]) @ rmat.transpose(0, 2, 1)
    return rot.T @ world.sum(axis=0) @ rot


def held_flat_point(c, alpha, omega, centre, moment, force, rot, roll_stop_s, links, mass
                    ) -> tuple[float, float]:
    """The FZMP of a tipping anchor foot (module docstring), ground frame.

    Args:
        c: (3,) the pivot: the anchor foot's CoP on the plane [m].
        alpha, omega: (3,) world-frame angular acceleration [rad/s^2] and velocity [rad/s] of the
            anchor foot.
        centre: (3,) its sole's centre, ground frame [m].
        moment, force: (3,) the ground's wrench of the actual motion (about the origin) [N m, N].
        rot: The ground frame's rotation.
        roll_stop_s: ``BalanceConfig.roll_stop_s`` [s].
        links: ``links()`` -> the links' CoMs (nb, 3) world [m] and their spin inertia (3, 3)
            ground [kg m^2]; called only if the foot lifts its sole (it may cost a kinematics pass).
        mass: (nb,) the links' masses [kg].
    """
    alpha = np.asarray(alpha) @ rot
    alpha = np.array((alpha[0], alpha[1], 0.0))
    omega = np.asarray(omega) @ rot
    omega = np.array((omega[0], omega[1], 0.0))
    # Only a rotation that lifts the sole off the ground is a tip: the sole's centre must
    # accelerate away from the plane. A foot rocking back down onto its sole (or braking a
    # rock) rotates the other way, and holding it flat would put the FZMP on the sole's own
    # side, hundreds of millimetres off (measured on walk.xml before this check).
    # A steady roll that lifts the sole is a tip as well (its acceleration may be nil): it
    # counts as the acceleration that would stop it within roll_stop_s.
    if float(cross3(omega, centre - c)[2]) > 0.0:
        alpha = alpha + omega / roll_stop_s
    if float(cross3(alpha, centre - c)[2]) <= 0.0:
        return (-float(moment[1]) / float(force[2]), float(moment[0]) / float(force[2]))
    xipos, spin = links()
    rho = xipos @ rot - c
    # Whole-robot inertia about the pivot: sum of m (|rho|^2 E - rho rho^T) + link spin inertias.
    mrr = (rho.T * mass) @ rho
    inertia = np.trace(mrr) * np.eye(3) - mrr + spin
    n_c = moment - cross3(c, force)
    n_flat = n_c - inertia @ alpha
    # First order: the normal force of the actual motion. (Dividing by the held-flat normal
    # force instead sent the FZMP kilometres away whenever a jolt made it near zero.)
    fz = float(force[2])
    if not fz > 1e-6:
        return (float(c[0]), float(c[1]))
    return (float(c[0] - n_flat[1] / fz), float(c[1] + n_flat[0] / fz))
