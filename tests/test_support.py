"""The tests' reference geometry (tests/support_reference.py, what the compiled sim.engine.geometry
is held to): shapes with known answers + property tests."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from tests import support_reference as support
from tests.support_reference import (
    EPS,
    SupportPolygon,
    contains,
    convex_hull,
    correction_vector,
    margin,
    nearest_boundary_point,
    polygon_area,
    rectangle,
    signed_distance,
)

TOL = 1e-12  # [m]

# A 0.10 x 0.06 m sole (half sizes 0.05 x 0.03), and the feet's lateral offset.
HL, HW, Y_FOOT = 0.05, 0.03, 0.048
SOLE = rectangle((0.0, 0.0), 0.0, HL, HW)

# No example database: the tests must not write a .hypothesis/ directory into the repository.
PROPERTY = settings(max_examples=200, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


def assert_points(actual, expected, tol=TOL):
    """Same vertex sequence (order matters), coordinates within ``tol``."""
    assert len(actual) == len(expected), (actual, expected)
    for a, e in zip(actual, expected):
        assert a == pytest.approx(e, abs=tol), (actual, expected)


def cross(o, a, b):
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def assert_valid_hull(hull):
    """Strictly convex and CCW, distinct vertices, starting at the lowest (x, y) vertex."""
    n = len(hull)
    assert all(type(v) is tuple and len(v) == 2 and all(type(c) is float for c in v) for v in hull)
    if n >= 1:
        assert hull[0] == min(hull)
    assert len(set(hull)) == n
    if n >= 3:
        for i in range(n):
            assert cross(hull[i - 2], hull[i - 1], hull[i]) > 0.0, hull
        assert polygon_area(hull) > 0.0


# --------------------------------------------------------------------------------------------
# convex_hull on known shapes
# --------------------------------------------------------------------------------------------


def test_square_with_interior_and_collinear_edge_points_gives_its_4_corners_ccw():
    corners = [(0.0, 0.0), (0.1, 0.0), (0.1, 0.1), (0.0, 0.1)]
    edge_points = [(0.05, 0.0), (0.1, 0.025), (0.1, 0.075), (0.05, 0.1), (0.0, 0.05), (0.025, 0.0)]
    interior = [(0.05, 0.05), (0.01, 0.09), (0.09, 0.01)]
    points = interior + [corners[2]] + edge_points + corners[::-1] + [corners[0]]  # + a duplicate
    hull = convex_hull(points)
    assert hull == tuple(corners)  # exact: inputs are exactly representable and collinear
    assert_valid_hull(hull)


def test_two_aligned_feet_give_one_rectangle_spanning_both_soles():
    feet = rectangle((0.0, Y_FOOT), 0.0, HL, HW) + rectangle((0.0, -Y_FOOT), 0.0, HL, HW)
    hull = convex_hull(feet)
    y = Y_FOOT + HW
    assert_points(hull, [(-HL, -y), (HL, -y), (HL, y), (-HL, y)])
    assert polygon_area(hull) == pytest.approx(0.10 * 2 * y, abs=1e-15)


def test_one_foot_ahead_gives_the_6_vertex_hull():
    left = rectangle((0.04, Y_FOOT), 0.0, HL, HW)  # x in [-0.01, 0.09], y in [0.018, 0.078]
    right = rectangle((-0.04, -Y_FOOT), 0.0, HL, HW)  # x in [-0.09, 0.01], y in [-0.078, -0.018]
    hull = convex_hull(left + right)
    # The inner front corner of the rear foot and the inner rear corner of the front foot are
    # inside the hull; everything else is a vertex.
    assert_points(hull, [(-0.09, -0.078), (0.01, -0.078), (0.09, 0.018),
                         (0.09, 0.078), (-0.01, 0.078), (-0.09, -0.018)])
    assert_valid_hull(hull)


def test_single_sole_gives_that_rectangle():
    assert convex_hull(SOLE) == SOLE  # rear-right corner is the lowest (x, y) one
    yawed = rectangle((0.3, -0.2), 0.4, HL, HW)
    hull = convex_hull(yawed)
    assert_valid_hull(hull)
    assert sorted(hull) == sorted(yawed)
    assert polygon_area(hull) == pytest.approx(0.10 * 0.06, rel=1e-12)


def test_collinear_points_give_the_segment_between_the_extreme_ends():
    pts = [(0.3, 0.15), (0.1, 0.05), (0.2, 0.1), (0.1, 0.05), (0.4, 0.2), (0.25, 0.125)]
    assert convex_hull(pts) == ((0.1, 0.05), (0.4, 0.2))
    assert convex_hull([(0.0, 0.2), (0.0, -0.1), (0.0, 0.0)]) == ((0.0, -0.1), (0.0, 0.2))
    # Within EPS of the line counts as collinear.
    assert convex_hull([(0.0, 0.0), (0.05, 1e-14), (0.1, 0.0)]) == ((0.0, 0.0), (0.1, 0.0))


def test_equal_points_give_a_point_and_no_points_give_empty():
    assert convex_hull([(0.1, 0.2)] * 5) == ((0.1, 0.2),)
    assert convex_hull([(0.1, 0.2), (0.1 + 1e-13, 0.2 - 1e-13), (0.1, 0.2 + 5e-13)]) == ((0.1, 0.2),)
    assert convex_hull([(0.1, 0.2)]) == ((0.1, 0.2),)
    assert convex_hull([]) == ()
    assert convex_hull(np.zeros((0, 2))) == ()
    assert convex_hull(iter([])) == ()


def test_numpy_input_with_extra_columns():
    corners3d = np.array([[x, y, 0.01 * i] for i, (x, y) in enumerate(SOLE)] + [[0.0, 0.0, 9.0]])
    hull = convex_hull(corners3d)
    assert hull == SOLE
    assert all(type(c) is float for v in hull for c in v)
    assert convex_hull(list(corners3d)) == SOLE  # a list of numpy rows works too


def test_nearly_degenerate_inputs_keep_far_corners_and_drop_slivers():
    # (1e-14, -1) is within EPS of the *line* through (0, 0) and (1e-14, 1) but 1 m from the
    # segment: it is a real corner; (0, 0) is the one within EPS of a hull edge.
    hull = convex_hull([(0.0, 0.0), (1e-14, -1.0), (1e-14, 1.0), (1.0, 0.0)])
    assert hull == ((1e-14, -1.0), (1.0, 0.0), (1e-14, 1.0))
    # A sliver 1e-13 m wide is a segment.
    hull = convex_hull([(0.0, 0.5), (0.0, 1.0), (5e-14, 0.0), (1e-13, 0.5)])
    assert hull == ((0.0, 1.0), (5e-14, 0.0))


@pytest.mark.parametrize("bad", [
    [(0.0, 0.0), (math.nan, 0.1), (0.1, 0.0)],
    [(0.0, 0.0), (0.1, math.inf), (0.1, 0.0)],
    [(-math.inf, 0.0)],
    [(0.0, 0.0), 1.0],
    [(0.0,)],
    np.array([0.0, 1.0]),  # one point, not a (k, 2) array
])
def test_invalid_points_raise_value_error(bad):
    with pytest.raises(ValueError):
        convex_hull(bad)


# --------------------------------------------------------------------------------------------
# signed_distance / nearest_boundary_point / correction_vector
# --------------------------------------------------------------------------------------------


def test_signed_distance_of_a_sole():
    assert signed_distance((0.0, 0.0), SOLE) == pytest.approx(0.03, abs=TOL)  # half the width
    assert signed_distance((HL + 0.02, 0.0), SOLE) == pytest.approx(-0.02, abs=TOL)  # past the toe
    assert signed_distance((HL + 0.03, HW + 0.04), SOLE) == pytest.approx(-0.05, abs=TOL)  # corner
    assert signed_distance((HL, 0.01), SOLE) == pytest.approx(0.0, abs=TOL)  # on the front edge
    assert signed_distance(SOLE[2], SOLE) == 0.0
    assert signed_distance((0.04, 0.0), SOLE) == pytest.approx(0.01, abs=TOL)  # nearest: toe edge


def test_signed_distance_of_degenerate_hulls():
    segment = ((0.0, 0.0), (0.1, 0.0))
    assert signed_distance((0.05, 0.01), segment) == pytest.approx(-0.01, abs=TOL)
    assert signed_distance((0.05, -0.01), segment) == pytest.approx(-0.01, abs=TOL)
    assert signed_distance((0.13, 0.04), segment) == pytest.approx(-0.05, abs=TOL)  # past an end
    assert signed_distance((0.05, 0.0), segment) == 0.0
    assert signed_distance((0.03, 0.04), ((0.0, 0.0),)) == pytest.approx(-0.05, abs=TOL)
    assert signed_distance((0.0, 0.0), ((0.0, 0.0),)) == 0.0
    assert signed_distance((0.0, 0.0), ()) == -math.inf
    assert math.copysign(1.0, signed_distance((0.05, 0.0), segment)) == 1.0  # +0.0, not -0.0


def test_nearest_boundary_point():
    assert_points([nearest_boundary_point((HL + 0.02, 0.01), SOLE)], [(HL, 0.01)])  # perpendicular
    assert_points([nearest_boundary_point((HL + 0.03, HW + 0.04), SOLE)], [(HL, HW)])  # corner
    assert_points([nearest_boundary_point((0.03, -0.005), SOLE)], [(HL, -0.005)])  # inside
    assert_points([nearest_boundary_point((0.05, 0.01), ((0.0, 0.0), (0.1, 0.0)))], [(0.05, 0.0)])
    assert nearest_boundary_point((0.3, 0.4), ((0.1, 0.2),)) == (0.1, 0.2)
    assert nearest_boundary_point((0.0, 0.0), ()) is None


def test_margin_returns_both_and_accepts_numpy():
    d, q = margin((HL + 0.02, 0.01), SOLE)
    assert d == pytest.approx(-0.02, abs=TOL)
    assert_points([q], [(HL, 0.01)])
    d2, q2 = margin(np.array([HL + 0.02, 0.01, 0.7]), np.array(SOLE))  # z is ignored
    assert (d2, q2) == (d, q)
    assert type(d2) is float and all(type(c) is float for c in q2)
    assert margin((0.0, 0.0), ()) == (-math.inf, None)


@pytest.mark.parametrize("point, expected_dp", [
    ((HL + 0.02, 0.01), (-0.02, 0.0)),  # in front of the toe: straight back
    ((0.0, -HW - 0.015), (0.0, 0.015)),  # beside the sole
    ((HL + 0.03, HW + 0.04), (-0.03, -0.04)),  # beyond a corner: to the corner
    ((-HL - 0.01, -HW - 0.01), (0.01, 0.01)),
])
def test_correction_vector_outside_ends_on_the_boundary(point, expected_dp):
    dp = correction_vector(point, SOLE)
    assert dp == pytest.approx(expected_dp, abs=TOL)
    moved = (point[0] + dp[0], point[1] + dp[1])
    assert abs(signed_distance(moved, SOLE)) <= 1e-12
    assert math.hypot(*dp) == pytest.approx(-signed_distance(point, SOLE), abs=TOL)


def test_correction_vector_is_zero_inside_on_the_boundary_and_for_an_empty_hull():
    assert correction_vector((0.01, 0.02), SOLE) == (0.0, 0.0)
    assert correction_vector((HL, 0.0), SOLE) == (0.0, 0.0)
    assert correction_vector(SOLE[0], SOLE) == (0.0, 0.0)
    assert correction_vector((1.0, 1.0), ()) == (0.0, 0.0)
    # Segment hull: every off-segment point is corrected onto it.
    assert correction_vector((0.05, 0.01), ((0.0, 0.0), (0.1, 0.0))) == pytest.approx((0.0, -0.01))


def test_contains():
    assert contains((0.0, 0.0), SOLE)
    assert contains((HL, HW), SOLE)  # corner
    assert not contains((HL + 0.001, 0.0), SOLE)
    assert contains((HL + 0.001, 0.0), SOLE, tol=0.002)
    assert contains((0.05, 0.0), ((0.0, 0.0), (0.1, 0.0)))
    assert not contains((0.0, 0.0), ())
    assert not contains((0.0, 0.0), (), tol=math.inf)


# --------------------------------------------------------------------------------------------
# rectangle / polygon_area
# --------------------------------------------------------------------------------------------


def test_rectangle_corners_ccw_and_yaw_quarter_turn_swaps_extents():
    assert SOLE == ((-HL, -HW), (HL, -HW), (HL, HW), (-HL, HW))
    turned = rectangle((0.1, 0.2), math.pi / 2, HL, HW)
    xs = [p[0] for p in turned]
    ys = [p[1] for p in turned]
    assert (min(xs), max(xs)) == pytest.approx((0.1 - HW, 0.1 + HW), abs=1e-15)
    assert (min(ys), max(ys)) == pytest.approx((0.2 - HL, 0.2 + HL), abs=1e-15)
    assert_points(turned[1:3], [(0.1 + HW, 0.2 + HL), (0.1 - HW, 0.2 + HL)], tol=1e-15)  # toe at +y
    for i in range(4):
        assert cross(turned[i - 2], turned[i - 1], turned[i]) > 0.0  # CCW
    assert rectangle(np.array([0.0, 0.0]), 0.0, HL, HW) == SOLE
    with pytest.raises(ValueError):
        rectangle((0.0, 0.0), 0.0, -HL, HW)
    with pytest.raises(ValueError):
        rectangle((0.0, 0.0), 0.0, HL, math.nan)


def test_polygon_area():
    assert polygon_area(SOLE) == pytest.approx(0.006, abs=1e-15)
    far_sole = rectangle((1000.0, -2000.0), 0.3, HL, HW)  # no cancellation far from the origin
    assert polygon_area(far_sole) == pytest.approx(0.006, rel=1e-9)
    tiny = ((1.0, 1.0), (1.0 + 3e-12, 1.0), (1.0, 1.0 + 3e-12))
    assert convex_hull(tiny) == tiny
    assert polygon_area(tiny) == pytest.approx(4.5e-24, rel=1e-3)
    assert polygon_area(SOLE[::-1]) == pytest.approx(0.006, abs=1e-15)  # order-independent
    assert polygon_area(((0.0, 0.0), (0.1, 0.0))) == 0.0
    assert polygon_area(((0.0, 0.0),)) == 0.0
    assert polygon_area(()) == 0.0


# --------------------------------------------------------------------------------------------
# SupportPolygon
# --------------------------------------------------------------------------------------------


def test_support_polygon_wraps_the_free_functions():
    both = rectangle((0.0, Y_FOOT), 0.0, HL, HW) + rectangle((0.0, -Y_FOOT), 0.0, HL, HW)
    sp = SupportPolygon.from_points(both)
    assert sp.kind == "polygon"
    assert sp.vertices == convex_hull(both)
    assert sp.area == pytest.approx(0.10 * 2 * (Y_FOOT + HW), abs=1e-15)
    assert sp.margin((0.0, 0.0)) == margin((0.0, 0.0), sp.vertices)
    assert sp.contains((0.0, 0.0)) and not sp.contains((0.2, 0.0))
    assert sp.contains((HL + 0.001, 0.0), tol=0.001 + 1e-12)
    assert sp.correction((HL + 0.02, 0.0)) == pytest.approx((-0.02, 0.0), abs=TOL)
    assert [SupportPolygon.from_points(p).kind for p in ([], [(0, 0)], [(0, 0), (1, 0)])] == [
        "empty", "point", "segment"]
    empty = SupportPolygon()
    assert empty.area == 0.0 and empty.margin((0.0, 0.0)) == (-math.inf, None)
    assert not empty.contains((0.0, 0.0)) and empty.correction((0.0, 0.0)) == (0.0, 0.0)
    with pytest.raises(AttributeError):
        sp.vertices = ()  # frozen
    assert SupportPolygon(np.array(SOLE)).vertices == SOLE  # converted to float tuples
    assert hash(SupportPolygon(SOLE)) == hash(SupportPolygon(list(SOLE)))


# --------------------------------------------------------------------------------------------
# Properties (scipy's Qhull is the slow reference; tests only)
# --------------------------------------------------------------------------------------------


def check_hull_properties(points, hull):
    assert_valid_hull(hull)
    for p in points:
        assert signed_distance(p, hull) >= -1e-12, (p, hull)
    if len(hull) >= 3:
        ref = ConvexHull(np.asarray(points, dtype=float))
        ref_vertices = {tuple(map(float, ref.points[i])) for i in ref.vertices}
        assert set(hull) == ref_vertices
        assert polygon_area(hull) == pytest.approx(ref.volume, rel=1e-9, abs=1e-18)


def test_random_point_clouds_match_scipy():
    rng = np.random.default_rng(20040101)
    for case in range(300):
        k = int(rng.integers(1, 16))
        if case % 3 == 0:  # contact corners of two randomly placed, yawed soles
            pts = []
            for _ in range(2):
                c = tuple(rng.uniform(-0.2, 0.2, 2).tolist())
                pts += rectangle(c, float(rng.uniform(-math.pi, math.pi)), HL, HW)
        else:
            pts = [tuple(p) for p in rng.uniform(-0.15, 0.15, (k, 2)).tolist()]
        hull = convex_hull(pts)
        assert convex_hull(np.array(pts)) == hull
        check_hull_properties(pts, hull)


# Coordinates on a 2**-16 m (~15 um) grid: exact in binary, and every cross product of
# differences is exact, so collinear points are exactly collinear (no rounding ambiguity for the
# scipy comparison) and a non-collinear point is always far more than EPS from a hull edge.
GRID = 2.0 ** -16
grid_coord = st.integers(-2**15, 2**15).map(lambda i: i * GRID)  # [-0.5, 0.5] m
grid_points = st.lists(st.tuples(grid_coord, grid_coord), max_size=20)
# Few distinct values: many duplicates and exactly collinear points.
coarse_coord = st.integers(-3, 3).map(lambda i: i * 0.125)
coarse_points = st.lists(st.tuples(coarse_coord, coarse_coord), max_size=12)


@PROPERTY
@given(st.one_of(grid_points, coarse_points))
def test_hull_properties_hypothesis(points):
    hull = convex_hull(points)
    check_hull_properties(points, hull)
    if len(set(points)) == 1:
        assert hull == (points[0],)
    if hull:
        assert contains(hull[0], hull)


@PROPERTY
@given(st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), min_size=1, max_size=12))
def test_hull_invariants_on_arbitrary_floats(points):
    # Any floats (hypothesis likes tiny, equal and nearly collinear values): the hull is still
    # strictly convex and CCW with distinct vertices, and every input point is within
    # a small multiple of EPS of it.
    hull = convex_hull(points)
    assert_valid_hull(hull)
    for p in points:
        assert signed_distance(p, hull) >= -4 * EPS


# Nearly degenerate clouds: points within a few EPS of a line or of one point.
noise = st.one_of(st.just(0.0), st.floats(-3e-12, 3e-12), st.floats(-1e-15, 1e-15))
unit = st.floats(-1.0, 1.0)


@st.composite
def nearly_degenerate_points(draw):
    x0, y0 = draw(unit), draw(unit)
    if draw(st.booleans()):  # around one point
        return [(x0 + draw(noise), y0 + draw(noise)) for _ in range(draw(st.integers(1, 8)))]
    angle = draw(st.one_of(st.floats(-math.pi, math.pi), st.sampled_from([0.0, math.pi / 2])))
    c, s = math.cos(angle), math.sin(angle)
    ts = draw(st.lists(unit, min_size=1, max_size=10))
    points = [(x0 + t * c + draw(noise), y0 + t * s + draw(noise)) for t in ts]
    return points + draw(st.lists(st.tuples(unit, unit), max_size=2))


@settings(PROPERTY, max_examples=150)
@given(nearly_degenerate_points())
def test_hull_of_nearly_degenerate_points(points):
    hull = convex_hull(points)
    assert_valid_hull(hull)
    for p in points:
        assert signed_distance(p, hull) >= -4 * EPS
    if len(hull) == 2:
        assert math.dist(*hull) > EPS
    for i in range(len(hull) if len(hull) >= 3 else 0):  # no vertex within EPS of its neighbours' chord
        chord = (hull[i - 1], hull[(i + 1) % len(hull)])
        assert -signed_distance(hull[i], chord) > EPS * (1 - 1e-9)


@PROPERTY
@given(grid_points.filter(lambda p: len(p) >= 3),
       st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)))
def test_margin_and_correction_properties(points, point):
    hull = convex_hull(points)
    d, q = margin(point, hull)
    # q is on the boundary, at distance |d| from the point.
    assert abs(signed_distance(q, hull)) <= 1e-12
    assert math.dist(point, q) == pytest.approx(abs(d), abs=1e-12)
    dp = correction_vector(point, hull)
    if d >= 0.0:
        assert dp == (0.0, 0.0)
        assert contains(point, hull)
    else:
        moved = (point[0] + dp[0], point[1] + dp[1])
        assert abs(signed_distance(moved, hull)) <= 1e-12
        assert math.hypot(*dp) == pytest.approx(-d, abs=1e-12)
    if len(hull) >= 3 and d > 1e-9:  # inside: the nearest edge line is at distance d
        lines = [abs(cross(hull[i - 1], hull[i], point)) / math.dist(hull[i - 1], hull[i])
                 for i in range(len(hull))]
        assert min(lines) == pytest.approx(d, abs=1e-12)


def test_width_is_the_narrowest_strip_and_on_line_takes_a_tolerance():
    rect = support.convex_hull([(0, 0), (0.1, 0), (0.1, 0.06), (0, 0.06)])
    assert support.width(rect) == pytest.approx(0.06)
    tilted = support.convex_hull([(math.cos(a) * 0.05, math.sin(a) * 0.05) for a in (0.3, 1.9, 3.5, 5.0)])
    # the narrowest strip is flush with one edge: its width is the smallest edge-to-vertex height
    heights = []
    for i in range(len(tilted)):
        (ax, ay), (bx, by) = tilted[i - 1], tilted[i]
        heights.append(max(abs((bx - ax) * (py - ay) - (by - ay) * (px - ax)) / math.hypot(bx - ax, by - ay)
                           for px, py in tilted))
    assert support.width(tilted) == pytest.approx(min(heights))
    assert support.width(((0, 0), (1, 0))) == 0.0 and support.width(((0, 0),)) == 0.0
    # two heels' rear edges, 0.6 mm apart in x: an area to the exact test, a line within 1 mm
    heels = [(0.0, 0.01), (0.0, 0.07), (0.0006, -0.01), (0.0006, -0.07)]
    assert support.spans_area(heels) and not support.on_line(heels, 0.0)
    assert support.on_line(heels, 0.001) and not support.on_line(heels, 0.0002)
    assert support.on_line([(0, 0), (1, 1), (2, 2)], 0.0)  # exactly collinear: a line at any tolerance
