"""The support-polygon geometry of many steps at once, compiled: ``sim.support``'s hull, margin and
area test over the rows of a recorded block.

Why compiled: the rollout engine steps a run at ~18 us a step; the same geometry called from
Python row by row (``sim.support`` on tuples) cost ~33 us a step on walk.xml (cProfile: the
hulls 0.33 s, the margins 0.10 s, the rectangles 0.05 s of a 13.5 s walk), twice the physics.
numba compiles these loops; they are line-for-line ports of ``sim.support`` (same operations
in the same order, so the same doubles come out, but for the last digit of a distance to a
one-point hull, where C's ``hypot`` and CPython's may differ: tests/test_engine.py compares them
with the Python functions), on padded arrays: a polygon is (MAX_POINTS, 2) coordinates and a
count. The Newton-Euler sums and the contact pass of a row are here too (in numpy on (n, 8, 3)
blocks they cost ~2.5 us a step more: ``python -m sim.bench``'s regular_ratio 1.45 against 1.32).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.support import EPS

EPS2 = EPS * EPS
MAX_POINTS = 8
"""Points a step's polygon is built from: 4 contacts (or 4 sole corners) a foot."""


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
def _lowest_first(hx, hy, m):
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
    """``sim.support._cleanup`` on hx/hy[:m] in place; returns the new count."""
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
        _lowest_first(hx, hy, m)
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
    """``sim.support.convex_hull_of`` of the k points px/py[:k] into hx/hy; returns the count."""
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
    """``sim.support.spans_area`` of the k points px/py[:k]."""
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
    """``sim.support.width`` of the hull hx/hy[:m]."""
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
    """``sim.support.on_line`` of the k points px/py[:k]."""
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
    """``sim.support.margin`` of point (px, py) to the hull hx/hy[:m]: (d, qx, qy, found)."""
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


@njit(cache=True, nogil=True)
def contact_polygons(pts, valid, bearing, zmp, poly, count, line_tol):
    """Per step: the hull of the valid contacts (into poly/count), the ZMP's margin to it, and
    whether the bearing contacts lie on a line (the edge).

    Args:
        pts: (n, 8, 2) contact points; valid, bearing: (n, 8) bool.
        zmp: (n, 2), nan where there is none.
        poly: (n, 8, 2) out; count: (n,) out.
        line_tol: The bearing contacts are an edge when all lie within this of one line [m]
            (``BalanceConfig.line_tol``).

    Returns:
        (margin (n,), edge (n,) bool).
    """
    n = pts.shape[0]
    out_margin = np.empty(n)
    edge = np.zeros(n, dtype=np.bool_)
    px = np.empty(MAX_POINTS)
    py = np.empty(MAX_POINTS)
    bx = np.empty(MAX_POINTS)
    by = np.empty(MAX_POINTS)
    hx = np.empty(MAX_POINTS)
    hy = np.empty(MAX_POINTS)
    for i in range(n):
        k = 0
        kb = 0
        for j in range(pts.shape[1]):
            if valid[i, j]:
                px[k] = pts[i, j, 0]
                py[k] = pts[i, j, 1]
                k += 1
                if bearing[i, j]:
                    bx[kb] = pts[i, j, 0]
                    by[kb] = pts[i, j, 1]
                    kb += 1
        m = hull(px, py, k, hx, hy)
        count[i] = m
        for v in range(m):
            poly[i, v, 0] = hx[v]
            poly[i, v, 1] = hy[v]
        z = zmp[i, 0]
        if z == z:
            out_margin[i] = margin(zmp[i, 0], zmp[i, 1], hx, hy, m)[0]
        else:
            out_margin[i] = -math.inf
        edge[i] = kb > 0 and on_line(bx, by, kb, line_tol)
    return out_margin, edge


@njit(cache=True, nogil=True)
def flat_polygons(flat, centre, yaw, half_length, half_width, rect_is_hull, poly, count):
    """Per step: the hull of the full sole rectangles of the feet that should be flat
    (``BalanceMeter._flat_polygon``), into poly/count.

    Args:
        flat: (n, 2) bool; centre: (n, 2, 2) each sole's centre; yaw: (n, 2) [rad].
    """
    n = flat.shape[0]
    px = np.empty(MAX_POINTS)
    py = np.empty(MAX_POINTS)
    hx = np.empty(MAX_POINTS)
    hy = np.empty(MAX_POINTS)
    for i in range(n):
        k = 0
        for f in range(2):
            if flat[i, f]:
                cx = centre[i, f, 0]
                cy = centre[i, f, 1]
                c = math.cos(yaw[i, f])
                s = math.sin(yaw[i, f])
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
                k += 4
        if k == 4 and rect_is_hull:
            for v in range(4):
                hx[v] = px[v]
                hy[v] = py[v]
            _lowest_first(hx, hy, 4)
            m = 4
        else:
            m = hull(px, py, k, hx, hy)
        count[i] = m
        for v in range(m):
            poly[i, v, 0] = hx[v]
            poly[i, v, 1] = hy[v]


@njit(cache=True, nogil=True)
def margins(points, poly, count):
    """Per step: the margin of ``points`` (n, 2) to the polygon and the shortest vector from the
    point to it where it is outside (``BalanceMeter._finish``'s correction)."""
    n = points.shape[0]
    out = np.empty(n)
    corr = np.zeros((n, 2))
    hx = np.empty(MAX_POINTS)
    hy = np.empty(MAX_POINTS)
    for i in range(n):
        m = count[i]
        for v in range(m):
            hx[v] = poly[i, v, 0]
            hy[v] = poly[i, v, 1]
        d, qx, qy, found = margin(points[i, 0], points[i, 1], hx, hy, m)
        out[i] = d
        if found and d < 0:
            corr[i, 0] = qx - points[i, 0]
            corr[i, 1] = qy - points[i, 1]
    return out, corr


class Polygons:
    """A run's polygons, one a step, held as padded arrays; reads as a sequence of hull tuples
    (``sim.support``'s form) without building 2 x 13,500 tuples a run.

    Args:
        coords: (n, MAX_POINTS, 2) vertices [m]; count: (n,) vertices of each polygon.
    """

    __slots__ = ("coords", "count")

    def __init__(self, coords: np.ndarray, count: np.ndarray) -> None:
        self.coords = coords
        self.count = count

    @classmethod
    def concat(cls, parts: list["Polygons"]) -> "Polygons":
        if not parts:
            return cls(np.zeros((0, MAX_POINTS, 2)), np.zeros(0, dtype=np.int64))
        return cls(np.concatenate([p.coords for p in parts]), np.concatenate([p.count for p in parts]))

    def __len__(self) -> int:
        return len(self.count)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return Polygons(self.coords[i], self.count[i])
        c = int(self.count[i])
        return tuple(map(tuple, self.coords[i, :c].tolist()))

    def __iter__(self):
        rows = self.coords.tolist()
        for r, c in zip(rows, self.count.tolist()):
            yield tuple(map(tuple, r[:c]))

    def __eq__(self, other) -> bool:
        try:
            return len(self) == len(other) and all(a == b for a, b in zip(self, other))
        except TypeError:
            return NotImplemented

    def __repr__(self) -> str:
        return f"Polygons({len(self)} steps)"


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
        # the waist's cfrc_int, from root_site's frame (the waist's axes) to the world's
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
                valid[i, q] = True
                gx = cx * rot[0, 0] + cy * rot[1, 0] + cz * rot[2, 0]  # pos @ rot
                gy = cx * rot[0, 1] + cy * rot[1, 1] + cz * rot[2, 1]
                pts[i, q, 0] = gx
                pts[i, q, 1] = gy
                normal[q] = f0
                foot[i, k] += f0
                total += f0
                sx += f0 * gx
                sy += f0 * gy
        if total > 1e-9:
            cop[i, 0] = sx / total
            cop[i, 1] = sy / total
            least = load_share * total
            for q in range(2 * slots):
                bearing[i, q] = valid[i, q] and normal[q] >= least
        sm0 = sm1 = sm2 = 0.0
        for b in range(len(mass)):
            qx, qy, qz = r[link_pos[b]], r[link_pos[b] + 1], r[link_pos[b] + 2]
            ax = r[link_acc[b]] * mass[b]
            ay = r[link_acc[b] + 1] * mass[b]
            az = r[link_acc[b] + 2] * mass[b]
            sm0 += qy * az - qz * ay
            sm1 += qz * ax - qx * az
            sm2 += qx * ay - qy * ax
        force[i, 0], force[i, 1], force[i, 2] = fx, fy, fz
        moment[i, 0], moment[i, 1], moment[i, 2] = mx, my, mz
        simple[i, 0], simple[i, 1], simple[i, 2] = sm0, sm1, sm2
    return force, moment, simple, pts, valid, bearing, foot, cop
