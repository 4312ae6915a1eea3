"""What holds the robot, for rows of a Trace: the support polygons, the edge, the FZMP's anchor and
flag; one implementation for both engines (the per-step engine calls it on one row a step, the
rollout engine on a block of rows).

Each engine reads its own sources (a live ``MjData``, or recorded sensor rows) into the Trace's
ZMP, CoM and foot forces and into the step's contact points and sole poses; :class:`SupportStage`
then does the rest, in two compiled passes with the rare held-flat FZMP in between (the module
docstring of ``sim.balance`` says what each measure means and why):

1. :func:`contact_rows`: the hull of the contacts and the ZMP's margin to it, whether the bearing
   contacts lie on a line (the edge) and for how many steps they have, the loaded anchor foot,
   and the FZMP where the anchor does not tip (the ZMP, or the CoM's projection without one);
2. the engine computes the held-flat FZMP of the steps whose anchor tips on an edge;
3. :func:`flat_rows`: the polygon of the soles that should be flat, the FZMP's margin to it, the
   correction and the flag.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.engine.geometry import hull, lowest_first, margin, on_line
from sim.record import MAX_POINTS, Trace

EDGE_STEPS = 5
"""[steps] consecutive steps on an edge before the robot counts as rotating about it (5 ms at the
1 ms step: the shortest edge event, ``sim.summary.EDGE_EVENT_S``). At a heel strike the bearing
contacts are on a line for 1-4 ms while the impact rocks the foot."""


@njit(cache=True, nogil=True)
def _gather(pts, valid, bearing, j, px, py, bx, by):
    """Row j's valid contact points into px/py and the bearing ones into bx/by: (k, kb)."""
    k = 0
    kb = 0
    for s in range(pts.shape[1]):
        if valid[j, s]:
            px[k] = pts[j, s, 0]
            py[k] = pts[j, s, 1]
            k += 1
            if bearing[j, s]:
                bx[kb] = pts[j, s, 0]
                by[kb] = pts[j, s, 1]
                kb += 1
    return k, kb


@njit(cache=True, nogil=True)
def contact_rows(start, pts, valid, bearing, line_tol, foot_load, edge_run,
                 zmp, com, foot_force, flat, poly, count, out_margin, edge, fzmp, anchor):
    """Pass 1 over the Trace rows ``start .. start + n - 1``.

    Args:
        start: The first row.
        pts: (n, slots, 2) the contact points on the ground plane [m]; valid, bearing: (n, slots)
            bool, a contact there and whether it bears load (``BalanceConfig.load_share``).
        line_tol: ``BalanceConfig.line_tol`` [m]; foot_load: a foot carries load above this [N].
        edge_run: Steps on an edge just before ``start``.
        zmp, com, foot_force, flat: The Trace's columns (read).
        poly, count, out_margin, edge, fzmp: The Trace's ``polygon`` (coords, count), ``margin``,
            ``edge`` and ``fzmp`` columns (written).
        anchor: (n,) out: the anchor foot (0 left, 1 right) where it is loaded and tips on an
            edge (the engine computes the held-flat FZMP there), else -1.

    Returns:
        Steps on an edge after the last row.
    """
    px = np.empty(MAX_POINTS)
    py = np.empty(MAX_POINTS)
    bx = np.empty(MAX_POINTS)
    by = np.empty(MAX_POINTS)
    hx = np.empty(MAX_POINTS)
    hy = np.empty(MAX_POINTS)
    for j in range(pts.shape[0]):
        i = start + j
        k, kb = _gather(pts, valid, bearing, j, px, py, bx, by)
        m = hull(px, py, k, hx, hy)
        count[i] = m
        for v in range(m):
            poly[i, v, 0] = hx[v]
            poly[i, v, 1] = hy[v]
        zx = zmp[i, 0]
        out_margin[i] = margin(zx, zmp[i, 1], hx, hy, m)[0] if zx == zx else -math.inf
        on_edge = kb > 0 and on_line(bx, by, kb, line_tol)
        edge[i] = on_edge
        edge_run = edge_run + 1 if on_edge else 0
        loaded_l = flat[i, 0] and foot_force[i, 0] > foot_load
        loaded_r = flat[i, 1] and foot_force[i, 1] > foot_load
        anchor[j] = -1
        if loaded_l or loaded_r or zx == zx:
            fzmp[i, 0], fzmp[i, 1] = zx, zmp[i, 1]
        else:  # nothing holds the robot: the CoM's projection
            fzmp[i, 0], fzmp[i, 1] = com[i, 0], com[i, 1]
        if (loaded_l or loaded_r) and edge_run >= EDGE_STEPS:
            left = loaded_l and (not loaded_r or foot_force[i, 0] >= foot_force[i, 1])
            anchor[j] = 0 if left else 1
    return edge_run


@njit(cache=True, nogil=True)
def _sole_corners(cx, cy, yaw, half_length, half_width, px, py, k):
    """The 4 corners of a sole rectangle (centre, heading yaw [rad]) counter-clockwise into
    px/py[k:k + 4]: rear right, front right, front left, rear left."""
    c = math.cos(yaw)
    s = math.sin(yaw)
    lx = c * half_length
    ly = s * half_length
    wx = -s * half_width
    wy = c * half_width
    px[k] = cx - lx - wx
    py[k] = cy - ly - wy
    px[k + 1] = cx + lx - wx
    py[k + 1] = cy + ly - wy
    px[k + 2] = cx + lx + wx
    py[k + 2] = cy + ly + wy
    px[k + 3] = cx - lx + wx
    py[k + 3] = cy - ly + wy


@njit(cache=True, nogil=True)
def flat_rows(start, centre, yaw, half_length, half_width, rect_is_hull, tolerance, foot_load,
              flat, foot_force, fzmp, poly, count, fzmp_margin, correction, flag):
    """Pass 3 over the Trace rows ``start .. start + n - 1``.

    Args:
        start: The first row.
        centre: (n, 2, 2) each sole's centre on the ground plane [m]; yaw: (n, 2) its heading [rad].
        half_length, half_width: The sole's half sizes [m]; rect_is_hull: both are positive (a
            sole's 4 corners are their own hull).
        tolerance: ``BalanceConfig.tolerance`` [m]; foot_load: a foot carries load above this [N].
        flat, foot_force, fzmp: The Trace's columns (read).
        poly, count, fzmp_margin, correction, flag: The Trace's ``flat_polygon`` (coords, count),
            ``fzmp_margin``, ``correction`` and ``flag`` columns (written).
    """
    px = np.empty(MAX_POINTS)
    py = np.empty(MAX_POINTS)
    hx = np.empty(MAX_POINTS)
    hy = np.empty(MAX_POINTS)
    for j in range(centre.shape[0]):
        i = start + j
        k = 0
        for f in range(2):
            if flat[i, f]:
                _sole_corners(centre[j, f, 0], centre[j, f, 1], yaw[j, f], half_length, half_width, px, py, k)
                k += 4
        if k == 4 and rect_is_hull:  # one sole: its corners, started at the lowest, are the hull
            for v in range(4):
                hx[v] = px[v]
                hy[v] = py[v]
            lowest_first(hx, hy, 4)
            m = 4
        else:
            m = hull(px, py, k, hx, hy)
        count[i] = m
        for v in range(m):
            poly[i, v, 0] = hx[v]
            poly[i, v, 1] = hy[v]
        d, qx, qy, found = margin(fzmp[i, 0], fzmp[i, 1], hx, hy, m)
        fzmp_margin[i] = d
        correction[i, 0], correction[i, 1] = 0.0, 0.0
        if found and d < 0:
            correction[i, 0] = qx - fzmp[i, 0]
            correction[i, 1] = qy - fzmp[i, 1]
        loaded = (flat[i, 0] and foot_force[i, 0] > foot_load) or (flat[i, 1] and foot_force[i, 1] > foot_load)
        flag[i] = (not loaded) or d < -tolerance


class SupportStage:
    """Passes 1 and 3 (module docstring) over the rows of a run's Trace, in order; it carries the
    steps on an edge from one call to the next.

    Args:
        config: ``sim.balance.BalanceConfig``.
        foot_load_n: A foot carries load above this [N].
        sole_half: The soles' half length and half width [m].
    """

    def __init__(self, config, foot_load_n: float, sole_half: tuple[float, float]) -> None:
        self._line_tol, self._tolerance = float(config.line_tol), float(config.tolerance)
        self._foot_load = float(foot_load_n)
        self._half = (float(sole_half[0]), float(sole_half[1]))
        self._rect_is_hull = min(sole_half) > 1e-6
        self.edge_run = 0
        """Steps on an edge so far."""

    def bind(self, trace: Trace) -> None:
        """Work on ``trace`` (its ZMP, CoM, foot forces and flat soles filled for the rows a call
        covers, before the call)."""
        c = trace.columns
        self._in = (c["zmp"], c["com"], c["foot_force"], c["flat"])
        self._contact_out = (c["polygon"].coords, c["polygon"].count, c["margin"], c["edge"], c["fzmp"])
        self._flat_in = (c["flat"], c["foot_force"], c["fzmp"])
        self._flat_out = (c["flat_polygon"].coords, c["flat_polygon"].count, c["fzmp_margin"],
                          c["correction"], c["flag"])

    def contacts(self, start: int, pts: np.ndarray, valid: np.ndarray, bearing: np.ndarray,
                 anchor: np.ndarray) -> None:
        """Pass 1 over ``len(pts)`` rows from ``start``; ``anchor`` (n,) int gets the tipping
        anchor feet (-1: none)."""
        self.edge_run = contact_rows(start, pts, valid, bearing, self._line_tol, self._foot_load, self.edge_run,
                                     *self._in, *self._contact_out, anchor)

    def soles(self, start: int, centre: np.ndarray, yaw: np.ndarray) -> None:
        """Pass 3 over ``len(centre)`` rows from ``start`` (after the held-flat FZMPs are in)."""
        flat_rows(start, centre, yaw, *self._half, self._rect_is_hull, self._tolerance, self._foot_load,
                  *self._flat_in, *self._flat_out)
