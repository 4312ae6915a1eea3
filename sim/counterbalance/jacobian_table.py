"""The learning table (thesis section 4.4.1): the (q_a, J) pairs a learning run stores, read by
the nearest q_a or by locally weighted regression (thesis 7.2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

REGRESSION_NEIGHBOURS = 40
"""Table entries a regression lookup fits (the nearest ones)."""
REGRESSION_DIRECTIONS = 3
"""Principal directions of the neighbours' joint offsets the local linear model uses: 40 entries
cannot fit a slope in each of 22 joints, and a walk's table varies along few directions."""


@dataclass
class JacobianTable:
    """(q_a, J) pairs of a learning run; read by the nearest q_a (squared joint distance) or, with
    ``regression``, by locally weighted linear regression over the entries near q (thesis 7.2)."""

    keys: np.ndarray  # (entries, joints) [rad]
    jacobians: np.ndarray  # (n, 2, k) [m/rad]
    regression: bool = False

    def lookup(self, q: np.ndarray) -> np.ndarray:
        """J (2, k) [m/rad] at the joint angles ``q`` (22,) [rad], as the table is read."""
        return self.regress(q) if self.regression else self.nearest(q)

    def nearest(self, q: np.ndarray) -> np.ndarray:
        """J (2, k) [m/rad] of the entry nearest to ``q`` (22,) [rad]."""
        if len(self.keys) == 0:
            raise ValueError("the Jacobian table is empty (the learning run stored nothing)")
        d = self.keys - q
        return self.jacobians[int(np.argmin(np.einsum("ij,ij->i", d, d)))]

    def regress(self, q: np.ndarray) -> np.ndarray:
        """J (2, k) [m/rad] at ``q`` by locally weighted linear regression: the
        ``REGRESSION_NEIGHBOURS`` nearest entries, Gaussian weights of width half the farthest
        one's distance, a linear model in their offsets' ``REGRESSION_DIRECTIONS`` principal
        directions; J is the model's value at ``q`` (its intercept)."""
        n = len(self.keys)
        if n == 0:
            raise ValueError("the Jacobian table is empty (the learning run stored nothing)")
        d = self.keys - q
        dist2 = np.einsum("ij,ij->i", d, d)
        near = np.argsort(dist2, kind="stable")[:REGRESSION_NEIGHBOURS]
        if len(near) < REGRESSION_DIRECTIONS + 2:
            return self.jacobians[near[0]]
        h2 = max(float(dist2[near[-1]]) / 4.0, 1e-12)
        w = np.sqrt(np.exp(-dist2[near] / (2.0 * h2)))
        offsets = d[near]
        _, _, vt = np.linalg.svd(offsets * w[:, None], full_matrices=False)
        x = np.hstack((np.ones((len(near), 1)), offsets @ vt[:REGRESSION_DIRECTIONS].T))
        y = self.jacobians[near].reshape(len(near), -1)
        beta, *_ = np.linalg.lstsq(x * w[:, None], y * w[:, None], rcond=None)
        return beta[0].reshape(self.jacobians.shape[1:])
