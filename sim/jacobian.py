"""The ZMP Jacobian (thesis Eq. 4.6): how the selected joints move the ZMP, and its inverse.

J maps a change of the k selected joints (rad) to a change of the ZMP's ground-plane position
(m), 2 x k, relative to the support foot: the support foot is held where it is and the floating
base moves with it, so a hip-roll column describes the body swaying over the foot, not the foot
being dragged by a base fixed in space.

Two ways of obtaining J:

- ``analytic``: the quasi-static limit (section 7.2's analytic wish). In a slow motion the ZMP is
  the CoM's ground projection, so J is the CoM Jacobian of MuJoCo (``mj_jacSubtreeCom``) with the
  support foot's constraint eliminated: J = Jc_q - Jc_b Jf_b^-1 Jf_q, rows x and y of the ground
  frame. Cheap (a few microseconds), exact for the kinematics, blind to dynamics.
- ``rollout``: the closed-loop response of the ZMP to a change of the servo targets, measured by
  finite differences over a short horizon on a copy of the state (the robot's soft servos and
  contacts included). A one-step finite difference of the dynamic ZMP would measure the servo's
  torque, not the posture (``shared/notes/measurements.md``), hence the horizon.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sim.robots import RobotSpec, robot_spec

SOURCES = ("analytic", "rollout")


def pinv(a: np.ndarray) -> np.ndarray:
    """Moore-Penrose pseudo-inverse with Appendix C's tolerance rule.

    Singular values not above max(m, n) * ||A||_2 * eps (eps = 2.22e-16) are treated as zero;
    numpy's pinv with that relative cutoff does the SVD of Figure C.1.
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    if a.size == 0 or not np.isfinite(a).all():
        raise ValueError(f"pinv needs a finite non-empty matrix, got shape {a.shape}")
    m, n = a.shape
    eps = np.finfo(float).eps
    # rcond is relative to the largest singular value (= ||A||_2), as Figure C.1's tolerance.
    return np.linalg.pinv(a, rcond=max(m, n) * eps)


def damped_pinv(a: np.ndarray, damping: float = 1e-3) -> np.ndarray:
    """Singularity-robust (damped least-squares) inverse A^T (A A^T + lambda^2 I)^-1 (section 6.3).

    Args:
        a: (m, n) matrix.
        damping: lambda, in the units of A's entries [m/rad for a ZMP Jacobian].
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    if damping < 0 or not np.isfinite(damping):
        raise ValueError(f"damping must be finite and >= 0, got {damping!r}")
    m = a.shape[0]
    return a.T @ np.linalg.inv(a @ a.T + damping ** 2 * np.eye(m))


@dataclass(frozen=True)
class JacobianSetup:
    """Indices the Jacobians need, for one model and one set of selected joints.

    Attributes:
        joints: Selected joint names.
        dofs: (k,) their dof addresses.
        columns: (k,) their indices in the robot's joint-table order (the motion's columns).
    """

    joints: tuple[str, ...]
    dofs: np.ndarray
    columns: np.ndarray

    @classmethod
    def create(cls, model: mujoco.MjModel, joints, robot: str | RobotSpec | None = None) -> JacobianSetup:
        """The setup of ``joints`` of ``robot`` (QRIO if None) on ``model`` (that robot's)."""
        spec = robot_spec(robot)
        joints = tuple(joints)
        if not joints:
            raise ValueError("select at least one joint for correction")
        unknown = [j for j in joints if j not in spec.index]
        if unknown:
            raise ValueError(f"unknown joint(s) {unknown} for robot {spec.name}; valid names are "
                             f"{list(spec.joint_names)}")
        if len(set(joints)) != len(joints):
            raise ValueError(f"joints listed twice in {list(joints)}")
        dofs = np.array([model.jnt_dofadr[model.joint(j).id] for j in joints])
        return cls(joints=joints, dofs=dofs, columns=np.array([spec.index[j] for j in joints]))


def analytic_jacobian(model: mujoco.MjModel, data: mujoco.MjData, setup: JacobianSetup,
                      support_body: int, ground_rotation: np.ndarray) -> np.ndarray:
    """(2, k) quasi-static ZMP Jacobian [m/rad]: CoM projection with the support foot held.

    ``data`` must have current kinematics (``mj_kinematics`` + ``mj_comPos``, as after a step).
    """
    nv = model.nv
    jc = np.zeros((3, nv))
    mujoco.mj_jacSubtreeCom(model, data, jc, 1)
    jp = np.zeros((3, nv))
    jr = np.zeros((3, nv))
    mujoco.mj_jacBody(model, data, jp, jr, support_body)
    jf = np.vstack((jp, jr))  # (6, nv)
    base = slice(0, 6)
    # Foot held: J_f,b v_b + J_f,q qdot = 0, so v_b = -J_f,b^-1 J_f,q qdot.
    held = jc[:, setup.dofs] - jc[:, base] @ np.linalg.solve(jf[:, base], jf[:, setup.dofs])
    return (ground_rotation.T @ held)[:2]
