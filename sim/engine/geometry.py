"""2D support-polygon geometry, compiled: convex hull, signed margin, area and line tests.

All points are (x, y) on the ground plane [m], as separate x and y arrays with a count. A *hull*
is counter-clockwise, has no repeated or collinear vertices (within ``EPS``) and starts at its
lowest-x (then lowest-y) vertex; degenerate hulls are kept: none (no contact), one point (a point
contact), two (a line contact, a sole on its edge).

The one implementation both engines use, per step and per block (``sim.engine.supports``).
Why compiled: called from Python on tuples the same geometry cost ~25 us a step (the hull of 8
contacts ~6 us, the line test ~9 us, the flat soles' polygon ~8 us); compiled it costs ~5 us
with the call overhead, per step as per block row. Measured on the whole per-step engine
(``python -m sim.bench 20``, two runs each, one core of a busy machine): ``step_run_step_us``
86-104 us with the Python geometry (main 9ef074e), 65-66 us compiled; ``measure_fields_us``
61-68 against 33-45 us. The pure-Python version it was ported from
lives on as the tests' reference (``tests/support_reference.py``): the same operations in the
same order, so the same doubles, but for the last digit of a distance to a one-point hull and
of a width, where C's ``hypot`` and CPython's may differ (tests/test_engine.py compares them).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

EPS = 1e-12
"""Geometric tolerance [m]: points closer than this are the same point, and a hull vertex closer
than this to the segment between its two neighbours is collinear (dropped)."""

EPS2 = EPS * EPS


@njit(cache=True, nogil=True)
def _near_segment(ax, ay, ox, oy, bx, by, eps2):
    wx = ax - ox
    wy = ay - oy
    ex = bx - ox
    ey = by - oy
    t = wx * ex + wy * ey
    l2 = ex * ex + ey * ey
    if t <= 0.0 or l2 == 0.0:
        d2 = wx * wx + wy * wy
    elif t >= l2:
        d2 = (ax - bx) ** 2 + (ay - by) ** 2
    else:
        c = wx * ey - wy * ex
        d2 = c * c / l2
    return d2 <= eps2


@njit(cache=True, nogil=True)
def _redundant(ox, oy, ax, ay, bx, by, eps2):
    ux = ax - ox
    uy = ay - oy
    vx = bx - ox
    vy = by - oy
    c = ux * vy - uy * vx
    if c <= 0.0:
        return True
    if c * c > eps2 * (vx * vx + vy * vy):
        return False
    return _near_segment(ax, ay, ox, oy, bx, by, eps2)


@njit(cache=True, nogil=True)
def _sorted(px, py, k):
    """Indices of the k points in (x, y) order (insertion sort: k <= 8; Python's tuple order)."""
    idx = np.arange(k)
    for i in range(1, k):
        j = i
        while j > 0:
            a = idx[j - 1]
            b = idx[j]
            if px[b] < px[a] or (px[b] == px[a] and py[b] < py[a]):
                idx[j - 1] = b
                idx[j] = a
                j -= 1
            else:
                break
    return idx


@njit(cache=True, nogil=True)
def lowest_first(hx, hy, m):
    """Rotate the cycle hx/hy[:m] to start at its lowest (x, y) vertex."""
    best = 0
    for i in range(1, m):
        if hx[i] < hx[best] or (hx[i] == hx[best] and hy[i] < hy[best]):
            best = i
    ox = hx[:m].copy()
    oy = hy[:m].copy()
    for i in range(m):
        hx[i] = ox[(best + i) % m]
        hy[i] = oy[(best + i) % m]


@njit(cache=True, nogil=True)
def _cleanup(hx, hy, m, eps2):
    """Slow path for nearly degenerate inputs: drop redundant vertices of hx/hy[:m] in place until
    none is left, then restart the cycle at the lowest vertex; returns the new count."""
    changed = True
    while changed and m >= 3:
        changed = False
        for i in range(m):
            p = (i - 1) % m
            q = (i + 1) % m
            if _redundant(hx[p], hy[p], hx[i], hy[i], hx[q], hy[q], eps2):
                for j in range(i, m - 1):
                    hx[j] = hx[j + 1]
                    hy[j] = hy[j + 1]
                m -= 1
                changed = True
                break
    if m == 2:
        if hx[1] < hx[0] or (hx[1] == hx[0] and hy[1] < hy[0]):
            hx[0], hx[1] = hx[1], hx[0]
            hy[0], hy[1] = hy[1], hy[0]
        if (hx[1] - hx[0]) ** 2 + (hy[1] - hy[0]) ** 2 <= eps2:
            return 1
        return 2
    if m >= 3:
        lowest_first(hx, hy, m)
    return m


@njit(cache=True, nogil=True)
def _chain(sx, sy, k, reverse, cx, cy, eps2):
    """One monotone chain of the sorted points sx/sy[:k] (the lower one, or the upper one when
    ``reverse``) into cx/cy; returns its length (``convex_hull_of``'s two loops)."""
    n = 0
    for j in range(k):
        i = k - 1 - j if reverse else j
        qx = sx[i]
        qy = sy[i]
        while n >= 2:
            ox = cx[n - 2]
            oy = cy[n - 2]
            ax = cx[n - 1]
            ay = cy[n - 1]
            bx = qx - ox
            by = qy - oy
            c = (ax - ox) * by - (ay - oy) * bx
            if c > 0.0 and (c * c > eps2 * (bx * bx + by * by) or not _near_segment(ax, ay, ox, oy, qx, qy, eps2)):
                break
            n -= 1
        cx[n] = qx
        cy[n] = qy
        n += 1
    return n


@njit(cache=True, nogil=True)
def hull(px, py, k, hx, hy):
    """The convex hull of the k points px/py[:k] into hx/hy (Andrew's monotone chain); returns its
    vertex count."""
    eps2 = EPS2
    if k == 0:
        return 0
    order = _sorted(px, py, k)
    sx = px[order]
    sy = py[order]
    if k < 2:
        hx[0] = sx[0]
        hy[0] = sy[0]
        return 1
    lx = np.empty(k)
    ly = np.empty(k)
    nl = _chain(sx, sy, k, False, lx, ly, eps2)
    ux = np.empty(k)
    uy = np.empty(k)
    nu = _chain(sx, sy, k, True, ux, uy, eps2)
    m = 0
    for i in range(nl - 1):
        hx[m] = lx[i]
        hy[m] = ly[i]
        m += 1
    for i in range(nu - 1):
        hx[m] = ux[i]
        hy[m] = uy[i]
        m += 1
    if m == 2:
        if (hx[1] - hx[0]) ** 2 + (hy[1] - hy[0]) ** 2 <= eps2:
            return 1
        return 2
    j = nl - 1
    if _redundant(hx[m - 1], hy[m - 1], hx[0], hy[0], hx[1], hy[1], eps2) or _redundant(
            hx[j - 1], hy[j - 1], hx[j], hy[j], hx[(j + 1) % m], hy[(j + 1) % m], eps2):
        return _cleanup(hx, hy, m, eps2)
    return m


@njit(cache=True, nogil=True)
def spans_area(px, py, k):
    """Whether the k points px/py[:k] span an area (their hull has more than 2 vertices), mostly
    without building the hull: three points whose triangle is higher than 1e-9 m over its longest
    side settle it (the hull drops only points within EPS of its edges, so a hull that is a
    segment keeps every triangle under 2 k EPS high); otherwise the hull decides."""
    if k < 3:
        return False
    if k <= 64:
        x0 = px[0]
        y0 = py[0]
        for i in range(1, k):
            ex = px[i] - x0
            ey = py[i] - y0
            e2 = ex * ex + ey * ey
            if e2 > 1e-18:
                for j in range(1, k):
                    fx = px[j] - x0
                    fy = py[j] - y0
                    c = ex * fy - ey * fx
                    longest2 = max(e2, fx * fx + fy * fy, (px[j] - px[i]) ** 2 + (py[j] - py[i]) ** 2)
                    if c * c > 1e-18 * longest2:
                        return True
                break
    hx = np.empty(k)
    hy = np.empty(k)
    return hull(px, py, k, hx, hy) > 2


@njit(cache=True, nogil=True)
def width(hx, hy, m):
    """Minimum width [m] of the hull hx/hy[:m]: the narrowest strip holding it, over the directions
    of its edges (rotating calipers); 0 for a point or a segment."""
    if m < 3:
        return 0.0
    best = math.inf
    ax = hx[m - 1]
    ay = hy[m - 1]
    for i in range(m):
        bx = hx[i]
        by = hy[i]
        ex = bx - ax
        ey = by - ay
        length = math.hypot(ex, ey)
        if length > EPS:
            far = 0.0
            for j in range(m):
                h = (ex * (hy[j] - ay) - ey * (hx[j] - ax)) / length
                if h > far:
                    far = h
            if far < best:
                best = far
        ax = bx
        ay = by
    return best if best < math.inf else 0.0


@njit(cache=True, nogil=True)
def on_line(px, py, k, tol):
    """Whether the k points px/py[:k] all lie within ``tol`` [m] of one line (their hull's width is
    at most 2 tol); tol = 0: the exact test, ``not spans_area``."""
    if not spans_area(px, py, k):
        return True
    if tol <= 0.0:
        return False
    hx = np.empty(k)
    hy = np.empty(k)
    m = hull(px, py, k, hx, hy)
    return width(hx, hy, m) <= 2.0 * tol


@njit(cache=True, nogil=True)
def margin(px, py, hx, hy, m):
    """Signed distance of the point (px, py) to the hull hx/hy[:m] and its nearest boundary point:
    (d, qx, qy, found). d [m] is positive inside (to the nearest edge), 0 on the boundary, negative
    outside; for a segment or a point minus the distance to it; no hull: (-inf, 0, 0, False)."""
    if m == 0:
        return -math.inf, 0.0, 0.0, False
    if m == 1:
        return 0.0 - math.hypot(px - hx[0], py - hy[0]), hx[0], hy[0], True
    if m == 2:
        ax = hx[0]
        ay = hy[0]
        first = 1
        inside = False
    else:
        ax = hx[m - 1]
        ay = hy[m - 1]
        first = 0
        inside = True
    best = math.inf
    qx = 0.0
    qy = 0.0
    for i in range(first, m):
        bx = hx[i]
        by = hy[i]
        ex = bx - ax
        ey = by - ay
        wx = px - ax
        wy = py - ay
        if ex * wy - ey * wx < 0.0:
            inside = False
        t = wx * ex + wy * ey
        if t <= 0.0:
            cx = ax
            cy = ay
        else:
            l2 = ex * ex + ey * ey
            if t >= l2:
                cx = bx
                cy = by
            else:
                t /= l2
                cx = ax + t * ex
                cy = ay + t * ey
        dx = px - cx
        dy = py - cy
        d2 = dx * dx + dy * dy
        if d2 < best:
            best = d2
            qx = cx
            qy = cy
        ax = bx
        ay = by
    d = math.sqrt(best)
    return (d if inside else 0.0 - d), qx, qy, True
