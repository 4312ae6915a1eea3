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

Computed to first order at the onset of rotation (``sim.fzmp.held_flat_point``).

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
from collections.abc import Iterable
from dataclasses import dataclass
from typing import cast

import mujoco
import numpy as np

from sim.engine.supports import EDGE_STEPS, SupportStage
from sim.fzmp import held_flat_point, spin_inertia
from sim.record import MAX_POINTS, Row, Trace
from sim.zmp import Contacts, GroundFrame, MultibodyZmp, foot_contacts, ground_wrench

NAN2 = (math.nan, math.nan)
ALPHA_WINDOW = 5  # [steps] the support foot's angular acceleration is averaged over this many
__all__ = ["ALPHA_WINDOW", "EDGE_STEPS", "BalanceConfig", "BalanceMeter", "held_flat_point", "spin_inertia"]

_Sums = tuple[list[float], list[float], list[float], list[float]]
"""The link sums of Eq. 2.13 (force, moment, simplified, CoM) as float lists."""

# The per-step contact buffer's valid-slot rows, by contact count.
_VALID = tuple(tuple(s < k for s in range(MAX_POINTS)) for k in range(MAX_POINTS + 1))


@dataclass(frozen=True)
class BalanceConfig:
    """Settings of the FZMP flag and of the edge measure (docs/concepts/yardstick.md, "The rules").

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


class BalanceMeter:
    """The per-step engine's balance measures: one live state a call, into a row of a Trace.

    Args:
        model: The robot model (needs geoms ``floor``, ``left_sole``, ``right_sole``).
        frame: The ground plane's frame.
        config: FZMP flag settings.

    It reads the live ``MjData`` (the link sums from MuJoCo's own Newton-Euler,
    :meth:`sim.zmp.MultibodyZmp.wrench_sums`; the contacts from ``data.contact``) into the
    Trace's ZMP, CoM, CoP and foot forces, and leaves the polygons, the edge and the FZMP to the
    compiled stage both engines share (``sim.engine.supports``).

    HOT PATH: the runner calls :meth:`measure_into` every 1 ms step. Every small numpy call costs
    ~1-2 us and every MjData field access ~0.2-0.6 us, so this is a handful of numpy calls and
    plain float arithmetic on ``.tolist()`` results; the per-link numpy path
    (:meth:`sim.zmp.MultibodyZmp.body_state`) is the reference the tests compare it with.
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
        rot = frame.rotation
        self._level = bool(np.array_equal(rot, np.eye(3)))  # flat ground: no rotations at all
        self._rot = rot.tolist()  # rows: world axis k in ground coordinates is _rot[k]
        self._ground_normal = rot[:, 2].tolist()  # the ground's normal, world frame
        self._efc_rows, self._foot_rows = _efc_rows(model, self.floor, self.sole_geoms)
        # Foot index of each geom pair (-1: not a floor-sole contact), as nested lists.
        pair_foot = [[-1] * model.ngeom for _ in range(model.ngeom)]
        for k, g in enumerate(self.sole_geoms):
            pair_foot[self.floor][g] = pair_foot[g][self.floor] = k
        self._pair_foot = pair_foot
        self._stage = SupportStage(self.config, self.foot_load_n, self.sole_half)
        # one row of the stage's inputs: contacts, sole poses, the tipping anchor
        self._pts, self._valid = np.zeros((1, MAX_POINTS, 2)), np.zeros((1, MAX_POINTS), dtype=bool)
        self._pts_flat, self._bearing = self._pts.reshape(-1), np.zeros((1, MAX_POINTS), dtype=bool)
        self._centre, self._yaw = np.zeros((1, 2, 2)), np.zeros((1, 2))
        self._anchor = np.zeros(1, dtype=np.int64)
        self._data = None
        self._trace: Trace | None = None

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
        # (time, (w_left, w_right)) of recent steps
        self._omega: deque[tuple[float, tuple[list[float], list[float]]]] = deque(maxlen=ALPHA_WINDOW + 1)
        self._stage.edge_run = 0  # consecutive steps on an edge

    def _bind_trace(self, trace: Trace) -> None:
        self._trace = trace
        self._stage.bind(trace)
        c = trace.columns
        self._out = (c["zmp"], c["zmp_simple"], c["com"], c["cop"], c["foot_force"], c["sole_tilt"], c["fzmp"],
                     c["flat"])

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

    def measure(self, data: mujoco.MjData, flat_feet: tuple[bool, bool] | None = None,
                external: tuple[tuple[np.ndarray, np.ndarray], ...] = ()) -> Row:
        """Balance measures of the step whose state ``data`` holds, as the one row of a Trace of
        its own (a run fills its trace with :meth:`measure_into` instead).

        Args:
            data: State after ``mj_step`` and ``mj_rnePostConstraint``.
            flat_feet: Which feet should be flat (``sim.stance``); None: the feet in contact.
            external: External wrenches on the robot, ground frame: (point, force) [m, N], or
                (point, force, torque) with a couple [N m] besides the force at the point.
        """
        trace = Trace.allocate(1, 0, "")
        if flat_feet is not None:
            trace.flat[0] = flat_feet
        self.measure_into(trace, 0, data, external, flat_from_load=flat_feet is None)
        return trace.row(0)

    def measure_into(self, trace: Trace, i: int, data: mujoco.MjData,
                     external: tuple[tuple, ...] = (), *, flat_from_load: bool = False) -> None:
        """The balance measures of the state ``data`` holds into row ``i`` of ``trace``, whose
        ``flat`` row says which soles should be flat (``flat_from_load``: the loaded feet, written
        there). ``data`` and ``external`` as for :meth:`measure`."""
        if data is not self._data:
            self._bind(data)
        if trace is not self._trace:
            self._bind_trace(trace)
        self._remember_omega(data)
        if not self.zmp_model.single_tree:
            state = self.zmp_model.body_state(data, self.frame)
            moment, force = ground_wrench(state)
            simple, _ = ground_wrench(state, rotational=False)
            com = (state.mass @ state.pos) / self.zmp_model.total_mass
            sums: _Sums = force.tolist(), moment.tolist(), simple.tolist(), com.tolist()
        else:
            sums = self.zmp_model.wrench_sums(data)
            if not self._level:
                sums = cast(_Sums, tuple(self._to_ground(v) for v in sums))
        self._finish(i, data, *sums, external, flat_from_load)

    def _to_ground(self, v: list[float]) -> list[float]:
        """A world vector in ground coordinates (R^T v, as ``v @ rotation``), in floats."""
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = self._rot
        x, y, z = v
        return [x * a0 + y * b0 + z * c0, x * a1 + y * b1 + z * c1, x * a2 + y * b2 + z * c2]

    def _finish(self, i, data, force, moment, simple, com, external, flat_from_load) -> None:
        """Everything after the link sums (ground frame, float lists) into row ``i``: the ZMPs
        and contacts here, the polygons, edge and FZMP in the shared stage."""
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
        zmp_, zmp_simple, com_, cop, foot_force, tilt, fzmp, flat = self._out
        zmp_[i] = (-m1 / f2, m0 / f2) if f2 > 1e-6 else NAN2  # zmp_from_wrench, inline
        fz = force[2]
        zmp_simple[i] = (-simple[1] / fz, simple[0] / fz) if fz > 1e-6 else NAN2
        com_[i] = com = (com[0], com[1], com[2])
        forces, cop[i] = self._contact_pass(data)
        foot_force[i] = forces
        if flat_from_load:
            flat[i] = (forces[0] > 0.0, forces[1] > 0.0)
        stage, anchor = self._stage, self._anchor
        stage.contacts(i, self._pts, self._valid, self._bearing, anchor)
        if anchor[0] >= 0:  # rare: the anchor foot tips on an edge
            fzmp[i] = self._held_flat_point(data, (m0, m1, m2), (f0, f1, f2), com, int(anchor[0]))
        mats = self._soles_xmat.tolist()  # both soles' orientations, read once a step
        tilt[i] = self._sole_tilts(mats)
        self._sole_poses(flat[i].tolist(), mats)
        stage.soles(i, self._centre, self._yaw)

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

    def _contact_pass(self, data: mujoco.MjData) -> tuple[tuple[float, float], tuple[float, float]]:
        """The floor-sole contacts, read as :func:`sim.zmp.foot_contacts` reads them (the normal
        force of a pyramidal contact is the sum of its pyramid edge forces), in one pass over
        plain lists: a numpy call per field and per sum would cost more than the whole loop.

        Returns (the total normal force on each foot [N], the centre of pressure (nan without
        load)); the contact points on the ground plane [m], in contact order, and which of them
        bear load (``load_share``) go into the stage's buffers (``_pts``, ``_valid``, ``_bearing``).
        """
        xy: list[float] = []  # x0, y0, x1, y1, ... of the floor-sole contacts
        normals: list[float] = []
        force = [0.0, 0.0]
        total = sx = sy = 0.0
        con = data.contact  # every field access builds an array: read each once
        if len(con):
            pos = con.pos if self._level else con.pos @ self.frame.rotation
            efc = data.efc_force.tolist()
            pair_foot = self._pair_foot
            foot_rows = self._foot_rows
            rows: Iterable[int]
            if foot_rows is None:
                rows = [self._efc_rows[dim] for dim in con.dim.tolist()]
            else:  # -1: the contact's rows are its foot's, see _efc_rows
                rows = itertools.repeat(-1)
            for (g1, g2), adr, (x, y, _), r in zip(con.geom.tolist(), con.efc_address.tolist(),
                                                   pos.tolist(), rows):
                k = pair_foot[g1][g2]
                if k < 0 or adr < 0:
                    continue
                n = sum(efc[adr:adr + (foot_rows[k] if r < 0 else r)])  # type: ignore[index]  # r < 0: foot_rows set
                xy += (x, y)
                normals.append(n)
                force[k] += n
                total += n
                sx += n * x
                sy += n * y
            # A nan or inf coordinate makes sx + sy non-finite; then look for it.
            if not math.isfinite(sx + sy) and not math.isfinite(sum(xy)):
                raise ValueError("points must be finite (got nan or inf)")
        k = len(normals)
        if k > MAX_POINTS:
            raise ValueError(f"the soles touched the floor at {k} points at t = {data.time:.3f} s; a step's "
                             f"polygon keeps {MAX_POINTS}")
        self._pts_flat[:2 * k] = xy
        self._valid[0] = _VALID[k]
        least = self.config.load_share * total
        self._bearing[0] = _VALID[0] if not total > 1e-9 else [n >= least for n in normals] + [False] * (MAX_POINTS - k)
        return (force[0], force[1]), ((sx / total, sy / total) if total > 1e-9 else NAN2)

    def _sole_poses(self, flat: list[bool], mats: list[list[float]]) -> None:
        """The centre on the ground plane and the heading [rad] of each sole that should be flat
        into the stage's buffers, from cached views (``mats``: the soles' orientations)."""
        if not (flat[0] or flat[1]):
            return
        centres = self._soles_xpos.tolist()
        for k in (0, 1):
            if flat[k]:
                centre = centres[self._sole_row[k]]
                m = mats[self._sole_row[k]]  # row-major 3x3: the sole's length axis is column 0
                axis = [m[0], m[3], m[6]]
                if not math.isfinite(sum(centre) + sum(axis)):
                    raise ValueError("points must be finite (got nan or inf)")
                if not self._level:
                    centre, axis = self._to_ground(centre), self._to_ground(axis)
                self._centre[0, k] = (centre[0], centre[1])
                self._yaw[0, k] = math.atan2(axis[1], axis[0])

    def _held_flat_point(self, data, moment, force, com, anchor: int) -> tuple[float, float]:
        """The FZMP: zero-moment point with the anchor foot's rotation taken out (first order),
        for an anchor foot whose contacts lie on a line (an edge or a corner). Rare: the foot
        is tipping, so this reads the contacts again with the per-field numpy reader."""
        con = self.contacts(data)
        pivot = con.cop(con.foot == anchor)  # the anchor foot's centre of pressure
        assert pivot is not None  # the anchor foot carries more than foot_load_n (SupportStage)
        c = np.array((pivot[0], pivot[1], 0.0))
        rot = self.frame.rotation
        centre = data.geom_xpos[self.sole_geoms[anchor]] @ rot
        return held_flat_point(c, self._foot_alpha(data, anchor), data.cvel[self.foot_bodies[anchor], :3],
                               centre, np.array(moment), np.array(force), rot, self.config.roll_stop_s,
                               lambda: (data.xipos[1:], self._spin_inertia(data)), self.zmp_model.mass)

    def _spin_inertia(self, data: mujoco.MjData) -> np.ndarray:
        """(3, 3) sum of the links' own inertia tensors, in the ground frame [kg m^2]."""
        return spin_inertia(data.ximat[1:], self.zmp_model.inertia, self.frame.rotation)


def _efc_rows(model: mujoco.MjModel, floor: int, soles: tuple[int, int]) -> tuple[list[int], tuple | None]:
    """The efc rows of a contact by its dimension, and those of each sole's floor contact if they
    are fixed (None: read ``con.dim`` each step).

    A pyramidal cone has 2 (dim - 1) edges (one row for a frictionless contact), an elliptic one
    has the normal force in its first row. Without explicit <pair>s a floor-sole contact's
    dimension is fixed by the geoms: the higher-priority geom's condim, or the larger of the two
    (MuJoCo's documented rule), so its rows are known and con.dim need not be read (~1 us)."""
    pyramidal = model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    efc_rows = [max(1, 2 * (dim - 1)) if pyramidal else 1 for dim in range(7)]
    if model.npair:
        return efc_rows, None
    dims = []
    for g in soles:
        p_floor, p_sole = model.geom_priority[floor], model.geom_priority[g]
        c_floor, c_sole = int(model.geom_condim[floor]), int(model.geom_condim[g])
        dims.append(max(c_floor, c_sole) if p_floor == p_sole else c_floor if p_floor > p_sole else c_sole)
    return efc_rows, tuple(efc_rows[d] for d in dims)
