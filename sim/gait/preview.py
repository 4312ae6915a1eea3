"""ZMP preview control of the cart-table (linear inverted pendulum) model (Kajita et al., 2003).

The CoM at constant height z_c moves so that the ZMP p = c - (z_c / g) c'' follows a reference
that is known ahead of time (the footsteps). The controller is the discrete LQ optimal servo of
Katayama et al. with integral action on the ZMP error and a preview of the reference, as in
Kajita's paper; it is solved once per (dt, z_c, horizon) with scipy's discrete Riccati solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

G = 9.81


@dataclass(frozen=True)
class PreviewGains:
    """Gains of the preview servo.

    Attributes:
        dt: Sample time [s].
        z_c: CoM height [m].
        gi: Integral gain on the accumulated ZMP error.
        gx: (3,) state gain on (c, c', c'').
        gd: (horizon,) preview gains on the future reference.
    """

    dt: float
    z_c: float
    gi: float
    gx: np.ndarray
    gd: np.ndarray

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cart-table A (3, 3), B (3,), C (3,) of the jerk-driven CoM."""
        return _cart_table(self.dt, self.z_c)


def _cart_table(dt: float, z_c: float):
    a = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    b = np.array([dt ** 3 / 6, dt * dt / 2, dt])
    c = np.array([1.0, 0.0, -z_c / G])
    return a, b, c


def preview_gains(dt: float, z_c: float, horizon_s: float = 1.6, *, q_e: float = 1.0,
                  r: float = 1e-6) -> PreviewGains:
    """LQ preview gains for sample time ``dt`` [s], CoM height ``z_c`` [m], preview ``horizon_s`` [s].

    ``q_e`` weighs the ZMP error and ``r`` the jerk, as in Kajita et al. (Q = 1, R = 1e-6).
    """
    if not (dt > 0 and z_c > 0 and horizon_s > dt):
        raise ValueError(f"need dt > 0, z_c > 0, horizon > dt; got {dt!r}, {z_c!r}, {horizon_s!r}")
    a, b, c = _cart_table(dt, z_c)
    # Augmented system on (integrated ZMP error, state increments).
    at = np.zeros((4, 4))
    at[0, 0] = 1.0
    at[0, 1:] = c @ a
    at[1:, 1:] = a
    bt = np.concatenate(([c @ b], b))[:, None]
    it = np.array([[1.0], [0.0], [0.0], [0.0]])
    q = np.zeros((4, 4))
    q[0, 0] = q_e
    p = solve_discrete_are(at, bt, q, np.array([[r]]))
    s = (r + bt.T @ p @ bt).item()
    k = (bt.T @ p @ at) / s
    ac = at - bt @ k
    steps = int(round(horizon_s / dt))
    # Preview gains on the future reference (the usual form of Kajita's controller):
    # Gd(1) = -Gi, X(1) = -Ac^T P I, Gd(j) = B^T X(j-1) / s, X(j) = Ac^T X(j-1).
    gd = np.empty(steps)
    gd[0] = -k[0, 0]
    x = -ac.T @ p @ it
    for j in range(1, steps):
        gd[j] = (bt.T @ x).item() / s
        x = ac.T @ x
    return PreviewGains(dt=dt, z_c=z_c, gi=float(k[0, 0]), gx=k[0, 1:].copy(), gd=gd)


def track(gains: PreviewGains, zmp_ref: np.ndarray, x0: float) -> tuple[np.ndarray, np.ndarray]:
    """CoM trajectory whose ZMP follows ``zmp_ref`` along one axis.

    Args:
        gains: From :func:`preview_gains`.
        zmp_ref: (n,) reference ZMP [m], one per sample; the last value is held for the preview.
        x0: Initial CoM position [m] (at rest).

    Returns:
        (com (n,) [m], zmp (n,) [m]) — the planned CoM and the cart-table ZMP it produces.
    """
    a, b, c = gains.matrices()
    n = len(zmp_ref)
    h = len(gains.gd)
    ref = np.concatenate((zmp_ref, np.full(h, zmp_ref[-1])))
    x = np.array([x0, 0.0, 0.0])
    err = 0.0
    com = np.empty(n)
    zmp = np.empty(n)
    for k in range(n):
        p = float(c @ x)
        com[k], zmp[k] = x[0], p
        err += p - ref[k]
        u = -gains.gi * err - float(gains.gx @ x) - float(gains.gd @ ref[k + 1:k + 1 + h])
        x = a @ x + b * u
    return com, zmp
