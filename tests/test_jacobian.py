"""ZMP Jacobian and its inverses (sim.jacobian)."""

import mujoco
import numpy as np
import pytest

from sim.jacobian import JacobianSetup, analytic_jacobian, damped_pinv, pinv
from sim.robot import initial_pose

EPS = 2.22e-16


def figure_c1(a):
    """Appendix C, Figure C.1, written out step by step: the slow reference."""
    m, n = a.shape
    u, d, vt = np.linalg.svd(a, full_matrices=False)
    tol = max(m, n) * np.linalg.norm(a, 2) * EPS
    r = int(np.sum(d > tol))
    if r == 0:
        return np.zeros((n, m))
    return vt[:r].T @ np.diag(1 / d[:r]) @ u[:, :r].T


@pytest.mark.parametrize("a", [
    np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]]),          # rank 1, 2 x 3 (a ZMP Jacobian shape)
    np.array([[0.036, 0.0], [0.0, -0.027]]),               # square, regular
    np.array([[1.0, 0.0], [0.0, 1e-17], [0.0, 0.0]]),      # tall, singular below the tolerance
    np.zeros((2, 3)),                                       # nothing to invert
    np.random.default_rng(1).normal(size=(2, 5)),          # wide, full row rank
])
def test_pinv_follows_appendix_c(a):
    p = pinv(a)
    assert p.shape == a.shape[::-1]
    assert np.allclose(p, figure_c1(a), atol=1e-12)
    # The four Moore-Penrose conditions of C.1.1.
    assert np.allclose(a @ p @ a, a, atol=1e-12)
    assert np.allclose(p @ a @ p, p, atol=1e-12)
    assert np.allclose((a @ p).T, a @ p, atol=1e-12)
    assert np.allclose((p @ a).T, p @ a, atol=1e-12)


def test_damped_inverse_stays_bounded_near_a_singularity():
    a = np.array([[1.0, 0.0], [0.0, 1e-6]])
    assert np.abs(pinv(a)).max() == pytest.approx(1e6)
    assert np.abs(damped_pinv(a, 1e-2)).max() < 1e2
    assert np.allclose(damped_pinv(a, 0.0), np.linalg.inv(a))


@pytest.mark.parametrize("alpha", [0.3, 0.5, 0.8])
def test_corrections_converge_as_table_4_1_says(alpha):
    """Linear ZMP p = J q: each iteration takes alpha of the remaining correction; after i
    iterations (1 - alpha)^i of it remains, and the total tends to the whole correction."""
    rng = np.random.default_rng(7)
    j = rng.normal(scale=0.04, size=(2, 3))
    target = np.array([0.012, -0.008])
    q = np.zeros(3)
    first = target - j @ q
    for i in range(1, 9):
        q = q + alpha * pinv(j) @ (target - j @ q)
        remainder = target - j @ q
        assert np.allclose(remainder, (1 - alpha) ** i * first, atol=1e-15)
    assert np.linalg.norm(target - j @ q) < 0.05 * np.linalg.norm(first) or alpha < 0.35


def test_back_1_column_has_the_sign_and_size_physics_predicts(robot):
    m = robot.model
    d = mujoco.MjData(m)
    robot.place(d, initial_pose())
    setup = JacobianSetup.create(m, ["back_1", "back_2"])
    j = analytic_jacobian(m, d, setup, m.body("left_foot").id, robot.frame.rotation)
    # Bending the trunk forward moves the CoM forward; rolling it right moves it to -y.
    assert j[0, 0] > 0 and abs(j[1, 0]) < 1e-9
    assert j[1, 1] < 0 and abs(j[0, 1]) < 1e-9
    # Size: the links above back_1 (trunk, arms, head) times the height of their CoM above the
    # joint, over the whole mass (a rigid rotation about the torso pitch axis).
    above = [m.body(n).id for n in ("body", "left_upper_arm", "left_lower_arm", "right_upper_arm",
                                     "right_lower_arm", "head")]
    axis = d.xanchor[m.joint("back_1").id]
    moment = sum(m.body_mass[b] * (d.xipos[b][2] - axis[2]) for b in above)
    assert j[0, 0] == pytest.approx(moment / m.body_mass.sum(), rel=1e-6)
    # And a finite difference of the CoM agrees (the feet do not move for a torso joint).
    c0 = d.subtree_com[1].copy()
    d.qpos[robot.qpos_index[0]] += 1e-6
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    assert (d.subtree_com[1][0] - c0[0]) / 1e-6 == pytest.approx(j[0, 0], rel=1e-4)


def test_hip_roll_column_holds_the_support_foot(robot):
    """With the left foot held, the left hip roll sways the whole body over it (not the foot)."""
    m = robot.model
    d = mujoco.MjData(m)
    robot.place(d, initial_pose())
    setup = JacobianSetup.create(m, ["left_hip_3"])
    j = analytic_jacobian(m, d, setup, m.body("left_foot").id, robot.frame.rotation)
    free = np.zeros((3, m.nv))
    mujoco.mj_jacSubtreeCom(m, d, free, 1)
    # A fixed base would only swing the left leg (measured 18 mm/rad); held foot: the body (68).
    assert abs(j[1, 0]) > 3 * abs(free[1, setup.dofs[0]])


def test_setup_refuses_unknown_or_repeated_joints(robot):
    with pytest.raises(ValueError, match="unknown joint"):
        JacobianSetup.create(robot.model, ["back_3"])
    with pytest.raises(ValueError, match="twice"):
        JacobianSetup.create(robot.model, ["back_1", "back_1"])
