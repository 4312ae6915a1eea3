"""Tests for sim.interpolate (thesis section 4.3.3 and Appendix B)."""

from __future__ import annotations

import numpy as np
import pytest

from sim.interpolate import METHODS, TIME_TOL, Trajectory, interpolate_joint

INTERPOLATING = tuple(m for m in METHODS if m != "bezier")


@pytest.fixture
def via() -> tuple[np.ndarray, np.ndarray]:
    """7 via points x 3 joints, uneven time steps, seeded."""
    rng = np.random.default_rng(2004)
    times = np.concatenate([[0.3], 0.3 + np.cumsum(rng.uniform(0.1, 0.9, size=6))])
    values = rng.uniform(-1.0, 1.0, size=(7, 3))
    return times, values


def dense(times: np.ndarray, k: int = 2001) -> np.ndarray:
    return np.linspace(times[0], times[-1], k)


# ---------------------------------------------------------------- all methods
@pytest.mark.parametrize("method", INTERPOLATING)
def test_passes_through_every_via_point(via, method):
    times, values = via
    traj = Trajectory(times, values, method)
    np.testing.assert_allclose(traj.sample(times), values, rtol=0, atol=1e-12)
    for t, q in zip(times, values):
        np.testing.assert_allclose(traj(t), q, rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_shapes_and_held_end_values(via, method):
    times, values = via
    traj = Trajectory(times, values, method)
    assert traj.method == method
    assert traj(1.0).shape == (3,)
    ts = np.array([times[0] - 5.0, times[0] - 1e-3, times[-1] + 1e-3, times[-1] + 7.0])
    q = traj.sample(ts)
    assert q.shape == (4, 3)
    np.testing.assert_allclose(q[:2], np.tile(traj(times[0]), (2, 1)), atol=1e-12)
    np.testing.assert_allclose(q[2:], np.tile(traj(times[-1]), (2, 1)), atol=1e-12)
    # first and last via points are always reached, bezier included (they are anchors)
    np.testing.assert_allclose(q[0], values[0], atol=1e-12)
    np.testing.assert_allclose(q[-1], values[-1], atol=1e-12)
    assert np.all(traj.velocity(ts) == 0.0)
    assert np.all(traj.acceleration(ts) == 0.0)


@pytest.mark.parametrize("method", METHODS)
def test_derivatives_match_finite_differences(via, method):
    times, values = via
    traj = Trajectory(times, values, method)
    # interior points away from via points (derivatives may jump there)
    ts = 0.5 * (times[:-1] + times[1:]) + 0.01
    h = 1e-6
    fd1 = (traj.sample(ts + h) - traj.sample(ts - h)) / (2 * h)
    fd2 = (traj.velocity(ts + h) - traj.velocity(ts - h)) / (2 * h)
    np.testing.assert_allclose(traj.velocity(ts), fd1, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(traj.acceleration(ts), fd2, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("method", METHODS)
def test_properties_are_copies(via, method):
    times, values = via
    traj = Trajectory(times, values, method)
    traj.times[0] = 99.0
    traj.values[0, 0] = 99.0
    times[1] = -99.0  # mutating the caller's input must not leak in either
    assert traj.times[0] != 99.0 and traj.values[0, 0] != 99.0 and traj.times[1] != -99.0


def test_whole_run_sampling_shape():
    rng = np.random.default_rng(0)
    times = np.linspace(0.0, 20.0, 41)
    values = rng.normal(size=(41, 22))
    ts = np.linspace(-1.0, 21.0, 20_000)
    for method in METHODS:
        assert Trajectory(times, values, method).sample(ts).shape == (20_000, 22)


# ---------------------------------------------------------------- simple (Appendix B)
def test_simple_zero_velocity_at_every_via_point(via):
    times, values = via
    traj = Trajectory(times, values, "simple")
    np.testing.assert_allclose(traj.velocity(times), 0.0, atol=1e-12)
    # and from the left side of each interior via point
    np.testing.assert_allclose(traj.velocity(times[1:] - 1e-12), 0.0, atol=1e-9)


def test_simple_midpoint_is_average(via):
    times, values = via
    traj = Trajectory(times, values, "simple")
    mids = 0.5 * (times[:-1] + times[1:])
    np.testing.assert_allclose(traj.sample(mids), 0.5 * (values[:-1] + values[1:]), atol=1e-12)


def test_simple_matches_direct_solve_of_eq_b8(via):
    times, values = via
    traj = Trajectory(times, values, "simple")
    A, B, C, D = traj.coefficients
    assert all(x.shape == (6, 3) for x in (A, B, C, D))
    i, j = 2, 1
    te, ts_ = times[i + 1] - times[i], 0.0
    H = np.array(
        [
            [te**3, te**2, te, 1.0],
            [3 * te**2, 2 * te, 1.0, 0.0],
            [ts_**3, ts_**2, ts_, 1.0],
            [3 * ts_**2, 2 * ts_, 1.0, 0.0],
        ]
    )
    y = np.array([values[i + 1, j], 0.0, values[i, j], 0.0])
    x = np.linalg.solve(H, y)  # Eq. (B.9)
    np.testing.assert_allclose([A[i, j], B[i, j], C[i, j], D[i, j]], x, rtol=1e-12, atol=1e-12)
    # and Eq. (B.10) evaluated by hand at a point inside the segment
    t = times[i] + 0.3 * te
    dt = t - times[i]
    expect = x[0] * dt**3 + x[1] * dt**2 + x[2] * dt + x[3]
    assert traj(t)[j] == pytest.approx(expect, abs=1e-12)


def test_simple_sample_equals_repeated_call(via):
    times, values = via
    traj = Trajectory(times, values, "simple")
    ts = np.linspace(times[0] - 0.5, times[-1] + 0.5, 97)
    np.testing.assert_array_equal(traj.sample(ts), np.array([traj(t) for t in ts]))


def test_simple_never_overshoots_segment_ends(via):
    times, values = via
    traj = Trajectory(times, values, "simple")
    for i in range(len(times) - 1):
        q = traj.sample(np.linspace(times[i], times[i + 1], 51))
        lo = np.minimum(values[i], values[i + 1])
        hi = np.maximum(values[i], values[i + 1])
        assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)


def test_coefficients_only_for_simple(via):
    with pytest.raises(ValueError, match="simple"):
        _ = Trajectory(*via, "akima").coefficients


# ---------------------------------------------------------------- monotone vs overshoot
def test_monotone_is_monotone_without_overshoot():
    times = np.array([0.0, 0.2, 0.9, 1.0, 1.7, 2.5, 3.0])
    up = np.array([0.0, 0.1, 0.1, 0.8, 0.85, 1.5, 1.5])
    values = np.stack([up, -2.0 * up], axis=1)  # increasing and decreasing joints
    traj = Trajectory(times, values, "monotone")
    ts = dense(times)
    q = traj.sample(ts)
    assert np.all(np.diff(q[:, 0]) >= -1e-12)
    assert np.all(np.diff(q[:, 1]) <= 1e-12)
    seg = np.clip(np.searchsorted(times, ts, side="right") - 1, 0, len(times) - 2)
    lo = np.minimum(values[seg], values[seg + 1])
    hi = np.maximum(values[seg], values[seg + 1])
    assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)


@pytest.mark.parametrize("method", ["polynomial", "cardinal"])
def test_other_methods_overshoot_a_step(method):
    times = np.arange(7.0)
    step = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0])[:, None]
    q = Trajectory(times, step, method).sample(dense(times))
    assert q.min() < -1e-3 or q.max() > 1.0 + 1e-3
    mono = Trajectory(times, step, "monotone").sample(dense(times))
    assert mono.min() >= -1e-12 and mono.max() <= 1.0 + 1e-12


# ---------------------------------------------------------------- cardinal
def test_cardinal_full_tension_equals_simple(via):
    times, values = via
    ts = dense(times, 301)
    card = Trajectory(times, values, "cardinal", tension=1.0)
    np.testing.assert_allclose(card.sample(ts), Trajectory(times, values).sample(ts), atol=1e-12)
    assert card.tension == 1.0


def test_cardinal_catmull_rom_tangents(via):
    times, values = via
    traj = Trajectory(times, values, "cardinal", tension=0.25)
    k = 3
    expect = 0.75 * (values[k + 1] - values[k - 1]) / (times[k + 1] - times[k - 1])
    np.testing.assert_allclose(traj.velocity(times[k : k + 1])[0], expect, atol=1e-12)


# ---------------------------------------------------------------- bezier
@pytest.mark.parametrize("m", [7, 8, 9])
def test_bezier_anchors_hull_and_handles(m):
    rng = np.random.default_rng(m)
    times = np.cumsum(rng.uniform(0.2, 0.8, size=m))
    values = rng.uniform(-1.0, 1.0, size=(m, 3))
    traj = Trajectory(times, values, "bezier")
    anchors = sorted(set(range(0, m, 3)) | {m - 1})
    np.testing.assert_allclose(traj.sample(times[anchors]), values[anchors], atol=1e-12)
    q = traj.sample(dense(times))
    assert np.all(q >= values.min(axis=0) - 1e-12)
    assert np.all(q <= values.max(axis=0) + 1e-12)
    assert np.all(np.isfinite(traj.velocity(dense(times))))
    handles = [k for k in range(m) if k not in anchors]
    assert np.max(np.abs(traj.sample(times[handles]) - values[handles])) > 1e-3


def test_bezier_two_points_is_a_line():
    traj = Trajectory([0.0, 2.0], [[0.0], [1.0]], "bezier")
    np.testing.assert_allclose(traj.sample(np.array([0.5, 1.0, 1.5]))[:, 0], [0.25, 0.5, 0.75])


# ---------------------------------------------------------------- adjust (Figure B.3)
@pytest.mark.parametrize("method", INTERPOLATING)
def test_adjust_merges_like_figure_b3(via, method):
    times, values = via
    traj = Trajectory(times, values, method, tension=0.3)
    tc = np.array([times[0] + 0.05, times[2], 0.5 * (times[4] + times[5]), times[-1] + 0.5])
    dq = np.arange(12.0).reshape(4, 3) * 0.01 + 0.01
    new = traj.adjust(tc, dq)
    assert isinstance(new, Trajectory) and new is not traj
    assert new.method == method and new.tension == 0.3
    expect_t = np.union1d(times, tc)
    np.testing.assert_array_equal(new.times, expect_t)
    assert len(new.times) == len(times) + len(tc) - 1  # times[2] not duplicated
    # original times untouched by corrections keep their via points
    untouched = [k for k in range(len(times)) if k != 2]
    np.testing.assert_allclose(new.sample(times[untouched]), values[untouched], atol=1e-12)
    # correction times get old value + dq
    np.testing.assert_allclose(new.sample(tc), traj.sample(tc) + dq, atol=1e-12)
    # the original is unchanged
    np.testing.assert_allclose(traj.sample(times), values, atol=1e-12)


def test_adjust_tolerance_and_bezier_keeps_method(via):
    times, values = via
    traj = Trajectory(times, values, "bezier")
    new = traj.adjust([times[3] + 0.1 * TIME_TOL], [[0.1, 0.2, 0.3]])
    np.testing.assert_array_equal(new.times, times)  # replaced, not duplicated
    assert new.method == "bezier"
    np.testing.assert_allclose(new.values[3], traj(times[3]) + [0.1, 0.2, 0.3], atol=1e-12)
    np.testing.assert_array_equal(np.delete(new.values, 3, 0), np.delete(values, 3, 0))
    # a single correction may also be given as scalar tc and (n,) dq
    one = Trajectory(times, values).adjust(times[1] + 0.01, np.ones(3))
    assert len(one.times) == len(times) + 1


@pytest.mark.parametrize(
    "tc, dq, word",
    [
        (np.zeros((2, 2)), np.zeros((2, 3)), "1-D"),
        ([1.0, 2.0], np.zeros((3, 3)), "shape"),
        ([1.0, 2.0], np.zeros((2, 4)), "shape"),
        ([1.0, np.nan], np.zeros((2, 3)), "finite"),
        ([1.0, 2.0], [[0, 0, 0], [0, np.inf, 0]], "finite"),
        ([2.0, 1.0], np.zeros((2, 3)), "increasing"),
    ],
)
def test_adjust_validation(via, tc, dq, word):
    with pytest.raises(ValueError, match=word):
        Trajectory(*via).adjust(tc, dq)


# ---------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "times, values, kwargs, word",
    [
        ([[0.0, 1.0]], [[0.0], [1.0]], {}, "1-D"),
        ([0.0, 1.0], [0.0, 1.0], {}, "2-D"),
        ([0.0, 1.0, 2.0], [[0.0], [1.0]], {}, "rows"),
        ([0.0], [[0.0]], {}, "at least 2"),
        ([0.0, np.inf], [[0.0], [1.0]], {}, "finite"),
        ([0.0, 1.0], [[0.0], [np.nan]], {}, "finite"),
        ([0.0, 1.0, 1.0], [[0.0], [1.0], [2.0]], {}, "strictly increasing"),
        ([0.0, 2.0, 1.0], [[0.0], [1.0], [2.0]], {}, "strictly increasing"),
        ([0.0, 1.0], [[0.0], [1.0]], {"method": "spline"}, "unknown method"),
        ([0.0, 1.0], [[0.0], [1.0]], {"method": "cardinal", "tension": 1.5}, "tension"),
        ([0.0, 1.0], [[0.0], [1.0]], {"tension": -0.1}, "tension"),
    ],
)
def test_validation_errors(times, values, kwargs, word):
    with pytest.raises(ValueError, match=word):
        Trajectory(times, values, **kwargs)


def test_unknown_method_lists_valid_names():
    with pytest.raises(ValueError) as err:
        Trajectory([0.0, 1.0], [[0.0], [1.0]], "spline")
    assert "'spline'" in str(err.value)
    assert all(m in str(err.value) for m in METHODS)


def test_non_finite_sample_times_rejected(via):
    with pytest.raises(ValueError, match="finite"):
        Trajectory(*via).sample([0.0, np.nan])


# ---------------------------------------------------------------- helper
@pytest.mark.parametrize("method", METHODS)
def test_interpolate_joint_matches_trajectory_column(via, method):
    times, values = via
    ts = dense(times, 101)
    got = interpolate_joint(times, values[:, 1], method, ts)
    assert got.shape == (101,)
    np.testing.assert_allclose(got, Trajectory(times, values, method).sample(ts)[:, 1], atol=1e-12)


# ---------------------------------------------------------------- linear: Webots' rule
def test_linear_without_stars_is_numpy_interp(via):
    times, values = via
    ts = np.linspace(times[0] - 0.5, times[-1] + 0.5, 999)
    got = Trajectory(times, values, "linear").sample(ts)
    want = np.stack([np.interp(ts, times, values[:, j]) for j in range(values.shape[1])], axis=1)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_linear_star_segments_hold_the_last_commanded_target():
    """motion.c's motion_compute_joint_pos: a segment with a '*' end commands nothing, so the
    target stays where the last commanded segment left it; a number between two '*' is never
    commanded; the last pose commands if it is a number."""
    t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    q = np.array([[1.0, 1.0], [9.0, 2.0], [2.0, 3.0], [9.0, 4.0], [3.0, 8.0], [6.0, 0.0]])
    c = np.array([[True, True], [False, True], [True, True], [False, True], [True, False],
                  [True, False]])
    traj = Trajectory(t, q, "linear", commanded=c)
    x = np.array([0.0, 0.5, 1.0, 2.0, 2.5, 3.5, 4.0, 4.5, 5.0, 6.0])
    got = traj.sample(x)
    # column 0: 1 * 2 * 3 6 -> held at 1 until 4 s (the 2 is never commanded), then 3 -> 6
    np.testing.assert_allclose(got[:, 0], [1, 1, 1, 1, 1, 1, 1, 4.5, 6, 6], atol=1e-12)
    # column 1: 1 2 3 4 * * -> linear to 4 at 3 s, then held there
    np.testing.assert_allclose(got[:, 1], [1, 1.5, 2, 3, 3.5, 4, 4, 4, 4, 4], atol=1e-12)
    v = traj.velocity(x)
    assert v[7, 0] == pytest.approx(3.0) and v[2, 0] == 0.0 and v[5, 1] == 0.0
    # the other methods pass through the values given (the held values of a '*')
    assert np.allclose(Trajectory(t, q, "simple", commanded=c).sample(np.array(t)), q)


def test_linear_first_star_holds_the_first_value_and_adjust_keeps_the_mask():
    t = [0.0, 1.0, 2.0]
    q = np.array([[0.5], [0.9], [0.2]])
    c = np.array([[False], [True], [True]])
    traj = Trajectory(t, q, "linear", commanded=c)
    assert traj.sample(np.array([0.0, 0.99, 1.0, 1.5]))[:, 0].tolist() == [0.5, 0.5, 0.5, 0.55]
    # a correction point in the '*' stretch stays uncommanded; in a commanded one it commands
    adjusted = traj.adjust([0.5, 1.5], np.array([[0.1], [0.1]]))
    assert adjusted.commanded[:, 0].tolist() == [False, False, True, True, True]
    np.testing.assert_allclose(adjusted.sample(np.array([0.7, 1.5])), [[0.5], [0.65]], atol=1e-12)
    assert traj.with_values(q + 1).commanded.tolist() == c.tolist()
