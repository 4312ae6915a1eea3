"""The balance measures of recorded steps, many at once: ``sim.balance.BalanceMeter`` from arrays.

The per-step meter reads a live ``MjData`` after each step; this reads the rows the rollout
engine recorded (``sim.sensors``: sensor data at each step's start, the start-of-step state) and
gives the same fields for a block of steps. The definitions are the per-step meter's (its module
docstring says what they mean and why); the arithmetic is done in numpy over the block, and the
polygon geometry calls the same ``sim.support`` functions row by row, so the two agree to
rounding (tests/test_engine.py holds them to it: CoP within 1e-9 m, flags at every step).

Blocks come in order (one per rollout chunk); the few rows of history a step needs (the foot's
angular velocity over ``ALPHA_WINDOW`` steps, the run of steps on an edge) are carried over.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sim.engine import geometry
from sim.balance import ALPHA_WINDOW, EDGE_STEPS, NAN2, BalanceConfig, held_flat_point, spin_inertia
from sim.sensors import CONTACT_SLOTS, FEET, SensorLayout
from sim.zmp import GroundFrame, MultibodyZmp


@dataclass
class Block:
    """The measures of a block of ``n`` recorded steps (ground frame, SI units), the columns of
    ``sim.runner.Trace`` (and of ``sim.balance.BalanceRecord``, one row a step).

    ``polygon``/``flat_polygon`` read as hull tuples (``sim.support``), one per step.
    """

    zmp: np.ndarray  # (n, 2)
    zmp_simple: np.ndarray  # (n, 2)
    com: np.ndarray  # (n, 3)
    cop: np.ndarray  # (n, 2)
    margin: np.ndarray  # (n,)
    fzmp: np.ndarray  # (n, 2)
    fzmp_margin: np.ndarray  # (n,)
    flag: np.ndarray  # (n,) bool
    correction: np.ndarray  # (n, 2)
    foot_force: np.ndarray  # (n, 2)
    trunk: np.ndarray  # (n, 3)
    edge: np.ndarray  # (n,) bool
    sole_tilt: np.ndarray  # (n, 2) [deg]
    polygon: geometry.Polygons
    flat_polygon: geometry.Polygons


class ArrayMeter:
    """Balance measures of recorded blocks of steps, for one model, ground frame and run.

    Args:
        model: The robot model with the balance sensors (``sim.sensors.sensor_mjcf``).
        frame: The ground plane's frame.
        config: FZMP flag settings.
        forces: ``forces(start, n)`` -> (n, nbody, 3) the world-frame external forces [N] on each
            body's centre of mass in steps start .. start + n - 1 (a force-mode wind, pushes;
            ``sim.runner.external_forces``); None: none.
    """

    def __init__(self, model: mujoco.MjModel, frame: GroundFrame, config: BalanceConfig | None,
                 forces=None) -> None:
        self.model, self.frame = model, frame
        self.config = config or BalanceConfig()
        self.layout = SensorLayout.of(model)
        zmp_model = MultibodyZmp(model)
        self.mass = model.body_mass[self.layout.links].copy()
        self.inertia = model.body_inertia[1:].copy()
        self.total_mass = zmp_model.total_mass
        self.foot_load_n = self.config.foot_load * self.total_mass * 9.81
        sole = model.geom("left_sole").id
        self.sole_half = (float(model.geom_size[sole][0]), float(model.geom_size[sole][1]))
        self.rect_is_hull = min(self.sole_half) > 1e-6
        self.rot = frame.rotation
        self.level = bool(np.array_equal(self.rot, np.eye(3)))
        self.forces = forces
        self._scratch = mujoco.MjData(model)
        c = self.layout.columns
        self._cols = np.array([c[k].start for k in ("base_xaxis", "base_yaxis", "base_zaxis", "root_force",
                                                     "root_torque", "base_pos", "left_contacts", "right_contacts")])
        self._link_pos = np.array([c[f"link_pos:{model.body(int(b)).name}"].start for b in self.layout.links])
        self._link_acc = np.array([c[f"link_acc:{model.body(int(b)).name}"].start for b in self.layout.links])
        self._trunk = "link_pos:body"  # the trace's trunk column: the "body" link's centre of mass
        # carried from block to block: the last ALPHA_WINDOW steps' (time, foot angular
        # velocities), and the steps on an edge so far
        self._hist_t = np.zeros(0)
        self._hist_w = np.zeros((0, 2, 3))
        self._edge_run = 0

    def _g(self, v: np.ndarray) -> np.ndarray:
        """World vectors (..., 3) in the ground frame."""
        return v if self.level else v @ self.rot

    def measure(self, time: np.ndarray, qpos: np.ndarray, sensordata: np.ndarray,
                flat: np.ndarray, start: int = 0) -> Block:
        """The measures of the next ``n`` steps.

        Args:
            time: (n,) simulation time after each step [s] (the state's time column).
            qpos: (n, nq) the state at each step's start.
            sensordata: (n, nsensordata) the sensors at each step's start.
            flat: (n, 2) bool, which feet should be flat (``sim.stance``).
            start: The block's first step in the run (for the external forces).
        """
        lay, n = self.layout, len(time)
        get = lambda name: lay.get(sensordata, name)  # noqa: E731
        found = np.stack([lay.contacts(sensordata, k)[:, 0, 0] for k in (0, 1)], axis=1)  # (n, 2)
        if np.any(found > CONTACT_SLOTS):
            row = int(np.flatnonzero((found > CONTACT_SLOTS).any(axis=1))[0])
            raise ValueError(f"a sole touched the floor at {int(found[row].max())} points at t = "
                             f"{time[row]:.3f} s; the contact sensors keep {CONTACT_SLOTS}")
        # the ground's wrench (sim.zmp.MultibodyZmp.wrench_sums less the external forces, as
        # Eqs. 2.14-2.15 take them out: the waist's cfrc_int plus the contact wrenches) and the
        # contact pass (BalanceMeter._contact_pass)
        f_ext, m_ext, simple, all_pts, valid, bearing, foot_force, cop = geometry.wrenches_and_contacts(
            np.ascontiguousarray(sensordata), self._cols, self._link_pos, self._link_acc, self.mass,
            CONTACT_SLOTS, self.config.load_share, self.rot)
        trunk = get(self._trunk).copy()
        com = self._g(get("com"))
        f_ext, m_ext, simple, trunk = (self._g(v) for v in (f_ext, m_ext, simple, trunk))
        # the simplified ZMP divides by the whole normal force, the external forces' included
        fz = f_ext[:, 2] if self.forces is None else f_ext[:, 2] + self._g(self.forces(start, n).sum(axis=1))[:, 2]
        zmp = _point(m_ext, f_ext[:, 2])
        zmp_simple = _point(simple, fz)
        # --- soles: tilts, flat polygons ---
        normal_g = self.rot[:, 2]
        sole_pos = [self._g(get(f"{f}_sole_pos")) for f in FEET]
        sole_x = [self._g(get(f"{f}_sole_xaxis")) for f in FEET]
        tilt = np.stack([np.degrees(np.arccos(np.clip(get(f"{f}_sole_zaxis") @ normal_g, -1.0, 1.0)))
                         for f in FEET], axis=1)
        yaw = np.stack([np.arctan2(sole_x[k][:, 1], sole_x[k][:, 0]) for k in (0, 1)], axis=1)
        # --- the contact hull, the ZMP's margin to it, the edge (compiled: sim.engine.geometry) ---
        poly = np.zeros((n, geometry.MAX_POINTS, 2))
        count = np.zeros(n, dtype=np.int64)
        margin, edge = geometry.contact_polygons(all_pts, valid, bearing, zmp, poly, count,
                                                     self.config.line_tol)
        polygons = geometry.Polygons(poly, count)
        # steps on an edge so far, each step (carried over from the last block)
        idx = np.arange(n)
        last_off = np.maximum.accumulate(np.where(edge, -1, idx)) if n else idx
        streak = np.where(last_off < 0, idx + 1 + self._edge_run, idx - last_off)
        if n:
            self._edge_run = int(streak[-1])
        tipping = streak >= EDGE_STEPS
        # --- the FZMP ---
        flat = np.asarray(flat, dtype=bool)
        loaded_lr = flat & (foot_force > self.foot_load_n)
        loaded = loaded_lr.any(axis=1)
        anchor = np.where(loaded_lr[:, 0] & (~loaded_lr[:, 1] | (foot_force[:, 0] >= foot_force[:, 1])), 0, 1)
        zmp_ok = ~np.isnan(zmp[:, 0])
        fzmp = np.where(loaded[:, None] | zmp_ok[:, None], zmp, com[:, :2])
        omega = np.stack([get(f"{f}_foot_angvel") for f in FEET], axis=1)  # (n, 2, 3) world
        hist_t = np.concatenate((self._hist_t, time))
        hist_w = np.concatenate((self._hist_w, omega))
        lead = len(self._hist_t)
        for i in np.flatnonzero(loaded & tipping).tolist():
            fzmp[i] = self._held_flat_point(i, lead, hist_t, hist_w, qpos[i], sensordata[i],
                                            m_ext[i], f_ext[i], int(anchor[i]), all_pts, valid)
        self._hist_t = hist_t[-ALPHA_WINDOW:]
        self._hist_w = hist_w[-ALPHA_WINDOW:]
        # --- the flat soles' polygon, the FZMP's margin to it ---
        centre = np.ascontiguousarray(np.stack([p[:, :2] for p in sole_pos], axis=1))
        fpoly = np.zeros((n, geometry.MAX_POINTS, 2))
        fcount = np.zeros(n, dtype=np.int64)
        geometry.flat_polygons(flat, centre, np.ascontiguousarray(yaw), *self.sole_half, self.rect_is_hull,
                               fpoly, fcount)
        flat_polygons = geometry.Polygons(fpoly, fcount)
        fzmp_margin, correction = geometry.margins(np.ascontiguousarray(fzmp), fpoly, fcount)
        flag = ~loaded | (fzmp_margin < -self.config.tolerance)
        return Block(zmp=zmp, zmp_simple=zmp_simple, com=com, cop=cop, margin=margin, fzmp=fzmp,
                     fzmp_margin=fzmp_margin, flag=flag, correction=correction, foot_force=foot_force,
                     trunk=trunk, edge=edge, sole_tilt=tilt, polygon=polygons, flat_polygon=flat_polygons)

    def _held_flat_point(self, i, lead, hist_t, hist_w, qpos, sensors, moment, force, anchor,
                         all_pts, valid) -> tuple[float, float]:
        """``BalanceMeter._held_flat_point`` for block row ``i`` (rare: a foot tipping on an
        edge); the links' poses come from the recorded start-of-step state by ``mj_kinematics``."""
        rot, lay = self.rot, self.layout
        cols = slice(anchor * CONTACT_SLOTS, (anchor + 1) * CONTACT_SLOTS)
        keep = valid[i, cols]
        pts = all_pts[i, cols][keep]
        slot = lay.contacts(sensors[None], anchor)[0]
        n = slot[keep, 1]
        total = float(n.sum())
        c2 = n @ pts / total if total > 1e-9 else np.zeros(2)
        c = np.array((c2[0], c2[1], 0.0))
        h = lead + i  # this step in the history arrays
        first = max(0, h - ALPHA_WINDOW)
        if h == 0:  # the run's first step: the foot's acceleration itself
            alpha = sensors[lay.columns[f"{FEET[anchor]}_foot_angacc"]]
        else:
            alpha = (hist_w[h, anchor] - hist_w[first, anchor]) / (hist_t[h] - hist_t[first])
        centre = sensors[lay.columns[f"{FEET[anchor]}_sole_pos"]] @ rot

        def links():  # the links' poses at the step's start, from its recorded state
            d = self._scratch
            d.qpos[:] = qpos
            mujoco.mj_kinematics(self.model, d)
            return d.xipos[1:], spin_inertia(d.ximat[1:], self.inertia, rot)

        return held_flat_point(c, alpha, hist_w[h, anchor], centre, moment, force, rot,
                               self.config.roll_stop_s, links, self.model.body_mass[1:])


def _point(moment: np.ndarray, fz: np.ndarray) -> np.ndarray:
    """(n, 2) the points of zero horizontal moment, (nan, nan) where fz <= 1e-6."""
    ok = fz > 1e-6
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.stack((-moment[:, 1] / fz, moment[:, 0] / fz), axis=1)
    p[~ok] = NAN2
    return p
