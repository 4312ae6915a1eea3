"""The interpolation methods' own pieces (``sim.interpolate``'s ``Trajectory`` builds and
evaluates with them): Appendix B's ``simple`` cubics and their Horner evaluation (Figure B.2),
Webots' ``linear`` rule in tables and its evaluation, the ``cardinal`` tangents and the
``bezier`` control polygon. Layout as in ``sim.interpolate``: rows = via points, columns =
joints.
"""

from __future__ import annotations

import numpy as np

LinearTables = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""``linear_tables``' (ok, hold, end, slope)."""


def simple_coefficients(
    t: np.ndarray, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Coefficient matrices A, B, C, D (Eq. B.13), each (m-1, n), for all segments at once.

    Each segment is solved in local time [t_s = 0, t_e = h] (as the thesis does, to keep
    Eq. B.8 well conditioned) with q(0)=q_i, q(h)=q_{i+1}, q'(0)=q'(h)=0. The closed form of
    x_i = H_i^-1 y_i (Eq. B.9) is d = q_i, c = 0, b = 3*dq/h^2, a = -2*dq/h^3 with
    dq = q_{i+1} - q_i; no matrix inverse or Figure B.1's t_s = epsilon is needed.
    """
    h = np.diff(t)[:, None]
    dq = np.diff(q, axis=0)
    a = -2.0 * dq / h**3
    b = 3.0 * dq / h**2
    c = np.zeros_like(dq)
    d = q[:-1].copy()
    return a, b, c, d


def cardinal_tangents(t: np.ndarray, q: np.ndarray, tension: float) -> np.ndarray:
    """Tangents m_k = (1-c)(p_{k+1}-p_{k-1})/(t_{k+1}-t_{k-1}), one-sided at the ends; (m, n)."""
    m = np.empty_like(q)
    m[1:-1] = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]
    m[0] = (q[1] - q[0]) / (t[1] - t[0])
    m[-1] = (q[-1] - q[-2]) / (t[-1] - t[-2])
    return (1.0 - tension) * m


def bezier(t: np.ndarray, q: np.ndarray):
    """Piecewise cubic Bezier with the via points as control polygon.

    Anchors are via points 0, 3, 6, ... and always the last one; the (up to two) points in
    between are handles. A short tail (1 or 2 points after the last full piece) becomes a
    linear or quadratic piece, degree-elevated exactly to cubic so that BPoly gets one degree
    for all pieces; elevation keeps the curve and its convex-hull property. Each piece is
    parametrised over its anchors' times.
    """
    from scipy.interpolate import BPoly

    m = len(t)
    starts = list(range(0, m - 1, 3))
    ctrl = np.empty((4, len(starts), q.shape[1]))
    breaks = [t[0]]
    for j, s in enumerate(starts):
        e = min(s + 3, m - 1)
        p = q[s : e + 1]
        if len(p) == 4:
            ctrl[:, j] = p
        elif len(p) == 3:  # quadratic -> cubic
            ctrl[:, j] = [p[0], (p[0] + 2 * p[1]) / 3, (2 * p[1] + p[2]) / 3, p[2]]
        else:  # linear -> cubic
            ctrl[:, j] = [p[0], (2 * p[0] + p[1]) / 3, (p[0] + 2 * p[1]) / 3, p[1]]
        breaks.append(t[e])
    return BPoly(ctrl, np.asarray(breaks), extrapolate=False)


def simple_eval(t: np.ndarray, abcd: np.ndarray, x: np.ndarray, der: int) -> np.ndarray:
    """Figure B.2 vectorised: segment by searchsorted, then Eq. (B.10) by Horner. ``t`` (m,) the
    via-point times [s], ``abcd`` (m-1, 4, n) the stacked coefficients, ``x`` (k,) times within
    [t_0, t_m] [s]; derivative ``der`` (0, 1, 2), (k, n).

    Local time is dt = t - t_i (Eq. B.10 with t_s = t_i); Figure B.2's line
    ``dt <- t(i+1) - t(i)`` would always return the segment's end value.
    """
    # t_i <= t < t_{i+1}; t == t_m falls in the last segment.
    i = np.clip(np.searchsorted(t, x, side="right") - 1, 0, len(t) - 2)
    dt = (x - t[i])[:, None]
    k = np.take(abcd, i, axis=0)  # (len(x), 4, n): rows a, b, c, d
    if der == 0:  # ((a dt + b) dt + c) dt + d, in place to avoid temporaries
        out = k[:, 0] * dt
        out += k[:, 1]
        out *= dt
        out += k[:, 2]
        out *= dt
        out += k[:, 3]
    elif der == 1:  # (3a dt + 2b) dt + c
        out = (3.0 * dt) * k[:, 0]
        out += 2.0 * k[:, 1]
        out *= dt
        out += k[:, 2]
    else:  # 6a dt + 2b
        out = (6.0 * dt) * k[:, 0]
        out += 2.0 * k[:, 1]
    return out


def linear_tables(t: np.ndarray, q: np.ndarray, mask: np.ndarray | None):
    """Webots' rule in tables: per segment (m-1, n) whether both ends command the joint, the
    target held on a segment that does not (the end of the last commanded segment before it,
    else the first value), and the slope; the target after the last via point (n,)."""
    m, n = q.shape
    slope = np.diff(q, axis=0) / np.diff(t)[:, None]
    if mask is None:
        ok = np.ones((m - 1, n), dtype=bool)
        return ok, np.empty((m - 1, n)), q[-1].copy(), slope
    ok = mask[:-1] & mask[1:]
    # row of the last commanded segment's end up to each segment: cumulative max of (s + 1)
    last_end = np.maximum.accumulate(np.where(ok, np.arange(1, m)[:, None], 0), axis=0)
    before = np.vstack((np.zeros((1, n), dtype=int), last_end[:-1]))  # strictly before segment s
    hold = np.take_along_axis(q, before, axis=0)
    end = np.where(mask[-1], q[-1], q[last_end[-1], np.arange(n)])
    return ok, hold, end, slope


def linear_eval(tables: LinearTables, t: np.ndarray, q: np.ndarray, x: np.ndarray, der: int) -> np.ndarray:
    """Webots' rule (``sim.interpolate``'s docstring) at times ``x`` (k,) [s], of the via points
    ``t`` (m,) [s], ``q`` (m, n) [rad] and their ``linear_tables``; derivative ``der``, (k, n)."""
    ok, hold, end, slope = tables
    m = len(t)
    # segment s = (s, s + 1) with t_s < x <= t_{s+1}: the first motion.c finds for x
    s = np.clip(np.searchsorted(t, x, side="left") - 1, 0, m - 2)
    before, after = x <= t[0], x >= t[-1]
    if der:
        out = np.where(ok[s], slope[s], 0.0) if der == 1 else np.zeros((len(x), q.shape[1]))
        out[before | after] = 0.0
        return out
    line = q[s] + (x - t[s])[:, None] * slope[s]
    out = np.where(ok[s], line, hold[s])
    out[before] = q[0]
    out[after] = end
    return out
