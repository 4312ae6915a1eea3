"""The rollout engine's balance measures: ``sim.balance.BalanceMeter`` from recorded arrays.

The per-step meter reads a live ``MjData`` after each step; this reads the rows the rollout
engine recorded (``sim.sensors``: sensor data at each step's start, the start-of-step state) for a
block of steps, into the same Trace columns. The definitions are the per-step meter's (the module
docstring of ``sim.balance`` says what they mean and why): the ground wrench and the contacts
come from the sensors here (compiled, ``sim.engine.contacts``), the polygons, the edge and the
FZMP from the stage both engines share (``sim.engine.supports``), so the two agree to rounding
(tests/test_engine.py holds them to it: CoP within 1e-9 m, flags at every step).

Blocks come in order (one per rollout chunk); the few rows of history a step needs (the foot's
angular velocity over ``ALPHA_WINDOW`` steps, the run of steps on an edge) are carried over.
"""

from __future__ import annotations

import mujoco
import numpy as np

from sim.balance import ALPHA_WINDOW, NAN2, BalanceConfig
from sim.engine.contacts import wrenches_and_contacts
from sim.engine.supports import SupportStage
from sim.fzmp import held_flat_points, spin_inertia
from sim.record import Trace
from sim.sensors import CONTACT_SLOTS, FEET, SensorLayout
from sim.zmp import GroundFrame, MultibodyZmp


class ArrayMeter:
    """Balance measures of recorded blocks of steps into a run's Trace, for one model, ground
    frame and run.

    Args:
        model: The robot model with the balance sensors (``sim.sensors.sensor_mjcf``).
        frame: The ground plane's frame.
        config: FZMP flag settings.
        trace: The run's Trace (its ``flat`` column filled: which soles should be flat).
        trunk: Body id of the robot's trunk (``sim.robot.Robot.trunk``): the trace's trunk column
            is its centre of mass.
        forces: ``forces(start, n)`` -> (n, nbody, 3) the world-frame external forces [N] on each
            body's centre of mass in steps start .. start + n - 1 (a force-mode wind, pushes;
            ``sim.engine.forces.external_forces``); None: none.
    """

    def __init__(self, model: mujoco.MjModel, frame: GroundFrame, config: BalanceConfig | None,
                 trace: Trace, *, trunk: int, forces=None) -> None:
        self.model, self.frame = model, frame
        self.config = config or BalanceConfig()
        self.layout = SensorLayout.of(model)
        self.mass = model.body_mass[self.layout.links].copy()
        self.inertia = model.body_inertia[1:].copy()
        self.total_mass = MultibodyZmp(model).total_mass
        self.foot_load_n = self.config.foot_load * self.total_mass * 9.81
        sole = model.geom("left_sole").id
        self.sole_half = (float(model.geom_size[sole][0]), float(model.geom_size[sole][1]))
        self.rot = frame.rotation
        self.level = bool(np.array_equal(self.rot, np.eye(3)))
        self.forces = forces
        self.trace = trace
        self.stage = SupportStage(self.config, self.foot_load_n, self.sole_half)
        self.stage.bind(trace)
        self._scratch = mujoco.MjData(model)
        c = self.layout.columns
        self._cols = np.array([c[k].start for k in ("base_xaxis", "base_yaxis", "base_zaxis", "root_force",
                                                     "root_torque", "base_pos", "left_contacts", "right_contacts")])
        self._link_pos = np.array([c[f"link_pos:{model.body(int(b)).name}"].start for b in self.layout.links])
        self._link_acc = np.array([c[f"link_acc:{model.body(int(b)).name}"].start for b in self.layout.links])
        self._trunk = f"link_pos:{model.body(int(trunk)).name}"  # the trace's trunk column
        # carried from block to block: the last ALPHA_WINDOW steps' (time, foot angular velocities)
        self._hist_t = np.zeros(0)
        self._hist_w = np.zeros((0, 2, 3))

    def _g(self, v: np.ndarray) -> np.ndarray:
        """World vectors (..., 3) in the ground frame."""
        return v if self.level else v @ self.rot

    def measure(self, start: int, time: np.ndarray, qpos: np.ndarray, sensordata: np.ndarray) -> None:
        """The measures of the trace's rows ``start .. start + n - 1``.

        Args:
            start: The block's first step in the run.
            time: (n,) simulation time after each step [s] (the state's time column).
            qpos: (n, nq) the state at each step's start.
            sensordata: (n, nsensordata) the sensors at each step's start.
        """
        lay, n, rows = self.layout, len(time), slice(start, start + len(time))
        c = self.trace.columns
        found = np.stack([lay.contacts(sensordata, k)[:, 0, 0] for k in (0, 1)], axis=1)  # (n, 2)
        if np.any(found > CONTACT_SLOTS):
            row = int(np.flatnonzero((found > CONTACT_SLOTS).any(axis=1))[0])
            raise ValueError(f"a sole touched the floor at {int(found[row].max())} points at t = "
                             f"{time[row]:.3f} s; the contact sensors keep {CONTACT_SLOTS}")
        # the ground's wrench (sim.zmp.MultibodyZmp.wrench_sums less the external forces, as
        # Eqs. 2.14-2.15 take them out: the waist's cfrc_int plus the contact wrenches) and the
        # contact pass (BalanceMeter._contact_pass)
        f_ext, m_ext, simple, all_pts, valid, bearing, c["foot_force"][rows], c["cop"][rows] = wrenches_and_contacts(
            np.ascontiguousarray(sensordata), self._cols, self._link_pos, self._link_acc, self.mass,
            CONTACT_SLOTS, self.config.load_share, self.rot)
        c["com"][rows] = self._g(lay.get(sensordata, "com"))
        f_ext, m_ext, simple, c["trunk"][rows] = (self._g(v) for v in (f_ext, m_ext, simple,
                                                                        lay.get(sensordata, self._trunk)))
        # the simplified ZMP divides by the whole normal force, the external forces' included
        fz = f_ext[:, 2] if self.forces is None else f_ext[:, 2] + self._g(self.forces(start, n).sum(axis=1))[:, 2]
        c["zmp"][rows] = _point(m_ext, f_ext[:, 2])
        c["zmp_simple"][rows] = _point(simple, fz)
        anchor = np.empty(n, dtype=np.int64)
        self.stage.contacts(start, all_pts, valid, bearing, anchor)
        self._tipping(start, anchor, time, qpos, sensordata, m_ext, f_ext, all_pts, valid)
        # the soles: tilts, and the flat soles' polygon with the FZMP's margin to it
        normal_g = self.rot[:, 2]
        c["sole_tilt"][rows] = np.stack([np.degrees(np.arccos(np.clip(lay.get(sensordata, f"{f}_sole_zaxis")
                                                                       @ normal_g, -1.0, 1.0))) for f in FEET], axis=1)
        sole_x = [self._g(lay.get(sensordata, f"{f}_sole_xaxis")) for f in FEET]
        yaw = np.stack([np.arctan2(sole_x[k][:, 1], sole_x[k][:, 0]) for k in (0, 1)], axis=1)
        centre = np.stack([self._g(lay.get(sensordata, f"{f}_sole_pos"))[:, :2] for f in FEET], axis=1)
        self.stage.soles(start, np.ascontiguousarray(centre), np.ascontiguousarray(yaw))

    def _tipping(self, start, anchor, time, qpos, sensordata, m_ext, f_ext, all_pts, valid) -> None:
        """The held-flat FZMP of the block's rows whose anchor foot tips on an edge (``anchor``
        >= 0; ``BalanceMeter._held_flat_point`` for each, in one batch), and the foot's angular
        velocities kept for the next block. The links' poses come from the recorded
        start-of-step state by ``mj_kinematics``."""
        lay = self.layout
        omega = np.stack([lay.get(sensordata, f"{f}_foot_angvel") for f in FEET], axis=1)  # (n, 2, 3)
        hist_t = np.concatenate((self._hist_t, time))
        hist_w = np.concatenate((self._hist_w, omega))
        lead = len(self._hist_t)
        self._hist_t = hist_t[-ALPHA_WINDOW:]
        self._hist_w = hist_w[-ALPHA_WINDOW:]
        rows = np.flatnonzero(anchor >= 0)
        if len(rows) == 0:
            return
        foot = anchor[rows]
        sd = sensordata[rows]
        # the pivot: the anchor foot's CoP, over its valid contact slots
        cols = foot[:, None] * CONTACT_SLOTS + np.arange(CONTACT_SLOTS)
        keep = valid[rows[:, None], cols]
        pts = np.where(keep[:, :, None], all_pts[rows[:, None], cols], 0.0)
        normal = np.where(keep, np.where(foot[:, None] == 0, lay.contacts(sd, 0)[:, :, 1],
                                         lay.contacts(sd, 1)[:, :, 1]), 0.0)
        total = normal.sum(axis=1)
        c = np.zeros((len(rows), 3))
        some = total > 1e-9
        c[some, :2] = np.einsum("ms,msk->mk", normal[some], pts[some]) / total[some, None]
        # the foot's angular acceleration over the last ALPHA_WINDOW steps (the first step: its own)
        h = lead + rows
        first = np.maximum(0, h - ALPHA_WINDOW)
        with np.errstate(invalid="ignore", divide="ignore"):
            alpha = (hist_w[h, foot] - hist_w[first, foot]) / (hist_t[h] - hist_t[first])[:, None]
        at_start = h == 0
        if at_start.any():
            acc = np.stack([lay.get(sd, f"{f}_foot_angacc") for f in FEET], axis=1)
            alpha[at_start] = acc[at_start, foot[at_start]]
        pos = np.stack([lay.get(sd, f"{f}_sole_pos") for f in FEET], axis=1)
        centre = pos[np.arange(len(rows)), foot] @ self.rot

        def links(tipping):  # the links' poses at those steps' starts, from their recorded states
            d, k = self._scratch, len(tipping)
            xipos, ximat = np.empty((k, self.model.nbody - 1, 3)), np.empty((k, self.model.nbody - 1, 9))
            for j, q in enumerate(qpos[rows[tipping]]):
                d.qpos[:] = q
                mujoco.mj_kinematics(self.model, d)
                xipos[j], ximat[j] = d.xipos[1:], d.ximat[1:]
            return xipos, spin_inertia(ximat, self.inertia, self.rot)

        self.trace.columns["fzmp"][start + rows] = held_flat_points(
            c, alpha, hist_w[h, foot], centre, m_ext[rows], f_ext[rows], self.rot, self.config.roll_stop_s,
            links, self.model.body_mass[1:])


def _point(moment: np.ndarray, fz: np.ndarray) -> np.ndarray:
    """(n, 2) the points of zero horizontal moment, (nan, nan) where fz <= 1e-6."""
    ok = fz > 1e-6
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.stack((-moment[:, 1] / fz, moment[:, 0] / fz), axis=1)
    p[~ok] = NAN2
    return p
