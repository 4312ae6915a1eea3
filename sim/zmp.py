"""Zero-moment point, centre of mass and centre of pressure of a MuJoCo multibody (thesis 2.5).

All points are expressed in the ground plane's frame (:class:`GroundFrame`): x along the walking
direction on the plane, z along the plane's normal, origin on the plane. On flat ground this is
the world frame. Every function here reads an ``MjData`` whose kinematics, ``cvel`` and ``cacc``
are current (``mj_step`` followed by ``mj_rnePostConstraint``: after ``mj_step`` these describe
the state at the start of the step, consistent with the contact forces of that step).

Two routes give the same link sums: :meth:`MultibodyZmp.body_state` with :func:`ground_wrench`
evaluates Eqs. 2.6-2.13 link by link in numpy (the reference), and
:meth:`MultibodyZmp.wrench_sums` takes each link's wrench from MuJoCo's own Newton-Euler pass
(``mj_rnePostConstraint``'s ``cfrc_int``), which the per-step balance measures use (~4 us against
~70 us; equal to 1e-13).

The ZMP is the point of the ground about which the moment of gravity, inertial forces and external
forces has no horizontal component (Eq. 2.8 / 2.13). With ``N`` the moment about the frame origin
and ``F`` the force the ground must supply, ``x = -N_y / F_z`` and ``y = N_x / F_z``; Eqs. 2.9-2.12
and 2.14-2.15 are this with some terms dropped. Keeping every term gives the point where the
contact forces act (the CoP), which is the check the tests make.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class GroundFrame:
    """The ground plane's frame in the world.

    Attributes:
        rotation: (3, 3) matrix whose columns are the plane's x, y, z axes in world coordinates.
        slope: Downhill slope along +x [rad] that produced ``rotation``.
    """

    rotation: np.ndarray
    slope: float = 0.0

    @classmethod
    def from_slope(cls, slope: float) -> GroundFrame:
        """A plane through the world origin that descends along +x by ``slope`` [rad]."""
        if not math.isfinite(slope) or abs(slope) >= 0.5:
            raise ValueError(f"slope must be a finite angle below 0.5 rad in magnitude, got {slope!r}")
        c, s = math.cos(slope), math.sin(slope)
        # Rotation about world +y by +slope tilts the plane's normal towards +x: downhill ahead.
        rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        return cls(rotation=rot, slope=float(slope))

    @property
    def quat(self) -> np.ndarray:
        """(4,) world-from-ground quaternion (w, x, y, z), for the floor geom."""
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, self.rotation.flatten())
        return q

    def to_ground(self, v: np.ndarray) -> np.ndarray:
        """Express world vectors (..., 3) in the ground frame (both share the origin)."""
        return v @ self.rotation

    def to_world(self, v: np.ndarray) -> np.ndarray:
        """Express ground-frame vectors (..., 3) in the world frame."""
        return v @ self.rotation.T


@dataclass(frozen=True)
class BodyState:
    """Per-link quantities of Eq. 2.6 in the ground frame, for the robot's nb links.

    Attributes:
        mass: (nb,) [kg].
        pos: (nb, 3) centre-of-mass positions r_i [m].
        acc: (nb, 3) centre-of-mass accelerations minus gravity, r''_i - g [m/s^2]
            (at rest this is +9.81 along the plane's normal on flat ground).
        hdot: (nb, 3) rate of each link's spin angular momentum, I_i w'_i + w_i x I_i w_i [N m].
    """

    mass: np.ndarray
    pos: np.ndarray
    acc: np.ndarray
    hdot: np.ndarray


class MultibodyZmp:
    """Computes link states and ZMP estimates for one model (indices and masses cached).

    Args:
        model: The robot model; every body but the world counts as a link.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.body_ids = np.arange(1, model.nbody)
        self.mass = model.body_mass[1:].copy()
        self.total_mass = float(self.mass.sum())
        self.inertia = model.body_inertia[1:].copy()  # (nb, 3) principal, in the inertial frame
        self.root = int(model.body_rootid[1])
        self._inertia_rows = self.inertia.T.copy()
        # MuJoCo's com-based quantities of every link are about subtree_com[root] only when all
        # links hang from one root; link_wrenches() relies on it.
        self.single_tree = bool((model.body_rootid[1:] == self.root).all())
        # cfrc_int[i] sums (link wrench - external wrench) over body i's subtree; row i of
        # this matrix is +1 at i and -1 at each child of i, so it undoes those subtree sums.
        nb = model.nbody - 1
        unsum = np.eye(nb)
        for child in range(2, model.nbody):
            parent = int(model.body_parentid[child])
            if parent >= 1:
                unsum[parent - 1, child - 1] = -1.0
        self._unsum = unsum
        self._data = None

    def _bind(self, data: mujoco.MjData) -> None:
        """Cache views of ``data``'s fixed-size arrays (they alias MjData's memory, so they stay
        current; fetching them through MjData costs ~0.2-0.6 us each per step). Keeps a
        reference to ``data`` so a view never outlives its buffer."""
        self._data = data
        self._cfrc_int = data.cfrc_int[1:]
        self._cfrc_ext = data.cfrc_ext[1:]
        self._origin = data.subtree_com[self.root]
        self._xipos = data.xipos[1:]
        nb = len(self.mass)
        self._links = np.empty((nb, 6))
        self._basis = np.ones((nb, 4))  # columns: 1, x_i, y_i, z_i
        self._basis_t = self._basis.T

    def link_wrenches(self, data: mujoco.MjData) -> np.ndarray:
        """(nb, 6) each link's Newton-Euler wrench from MuJoCo, world axes: rows are
        (torque about the CoM, force) with force = m_i (r''_i - g) of Eq. 2.6 and torque =
        (r_i - com) x m_i (r''_i - g) + I_i w'_i + w_i x I_i w_i.

        ``mj_rnePostConstraint`` computes per link cinert * cacc + cvel x* (cinert * cvel) (the
        spatial form of those terms, with gravity as cacc of the world = -g), subtracts the
        link's external wrench cfrc_ext and sums the result over subtrees into cfrc_int; this
        undoes the subtree sums and adds cfrc_ext back. Same quantities as :meth:`body_state`
        (measured equal to 1e-13), computed in C: two numpy calls instead of ~30. The array is
        reused by the next call; copy it to keep it.
        """
        if data is not self._data:
            self._bind(data)
        links = np.matmul(self._unsum, self._cfrc_int, out=self._links)
        return np.add(links, self._cfrc_ext, out=links)

    def wrench_sums(self, data: mujoco.MjData) -> tuple[list[float], list[float], list[float], list[float]]:
        """The sums of Eq. 2.13 over the links, from :meth:`link_wrenches`, in the world frame.

        Returns:
            (F, N, N_simple, com) as float lists [N, N m, N m, m]: F = sum_i m_i (r''_i - g);
            N = sum_i r_i x m_i (r''_i - g) + I_i w'_i + w_i x I_i w_i, about the world origin
            (Eqs. 2.11-2.13); N_simple = sum_i r_i x m_i (r''_i - g), the thesis' Eq. 2.9-2.10
            without link inertia; com, the robot's centre of mass (subtree_com of the root).
        """
        if not self.single_tree:
            raise ValueError("wrench_sums needs every link in one kinematic tree")
        links = self.link_wrenches(data)
        basis = self._basis
        basis[:, 1:] = self._xipos
        # One (4, nb) @ (nb, 6) product: row 0 sums the link wrenches, rows 1-3 are
        # sum_i r_i f_i^T, whose antisymmetric part is sum_i r_i x f_i (np.cross on (nb, 3)
        # costs ~15 us; the whole of this method ~4 us).
        (t0, t1, t2, f0, f1, f2), r0, r1, r2 = (self._basis_t @ links).tolist()
        com = self._origin.tolist()
        c0, c1, c2 = com
        # The torques are about the CoM: carry them to the origin, N = com x F + sum_i torque_i.
        moment = [c1 * f2 - c2 * f1 + t0, c2 * f0 - c0 * f2 + t1, c0 * f1 - c1 * f0 + t2]
        simple = [r1[5] - r2[4], r2[3] - r0[5], r0[4] - r1[3]]
        return [f0, f1, f2], moment, simple, com

    def body_state(self, data: mujoco.MjData, frame: GroundFrame) -> BodyState:
        """Link CoM positions, accelerations and spin momentum rates from ``cvel``/``cacc``."""
        # Rows are x, y, z components over links: each product is one numpy call on (nb,)
        # rows, 3x faster than np.cross/einsum on (nb, 3) (measured: 32 us vs 150 us a step).
        origin = data.subtree_com[self.root]
        cvel = data.cvel[1:].T
        cacc = data.cacc[1:].T
        pos_w = data.xipos[1:]
        rho = pos_w.T - origin[:, None]
        omega, alpha = cvel[:3], cacc[:3]
        # Spatial (com-based) to classical point acceleration, as mj_objectAcceleration does.
        vel = cvel[3:] + _cross(omega, rho)
        acc_w = cacc[3:] + _cross(alpha, rho) + _cross(omega, vel)
        # Spin momentum rate in each link's inertial frame, then back to world.
        rmat = data.ximat[1:].reshape(-1, 3, 3)
        w_b = np.matmul(omega.T[:, None, :], rmat)[:, 0, :].T
        a_b = np.matmul(alpha.T[:, None, :], rmat)[:, 0, :].T
        hdot_b = self._inertia_rows * a_b + _cross(w_b, self._inertia_rows * w_b)
        hdot_w = np.matmul(rmat, hdot_b.T[:, :, None])[:, :, 0]
        rot = frame.rotation
        return BodyState(mass=self.mass, pos=pos_w @ rot, acc=acc_w.T @ rot, hdot=hdot_w @ rot)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (3, k) arrays."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def ground_wrench(state: BodyState, *, rotational: bool = True,
                  external: tuple[tuple[np.ndarray, np.ndarray], ...] = ()) -> tuple[np.ndarray, np.ndarray]:
    """The wrench the ground must supply for the links' motion (Eqs. 2.6, 2.13).

    Args:
        state: Link quantities in the ground frame.
        rotational: Keep the I w' + w x I w terms (Eqs. 2.11-2.12); False gives Eq. 2.9-2.10.
        external: (point (3,), force (3,)) pairs in the ground frame [m, N], e.g. wind on the
            trunk (Eqs. 2.14-2.15), or (point, force, torque (3,) [N m]) with a couple as well.

    Returns:
        (moment about the frame origin (3,) [N m], force (3,) [N]).
    """
    f = state.mass[:, None] * state.acc
    force = f.sum(axis=0)
    # sum_i r_i x f_i from one 3x3 product (np.cross on (nb, 3) costs ~15 us; this ~2 us).
    rf = state.pos.T @ f
    moment = np.array((rf[1, 2] - rf[2, 1], rf[2, 0] - rf[0, 2], rf[0, 1] - rf[1, 0]))
    if rotational:
        moment = moment + state.hdot.sum(axis=0)
    for item in external:
        point, fext = item[0], item[1]
        force = force - fext
        moment = moment - cross3(point, fext)
        if len(item) > 2:  # and a couple
            moment = moment - np.asarray(item[2], dtype=float)
    return moment, force


def cross3(a, b) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross costs ~20 us on this machine; this ~2 us)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def zmp_from_wrench(moment: np.ndarray, force: np.ndarray) -> tuple[float, float]:
    """The point of the plane z = 0 about which ``moment`` has no horizontal part [m].

    Returns (nan, nan) when the normal force is not positive (nothing presses on the ground,
    e.g. in free fall): the ZMP does not exist then.
    """
    fz = float(force[2])
    if not fz > 1e-6:
        return math.nan, math.nan
    return -float(moment[1]) / fz, float(moment[0]) / fz


def zmp(state: BodyState, *, rotational: bool = True, external=()) -> tuple[float, float]:
    """ZMP [m] in the ground frame; ``rotational=False`` is the thesis' simplified Eq. 2.9-2.10."""
    return zmp_from_wrench(*ground_wrench(state, rotational=rotational, external=external))


def center_of_mass(data: mujoco.MjData, frame: GroundFrame, root: int = 1) -> np.ndarray:
    """(3,) whole-robot centre of mass [m] in the ground frame."""
    return data.subtree_com[root] @ frame.rotation


@dataclass(frozen=True)
class Contacts:
    """Foot-ground contacts of one step, in the ground frame.

    Attributes:
        points: (k, 2) contact positions on the plane [m].
        normal: (k,) normal forces [N].
        foot: (k,) index of the foot in the ``feet`` tuple given to :func:`foot_contacts`.
    """

    points: np.ndarray
    normal: np.ndarray
    foot: np.ndarray

    def cop(self, mask: np.ndarray | None = None) -> tuple[float, float] | None:
        """Centre of pressure [m] of all (or the masked) contacts; None without load."""
        n = self.normal if mask is None else self.normal[mask]
        total = float(n.sum())
        if total <= 1e-9:
            return None
        p = self.points if mask is None else self.points[mask]
        c = n @ p / total
        return float(c[0]), float(c[1])

    def foot_force(self, index: int) -> float:
        """Total normal force [N] on one foot."""
        return float(self.normal[self.foot == index].sum())


def foot_contacts(model: mujoco.MjModel, data: mujoco.MjData, frame: GroundFrame,
                  floor: int, feet: tuple[int, ...]) -> Contacts:
    """Contacts between the floor geom and the foot geoms, with MuJoCo's normal forces.

    Reads the contact array at once instead of looping over ``data.contact[i]`` (measured hot
    path). The normal force of a pyramidal-cone contact is the sum of its pyramid edge forces,
    as ``mj_contactForce`` decodes it.
    """
    ncon = data.ncon
    if ncon == 0:
        empty = np.zeros((0, 2))
        return Contacts(points=empty, normal=np.zeros(0), foot=np.zeros(0, dtype=int))
    con = data.contact
    geom = con.geom
    other = np.where(geom[:, 0] == floor, geom[:, 1], geom[:, 0])
    on_floor = (geom[:, 0] == floor) | (geom[:, 1] == floor)
    foot = np.full(ncon, -1)
    for k, g in enumerate(feet):
        foot[other == g] = k
    keep = on_floor & (foot >= 0) & (con.efc_address >= 0)
    adr = con.efc_address[keep]
    dim = con.dim[keep]
    if model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL:
        if dim.size and (dim == dim[0]).all():  # the usual case: one gather for all contacts
            rows = max(1, 2 * (int(dim[0]) - 1))
            normal = data.efc_force[adr[:, None] + np.arange(rows)].sum(axis=1)
        else:
            normal = np.array([data.efc_force[a:a + max(1, 2 * (n - 1))].sum() for a, n in zip(adr, dim)])
    else:
        normal = data.efc_force[adr]
    pts = con.pos[keep] @ frame.rotation
    return Contacts(points=pts[:, :2].copy(), normal=np.asarray(normal, dtype=float), foot=foot[keep])
