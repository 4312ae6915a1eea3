"""The ground wrench and the foot contacts of recorded sensor rows, compiled (the rollout engine's
input to the balance measures: ``sim.engine.measures``).

Why compiled: in numpy on (n, 8, 3) blocks the same sums cost ~2.5 us a step more (``python -m
sim.bench``'s regular_ratio 1.45 against 1.32).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _waist_wrench(r, col):
    """The waist's cfrc_int of sensor row ``r``, from root_site's frame (the waist's axes) to the
    world's: force and moment about the origin."""
    fx = fy = fz = 0.0
    tx = ty = tz = 0.0
    for j in range(3):
        a = col[j]
        fx += r[a] * r[col[3] + j]
        fy += r[a + 1] * r[col[3] + j]
        fz += r[a + 2] * r[col[3] + j]
        tx += r[a] * r[col[4] + j]
        ty += r[a + 1] * r[col[4] + j]
        tz += r[a + 2] * r[col[4] + j]
    px, py, pz = r[col[5]], r[col[5] + 1], r[col[5] + 2]
    mx = tx + (py * fz - pz * fy)
    my = ty + (pz * fx - px * fz)
    mz = tz + (px * fy - py * fx)
    return fx, fy, fz, mx, my, mz


@njit(cache=True, nogil=True)
def _add_contacts(r, col, slots, rot, pts, valid, normal, foot, w):
    """Sensor row ``r``'s foot contacts into its rows ``pts``, ``valid``, ``normal`` and ``foot``,
    their wrenches added to ``w`` (fx, fy, fz, mx, my, mz); returns ``w``, the total normal force
    and its moment sums on the ground plane (for the CoP)."""
    fx, fy, fz, mx, my, mz = w
    total = 0.0
    sx = 0.0
    sy = 0.0
    for k in range(2):
        base = col[6 + k]
        found = int(r[base])
        for s in range(min(found, slots)):
            o = base + 13 * s
            f0, f1, f2 = r[o + 1], r[o + 2], r[o + 3]
            cx, cy, cz = r[o + 4], r[o + 5], r[o + 6]
            n0, n1, n2 = r[o + 7], r[o + 8], r[o + 9]
            t0, t1, t2 = r[o + 10], r[o + 11], r[o + 12]
            b0 = n1 * t2 - n2 * t1
            b1 = n2 * t0 - n0 * t2
            b2 = n0 * t1 - n1 * t0
            wx = f0 * n0 + f1 * t0 + f2 * b0
            wy = f0 * n1 + f1 * t1 + f2 * b1
            wz = f0 * n2 + f1 * t2 + f2 * b2
            fx += wx
            fy += wy
            fz += wz
            mx += cy * wz - cz * wy
            my += cz * wx - cx * wz
            mz += cx * wy - cy * wx
            q = k * slots + s
            valid[q] = True
            gx = cx * rot[0, 0] + cy * rot[1, 0] + cz * rot[2, 0]  # pos @ rot
            gy = cx * rot[0, 1] + cy * rot[1, 1] + cz * rot[2, 1]
            pts[q, 0] = gx
            pts[q, 1] = gy
            normal[q] = f0
            foot[k] += f0
            total += f0
            sx += f0 * gx
            sy += f0 * gy
    return (fx, fy, fz, mx, my, mz), total, sx, sy


@njit(cache=True, nogil=True)
def _simple_moment(r, link_pos, link_acc, mass):
    """The simplified moment of sensor row ``r``: the links' sum of pos x (mass acc)."""
    sm0 = sm1 = sm2 = 0.0
    for b in range(len(mass)):
        qx, qy, qz = r[link_pos[b]], r[link_pos[b] + 1], r[link_pos[b] + 2]
        ax = r[link_acc[b]] * mass[b]
        ay = r[link_acc[b] + 1] * mass[b]
        az = r[link_acc[b] + 2] * mass[b]
        sm0 += qy * az - qz * ay
        sm1 += qz * ax - qx * az
        sm2 += qx * ay - qy * ax
    return sm0, sm1, sm2


@njit(cache=True, nogil=True)
def wrenches_and_contacts(sd, col, link_pos, link_acc, mass, slots, load_share, rot):
    """Per recorded row of sensor data ``sd`` (n, nsensordata): the wrench the ground supplies
    (the robot's Newton-Euler sums less the external forces: the waist's ``cfrc_int`` plus the
    contact wrenches), the simplified moment and the foot contacts (``sim.engine.measures``;
    world frame).

    ``col``: column of base_xaxis, base_yaxis, base_zaxis, root_force, root_torque, base_pos,
    left_contacts, right_contacts; ``link_pos``/``link_acc``: each link's columns; ``mass`` (nb,);
    ``slots`` contacts a foot; ``load_share`` as
    ``BalanceConfig.load_share``; ``rot`` (3, 3) the ground frame (columns: its axes).

    Returns:
        ground force, ground moment (about the origin), simple moment (n, 3), world frame; contact points on
        the ground plane (n, 2 slots, 2), valid and bearing (n, 2 slots) bool, foot forces (n, 2),
        CoP on the ground plane (n, 2; nan without load).
    """
    n = sd.shape[0]
    force = np.zeros((n, 3))
    moment = np.zeros((n, 3))
    simple = np.zeros((n, 3))
    pts = np.zeros((n, 2 * slots, 2))
    valid = np.zeros((n, 2 * slots), dtype=np.bool_)
    bearing = np.zeros((n, 2 * slots), dtype=np.bool_)
    foot = np.zeros((n, 2))
    cop = np.full((n, 2), np.nan)
    normal = np.zeros(2 * slots)
    for i in range(n):
        r = sd[i]
        w, total, sx, sy = _add_contacts(r, col, slots, rot, pts[i], valid[i], normal, foot[i], _waist_wrench(r, col))
        if total > 1e-9:
            cop[i, 0] = sx / total
            cop[i, 1] = sy / total
            least = load_share * total
            for q in range(2 * slots):
                bearing[i, q] = valid[i, q] and normal[q] >= least
        force[i, 0], force[i, 1], force[i, 2] = w[0], w[1], w[2]
        moment[i, 0], moment[i, 1], moment[i, 2] = w[3], w[4], w[5]
        simple[i, 0], simple[i, 1], simple[i, 2] = _simple_moment(r, link_pos, link_acc, mass)
    return force, moment, simple, pts, valid, bearing, foot, cop
