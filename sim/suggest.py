"""Which joints to correct: rank joint sets by how well their Jacobian columns can make the ZMP
corrections a run's flagged steps ask for (the thesis leaves the choice to the user, 6.3).

For a run played open loop, each flagged step i asks for a ZMP shift dp_i (the FZMP's shortest
way back into the flat soles, capped at ``max_dp`` as the loop caps it) and has a quasi-static
ZMP Jacobian J_i (2, 22) of every joint (``sim.jacobian.analytic_jacobian``, the support foot
held). A set S of joints can answer with dq = J_S^+ dp_i, which the loop would clip to
``max_step`` per joint and which the joint limits bound. The score of S is

    score(S) = sum_i s_i |J_S dq_i| / sum_i |dp_i|,   s_i = min(1, max_step / |dq_i|_inf, headroom_i)

the share of the asked-for correction S can deliver within one step's clip and its joints' room
to their limits (headroom_i: the largest fraction of dq_i that keeps every joint inside its range).
The leg columns the loop would not move are zeroed, as it does: both legs in double support,
and by default (``legs`` "swing") the support leg's. Also reported: the residual
share (what lies outside the span of S's columns), the median conditioning of J_S
(sigma_min / sigma_max; 0 for one column) and the median headroom.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import mujoco
import numpy as np

from sim.counterbalance.config import CorrectionConfig
from sim.counterbalance.observer import BOTH_LOADED_N
from sim.jacobian import JacobianSetup, analytic_jacobian
from sim.motion import Motion
from sim.robots import DEFAULT_ROBOT, robot_spec
from sim.runner import RunConfig, RunResult, run


@dataclass(frozen=True)
class Demand:
    """What a run's flagged steps ask for.

    Attributes:
        dp: (p, 2) ZMP corrections, capped at ``max_dp`` [m].
        jacobians: (p, 2, n) ZMP Jacobian of every joint, the robot's joint-table order [m/rad].
        q: (p, n) joint angles at the steps [rad].
        both_loaded: (p,) both feet carry load (the leg columns do not count then).
        loaded: (p,) 0 left / 1 right: the more loaded foot.
        run: The run.
        robot: The robot's name (``sim.robots``).
    """

    dp: np.ndarray
    jacobians: np.ndarray
    q: np.ndarray
    both_loaded: np.ndarray
    loaded: np.ndarray
    run: RunResult
    robot: str = DEFAULT_ROBOT


@dataclass(frozen=True)
class Ranked:
    """A joint set's score (module docstring) and what goes into it."""

    joints: tuple[str, ...]
    score: float
    residual: float
    conditioning: float
    headroom: float


def demand(motion: Motion, config: RunConfig, settings: CorrectionConfig | None = None) -> Demand:
    """Play ``motion`` and collect its flagged steps' corrections and Jacobians."""
    settings = settings or CorrectionConfig()
    robot = config.world(motion)
    res = run(motion, config, robot=robot)
    tr = res.trace
    model = robot.model
    n = robot.spec.n_joints
    setup = JacobianSetup.create(model, robot.spec.joint_names, robot.spec)
    feet = (model.body("left_foot").id, model.body("right_foot").id)
    d = mujoco.MjData(model)
    rows = [i for i in np.flatnonzero(tr.flag).tolist() if np.hypot(*tr.correction[i]) > 0.0]
    dp, jac, q, both, loaded = [], [], [], [], []
    for i in rows:
        d.qpos[:7] = tr.base[i]
        d.qpos[robot.qpos_index] = tr.q_actual[i]
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        support = feet[0] if tr.foot_force[i, 0] >= tr.foot_force[i, 1] else feet[1]
        jac.append(analytic_jacobian(model, d, setup, support, robot.frame.rotation))
        c = tr.correction[i]
        norm = float(np.hypot(*c))
        dp.append(c * min(1.0, settings.max_dp / norm))
        q.append(tr.q_actual[i])
        both.append(min(tr.foot_force[i]) > BOTH_LOADED_N)
        loaded.append(0 if tr.foot_force[i, 0] >= tr.foot_force[i, 1] else 1)
    return Demand(dp=np.array(dp).reshape(-1, 2), jacobians=np.array(jac).reshape(-1, 2, n),
                  q=np.array(q).reshape(-1, n), both_loaded=np.array(both, dtype=bool),
                  loaded=np.array(loaded, dtype=int), run=res, robot=robot.name)


def candidate_sets(candidates: tuple[str, ...], max_joints: int, robot: str | None = None
                   ) -> list[tuple[str, ...]]:
    """Every set of 1 .. ``max_joints`` of ``candidates`` (in ``robot``'s joint-table order)."""
    names = robot_spec(robot).joint_names
    unknown = [j for j in candidates if j not in names]
    if unknown:
        raise ValueError(f"unknown joint(s) {unknown} for robot {robot_spec(robot).name}; valid names "
                         f"are {', '.join(names)}")
    if not 1 <= max_joints <= len(candidates):
        raise ValueError(f"max_joints must be 1 .. {len(candidates)}, got {max_joints}")
    ordered = [j for j in names if j in candidates]
    return [s for k in range(1, max_joints + 1) for s in itertools.combinations(ordered, k)]


def score(joints: tuple[str, ...], need: Demand, max_step: float, legs: str = "swing") -> Ranked:
    """The score of one joint set (module docstring); ``legs`` as ``CorrectionConfig.legs``."""
    table = robot_spec(need.robot)
    cols = np.array([table.index[j] for j in joints])
    if not len(need.dp):
        return Ranked(joints, 0.0, 0.0, 0.0, 1.0)
    j = need.jacobians[:, :, cols].copy()  # (p, 2, k)
    # the leg columns the loop masks (sim.counterbalance.observer._dq): both legs in double
    # support, else the support leg's ("swing") or the swing leg's ("support")
    side = np.array([{"left_leg": 0, "right_leg": 1}.get(table.by_name[n].group, -1) for n in joints])
    if (side >= 0).any():
        masked = need.both_loaded[:, None] & (side >= 0)[None, :]
        if legs != "both":
            keep_side = need.loaded if legs == "swing" else 1 - need.loaded
            masked |= (side[None, :] == keep_side[:, None])
        j[np.broadcast_to(masked[:, None, :], j.shape)] = 0.0
    pinv = np.linalg.pinv(j)  # (p, k, 2)
    dq = np.einsum("pkd,pd->pk", pinv, need.dp)
    achieved = np.einsum("pdk,pk->pd", j, dq)
    lower, upper = table.lower[cols], table.upper[cols]
    q = need.q[:, cols]
    room = np.where(dq > 0, upper - q, q - lower)
    with np.errstate(divide="ignore", invalid="ignore"):
        head = np.where(np.abs(dq) > 0, np.clip(room, 0.0, None) / np.abs(dq), np.inf).min(axis=1)
        clip = np.where(np.abs(dq).max(axis=1) > 0, max_step / np.abs(dq).max(axis=1), np.inf)
    s = np.minimum(1.0, np.minimum(head, clip))
    asked = np.linalg.norm(need.dp, axis=1).sum()
    delivered = (s * np.linalg.norm(achieved, axis=1)).sum()
    residual = np.linalg.norm(need.dp - achieved, axis=1).sum()
    sv = np.linalg.svd(j, compute_uv=False)  # (p, min(2, k))
    cond = np.where(sv[:, 0] > 0, sv[:, -1] / np.where(sv[:, 0] > 0, sv[:, 0], 1.0), 0.0) if sv.shape[1] > 1 \
        else np.zeros(len(sv))
    return Ranked(joints, float(delivered / asked), float(residual / asked), float(np.median(cond)),
                  float(np.median(np.minimum(head, 1.0))))


def rank(need: Demand, sets: list[tuple[str, ...]], max_step: float, legs: str = "swing") -> list[Ranked]:
    """``sets`` best first (score, then conditioning, then fewer joints); empty when the run has
    no flagged step (nothing asks for a correction)."""
    if not len(need.dp):
        return []
    return sorted((score(s, need, max_step, legs) for s in sets),
                  key=lambda r: (-round(r.score, 9), -r.conditioning, len(r.joints)))


def default_candidates(robot: str | None = None) -> tuple[str, ...]:
    """Every joint of ``robot`` (QRIO if None) but the head's (its mass is too small to move the
    ZMP)."""
    spec = robot_spec(robot)
    return tuple(j for j in spec.joint_names if j not in spec.role("head"))
