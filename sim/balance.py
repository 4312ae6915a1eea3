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

The rotation counts only while it lifts the sole (its centre accelerates away from the ground),
and only while all the foot-ground contacts lie on a line (the support polygon
has collapsed to an edge or a corner): contacts spanning an area hold the robot, whether one sole
lies flat or two feet touch on two edges (a trailing heel coming up in double support is no
fall), and the small rocking MuJoCo's soft contacts give a flat foot would otherwise jitter the
FZMP by millimetres.

Computed here to first order at the onset of rotation (the support foot's angular velocity is
small then; the velocity-product terms of the rigid rotation are dropped): with the pivot c at the
support foot's CoP, the whole robot's inertia I_c about c, the foot's horizontal angular
acceleration alpha, and the ground wrench (N_c, F) of the actual motion,

    N_flat = N_c - I_c alpha,   FZMP = c + (-N_flat_y, N_flat_x) / F_z.

The FZMP flag fires when the FZMP is outside the polygon of the soles that should be flat
(``sim.stance``: the full sole rectangles where the feet are, not just their touching corners) by
more than ``tolerance``, or when no foot that should be flat carries load. The imbalance distance
is how far outside it is, and the correction of section 4.4 is the shortest vector from the FZMP
to that polygon.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass

import mujoco
import numpy as np

from sim import support
from sim.zmp import Contacts, GroundFrame, MultibodyZmp, cross3, foot_contacts, ground_wrench

NAN2 = (math.nan, math.nan)
ALPHA_WINDOW = 5  # [steps] the support foot's angular acceleration is averaged over this many
EDGE_STEPS = 5
"""[steps] consecutive steps on an edge before the robot counts as rotating about it (5 ms at the
1 ms step: the shortest edge event, ``sim.runner.EDGE_EVENT_S``)."""


@dataclass(frozen=True)
class BalanceConfig:
    """Settings of the FZMP flag and of the edge measure (README, "The fictitious ZMP").

    Attributes:
        tolerance: Distance [m] the FZMP must be outside the flat-sole polygon to count. It keeps
            contact-solver noise of a flat, still foot (measured well under 1 mm) from counting.
        load_share: A contact bears load when it carries at least this share of the total normal
            force. The support that holds the robot (is it on an area or on an edge?) is that of
            the bearing contacts: counted whatever they carried, a nearly unloaded corner turned
            an edge into an area and hid 0.35 s of the 0.65 s walk.xml stands on an edge.
        foot_load: A foot carries load above this fraction of the robot's weight (2%: 1.25 N for
            QRIO); below it a foot that should be flat counts as not holding the robot.
        roll_stop_s: A steady roll counts as the angular acceleration that would stop it within
            this time [s]: the FZMP of a foot rolling on an edge at angular velocity w, lifting
            its sole, moves out as if it accelerated by w / roll_stop_s, so a roll onto the toes is
            flagged while it lasts, not only while it speeds up.
        line_tol: The bearing contacts are an edge (the robot can rotate about them) when all lie
            within this distance [m] of one line. Exactly on a line (0) missed HOAP-2 standing on
            both heels' rear edges, its four bearing contacts within 0.64 mm of one line: 0.32 s
            of exp4-strong's regular run counted as an area.
    """

    tolerance: float = 0.002
    load_share: float = 0.01
    foot_load: float = 0.02
    roll_stop_s: float = 0.1
    line_tol: float = 0.001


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
        edge: Whether the robot is on an edge: every bearing contact (``load_share``) lies within
            ``line_tol`` of one line (or there is one), so the whole robot can rotate about it.
        sole_tilt: Tilt of the left and right sole from the ground plane [deg].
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
    edge: bool = False
    sole_tilt: tuple[float, float] = (0.0, 0.0)


class BalanceMeter:
    """Per-step balance measures for one model and ground frame.

    Args:
        model: The robot model (needs geoms ``floor``, ``left_sole``, ``right_sole``).
        frame: The ground plane's frame.
        config: FZMP flag settings.

    HOT PATH: the runner calls :meth:`measure_fields` every 1 ms step. On the target machine
    every small numpy call costs ~1-2 us and every MjData field access ~0.2-0.6 us, so the step
    is a handful of numpy calls (the link sums come from MuJoCo's own Newton-Euler, see
    :meth:`sim.zmp.MultibodyZmp.wrench_sums`) and plain float arithmetic on ``.tolist()``
    results; the per-link numpy path (:meth:`sim.zmp.MultibodyZmp.body_state`) is the reference
    the tests compare it with.
    """

    FEET = ("left", "right")

    def __init__(self, model: mujoco.MjModel, frame: GroundFrame, config: BalanceConfig | None = None) -> None:
        self.model = model
        self.frame = frame
        self.config = config or BalanceConfig()
        self.zmp_model = MultibodyZmp(model)
        self.foot_load_n = self.config.foot_load * self.zmp_model.total_mass * 9.81  # [N]
        self.floor = model.geom("floor").id
        self.sole_geoms = tuple(model.geom(f"{f}_sole").id for f in self.FEET)
        self.foot_bodies = tuple(int(model.geom_bodyid[g]) for g in self.sole_geoms)
        half = model.geom_size[self.sole_geoms[0]]
        self.sole_half = (float(half[0]), float(half[1]))
        # Per-model constants of the hot path.
        rot = frame.rotation
        self._level = bool(np.array_equal(rot, np.eye(3)))  # flat ground: no rotations at all
        self._rot = rot.tolist()  # rows: world axis k in ground coordinates is _rot[k]
        self._ground_normal = rot[:, 2].tolist()  # the ground's normal, world frame
        # efc rows of a contact by its dimension: a pyramidal cone has 2 (dim - 1) edges (one
        # row for a frictionless contact), an elliptic one has the normal force in its first row.
        pyramidal = model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
        self._efc_rows = [max(1, 2 * (dim - 1)) if pyramidal else 1 for dim in range(7)]
        # Without explicit <pair>s a floor-sole contact's dimension is fixed by the geoms: the
        # higher-priority geom's condim, or the larger of the two (MuJoCo's documented rule), so
        # its rows are known and con.dim need not be read each step (~1 us).
        self._foot_rows = None
        if model.npair == 0:
            dims = []
            for g in self.sole_geoms:
                p_floor, p_sole = model.geom_priority[self.floor], model.geom_priority[g]
                c_floor, c_sole = int(model.geom_condim[self.floor]), int(model.geom_condim[g])
                dims.append(max(c_floor, c_sole) if p_floor == p_sole else
                            c_floor if p_floor > p_sole else c_sole)
            self._foot_rows = tuple(self._efc_rows[d] for d in dims)
        self._rect_is_hull = min(self.sole_half) > 1e-6  # a sole's 4 corners are their own hull
        # Foot index of each geom pair (-1: not a floor-sole contact), as nested lists.
        pair_foot = [[-1] * model.ngeom for _ in range(model.ngeom)]
        for k, g in enumerate(self.sole_geoms):
            pair_foot[self.floor][g] = pair_foot[g][self.floor] = k
        self._pair_foot = pair_foot
        self._data = None

    def _bind(self, data: mujoco.MjData) -> None:
        """Cache flat views of ``data``'s fixed-size arrays (see MultibodyZmp._bind)."""
        self._data = data
        # Both soles' rows in one view (geom ids lo, hi: the slice lo:hi+1:hi-lo), so one
        # .tolist() reads both poses.
        lo, hi = sorted(self.sole_geoms)
        rows = slice(lo, hi + 1, hi - lo)
        self._soles_xpos = data.geom_xpos[rows]
        self._soles_xmat = data.geom_xmat[rows]
        self._sole_row = (0, 1) if self.sole_geoms[0] == lo else (1, 0)
        self._feet_cvel = [data.cvel[b] for b in self.foot_bodies]
        self._omega = deque(maxlen=ALPHA_WINDOW + 1)  # (time, (w_left, w_right)) of recent steps
        self._edge_run = 0  # consecutive steps on an edge

    def _remember_omega(self, data: mujoco.MjData) -> None:
        """Keep the feet's angular velocities of the last ALPHA_WINDOW steps (once per step)."""
        t = data.time
        if not self._omega or self._omega[-1][0] != t:
            self._omega.append((t, (self._feet_cvel[0][:3].tolist(), self._feet_cvel[1][:3].tolist())))

    def _foot_alpha(self, data: mujoco.MjData, foot: int) -> np.ndarray:
        """The foot's angular acceleration (world frame) averaged over the last ALPHA_WINDOW steps.

        A contact impulse kicks one step's ``cacc`` of a light foot rocking on an edge by tens of
        rad/s^2; averaged over 5 ms it is the rotation the robot is really making (single 1-2 ms
        FZMP spikes metres away were most of the walk_tuned.xml count under a strong wind)."""
        if len(self._omega) < 2:
            return data.cacc[self.foot_bodies[foot], :3].copy()
        (t0, w0), (t1, w1) = self._omega[0], self._omega[-1]
        return (np.array(w1[foot]) - np.array(w0[foot])) / (t1 - t0)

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
            external: External wrenches on the robot, ground frame: (point, force) [m, N], or
                (point, force, torque) with a couple [N m] besides the force at the point.
        """
        return BalanceRecord(*self.measure_fields(data, flat_feet, external))

    def measure_fields(self, data: mujoco.MjData, flat_feet: tuple[bool, bool] | None = None,
                       external: tuple[tuple[np.ndarray, np.ndarray], ...] = ()) -> tuple:
        """:meth:`measure` without building the record: its fields as a tuple, in order.

        For the runner's loop (building the frozen dataclass costs ~1.5 us a step).
        """
        if data is not self._data:
            self._bind(data)
        self._remember_omega(data)
        if not self.zmp_model.single_tree:
            return self._measure_per_link(data, flat_feet, external)
        force, moment, simple, com = self.zmp_model.wrench_sums(data)
        if not self._level:
            force, moment, simple, com = (self._to_ground(v) for v in (force, moment, simple, com))
        return self._finish(data, force, moment, simple, com, flat_feet, external)

    def _measure_per_link(self, data, flat_feet, external) -> tuple:
        """:meth:`measure_fields` from the per-link numpy path (models with several trees)."""
        state = self.zmp_model.body_state(data, self.frame)
        moment, force = ground_wrench(state)
        simple, _ = ground_wrench(state, rotational=False)
        com = (state.mass @ state.pos) / self.zmp_model.total_mass
        return self._finish(data, force.tolist(), moment.tolist(), simple.tolist(), com.tolist(),
                            flat_feet, external)

    def _to_ground(self, v: list[float]) -> list[float]:
        """A world vector in ground coordinates (R^T v, as ``v @ rotation``), in floats."""
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = self._rot
        x, y, z = v
        return [x * a0 + y * b0 + z * c0, x * a1 + y * b1 + z * c1, x * a2 + y * b2 + z * c2]

    def _finish(self, data, force, moment, simple, com, flat_feet, external) -> tuple:
        """Everything after the link sums (ground frame, float lists): ZMPs, contacts, polygons,
        FZMP. Returns the fields of :class:`BalanceRecord` in order."""
        f0, f1, f2 = force
        m0, m1, m2 = moment
        for item in external:  # Eqs. 2.14-2.15: the ground need not supply these
            point, fext = item[0], item[1]
            px, py, pz = float(point[0]), float(point[1]), float(point[2])
            e0, e1, e2 = float(fext[0]), float(fext[1]), float(fext[2])
            f0, f1, f2 = f0 - e0, f1 - e1, f2 - e2
            m0, m1, m2 = m0 - (py * e2 - pz * e1), m1 - (pz * e0 - px * e2), m2 - (px * e1 - py * e0)
            if len(item) > 2:  # and a couple
                m0, m1, m2 = m0 - float(item[2][0]), m1 - float(item[2][1]), m2 - float(item[2][2])
        zmp = (-m1 / f2, m0 / f2) if f2 > 1e-6 else NAN2  # zmp_from_wrench, inline
        fz = force[2]
        zmp_simple = (-simple[1] / fz, simple[0] / fz) if fz > 1e-6 else NAN2
        com = (com[0], com[1], com[2])

        by_foot, forces, cop, bearing = self._contact_pass(data)
        polygon = support.convex_hull_of(by_foot[0] + by_foot[1])  # order-free: the hull sorts
        margin = support.margin(zmp, polygon)[0] if zmp[0] == zmp[0] else -math.inf
        if flat_feet is None:
            flat_feet = (forces[0] > 0.0, forces[1] > 0.0)
        mats = self._soles_xmat.tolist()  # both soles' orientations, read once a step
        flat_polygon = self._flat_polygon(flat_feet, mats)
        # what holds the robot: the hull of the bearing contacts (an area, an edge, a corner)
        edge = bool(bearing) and support.on_line(bearing, self.config.line_tol)
        self._edge_run = self._edge_run + 1 if edge else 0
        # the robot rotates about an edge once it has stood on it for EDGE_STEPS steps: at a heel
        # strike the bearing contacts are on a line for 1-4 ms while the impact rocks the foot
        tipping = self._edge_run >= EDGE_STEPS
        # The anchor: the more loaded of the feet that should be flat and carry load.
        loaded_l = flat_feet[0] and forces[0] > self.foot_load_n
        loaded_r = flat_feet[1] and forces[1] > self.foot_load_n
        loaded = loaded_l or loaded_r
        if loaded:
            anchor = 0 if loaded_l and (not loaded_r or forces[0] >= forces[1]) else 1
            if not tipping:
                # The bearing contacts span an area (or have been on a line for less than
                # EDGE_STEPS), so the robot is not rotating about an edge (in double support the
                # two feet hold it even while one heel comes up): what
                # cacc shows of the anchor's rotation is contact-solver rocking (measured up to
                # 7 mm of FZMP jitter) or one foot rolling. Holding it flat takes nothing out.
                fzmp = zmp
            else:
                fzmp = self._held_flat_point(data, (m0, m1, m2), (f0, f1, f2), com, anchor)
        else:
            fzmp = zmp if zmp[0] == zmp[0] else (com[0], com[1])
        fzmp_margin, nearest = support.margin(fzmp, flat_polygon)
        flag = (not loaded) or fzmp_margin < -self.config.tolerance
        if nearest is not None and fzmp_margin < 0:
            correction = (nearest[0] - fzmp[0], nearest[1] - fzmp[1])
        else:
            correction = (0.0, 0.0)
        return (zmp, zmp_simple, com, cop, polygon, margin, flat_polygon, fzmp, fzmp_margin,
                flag, correction, forces, edge, self._sole_tilts(mats))

    def _sole_tilts(self, mats: list[list[float]]) -> tuple[float, float]:
        """Each sole's tilt from the ground plane [deg] (the angle of its normal to the ground's),
        from ``mats``: the soles' ``geom_xmat`` rows as lists."""
        n0, n1, n2 = self._ground_normal
        out = []
        for k in (0, 1):
            m = mats[self._sole_row[k]]  # row-major 3x3: the sole's normal is column 2
            c = m[2] * n0 + m[5] * n1 + m[8] * n2
            out.append(math.degrees(math.acos(max(-1.0, min(1.0, c)))))
        return (out[0], out[1])

    def _contact_pass(self, data: mujoco.MjData) -> tuple[tuple, tuple, tuple]:
        """The floor-sole contacts, read as :func:`sim.zmp.foot_contacts` reads them (the normal
        force of a pyramidal contact is the sum of its pyramid edge forces), in one pass over
        plain lists: a numpy call per field and per sum would cost more than the whole loop.

        Returns:
            (by_foot, foot forces, cop, bearing): each foot's contact points (x, y) on the
            ground plane [m], the total normal force on each foot [N], the centre of pressure
            (nan without load), and the points of the contacts that bear load (``load_share``).
        """
        by_foot = ([], [])
        loads: list[tuple[float, float, float]] = []  # (x, y, normal force) of every contact
        force = [0.0, 0.0]
        total = sx = sy = 0.0
        con = data.contact  # every field access builds an array: read each once
        if len(con):
            pos = con.pos if self._level else con.pos @ self.frame.rotation
            efc = data.efc_force.tolist()
            pair_foot = self._pair_foot
            foot_rows = self._foot_rows
            if foot_rows is None:
                rows = [self._efc_rows[dim] for dim in con.dim.tolist()]
            else:  # -1: the contact's rows are its foot's, see __init__
                rows = itertools.repeat(-1)
            for (g1, g2), adr, (x, y, _), r in zip(con.geom.tolist(), con.efc_address.tolist(),
                                                   pos.tolist(), rows):
                k = pair_foot[g1][g2]
                if k < 0 or adr < 0:
                    continue
                n = sum(efc[adr:adr + (foot_rows[k] if r < 0 else r)])
                by_foot[k].append((x, y))
                loads.append((x, y, n))
                force[k] += n
                total += n
                sx += n * x
                sy += n * y
            # A nan or inf coordinate makes sx + sy non-finite; then look for it, as
            # support.convex_hull would.
            if not math.isfinite(sx + sy):
                if not math.isfinite(sum([x + y for x, y in by_foot[0] + by_foot[1]])):
                    raise ValueError("points must be finite (got nan or inf)")
        cop = (sx / total, sy / total) if total > 1e-9 else NAN2
        least = self.config.load_share * total
        bearing = [(x, y) for x, y, n in loads if n >= least] if total > 1e-9 else []
        return by_foot, (force[0], force[1]), cop, bearing

    def _flat_polygon(self, flat_feet: tuple[bool, bool],
                      mats: list[list[float]] | None = None) -> tuple[tuple[float, float], ...]:
        """Hull of the full sole rectangles of the feet that should be flat, as
        :meth:`sole_rectangle` gives them (from cached views: that method costs ~3 us a foot);
        ``mats``: the soles' orientations if the step has read them already."""
        if not (flat_feet[0] or flat_feet[1]):
            return ()
        centres = self._soles_xpos.tolist()
        if mats is None:
            mats = self._soles_xmat.tolist()
        corners = []
        for k in (0, 1):
            if flat_feet[k]:
                centre = centres[self._sole_row[k]]
                m = mats[self._sole_row[k]]  # row-major 3x3: the sole's length axis is column 0
                axis = [m[0], m[3], m[6]]
                if not math.isfinite(sum(centre) + sum(axis)):  # as support.convex_hull refuses
                    raise ValueError("points must be finite (got nan or inf)")
                if not self._level:
                    centre, axis = self._to_ground(centre), self._to_ground(axis)
                yaw = math.atan2(axis[1], axis[0])
                corners.extend(support.rectangle((centre[0], centre[1]), yaw, *self.sole_half))
        if len(corners) == 4 and self._rect_is_hull:
            # One sole: its corners, CCW, are the hull once started at the lowest (x, y) one
            # (what convex_hull returns; ~0.5 us instead of ~2.5 us).
            k = corners.index(min(corners))
            return tuple(corners[k:] + corners[:k])
        return support.convex_hull_of(corners)

    def _held_flat_point(self, data, moment, force, com, anchor: int) -> tuple[float, float]:
        """The FZMP: zero-moment point with the anchor foot's rotation taken out (first order),
        for an anchor foot whose contacts lie on a line (an edge or a corner). Rare: the foot
        is tipping, so this reads the contacts again with the per-field numpy reader."""
        con = self.contacts(data)
        pivot = con.cop(con.foot == anchor)  # the anchor foot's centre of pressure
        c = np.array((pivot[0], pivot[1], 0.0))
        rot = self.frame.rotation
        centre = data.geom_xpos[self.sole_geoms[anchor]] @ rot
        return held_flat_point(c, self._foot_alpha(data, anchor), data.cvel[self.foot_bodies[anchor], :3],
                               centre, np.array(moment), np.array(force), rot, self.config.roll_stop_s,
                               lambda: (data.xipos[1:], self._spin_inertia(data)), self.zmp_model.mass)

    def _spin_inertia(self, data: mujoco.MjData) -> np.ndarray:
        """(3, 3) sum of the links' own inertia tensors, in the ground frame [kg m^2]."""
        return spin_inertia(data.ximat[1:], self.zmp_model.inertia, self.frame.rotation)


def spin_inertia(ximat: np.ndarray, inertia: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """(3, 3) sum of the links' own inertia tensors in the ground frame [kg m^2], from their
    orientations ``ximat`` (nb, 9) and principal inertias ``inertia`` (nb, 3)."""
    rmat = ximat.reshape(-1, 3, 3)
    world = (rmat * inertia[:, None, :]) @ rmat.transpose(0, 2, 1)
    return rot.T @ world.sum(axis=0) @ rot


def held_flat_point(c, alpha, omega, centre, moment, force, rot, roll_stop_s, links, mass
                    ) -> tuple[float, float]:
    """The FZMP of a tipping anchor foot (module docstring), ground frame.

    Args:
        c: (3,) the pivot: the anchor foot's CoP on the plane [m].
        alpha, omega: (3,) world-frame angular acceleration [rad/s^2] and velocity [rad/s] of the
            anchor foot.
        centre: (3,) its sole's centre, ground frame [m].
        moment, force: (3,) the ground's wrench of the actual motion (about the origin) [N m, N].
        rot: The ground frame's rotation.
        roll_stop_s: ``BalanceConfig.roll_stop_s`` [s].
        links: ``links()`` -> the links' CoMs (nb, 3) world [m] and their spin inertia (3, 3)
            ground [kg m^2]; called only if the foot lifts its sole (it may cost a kinematics pass).
        mass: (nb,) the links' masses [kg].
    """
    alpha = np.asarray(alpha) @ rot
    alpha = np.array((alpha[0], alpha[1], 0.0))
    omega = np.asarray(omega) @ rot
    omega = np.array((omega[0], omega[1], 0.0))
    # Only a rotation that lifts the sole off the ground is a tip: the sole's centre must
    # accelerate away from the plane. A foot rocking back down onto its sole (or braking a
    # rock) rotates the other way, and holding it flat would put the FZMP on the sole's own
    # side, hundreds of millimetres off (measured on walk.xml before this check).
    # A steady roll that lifts the sole is a tip as well (its acceleration may be nil): it
    # counts as the acceleration that would stop it within roll_stop_s.
    if float(cross3(omega, centre - c)[2]) > 0.0:
        alpha = alpha + omega / roll_stop_s
    if float(cross3(alpha, centre - c)[2]) <= 0.0:
        return (-float(moment[1]) / float(force[2]), float(moment[0]) / float(force[2]))
    xipos, spin = links()
    rho = xipos @ rot - c
    # Whole-robot inertia about the pivot: sum of m (|rho|^2 E - rho rho^T) + link spin inertias.
    mrr = (rho.T * mass) @ rho
    inertia = np.trace(mrr) * np.eye(3) - mrr + spin
    n_c = moment - cross3(c, force)
    n_flat = n_c - inertia @ alpha
    # First order: the normal force of the actual motion. (Dividing by the held-flat normal
    # force instead sent the FZMP kilometres away whenever a jolt made it near zero.)
    fz = float(force[2])
    if not fz > 1e-6:
        return (float(c[0]), float(c[1]))
    return (float(c[0] - n_flat[1] / fz), float(c[1] + n_flat[0] / fz))
