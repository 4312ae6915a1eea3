"""The tests' reference for the support-polygon geometry: the pure-Python version of
``sim.engine.geometry`` (convex hull of the foot contacts, stability margin, ZMP correction).

Both engines use the compiled geometry (``sim.engine.geometry``, ``sim.engine.supports``); this is
what it was ported from, operation for operation, kept to test it against (tests/test_engine.py)
and tested itself on shapes with known answers (tests/test_support.py).

All points are ``(x, y)`` in the ground plane, in [m]. A *hull* is a tuple of such points as
returned by :func:`convex_hull`: counter-clockwise, no repeated or collinear vertices, starting at
the lowest-x (then lowest-y) vertex. Degenerate hulls are kept as they are: ``()`` (no contact),
``(p,)`` (a point contact) and ``(a, b)`` (a line contact, e.g. a sole on its edge). It works on
plain Python floats and tuples and the ``math`` module (measured: a monotone chain on 8 points as
tuples ~5 us, ``scipy.spatial.ConvexHull`` ~30 us).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from sim.engine.geometry import EPS  # the compiled geometry's own tolerance

__all__ = [
    "EPS",
    "Point",
    "SupportPolygon",
    "contains",
    "convex_hull",
    "convex_hull_of",
    "correction_vector",
    "margin",
    "nearest_boundary_point",
    "polygon_area",
    "rectangle",
    "signed_distance",
    "spans_area",
    "on_line",
    "width",
]

Point = tuple[float, float]
"""A point ``(x, y)`` in the ground plane [m]."""


_EPS2 = EPS * EPS


# --------------------------------------------------------------------------------------------
# Boundary conversion (numpy arrays / sequences -> tuples of Python floats)
# --------------------------------------------------------------------------------------------


def _as_points(points: Any) -> list[Point]:
    """Convert an iterable of ``(x, y[, ...])`` pairs or a ``(k, >=2)`` array to a list of tuples."""
    tolist = getattr(points, "tolist", None)
    if tolist is not None:  # numpy array: one C-level conversion instead of k*2 numpy scalars
        points = tolist()
    try:
        pts = [(float(p[0]), float(p[1])) for p in points]
    except (TypeError, IndexError, KeyError) as exc:
        raise ValueError(
            "points must be an iterable of (x, y) pairs or a (k, >=2) array"
        ) from exc
    # One sum instead of 2k isfinite calls; any nan/inf (or inf - inf) makes it non-finite.
    if not math.isfinite(sum([x + y for x, y in pts])):
        raise ValueError("points must be finite (got nan or inf)")
    return pts


def _as_point(point: Any) -> Point:
    """Convert an ``(x, y[, ...])`` sequence or array to a tuple of two floats (extra items ignored)."""
    tolist = getattr(point, "tolist", None)
    if tolist is not None:
        point = tolist()
    try:
        return (float(point[0]), float(point[1]))
    except (TypeError, IndexError, KeyError) as exc:
        raise ValueError("a point must be an (x, y) pair") from exc


def _as_hull(hull: Any) -> tuple[Point, ...]:
    """Convert a hull given as a list / array of vertices to a tuple of float tuples (no checks)."""
    tolist = getattr(hull, "tolist", None)
    if tolist is not None:
        hull = tolist()
    try:
        return tuple([(float(v[0]), float(v[1])) for v in hull])
    except (TypeError, IndexError, KeyError) as exc:
        raise ValueError("a hull must be a sequence of (x, y) vertices") from exc


# --------------------------------------------------------------------------------------------
# Convex hull
# --------------------------------------------------------------------------------------------


def _near_segment(a: Point, o: Point, b: Point) -> bool:
    """True if ``a`` is within :data:`EPS` of the segment ``o``-``b`` (slow path, rarely run)."""
    wx = a[0] - o[0]
    wy = a[1] - o[1]
    ex = b[0] - o[0]
    ey = b[1] - o[1]
    t = wx * ex + wy * ey
    l2 = ex * ex + ey * ey
    if t <= 0.0 or l2 == 0.0:
        d2 = wx * wx + wy * wy
    elif t >= l2:
        d2 = (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2
    else:
        c = wx * ey - wy * ex
        d2 = c * c / l2
    return d2 <= _EPS2


def _redundant(o: Point, a: Point, b: Point) -> bool:
    """True if hull vertex ``a`` (between ``o`` and ``b`` going CCW) is not a strict left turn or
    lies within :data:`EPS` of the segment ``o``-``b`` (collinear or a near-duplicate).

    Only the distance to the *segment* counts: a vertex close to the line through ``o`` and
    ``b`` but beyond either end (a hairpin of a thin polygon) is a real corner.
    """
    ax = a[0] - o[0]
    ay = a[1] - o[1]
    bx = b[0] - o[0]
    by = b[1] - o[1]
    c = ax * by - ay * bx
    if c <= 0.0:
        return True
    if c * c > _EPS2 * (bx * bx + by * by):  # farther than EPS from the line: fast accept
        return False
    return _near_segment(a, o, b)


def _cleanup(hull: list[Point]) -> tuple[Point, ...]:
    """Slow path for nearly degenerate inputs: drop redundant vertices until none is left, then
    restart the cycle at the lowest-x (then lowest-y) vertex."""
    changed = True
    while changed and len(hull) >= 3:
        changed = False
        n = len(hull)
        for i in range(n):
            if _redundant(hull[i - 1], hull[i], hull[(i + 1) % n]):
                del hull[i]
                changed = True
                break
    if len(hull) == 2:
        a, b = sorted(hull)
        if (b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2 <= _EPS2:
            return (a,)
        return (a, b)
    k = hull.index(min(hull))
    return tuple(hull[k:] + hull[:k])


def convex_hull(points: Iterable[Sequence[float]] | Any) -> tuple[Point, ...]:
    """Convex hull of 2D points (Andrew's monotone chain), ``O(k log k)``.

    Args:
        points: ``k`` points [m], as an iterable of ``(x, y)`` pairs or a ``(k, 2)`` /
            ``(k, >=2)`` array; extra columns (e.g. ``z``) are ignored.

    Returns:
        The hull vertices [m] as a tuple of ``(x, y)`` float tuples: counter-clockwise, no
        repeated or collinear vertices (within :data:`EPS`), starting at the lowest-x (then
        lowest-y) vertex. Degenerate results are kept: ``()`` for no points, ``(p,)`` for one
        point or all points equal within :data:`EPS`, ``(a, b)`` for collinear points (the
        two extreme ends, ``a`` first in (x, y) order).

    Raises:
        ValueError: if the points are not ``(x, y)`` pairs or contain nan / inf.
    """
    return convex_hull_of(_as_points(points))


def convex_hull_of(pts: list[Point]) -> tuple[Point, ...]:
    """:func:`convex_hull` of a list of ``(x, y)`` tuples of finite Python floats, without the
    conversion and checks (the caller guarantees them; they cost ~2 us of the ~8 us on 8
    points).
    """
    pts = sorted(pts)
    if len(pts) < 2:
        return tuple(pts)
    eps2 = _EPS2
    # Keep ``a`` = chain[-1] only if (o, a, b) turns strictly left and ``a`` is farther than EPS
    # from the segment o-b (the cheap line-distance test settles almost every case; the
    # segment test runs only when ``a`` is within EPS of the line). Exact duplicates have a
    # zero cross product and are popped like collinear points.
    lower: list[Point] = []
    for p in pts:
        px, py = p
        while len(lower) >= 2:
            ox, oy = lower[-2]
            ax, ay = lower[-1]
            bx = px - ox
            by = py - oy
            c = (ax - ox) * by - (ay - oy) * bx
            if c > 0.0 and (
                c * c > eps2 * (bx * bx + by * by) or not _near_segment(lower[-1], lower[-2], p)
            ):
                break
            lower.pop()
        lower.append(p)
    upper: list[Point] = []
    for p in reversed(pts):
        px, py = p
        while len(upper) >= 2:
            ox, oy = upper[-2]
            ax, ay = upper[-1]
            bx = px - ox
            by = py - oy
            c = (ax - ox) * by - (ay - oy) * bx
            if c > 0.0 and (
                c * c > eps2 * (bx * bx + by * by) or not _near_segment(upper[-1], upper[-2], p)
            ):
                break
            upper.pop()
        upper.append(p)
    hull = lower[:-1] + upper[:-1]
    n = len(hull)
    if n == 2:
        a, b = hull
        if (b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2 <= eps2:
            return (a,)
        return (a, b)
    # Every vertex inside a chain was checked against its neighbours while it was built; only
    # the two vertices where the chains meet (lowest and highest in (x, y) order) were not.
    k = len(lower) - 1
    if _redundant(hull[-1], hull[0], hull[1]) or _redundant(
        hull[k - 1], hull[k], hull[(k + 1) % n]
    ):
        return _cleanup(hull)
    return tuple(hull)


def spans_area(pts: list[Point]) -> bool:
    """``len(convex_hull_of(pts)) > 2`` (the points are not all on one segment), mostly without
    building the hull (~1 us instead of ~2.5 us for 4 points).

    Three points whose triangle is higher than 1e-9 m over its longest side settle it: the hull
    only drops points within EPS of its edges, so with n points every point lies within n * EPS
    of the hull, and a hull that is a segment would keep every triangle under 2 n EPS high.
    Otherwise (nearly collinear points, or many points) the hull decides.
    """
    n = len(pts)
    if n < 3:
        return False
    if n <= 64:  # 2 * 64 * EPS < 1e-9
        x0, y0 = pts[0]
        for x1, y1 in pts[1:]:
            ex = x1 - x0
            ey = y1 - y0
            e2 = ex * ex + ey * ey
            if e2 > 1e-18:
                for x2, y2 in pts[1:]:
                    fx = x2 - x0
                    fy = y2 - y0
                    c = ex * fy - ey * fx  # twice the triangle's area
                    longest2 = max(e2, fx * fx + fy * fy, (x2 - x1) ** 2 + (y2 - y1) ** 2)
                    if c * c > 1e-18 * longest2:  # height c / longest > 1e-9
                        return True
                break
    return len(convex_hull_of(pts)) > 2


def width(hull: Sequence[Point]) -> float:
    """Minimum width [m] of a convex ``hull`` (CCW, as :func:`convex_hull` gives it): the
    narrowest strip holding it, over the directions of its edges (rotating calipers; the
    narrowest strip of a convex polygon is flush with one of its edges). 0 for a point or a
    segment."""
    m = len(hull)
    if m < 3:
        return 0.0
    best = math.inf
    ax, ay = hull[-1]
    for bx, by in hull:
        ex, ey = bx - ax, by - ay
        length = math.hypot(ex, ey)
        if length > EPS:
            far = 0.0
            for px, py in hull:
                h = (ex * (py - ay) - ey * (px - ax)) / length  # >= 0 left of a CCW edge
                if h > far:
                    far = h
            if far < best:
                best = far
        ax, ay = bx, by
    return best if best < math.inf else 0.0


def on_line(pts: list[Point], tol: float = 0.0) -> bool:
    """Whether every point lies within ``tol`` [m] of one line (the hull's minimum width is at
    most 2 ``tol``); ``tol`` = 0: ``not spans_area(pts)``, the exact test.

    Why a tolerance: a robot standing on both heels' rear edges has its load-bearing contacts
    within a fraction of a millimetre of one line (HOAP-2, exp4-strong: 0.64 mm at most), which
    the exact test calls an area, though the robot can rotate about that line."""
    if not spans_area(pts):
        return True
    if tol <= 0.0:
        return False
    return width(convex_hull_of(pts)) <= 2.0 * tol


# --------------------------------------------------------------------------------------------
# Distances
# --------------------------------------------------------------------------------------------


def margin(point: Sequence[float] | Any, hull: Sequence[Point] | Any) -> tuple[float, Point | None]:
    """Signed distance and nearest boundary point in one pass (what the sim loop calls).

    Args:
        point: ``(x, y)`` [m] (a tuple is the fast path; sequences / arrays are converted, and
            extra items such as ``z`` are ignored).
        hull: Hull vertices [m] as returned by :func:`convex_hull` (CCW). A tuple of float
            tuples is the fast path; lists / ``(n, 2)`` arrays are converted first.

    Returns:
        ``(d, q)``: ``d`` [m] is the stability margin, positive inside (distance to the nearest
        edge), 0 on the boundary, negative outside (minus the distance to the polygon); for a
        segment or point hull ``d`` is minus the distance to it (0 on it). ``q`` is the closest
        point of the hull's boundary (inside: on the nearest edge). Empty hull: ``(-inf, None)``.
    """
    if type(point) is not tuple:
        point = _as_point(point)
    px = point[0]
    py = point[1]
    if type(hull) is not tuple:
        hull = _as_hull(hull)
    n = len(hull)
    if n == 0:
        return -math.inf, None
    if n == 1:
        v = hull[0]
        return 0.0 - math.hypot(px - v[0], py - v[1]), (v[0], v[1])
    if n == 2:  # one segment, never "inside"
        ax, ay = hull[0]
        verts = hull[1:]
        inside = False
    else:  # closed polygon: edges (hull[i-1], hull[i])
        ax, ay = hull[-1]
        verts = hull
        inside = True
    best = math.inf
    qx = qy = 0.0
    for bx, by in verts:
        ex = bx - ax
        ey = by - ay
        wx = px - ax
        wy = py - ay
        if ex * wy - ey * wx < 0.0:  # strictly right of a CCW edge -> outside
            inside = False
        t = wx * ex + wy * ey
        if t <= 0.0:  # closest to the edge's start (also covers a zero-length edge)
            cx = ax
            cy = ay
        else:
            l2 = ex * ex + ey * ey
            if t >= l2:  # closest to the edge's end
                cx = bx
                cy = by
            else:  # foot of the perpendicular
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
    return (d if inside else 0.0 - d), (qx, qy)  # 0.0 - 0.0 is +0.0: no "-0.0" on the boundary


def signed_distance(point: Sequence[float] | Any, hull: Sequence[Point] | Any) -> float:
    """Stability margin [m] of ``point`` ``(x, y)`` [m] with respect to ``hull``.

    Positive inside (distance to the nearest edge), 0 on the boundary, negative outside (minus
    the distance to the polygon). For a segment or point hull: minus the distance to it (0 when
    on it). Empty hull: ``-math.inf``. See :func:`margin`.
    """
    return margin(point, hull)[0]


def nearest_boundary_point(point: Sequence[float] | Any, hull: Sequence[Point] | Any) -> Point | None:
    """The point ``(x, y)`` [m] of the hull's boundary closest to ``point`` ``(x, y)`` [m].

    For a point inside, the closest point on the nearest edge; outside, the closest point of
    the polygon (a corner or the foot of a perpendicular). ``None`` for an empty hull.
    """
    return margin(point, hull)[1]


def contains(point: Sequence[float] | Any, hull: Sequence[Point] | Any, tol: float = 0.0) -> bool:
    """True if ``point`` ``(x, y)`` [m] is inside or on ``hull``: signed distance ``>= -tol``.

    ``tol`` [m] >= 0 accepts points up to that far outside. Always False for an empty hull.
    """
    if not len(hull):
        return False
    return margin(point, hull)[0] >= -tol


def correction_vector(point: Sequence[float] | Any, hull: Sequence[Point] | Any) -> Point:
    """Balance correction ``dp = (dx, dy)`` [m]: the shortest vector from ``point`` to the hull.

    For a point outside, ``point + dp`` is the closest point of the hull, ON its boundary (not
    beyond it). ``(0.0, 0.0)`` when the point is inside or on the boundary, and for an empty hull.
    """
    if type(point) is not tuple:
        point = _as_point(point)
    d, q = margin(point, hull)
    if q is None or d >= 0.0:
        return (0.0, 0.0)
    return (q[0] - point[0], q[1] - point[1])


# --------------------------------------------------------------------------------------------
# Shapes
# --------------------------------------------------------------------------------------------


def rectangle(center: Sequence[float] | Any, yaw: float, half_length: float, half_width: float) -> tuple[Point, ...]:
    """The 4 corners of a sole rectangle, counter-clockwise.

    Args:
        center: Sole centre ``(x, y)`` [m].
        yaw: Heading [rad] of the sole's length axis, from +x towards +y.
        half_length: Half of the sole length [m] (along the yaw direction), >= 0.
        half_width: Half of the sole width [m] (across it), >= 0.

    Returns:
        ``(rear_right, front_right, front_left, rear_left)`` [m] (CCW; for yaw = 0 "front" is
        +x and "left" is +y). Feed it (or several soles' corners) to :func:`convex_hull`; with a
        zero half size the corners repeat, so it is then not a valid hull by itself.

    Raises:
        ValueError: if a half size is negative or not finite.
    """
    if not (0.0 <= half_length < math.inf and 0.0 <= half_width < math.inf):
        raise ValueError(
            f"half_length and half_width must be finite and >= 0 [m], got {half_length!r}, {half_width!r}"
        )
    if type(center) is not tuple:
        center = _as_point(center)
    cx = center[0]
    cy = center[1]
    c = math.cos(yaw)
    s = math.sin(yaw)
    lx = c * half_length  # half-length vector (along the sole)
    ly = s * half_length
    wx = -s * half_width  # half-width vector (to the sole's left)
    wy = c * half_width
    return (
        (cx - lx - wx, cy - ly - wy),
        (cx + lx - wx, cy + ly - wy),
        (cx + lx + wx, cy + ly + wy),
        (cx - lx + wx, cy - ly + wy),
    )


def polygon_area(hull: Sequence[Point] | Any) -> float:
    """Enclosed area [m^2] of a polygon (shoelace formula); 0 for fewer than 3 vertices.

    Returned as an absolute value, so the vertex order (CCW or CW) does not matter.
    """
    if type(hull) is not tuple:
        hull = _as_hull(hull)
    if len(hull) < 3:
        return 0.0
    # Shoelace relative to the first vertex (a triangle fan): no cancellation of large
    # world coordinates for a small polygon far from the origin.
    x0, y0 = hull[0]
    s = 0.0
    ax = hull[1][0] - x0
    ay = hull[1][1] - y0
    for v in hull[2:]:
        bx = v[0] - x0
        by = v[1] - y0
        s += ax * by - ay * bx
        ax = bx
        ay = by
    return abs(s) * 0.5


# --------------------------------------------------------------------------------------------
# Object wrapper (convenience; the free functions above are the fast path)
# --------------------------------------------------------------------------------------------

Kind = Literal["empty", "point", "segment", "polygon"]


@dataclass(frozen=True, slots=True)
class SupportPolygon:
    """An immutable support polygon.

    Attributes:
        vertices: Hull vertices ``(x, y)`` [m], CCW as returned by :func:`convex_hull` (use
            :meth:`from_points` for arbitrary contact points; the constructor only converts
            them to float tuples and does not re-check convexity or order).
    """

    vertices: tuple[Point, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", _as_hull(self.vertices))

    @classmethod
    def from_points(cls, points: Iterable[Sequence[float]] | Any) -> SupportPolygon:
        """The support polygon (convex hull) of contact points [m]; see :func:`convex_hull`."""
        return cls(convex_hull(points))

    @property
    def kind(self) -> Kind:
        """``"empty"``, ``"point"``, ``"segment"`` or ``"polygon"`` (by vertex count 0, 1, 2, >=3)."""
        n = len(self.vertices)
        return "empty" if n == 0 else "point" if n == 1 else "segment" if n == 2 else "polygon"

    @property
    def area(self) -> float:
        """Enclosed area [m^2]; 0 unless :attr:`kind` is ``"polygon"``."""
        return polygon_area(self.vertices)

    def margin(self, point: Sequence[float] | Any) -> tuple[float, Point | None]:
        """``(signed distance [m], nearest boundary point)`` of ``point``; see :func:`margin`."""
        return margin(point, self.vertices)

    def contains(self, point: Sequence[float] | Any, tol: float = 0.0) -> bool:
        """True if ``point`` is inside or within ``tol`` [m] of the polygon; see :func:`contains`."""
        return contains(point, self.vertices, tol)

    def correction(self, point: Sequence[float] | Any) -> Point:
        """Shortest vector [m] from ``point`` onto the polygon; see :func:`correction_vector`."""
        return correction_vector(point, self.vertices)
