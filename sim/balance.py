"""Balance measures of one control step, and our definition of the fictitious ZMP (FZMP).

Why a definition is needed: with every term of Eq. 2.13 kept, the computed ZMP equals the centre
of pressure of MuJoCo's contact forces, which can never leave the hull of the contact points.
When the robot tips, the contacts shrink to the edge it rotates about and the ZMP sits on that
edge. So the thesis' "ZMP outside the support polygon" never happens by itself in an exact
simulator, and the imbalance has to be measured as Vukobratovic defines the FZMP:

    The FZMP is the point of the ground where the horizontal moment of gravity, inertial and
    external forces would vanish if the support foot were held flat, i.e. for the robot's actual
    joint motion with the rotation of the support foot taken out.

While the support foot is flat and still, taking out its rotation changes nothing: the FZMP is
the ZMP (= CoP) and lies inside the soles. When the foot starts to rotate about an edge with
angular acceleration ``alpha``, the robot's whole-body moment of inertia about that edge times
``alpha`` is the moment the ground could not supply; holding the foot flat would need the
reaction that far beyond the edge, so the FZMP leaves the soles by a distance proportional to the
unbalanced moment (Fig. 2.5b), from the first step of the rotation.

The rotation counts only while the support foot's contacts lie on a line (an edge or a corner):
a sole touching over an area cannot be rotating about an edge, and the small rocking MuJoCo's soft
contacts give a flat foot would otherwise jitter the FZMP by millimetres.

Computed here to first order at the onset of rotation (the support foot's angular velocity is
small then; the velocity-product terms of the rigid rotation are dropped): with the pivot c at the
support foot's CoP, the whole robot's inertia I_c about c, the foot's horizontal angular
acceleration alpha, and the ground wrench (N_c, F) of the actual motion,

    N_flat = N_c - I_c alpha,   F_flat = F - alpha x M (com - c),
    FZMP   = c + (-N_flat_y, N_flat_x) / F_flat_z.

The FZMP flag fires when the FZMP is outside the polygon of the soles that should be flat
(``sim.stance``: the full sole rectangles where the feet are, not just their touching corners) by
more than ``tolerance``, or when no foot that should be flat carries load. The imbalance distance
is how far outside it is, and the correction of section 4.4 is the shortest vector from the FZMP
to that polygon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from sim import support
from sim.zmp import BodyState, Contacts, GroundFrame, MultibodyZmp, cross3, foot_contacts, ground_wrench, zmp_from_wrench

NAN2 = (math.nan, math.nan)


@dataclass(frozen=True)
class BalanceConfig:
    """Settings of the FZMP flag.

    Attributes:
        tolerance: Distance [m] the FZMP must be outside the flat-sole polygon to count. It keeps
            contact-solver noise of a flat, still foot (measured well under 1 mm) from counting.
    """

    tolerance: float = 0.002


@dataclass(frozen=True)
class BalanceRecord:
    """Everything the balance measures give for one step, in the ground frame [m, N].

    Attributes:
        zmp: ZMP with all terms of Eqs. 2.11-2.15 (x, y).
        zmp_simple: The thesis' simplified ZMP, Eq. 2.9-2.10 (no link inertia, no external force).
        com: Centre of mass (x, y, z).
        cop: Centre of pressure of the foot contact forces (nan without contact).
        polygon: Support polygon: convex hull of the foot-ground contact points.
        margin: Signed distance of the ZMP to ``polygon`` (positive inside).
        flat_polygon: Hull of the soles that should be flat.
        fzmp: The FZMP point (see the module docstring).
        fzmp_margin: Signed distance of the FZMP to ``flat_polygon``.
        flag: Whether this step is a fictitious-ZMP step.
        correction: Shortest vector from the FZMP to ``flat_polygon`` (0 when inside).
        foot_force: Normal force on the left and right foot.
    """

    zmp: tuple[float, float]
    zmp_simple: tuple[float, float]
    com: tuple[float, float, float]
    cop: tuple[float, float]
    polygon: tuple[tuple[float, float], ...]
    margin: float
    flat_polygon: tuple[tuple[float, float], ...]
    fzmp: tuple[float, float]
    fzmp_margin: float
    flag: bool
    correction: tuple[float, float]
    foot_force: tuple[float, float]


class BalanceMeter:
    """Per-step balance measures for one model and ground frame.

    Args:
        model: The robot model (needs geoms ``floor``, ``left_sole``, ``right_sole``).
        frame: The ground plane's frame.
        config: FZMP flag settings.
    """

    FEET = ("left", "right")

    def __init__(self, model: mujoco.MjModel, frame: GroundFrame, config: BalanceConfig | None = None) -> None:
        self.model = model
        self.frame = frame
        self.config = config or BalanceConfig()
        self.zmp_model = MultibodyZmp(model)
        self.floor = model.geom("floor").id
        self.sole_geoms = tuple(model.geom(f"{f}_sole").id for f in self.FEET)
        self.foot_bodies = tuple(int(model.geom_bodyid[g]) for g in self.sole_geoms)
        half = model.geom_size[self.sole_geoms[0]]
        self.sole_half = (float(half[0]), float(half[1]))

    def contacts(self, data: mujoco.MjData) -> Contacts:
        """The foot-ground contacts of the current step."""
        return foot_contacts(self.model, data, self.frame, self.floor, self.sole_geoms)

    def sole_rectangle(self, data: mujoco.MjData, foot: int) -> tuple[tuple[float, float], ...]:
        """The sole's full rectangle on the ground plane, where the foot is now."""
        g = self.sole_geoms[foot]
        centre = data.geom_xpos[g] @ self.frame.rotation
        axis = data.geom_xmat[g].reshape(3, 3)[:, 0] @ self.frame.rotation
        yaw = math.atan2(axis[1], axis[0])
        return support.rectangle((float(centre[0]), float(centre[1])), yaw, *self.sole_half)

    def measure(self, data: mujoco.MjData, flat_feet: tuple[bool, bool] | None = None,
                external: tuple[tuple[np.ndarray, np.ndarray], ...] = ()) -> BalanceRecord:
        """Balance measures of the step whose state ``data`` holds.

        Args:
            data: State after ``mj_step`` and ``mj_rnePostConstraint``.
            flat_feet: Which feet should be flat (``sim.stance``); None: the feet in contact.
            external: (point, force) pairs in the ground frame [m, N] applied to the robot.
        """
        state = self.zmp_model.body_state(data, self.frame)
        moment, force = ground_wrench(state, external=external)
        zmp = zmp_from_wrench(moment, force)
        zmp_simple = zmp_from_wrench(*ground_wrench(state, rotational=False))
        com = (state.mass @ state.pos) / self.zmp_model.total_mass
        con = self.contacts(data)
        cop = con.cop() or NAN2
        polygon = support.convex_hull(con.points)
        margin = support.signed_distance(zmp, polygon) if zmp[0] == zmp[0] else -math.inf
        forces = (con.foot_force(0), con.foot_force(1))
        if flat_feet is None:
            flat_feet = (forces[0] > 0.0, forces[1] > 0.0)
        corners = []
        for k in (0, 1):
            if flat_feet[k]:
                corners.extend(self.sole_rectangle(data, k))
        flat_polygon = support.convex_hull(corners)
        loaded = [k for k in (0, 1) if flat_feet[k] and forces[k] > 1e-6]
        if loaded:
            anchor = max(loaded, key=lambda k: forces[k])
            fzmp = self._held_flat_point(data, state, moment, force, com, con, anchor)
        else:
            fzmp = zmp if zmp[0] == zmp[0] else (float(com[0]), float(com[1]))
        fzmp_margin, nearest = support.margin(fzmp, flat_polygon)
        flag = (not loaded) or fzmp_margin < -self.config.tolerance
        if nearest is not None and fzmp_margin < 0:
            correction = (nearest[0] - fzmp[0], nearest[1] - fzmp[1])
        else:
            correction = (0.0, 0.0)
        return BalanceRecord(
            zmp=zmp, zmp_simple=zmp_simple, com=(float(com[0]), float(com[1]), float(com[2])),
            cop=cop, polygon=polygon, margin=margin, flat_polygon=flat_polygon, fzmp=fzmp,
            fzmp_margin=fzmp_margin, flag=bool(flag), correction=correction, foot_force=forces,
        )

    def _held_flat_point(self, data, state: BodyState, moment, force, com, con: Contacts, anchor: int):
        """The FZMP: zero-moment point with the anchor foot's rotation taken out (first order)."""
        mask = con.foot == anchor
        pivot2 = con.cop(mask)
        c = np.array((pivot2[0], pivot2[1], 0.0))
        if len(support.convex_hull(con.points[mask])) > 2:
            # The sole touches over an area, so it is not rotating about an edge: what cacc shows
            # of its rotation is contact-solver rocking (measured up to 7 mm of FZMP jitter).
            return zmp_from_wrench(moment, force)
        alpha = data.cacc[self.foot_bodies[anchor], :3] @ self.frame.rotation
        alpha = np.array((alpha[0], alpha[1], 0.0))
        rho = state.pos - c
        mass = state.mass
        # Whole-robot inertia about the pivot: sum of m (|rho|^2 E - rho rho^T) + link spin inertias.
        mrr = (rho.T * mass) @ rho
        inertia = np.trace(mrr) * np.eye(3) - mrr + self._spin_inertia(data)
        total = self.zmp_model.total_mass
        n_c = moment - cross3(c, force)
        n_flat = n_c - inertia @ alpha
        f_flat = force - cross3(alpha, total * (com - c))
        fz = float(f_flat[2])
        if not fz > 1e-6:
            return (float(c[0]), float(c[1]))
        return (float(c[0] - n_flat[1] / fz), float(c[1] + n_flat[0] / fz))

    def _spin_inertia(self, data: mujoco.MjData) -> np.ndarray:
        """(3, 3) sum of the links' own inertia tensors, in the ground frame [kg m^2]."""
        rmat = data.ximat[1:].reshape(-1, 3, 3)
        world = (rmat * self.zmp_model.inertia[:, None, :]) @ rmat.transpose(0, 2, 1)
        rot = self.frame.rotation
        return rot.T @ world.sum(axis=0) @ rot
