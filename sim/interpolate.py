"""Whole-body joint trajectories from via points (thesis section 4.3.3 and Appendix B).

A motion is a set of via points: ``times`` shape (m,) in [s], strictly increasing, and
``values`` shape (m, n) in [rad], where row k holds all n joint angles at ``times[k]``.
Note the layout: rows = via points, columns = joints, i.e. the *transpose* of the thesis'
matrix M in Eq. (B.11) (which has one row per joint). The coefficient matrices A, B, C, D of
Eq. (B.13) are transposed the same way: shape (m-1, n), row i = segment [t_i, t_{i+1}].

Methods (``METHODS``), all evaluated for the whole body at once:

* ``simple``      Appendix B: one cubic per consecutive pair with zero velocity at every via
                  point (Eqs. B.3-B.10). The thesis' choice: cheap, passes through every via
                  point, never overshoots a segment's end values.
* ``akima``       Akima (1970) cubic spline (scipy ``Akima1DInterpolator``).
* ``monotone``    Fritsch-Carlson (1980) monotone cubic (scipy ``PchipInterpolator``).
* ``cardinal``    Cardinal cubic spline with tension c in [0, 1]; c = 0 is Catmull-Rom and
                  c = 1 (all tangents zero) coincides with ``simple``.
* ``bezier``      Piecewise cubic Bezier using the via points as the control polygon; passes
                  only through the anchors (via points 0, 3, 6, ... and the last one).
* ``polynomial``  One global interpolating polynomial per joint; oscillates between via
                  points (thesis Figure 4.2) and is provided only for comparison.
* ``linear``      Straight lines between via points, as Webots plays a ``.motion`` file
                  (``cyberbotics/webots`` ``src/controller/c/motion.c``,
                  ``motion_compute_joint_pos``), with its rule for a via point that does not
                  command a joint (``commanded`` False, the file's ``*``): on a segment with
                  such an end the joint is not commanded, so its target stays the last one
                  commanded (the end of the last fully commanded segment before, or the first
                  via point's value); after the last via point it is that point's value if
                  commanded, else the same held target. The first via point's value holds
                  before it. The other methods ignore ``commanded`` and pass through the values
                  given (for a ``*`` the held value: Figure 4.1's hold).

Outside [times[0], times[-1]] every method holds the end values (velocity and acceleration 0).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from sim.interp_methods import (
    LinearTables,
    bezier,
    cardinal_tangents,
    linear_eval,
    linear_tables,
    simple_coefficients,
    simple_eval,
)

# scipy.interpolate is imported where a spline is built (it takes ~0.4 s to import, and the
# command line's help and the linear and simple methods need none of it).

METHODS: tuple[str, ...] = ("simple", "akima", "monotone", "cardinal", "bezier", "polynomial", "linear")

#: Two times closer than this [s] are "the same time" when merging corrections (Figure B.3).
TIME_TOL: float = 1e-9


def _shape_str(a: Any) -> str:
    return f"shape {np.shape(a)}"


def _as_float_array(x: ArrayLike, name: str) -> np.ndarray:
    try:
        return np.array(x, dtype=float)  # np.array copies: callers can't mutate our data
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {x!r}") from exc


def _validate_via_points(
    times: ArrayLike, values: ArrayLike, method: str, tension: float
) -> tuple[np.ndarray, np.ndarray, str, float]:
    """Check the via-point matrix; return float copies. Raises ValueError naming the problem."""
    t = _as_float_array(times, "times")
    v = _as_float_array(values, "values")
    if t.ndim != 1:
        raise ValueError(f"times must be 1-D with shape (m,), got {_shape_str(t)}")
    if v.ndim != 2:
        raise ValueError(f"values must be 2-D with shape (m, n), got {_shape_str(v)}")
    if v.shape[0] != t.shape[0]:
        raise ValueError(
            f"values must have one row per via point: {v.shape[0]} rows for "
            f"{t.shape[0]} times (values {_shape_str(v)}, times {_shape_str(t)})"
        )
    if t.shape[0] < 2:
        raise ValueError(f"need at least 2 via points, got {t.shape[0]}")
    if v.shape[1] < 1:
        raise ValueError(f"values must have at least 1 joint column, got {_shape_str(v)}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"times must be finite, got {t.tolist()}")
    if not np.all(np.isfinite(v)):
        bad = np.argwhere(~np.isfinite(v))[0]
        raise ValueError(
            f"values must be finite, got {v[tuple(bad)]} at via point {bad[0]}, joint {bad[1]}"
        )
    steps = np.diff(t)
    if np.any(steps <= 0.0):
        k = int(np.argmax(steps <= 0.0))
        raise ValueError(
            f"times must be strictly increasing, got times[{k}]={t[k]} and "
            f"times[{k + 1}]={t[k + 1]}"
        )
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; valid methods are {', '.join(METHODS)}")
    try:
        c = float(tension)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"tension must be a number in [0, 1], got {tension!r}") from exc
    if not (0.0 <= c <= 1.0):  # also rejects NaN
        raise ValueError(f"tension must be in [0, 1], got {tension!r}")
    return t, v, method, c


class Trajectory:
    """Whole-body joint trajectory interpolated through (or, for bezier, guided by) via points.

    Args:
        times: Via-point times, shape (m,), strictly increasing, [s]; m >= 2.
        values: Joint angles, shape (m, n), [rad]; row k = all joints at ``times[k]``
            (transpose of the thesis' Eq. B.11 layout).
        method: One of ``METHODS``.
        tension: Cardinal-spline tension c in [0, 1] (only used by ``cardinal``).
        commanded: (m, n) bool, False where a via point does not command a joint (a ``.motion``
            file's ``*``; ``linear`` plays it as Webots does, the other methods ignore it);
            None: every via point commands every joint.

    Raises:
        ValueError: On malformed input; the message echoes what was received.
    """

    def __init__(
        self, times: ArrayLike, values: ArrayLike, method: str = "simple", *, tension: float = 0.0,
        commanded: ArrayLike | None = None,
    ) -> None:
        t, q, method, c = _validate_via_points(times, values, method, tension)
        self._t, self._q, self._method, self._tension = t, q, method, c
        self._mask: np.ndarray | None = None
        if commanded is not None:
            mask = np.array(commanded, dtype=bool)
            if mask.shape != q.shape:
                raise ValueError(f"commanded must have the values' shape {q.shape}, got {mask.shape}")
            self._mask = None if mask.all() else mask
        self._coef: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._abcd: np.ndarray = np.empty((0, 4, 0))
        self._pp: Any = None  # scipy piecewise polynomial (PPoly/BPoly) or barycentric
        self._d1: Any = None
        self._d2: Any = None
        self._linear: LinearTables | None = None
        if method == "linear":
            self._linear = linear_tables(t, q, self._mask)
            return
        if method == "simple":
            self._coef = simple_coefficients(t, q)
            # stacked (m-1, 4, n) so evaluation gathers all four coefficients in one take()
            self._abcd = np.stack(self._coef, axis=1)
            return
        from scipy.interpolate import (
            Akima1DInterpolator,
            BarycentricInterpolator,
            CubicHermiteSpline,
            PchipInterpolator,
        )

        if method == "akima":
            self._pp = Akima1DInterpolator(t, q, axis=0)
        elif method == "monotone":
            # scipy's PCHIP uses Fritsch-Carlson-type monotone derivative limits (weighted
            # harmonic mean of the neighbouring slopes, 0 at local extrema): no overshoot.
            self._pp = PchipInterpolator(t, q, axis=0)
        elif method == "cardinal":
            self._pp = CubicHermiteSpline(t, q, cardinal_tangents(t, q, c), axis=0)
        elif method == "bezier":
            self._pp = bezier(t, q)
        else:  # polynomial: barycentric Lagrange form, numerically stable evaluation
            self._pp = BarycentricInterpolator(t, q, axis=0)
            return
        self._d1 = self._pp.derivative(1)
        self._d2 = self._pp.derivative(2)

    # ------------------------------------------------------------------ properties
    @property
    def times(self) -> np.ndarray:
        """Via-point times, shape (m,), [s] (a copy)."""
        return self._t.copy()

    @property
    def values(self) -> np.ndarray:
        """Via-point joint angles, shape (m, n), [rad] (a copy)."""
        return self._q.copy()

    @property
    def method(self) -> str:
        """Interpolation method name (one of ``METHODS``)."""
        return self._method

    @property
    def commanded(self) -> np.ndarray | None:
        """(m, n) bool, False where a via point does not command a joint; None if all do (a copy)."""
        return None if self._mask is None else self._mask.copy()

    def with_values(self, values: ArrayLike) -> Trajectory:
        """The same times, method, tension and ``commanded`` with new values (m, n) [rad]."""
        return Trajectory(self._t, values, self._method, tension=self._tension, commanded=self._mask)

    @property
    def tension(self) -> float:
        """Cardinal tension c in [0, 1]."""
        return self._tension

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return int(self._q.shape[1])

    @property
    def duration(self) -> float:
        """times[-1] - times[0], [s]."""
        return float(self._t[-1] - self._t[0])

    @property
    def coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of Eq. (B.13), each shape (m-1, n) (copies); ``simple`` only.

        Segment i on [t_i, t_{i+1}]: q(t) = A[i] dt^3 + B[i] dt^2 + C[i] dt + D[i], dt = t - t_i.
        """
        if self._coef is None:
            raise ValueError(f"coefficients exist only for method 'simple', not {self._method!r}")
        return tuple(x.copy() for x in self._coef)  # type: ignore[return-value]

    # ------------------------------------------------------------------ evaluation
    def __call__(self, t: float) -> np.ndarray:
        """Joint angles at time ``t`` [s]; shape (n,) [rad]."""
        return self._eval(t, 0)

    def sample(self, ts: ArrayLike) -> np.ndarray:
        """Joint angles at times ``ts`` [s], shape (k,) -> (k, n) [rad]; one vectorised pass."""
        return self._eval(ts, 0)

    def velocity(self, ts: ArrayLike) -> np.ndarray:
        """Joint velocities at ``ts`` [s], shape (k,) -> (k, n) [rad/s]; 0 outside the range."""
        return self._eval(ts, 1)

    def acceleration(self, ts: ArrayLike) -> np.ndarray:
        """Joint accelerations, shape (k,) -> (k, n) [rad/s^2]; 0 outside the range.

        At interior via points the one-sided value of the segment starting there is returned
        (``simple``, ``bezier`` and the Hermite methods are only C1 there).
        """
        return self._eval(ts, 2)

    def _eval(self, ts: ArrayLike, der: int) -> np.ndarray:
        """Evaluate derivative ``der`` at any-shaped ``ts``; returns ts.shape + (n,)."""
        x = _as_float_array(ts, "ts")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"sample times must be finite, got {x.tolist()}")
        shape = x.shape
        x = x.reshape(-1)
        t0, t1 = self._t[0], self._t[-1]
        xc = np.clip(x, t0, t1)  # hold end values outside [t0, t1]
        if self._linear is not None:
            out = linear_eval(self._linear, self._t, self._q, x, der)
        elif self._coef is not None:
            out = simple_eval(self._t, self._abcd, xc, der)
        elif der == 0:
            out = self._pp(xc)
        elif self._d1 is None:  # barycentric: derivative evaluated directly
            out = self._pp.derivative(xc, der)
        else:
            out = (self._d1 if der == 1 else self._d2)(xc)
        out = np.asarray(out, dtype=float).reshape(x.shape[0], self.n_joints)
        if der:
            out[(x < t0) | (x > t1)] = 0.0
        return out.reshape(shape + (self.n_joints,))

    # ------------------------------------------------------------------ corrections
    def adjust(self, tc: ArrayLike, dq: ArrayLike) -> Trajectory:
        """Merge correction via points and re-initialise (Figure B.3); returns a new Trajectory.

        Args:
            tc: Correction times, shape (p,), strictly increasing, [s] (a scalar is taken as
                p = 1). May lie outside the current range, which then grows.
            dq: Per-joint offsets, shape (p, n), [rad] (shape (n,) accepted when p = 1).

        The merged times are the sorted union of ``times`` and ``tc``; a ``tc`` within
        ``TIME_TOL`` of an existing time replaces that via point (its time is kept) instead of
        duplicating it. Values: at an untouched original time, the original via point (for
        the interpolating methods this is exactly self(t); for ``bezier`` keeping the control
        point, rather than the curve value, stops repeated adjustments from smoothing the
        motion away); at a correction time, self(tc_j) + dq_j. Same method and tension.
        """
        tcs, d = _correction_points(tc, dq, self.n_joints)
        if tcs.shape[0] == 0:
            return self.with_values(self._q)

        t = self._t
        # Nearest original time for every correction time.
        j = np.clip(np.searchsorted(t, tcs), 1, len(t) - 1)
        left, right = t[j - 1], t[j]
        near = np.where(tcs - left <= right - tcs, j - 1, j)
        match = np.abs(t[near] - tcs) <= TIME_TOL
        if len(np.unique(near[match])) != int(match.sum()):
            raise ValueError(f"two tc entries match the same via-point time, got {tcs.tolist()}")
        tc_used = np.where(match, t[near], tcs)
        keep = np.ones(len(t), dtype=bool)
        keep[near[match]] = False

        new_t = np.concatenate([t[keep], tc_used])
        new_q = np.concatenate([self._q[keep], self.sample(tc_used) + d])
        order = np.argsort(new_t, kind="stable")
        mask = None
        if self._mask is not None:
            # a new via point commands a joint where the segment it falls in does (a '*'
            # stretch stays uncommanded), a replaced one keeps the old point's
            seg = np.clip(np.searchsorted(t, tc_used, side="left") - 1, 0, len(t) - 2)
            inside = self._mask[seg] & self._mask[seg + 1]
            inside[match] = self._mask[near[match]]
            mask = np.concatenate([self._mask[keep], inside])[order]
        return Trajectory(new_t[order], new_q[order], self._method, tension=self._tension,
                          commanded=mask)

    def __repr__(self) -> str:
        return (
            f"Trajectory(method={self._method!r}, via_points={len(self._t)}, "
            f"joints={self.n_joints}, t=[{self._t[0]:g}, {self._t[-1]:g}] s)"
        )


def _correction_points(tc: ArrayLike, dq: ArrayLike, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``Trajectory.adjust``'s corrections checked: times (p,) [s], finite, strictly increasing
    (steps > TIME_TOL; a scalar is p = 1), and offsets (p, n) [rad], finite ((n,) for p = 1)."""
    tcs = _as_float_array(tc, "tc")
    if tcs.ndim == 0:
        tcs = tcs.reshape(1)
    d = _as_float_array(dq, "dq")
    if d.ndim == 1 and tcs.ndim == 1 and tcs.shape[0] == 1 and d.shape[0] == n:
        d = d.reshape(1, n)
    if tcs.ndim != 1:
        raise ValueError(f"tc must be 1-D with shape (p,), got {_shape_str(tcs)}")
    if d.ndim != 2 or d.shape != (tcs.shape[0], n):
        raise ValueError(f"dq must have shape (p, n) = ({tcs.shape[0]}, {n}), got {_shape_str(d)}")
    if not np.all(np.isfinite(tcs)):
        raise ValueError(f"tc must be finite, got {tcs.tolist()}")
    if not np.all(np.isfinite(d)):
        raise ValueError("dq must be finite, got non-finite offsets")
    if tcs.shape[0] > 1 and np.any(np.diff(tcs) <= TIME_TOL):
        raise ValueError(f"tc must be strictly increasing (steps > {TIME_TOL} s), got {tcs.tolist()}")
    return tcs, d


def interpolate_joint(
    times: ArrayLike,
    values_1d: ArrayLike,
    method: str,
    ts: ArrayLike,
    *,
    tension: float = 0.0,
) -> np.ndarray:
    """Interpolate a single joint (e.g. for a Figure 4.2-style comparison plot).

    Args:
        times: Via-point times, shape (m,), [s].
        values_1d: That joint's angles, shape (m,), [rad].
        method: One of ``METHODS``.
        ts: Sample times, shape (k,), [s].
        tension: Cardinal tension in [0, 1].

    Returns:
        Angles at ``ts``, shape (k,), [rad].
    """
    v = _as_float_array(values_1d, "values_1d")
    if v.ndim != 1:
        raise ValueError(f"values_1d must be 1-D with shape (m,), got {_shape_str(v)}")
    return Trajectory(times, v[:, None], method, tension=tension).sample(ts)[..., 0]
