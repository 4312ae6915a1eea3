"""What the counterbalance watches during a run: the (q_a, J) of the learning table
(``sim.counterbalance.jacobian_table``; J from ``sim.counterbalance.jacobian_source``) and the
flagged steps whose corrections shape the next motion (thesis sections 4.4.1-4.4.2)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sim.counterbalance.config import CorrectionConfig
from sim.counterbalance.jacobian_source import JacobianSource
from sim.counterbalance.jacobian_table import JacobianTable
from sim.jacobian import JacobianSetup, damped_pinv, pinv
from sim.robot import Robot

BOTH_LOADED_N = 10.0
"""Both feet carry more than this [N]: the legs close a chain through the ground, and one leg
joint alone cannot sway the body without fighting the other leg (correcting exp2's hip rolls in
double support threw the robot every time)."""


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
