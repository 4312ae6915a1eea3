"""What the counterbalance watches during a run: the learning table of (q_a, J) and the
flagged steps whose corrections shape the next motion (thesis sections 4.4.1-4.4.2)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from sim.counterbalance.config import CorrectionConfig
from sim.engine.rollout import STATE
from sim.jacobian import JacobianSetup, analytic_jacobian, damped_pinv, pinv
from sim.motors import Servo
from sim.robot import Robot
from sim.sensors import CONTACT_SLOTS, SensorLayout, has_balance_sensors
from sim.zmp import foot_contacts

BATCH_STEPS = 32
"""Steps whose finite-difference horizons go into one ``mujoco.rollout`` call."""
BOTH_LOADED_N = 10.0
"""Both feet carry more than this [N]: the legs close a chain through the ground, and one leg
joint alone cannot sway the body without fighting the other leg (correcting exp2's hip rolls in
double support threw the robot every time)."""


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


@dataclass
class Corrections:
    """Correction via points: times (p,) [s], offsets (p, k) [rad] of ``joints``."""

    joints: tuple[str, ...]
    times: np.ndarray
    offsets: np.ndarray

    @classmethod
    def none(cls, joints: tuple[str, ...]) -> Corrections:
        return cls(joints, np.zeros(0), np.zeros((0, len(joints))))

    def pooled(self, spacing: float) -> Corrections:
        """Pool the points into windows of ``spacing`` seconds (mean time, mean offset)."""
        if spacing <= 0 or len(self.times) == 0:
            return self
        groups = np.floor(self.times / spacing).astype(int)
        _, start = np.unique(groups, return_index=True)
        ends = np.append(start[1:], len(self.times))
        t = np.array([self.times[a:b].mean() for a, b in zip(start, ends)])
        o = np.array([self.offsets[a:b].mean(axis=0) for a, b in zip(start, ends)])
        return Corrections(self.joints, t, o)

    def __add__(self, other: Corrections) -> Corrections:
        return Corrections(self.joints, np.concatenate((self.times, other.times)),
                           np.concatenate((self.offsets, other.offsets)))

    def sorted(self) -> Corrections:
        order = np.argsort(self.times, kind="stable")
        return Corrections(self.joints, self.times[order], self.offsets[order])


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


@dataclass
class FlaggedSteps:
    """The flagged steps of one run, as the corrections need them (p rows).

    ``jacobians`` is set when J was computed at the step (online modes); table modes look J up
    afterwards, in whichever table the iteration uses, so a run's corrections can be recomputed
    for another alpha or table without playing the run again (the physics is deterministic).
    """

    times: np.ndarray  # (p,) [s] of the step after each flagged one (where a correction acts)
    q: np.ndarray  # (p, joints) joint angles [rad]
    dp: np.ndarray  # (p, 2) ZMP correction, capped at max_dp [m]
    norm: np.ndarray  # (p,) |dp| before the cap [m]
    loaded: np.ndarray  # (p,) 0 left / 1 right: the more loaded foot
    both_loaded: np.ndarray  # (p,) bool: both feet above BOTH_LOADED_N
    jacobians: np.ndarray | None  # (p, 2, k) [m/rad]


class Observer:
    """A ``sim.runner.Controller`` for one run of the loop: stores (q_a, J) every ``sample_dt``
    (``learn``) and the flagged steps. With ``live`` it also commands each correction at the
    next step (the thesis' compensation run, Figure 4.5 (c)-(d)) using ``table`` and ``alpha``."""

    def __init__(self, source: JacobianSource, robot: Robot, setup: JacobianSetup, cfg: CorrectionConfig,
                 *, learn: bool, dt: float, live: bool = False, alpha: float | None = None,
                 table: JacobianTable | None = None) -> None:
        self.source, self.robot, self.setup, self.cfg = source, robot, setup, cfg
        self.learn, self.dt, self.live = learn, dt, live
        self.alpha = cfg.alpha if alpha is None else alpha
        self.table = table
        self.every = max(1, int(round(cfg.sample_dt / dt)))
        self.keys: list[np.ndarray] = []
        self.jacs: list[np.ndarray] = []
        self._rows: list[tuple] = []
        self._live_dq: list[np.ndarray] = []
        self.pending: np.ndarray | None = None
        self.leg_columns = np.array([k for k, name in enumerate(setup.joints)
                                     if robot.spec.by_name[name].group.endswith("_leg")], dtype=int)
        self.side_columns = tuple(np.array([k for k, name in enumerate(setup.joints)
                                            if robot.spec.by_name[name].group == f"{side}_leg"], dtype=int)
                                  for side in ("left", "right"))

    def command(self, step, t, q_target):
        if self.pending is None:
            return q_target
        q = q_target.copy()
        q[self.setup.columns] += self.pending
        self.pending = None
        return q

    def observe(self, step, t, record, data):
        if self.learn and step % self.every == 0:
            self.keys.append(data.qpos[self.robot.qpos_index].copy())
            self.jacs.append(self.source(step, record, data))
        if not record.flag:
            return
        dp = np.array(record.correction)
        norm = float(np.hypot(*dp))
        if norm == 0.0:  # flagged for lack of load: there is no direction to correct in
            return
        if norm > self.cfg.max_dp:
            dp = dp * (self.cfg.max_dp / norm)
        q = data.qpos[self.robot.qpos_index].copy()
        online = None if self.cfg.table else self.source(step, record, data)
        row = (t + self.dt, q, dp, norm, 0 if record.foot_force[0] >= record.foot_force[1] else 1,
               min(record.foot_force) > BOTH_LOADED_N, online)
        self._rows.append(row)
        if self.live:
            assert online is not None or self.table is not None  # table modes are given the table (loop)
            j = online if online is not None else self.table.lookup(q)
            raw = _dq(j, row, self, self.alpha)
            self.pending = np.clip(raw, -self.cfg.max_step, self.cfg.max_step)
            self._live_dq.append(raw)

    def replay(self, result, jacobians: dict[int, np.ndarray] | None = None) -> None:
        """:meth:`observe` every step of a run played open loop without this observer (the
        rollout engine): the steps it looks at (every ``sample_dt`` when learning, the flagged
        ones) get a scratch MjData as the per-step engine leaves it after the step, the
        kinematics of the step's start (``mj_kinematics`` + ``mj_comPos`` from the recorded
        state: the same numbers) and the step's end in ``qpos``. Not for live runs (they
        command). Rollout Jacobians come in ``jacobians`` (step -> J, :meth:`JacobianSource.batch`)
        for every step the observer looks at."""
        if self.live:
            raise ValueError("replay serves open-loop runs only")
        if self.cfg.source != "analytic" and jacobians is None:
            raise ValueError("replay of a rollout-Jacobian run needs the Jacobians (JacobianSource.batch)")
        tr = result.trace
        n = len(tr.t)
        if n == 0:
            return
        model, index = self.robot.model, self.robot.qpos_index
        d = mujoco.MjData(model)
        qpos = np.empty((n + 1, model.nq))
        qpos[:n, :7] = tr.base
        qpos[:n, index] = tr.q_actual
        qpos[n] = result.end_qpos
        source = self.source
        if jacobians is not None:
            # the replay's J in place of the source's (restored below): the same call, not a JacobianSource
            self.source = lambda step, record, data: jacobians[step]  # type: ignore[assignment]
        try:
            self._replay_steps(self.replay_steps(result), qpos, tr, d)
        finally:
            self.source = source

    def replay_steps(self, result) -> list[int]:
        """The steps :meth:`replay` looks at: the flagged ones, and every ``sample_dt`` when learning."""
        tr = result.trace
        steps = set(np.flatnonzero(tr.flag).tolist())
        if self.learn:
            steps.update(range(0, len(tr.t), self.every))
        return sorted(steps)

    def jacobian_steps(self, steps: int, flagged: np.ndarray | None = None) -> list[int]:
        """The steps of a ``steps``-step run at which :meth:`observe` asks for J: every
        ``sample_dt`` when learning, the flagged ones (``flagged``: their indices) when J is
        computed online."""
        out = set(range(0, steps, self.every)) if self.learn else set()
        if not self.cfg.table and flagged is not None:
            out.update(int(i) for i in flagged)
        return sorted(out)

    def _replay_steps(self, steps, qpos, tr, d) -> None:
        model = self.robot.model
        for i in steps:
            d.qpos[:] = qpos[i]
            mujoco.mj_kinematics(model, d)
            mujoco.mj_comPos(model, d)
            d.qpos[:] = qpos[i + 1]
            self.observe(i, float(tr.t[i]), tr.row(i), d)

    def flagged(self) -> FlaggedSteps:
        k, n = len(self.setup.joints), self.robot.qpos_index.size
        rows = self._rows
        return FlaggedSteps(
            times=np.array([r[0] for r in rows]), q=np.array([r[1] for r in rows]).reshape(-1, n),
            dp=np.array([r[2] for r in rows]).reshape(-1, 2), norm=np.array([r[3] for r in rows]),
            loaded=np.array([r[4] for r in rows], dtype=int),
            both_loaded=np.array([r[5] for r in rows], dtype=bool),
            jacobians=None if self.cfg.table else np.array([r[6] for r in rows]).reshape(-1, 2, k))

    def new_table(self) -> JacobianTable:
        k = len(self.setup.joints)
        n = self.robot.qpos_index.size
        return JacobianTable(regression=self.cfg.regression, keys=np.array(self.keys).reshape(-1, n),
                             jacobians=np.array(self.jacs).reshape(-1, 2, k))

    def raw_corrections(self, alpha: float, table: JacobianTable | None) -> np.ndarray:
        """(p, k) dq = alpha J# dp [rad] at each flagged step, before the ``max_step`` clip.

        Live runs return what they commanded; the others compute it now with ``table`` (table
        modes) or the J stored at the step (online modes)."""
        k = len(self.setup.joints)
        if self.live:
            return np.array(self._live_dq).reshape(-1, k)
        out = np.zeros((len(self._rows), k))
        for i, row in enumerate(self._rows):
            j = row[6]
            if j is None:  # a table mode: J from the table
                assert table is not None, "a table mode's corrections need its table"
                j = table.lookup(row[1])
            out[i] = _dq(j, row, self, alpha)
        return out

    def corrections(self, alpha: float, table: JacobianTable | None, *, minus_mean: bool = False
                    ) -> tuple[Corrections, np.ndarray]:
        """The correction points of this run (clipped to ``max_step``) and the mean dq (k,)
        before the clip (0 without any). With ``minus_mean``, each dq less the mean."""
        raw = self.raw_corrections(alpha, table)
        k = len(self.setup.joints)
        mean = raw.mean(axis=0) if len(raw) else np.zeros(k)
        step = self.cfg.max_step
        offsets = np.clip(raw - mean if minus_mean and len(raw) else raw, -step, step)
        times = np.array([r[0] for r in self._rows])
        return Corrections(self.setup.joints, times, offsets.reshape(-1, k)), mean


def _dq(j: np.ndarray, row: tuple, obs: Observer, alpha: float) -> np.ndarray:
    """dq = alpha J# dp (J# dp itself once |dp| < zeta) with the leg columns masked."""
    _, _, dp, norm, loaded, both, _ = row
    cfg = obs.cfg
    if obs.leg_columns.size and both:
        j = j.copy()
        j[:, obs.leg_columns] = 0.0
    elif obs.leg_columns.size and cfg.legs != "both":
        j = j.copy()
        j[:, obs.side_columns[loaded if cfg.legs == "swing" else 1 - loaded]] = 0.0
    inv = pinv(j) if cfg.inverse == "pinv" else damped_pinv(j, cfg.damping)
    qdot = inv @ dp
    return qdot if norm < cfg.zeta else alpha * qdot
