"""Make a walk: plan, preview-control CoM, whole-body IK, and write it as Figure 4.1 via points.

The written motion has a FIRST_STEP (from standing: the weight shift and the first, right, step),
one steady left and one steady right step (WALK_LEFT, WALK_RIGHT) taken from the middle of the
walk and repeated through the PLAY order, and a LAST_STEP (the remaining step, the closing step
and standing still). The steady steps are valid for every repetition because in the steady
state of a periodic footstep plan the joint angles repeat: they depend on the feet and CoM
relative to each other, not on how far the robot has walked.

Via points are written every ``via_dt`` (default 40 ms). With Appendix B's simple cubic the
joints stop at every via point, so the spacing must be short next to the servo's response
(kv/kp = 20 ms, bandwidth near 10 Hz): 40 ms keeps the interpolated targets within a few
milliradians of the IK solution while a step of 0.8 s still needs only 20 via points per joint.
Values are rounded to 1e-5 rad, so the same parameters give the same file byte for byte.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np

from sim.gait.ik import solve_plan
from sim.gait.plan import GaitParams, GaitPlan, _smooth, plan_walk, static_com
from sim.gait.preview import preview_gains, track
from sim.motion import Motion, PlayItem, Sequence, motion_to_bytes
from sim.robot import Robot

DECIMALS = 5


@dataclass(frozen=True)
class Walk:
    """A generated walk.

    Attributes:
        motion: The motion in Figure 4.1 form.
        plan: The footstep plan it came from.
        com: (n, 3) planned CoM [m].
        q: (n, joints) IK joint angles at the plan's samples [rad].
        ik_error: Worst IK task error [m].
    """

    motion: Motion
    plan: GaitPlan
    com: np.ndarray
    q: np.ndarray
    ik_error: float


def _rest_geometry(robot: Robot, q0: np.ndarray) -> tuple[float, float, float]:
    """Sole-centre x [m], sole height [m] and CoM (x, z) of the initial pose standing."""
    data = mujoco.MjData(robot.model)
    robot.place(data, q0)
    sole = data.site_xpos[robot.sole_sites[0]]
    com = data.subtree_com[1]
    return float(sole[0]), float(com[0]), float(com[2])


def make_walk(params: GaitParams, robot: str | None = None) -> Walk:
    """Generate the walk of ``params`` for ``robot`` (QRIO if None; deterministic)."""
    loaded = Robot.load(0.0, robot)
    q0 = loaded.spec.pose()
    sole_x, com_x0, com_z0 = _rest_geometry(loaded, q0)
    plan = plan_walk(params)
    shift = np.array([sole_x, 0.0, 0.0])
    left, right = plan.left + shift, plan.right + shift
    zref = plan.zmp_ref + shift[:2]
    z_c = params.com_height or com_z0
    if params.preview:
        gains = preview_gains(params.dt, z_c)
        cx, _ = track(gains, zref[:, 0], com_x0)
        cy, _ = track(gains, zref[:, 1], 0.0)
        com_xy = np.stack((cx, cy), axis=1)
    else:
        com_xy = static_com(zref, params.dt)
    com = np.column_stack((com_xy, _com_height(plan, com_z0, z_c)))
    ik = solve_plan(loaded, q0, left, right, com, torso=params.torso,
                    max_step=max_step(loaded.spec, params.dt, params.interp))
    motion = _to_motion(plan, ik.q, params, loaded.spec.joint_names, loaded.name)
    return Walk(motion=motion, plan=plan, com=com, q=ik.q, ik_error=ik.max_error)


INTERP_PEAK = {"simple": 1.5, "linear": 1.0}
"""Peak over mean speed between two via points: Appendix B's simple cubic (3/2: zero speed at
both ends), Webots' straight line (1)."""

SPEED_MARGIN = 0.95
"""The share of each motor's maxVelocity a generated walk may command."""


def max_step(robot, dt: float, interp: str = "simple") -> np.ndarray:
    """(n,) the most each joint may turn in one plan sample of ``dt`` [s]: its motor's
    maxVelocity x ``SPEED_MARGIN`` / ``INTERP_PEAK[interp]``, so the written via points, played
    with ``interp``, never command a joint faster than its motor turns."""
    return robot.motor_array("max_velocity") * SPEED_MARGIN / INTERP_PEAK[interp] * dt


def _com_height(plan: GaitPlan, z_rest: float, z_c: float) -> np.ndarray:
    """(n,) CoM height [m]: from the initial pose's ``z_rest`` to the walk's ``z_c`` over the
    standing time before the first step (minimum jerk), then constant.

    A ``com_height`` below the initial pose's (a deeper crouch, so that the legs reach the
    footprints of a long step) is thus reached gradually, not in the first via point; the vertical
    acceleration it needs (under 6 z / prep_s^2, 0.1 m/s^2 for 16 mm in 1 s) is negligible next to
    g, so the cart-table model at constant ``z_c`` still holds. Without ``com_height`` the height is
    ``z_rest`` throughout, exactly as before.
    """
    z = np.full(len(plan.t), z_c)
    if z_c != z_rest:
        z += (z_rest - z_c) * (1.0 - _smooth(plan.t / plan.params.prep_s))
    return z


def _samples(q: np.ndarray, dt: float, t_start: float, t_end: float, via_dt: float):
    """Via-point times (from ``t_start``) and rounded joint rows over (t_start, t_end]."""
    count = int(round((t_end - t_start) / via_dt))
    times = tuple(round(via_dt * (j + 1), 6) for j in range(count))
    rows = [q[int(round((t_start + tt) / dt))] for tt in times]
    return times, np.round(np.array(rows), DECIMALS)


def _sequence(seq_id: str, comment: str, names: tuple[str, ...], times, rows) -> Sequence:
    values = {name: tuple(float(v) for v in rows[:, k]) for k, name in enumerate(names)}
    return Sequence.explicit(seq_id, times, values, comment=comment)


def _to_motion(plan: GaitPlan, q: np.ndarray, params: GaitParams, names: tuple[str, ...],
               robot: str) -> Motion:
    steps = plan.steps
    dt, via = params.dt, params.via_dt
    first = steps[0]
    m = max(2, 2 * (params.steps // 4))  # a steady left step (even index: left swing)
    if m + 1 >= params.steps:
        m = params.steps - 2 if params.steps % 2 == 0 else params.steps - 1
    left_step, right_step = steps[m - 1], steps[m]  # steps are 1-based in the text, 0-based here
    if left_step.swing != "left" or right_step.swing != "right":
        raise AssertionError("steady-step selection picked the wrong swing sides")
    seqs = [
        _sequence("FIRST_STEP", "Start from standing: shift onto the left foot; right leg forward", names,
                  *_samples(q, dt, 0.0, first.t_end, via)),
        _sequence("WALK_LEFT", "Steady step: left leg swings forward", names,
                  *_samples(q, dt, left_step.t_start, left_step.t_end, via)),
        _sequence("WALK_RIGHT", "Steady step: right leg swings forward", names,
                  *_samples(q, dt, right_step.t_start, right_step.t_end, via)),
    ]
    last_start = steps[params.steps - 1].t_end
    seqs.append(_sequence("LAST_STEP", "Closing step beside the leading foot, then stand", names,
                          *_samples(q, dt, last_start, plan.t[-1], via)))
    play = [PlayItem("FIRST_STEP")]
    for k in range(2, params.steps + 1):
        play.append(PlayItem("WALK_LEFT" if steps[k - 1].swing == "left" else "WALK_RIGHT"))
    play.append(PlayItem("LAST_STEP"))
    return Motion(joints=names, sequences=tuple(seqs), play=tuple(play), robot=robot,
                  interp=None if params.interp == "simple" else params.interp)


def walk_bytes(walk: Walk, command: str) -> bytes:
    """The motion file, with the command that made it.

    The command goes in FIRST_STEP's ``comment`` attribute (Figure 4.1's comment), because an
    XML comment cannot hold the double hyphens of its options; an XML comment points there.
    """
    seqs = list(walk.motion.sequences)
    first = seqs[0]
    seqs[0] = Sequence.explicit(first.id, first.times, dict(first.values),
                                comment=f"{first.comment}. Generated by: {command}")
    body = motion_to_bytes(replace(walk.motion, sequences=tuple(seqs)))
    decl, rest = body.split(b"\n", 1)
    note = b"<!-- Made by the gait generator; the exact command is in FIRST_STEP's comment. -->"
    return decl + b"\n" + note + b"\n" + rest
