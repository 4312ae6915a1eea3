"""J (2, k) [m/rad], the ZMP Jacobian of the selected joints at a run's state, as the
counterbalance's observer asks for it: analytic (``sim.jacobian``), or the finite-difference
response of the mean CoP over a rollout horizon, one step at a time or in batches of
``mujoco.rollout`` from a rollout-engine run's kept states."""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from sim.counterbalance.config import CorrectionConfig
from sim.engine.rollout import STATE
from sim.jacobian import JacobianSetup, analytic_jacobian
from sim.motors import Servo
from sim.robot import Robot
from sim.sensors import CONTACT_SLOTS, SensorLayout, has_balance_sensors
from sim.zmp import foot_contacts

BATCH_STEPS = 32
"""Steps whose finite-difference horizons go into one ``mujoco.rollout`` call."""


class JacobianSource:
    """J (2, k) [m/rad] of the selected joints at the current state, analytic or by rollout."""

    def __init__(self, robot: Robot, setup: JacobianSetup, cfg: CorrectionConfig, targets: np.ndarray) -> None:
        self.robot, self.setup, self.cfg = robot, setup, cfg
        # the rollout steps the servo's controls, as the run does (sim.motors.Servo)
        self.targets = (Servo.of(robot.spec, targets[0], float(robot.model.opt.timestep)).references(targets)
                        if cfg.source == "rollout" else targets)
        self.model = robot.model
        self.feet = (self.model.body("left_foot").id, self.model.body("right_foot").id)
        self.scratch = mujoco.MjData(self.model) if cfg.source == "rollout" else None
        self.horizon = max(2, int(round(cfg.rollout_horizon / self.model.opt.timestep)))
        self.floor = self.model.geom("floor").id
        self.soles = (self.model.geom("left_sole").id, self.model.geom("right_sole").id)
        self.layout = SensorLayout.of(self.model) if has_balance_sensors(self.model) else None

    def __call__(self, step: int, record, data: mujoco.MjData) -> np.ndarray:
        support = self.feet[0] if record.foot_force[0] >= record.foot_force[1] else self.feet[1]
        if self.cfg.source == "analytic":
            return analytic_jacobian(self.model, data, self.setup, support, self.robot.frame.rotation)
        return self._rollout(step, data)

    def _rollout(self, step: int, data: mujoco.MjData) -> np.ndarray:
        """Finite-difference response of the mean CoP over the horizon's second half."""
        base = self._mean_cop(step, data, None)
        cols = [(self._mean_cop(step, data, k) - base) / self.cfg.rollout_delta
                for k in range(len(self.setup.joints))]
        return np.array(cols).T

    def batch(self, states: dict[int, tuple[np.ndarray, np.ndarray]], xfrc: np.ndarray,
              threads: int = 1) -> dict[int, np.ndarray]:
        """:meth:`_rollout` at many steps at once: every finite-difference horizon of every step
        as one ``mujoco.rollout`` call on ``threads`` threads, from the states a rollout-engine
        run kept (``sim.runner.RunResult.states``: state and warm start after each step), with
        the run's ``xfrc`` (nbody, 6) held. The same physics as stepping each horizon from a copy
        of the run's data; the mean CoP is summed in another order (last-digit differences).

        Returns:
            step -> J (2, k) [m/rad].
        """
        steps = sorted(states)
        out: dict[int, np.ndarray] = {}
        datas = [mujoco.MjData(self.model) for _ in range(max(1, int(threads)))]
        for a in range(0, len(steps), BATCH_STEPS):  # bounded memory: ~25 MB of sensors a group
            out.update(self._batch(steps[a:a + BATCH_STEPS], states, xfrc, datas))
        return out

    def _batch(self, steps, states, xfrc, datas) -> dict[int, np.ndarray]:
        """:meth:`batch` for one group of steps."""
        m, k, h = self.model, len(self.setup.joints), self.horizon
        per = k + 1  # the base horizon, then one per joint
        last = len(self.targets) - 1
        init = np.empty((len(steps) * per, mujoco.mj_stateSize(m, STATE)))
        warm = np.empty((len(steps) * per, m.nv))
        spec = mujoco.mjtState.mjSTATE_CTRL
        xfrc = np.asarray(xfrc, dtype=float).reshape(-1)
        push = bool(np.any(xfrc != 0.0))
        width = m.nu + (len(xfrc) if push else 0)
        if push:
            spec = spec | mujoco.mjtState.mjSTATE_XFRC_APPLIED
        ctrl = np.empty((len(steps) * per, h, width))
        for a, step in enumerate(steps):
            state, w = states[step]
            rows = self.targets[np.minimum(step + 1 + np.arange(h), last)]
            for j in range(per):
                b = a * per + j
                init[b], warm[b] = state, w
                ctrl[b, :, :m.nu] = rows
                if j:
                    ctrl[b, :, self.setup.columns[j - 1]] += self.cfg.rollout_delta
                if push:
                    ctrl[b, :, m.nu:] = xfrc
        _, sd = mj_rollout.rollout(m, datas, init, ctrl, control_spec=spec, initial_warmstart=warm)
        cop = self._cops(sd[:, h // 2:])  # (batch, h - h // 2, 2), nan without load
        loaded = ~np.isnan(cop[..., 0])
        mean = np.where(loaded[..., None], cop, 0.0).sum(axis=1) / np.maximum(loaded.sum(axis=1), 1)[:, None]
        mean = mean.reshape(len(steps), per, 2)
        jac = (mean[:, 1:] - mean[:, :1]) / self.cfg.rollout_delta  # (p, k, 2)
        return {step: jac[a].T.copy() for a, step in enumerate(steps)}

    def _cops(self, sd: np.ndarray) -> np.ndarray:
        """(..., 2) the CoP of the foot contacts in recorded sensor rows (..., nsensordata)."""
        lay = self.layout
        assert lay is not None  # the states are a rollout-engine run's, which needs the balance sensors
        shape = sd.shape[:-1]
        flat = sd.reshape(-1, sd.shape[-1])
        num = np.zeros((len(flat), 2))
        total = np.zeros(len(flat))
        for foot in (0, 1):
            slots = lay.contacts(flat, foot)
            valid = np.arange(CONTACT_SLOTS)[None, :] < slots[:, 0, 0][:, None]
            n = np.where(valid, slots[..., 1], 0.0)
            pts = slots[..., 4:7] @ self.robot.frame.rotation
            num += (n[..., None] * pts[..., :2]).sum(axis=1)
            total += n.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cop = np.where((total > 1e-9)[:, None], num / total[:, None], np.nan)
        return cop.reshape(*shape, 2)

    def _mean_cop(self, step: int, data: mujoco.MjData, joint: int | None) -> np.ndarray:
        m, d = self.model, self.scratch
        assert d is not None  # made for the source "rollout", the only one that rolls out
        mujoco.mj_copyData(d, m, data)
        acc = np.zeros(2)
        count = 0
        last = len(self.targets) - 1
        for h in range(self.horizon):
            q = self.targets[min(step + 1 + h, last)].copy()
            if joint is not None:
                q[self.setup.columns[joint]] += self.cfg.rollout_delta
            d.ctrl[:] = q
            mujoco.mj_step(m, d)
            if h >= self.horizon // 2:
                cop = foot_contacts(m, d, self.robot.frame, self.floor, self.soles).cop()
                if cop is not None:
                    acc += cop
                    count += 1
        return acc / max(count, 1)
