"""From recorded corrections to a new motion: pooling, lead, spreading, Figure B.3's merge,
the held lean, and the corrected motion as a Figure 4.1 file that plays exactly as the loop ran it."""

from __future__ import annotations

import math
import re

import numpy as np

from sim.counterbalance.config import CorrectionConfig
from sim.counterbalance.observer import Corrections
from sim.interpolate import Trajectory  # noqa: F401  (the type these functions take)
from sim.motion import Motion, PlayItem, Sequence, motion_to_bytes, parse_motion
from sim.robots import RobotSpec, robot_spec


def motion_trajectory(motion: Motion, interp: str = "simple") -> tuple[Trajectory, tuple]:
    """The whole-body trajectory of a motion from its robot's initial pose, and its played spans."""
    keys = motion.keyframes(robot_spec(motion.robot).pose())
    return keys.trajectory(interp), keys.spans


def limits(q: np.ndarray, robot: str | RobotSpec | None = None) -> np.ndarray:
    """``q`` (..., n) [rad] clipped to the robot's joint limits (QRIO's Table 3.3 if None)."""
    spec = robot_spec(robot)
    return np.clip(q, spec.lower, spec.upper)


def shape(corr: Corrections, settings: CorrectionConfig, dt: float) -> Corrections:
    """Pool the correction points (``spacing``) and move them ``lead`` earlier (not before ``dt``)."""
    corr = corr.pooled(settings.spacing)
    if settings.lead > 0 and len(corr.times):
        corr = Corrections(corr.joints, np.maximum(corr.times - settings.lead, dt),
                           corr.offsets).pooled(settings.spacing)
    return corr


def single_support_legs(corr: Corrections, flat: np.ndarray, leg_columns: np.ndarray,
                        dt: float) -> Corrections:
    """Drop the leg joints' part of correction points that land where both soles are scheduled
    flat (``flat`` (steps, 2) bool, the run's schedule): there one leg joint alone cannot sway
    the body (``CorrectionConfig.leg_double`` = "drop")."""
    if not leg_columns.size or not len(corr.times):
        return corr
    idx = np.clip(np.round(corr.times / dt).astype(int), 0, len(flat) - 1)
    both = flat[idx].all(axis=1)
    offsets = corr.offsets.copy()
    offsets[np.ix_(both, leg_columns)] = 0.0
    return Corrections(corr.joints, corr.times, offsets)


def merge(traj: Trajectory, corr: Corrections, width: float = 0.0, cap: float = math.inf,
          robot: str | RobotSpec | None = None) -> Trajectory:
    """MG -> MG': Figure B.3's adjustment with the correction via points, within joint limits.

    With ``width`` > 0 [s] each correction is also spread over the motion's own via points
    within ``width`` of it by a raised-cosine weight (1 at the correction, 0 at ``width``), so a
    correction on a motion with via points every 40 ms is a lean, not a 40 ms blip. ``cap``
    [rad] bounds the summed offset of overlapping spread corrections at any via point.
    """
    if len(corr.times) == 0:
        return traj
    spec = robot_spec(robot)
    cols = [spec.index[j] for j in corr.joints]
    keep = corr.times < traj.times[-1]
    tc, off = corr.times[keep], corr.offsets[keep]
    if len(tc) == 0:
        return traj
    base = traj
    if width > 0:
        # Spread first (on the motion's own via points), then merge the correction points on the
        # spread motion so they keep exactly their own offset on top of their neighbours' share.
        values = traj.values.copy()
        d = np.abs(traj.times[:, None] - tc[None, :])  # (m, p)
        w = np.where(d < width, 0.5 * (1 + np.cos(np.pi * d / width)), 0.0)
        values[:, cols] += np.clip(w @ off, -cap, cap)
        base = traj.with_values(limits(values, spec))
        dc = np.abs(tc[:, None] - tc[None, :])
        share = np.where(dc < width, 0.5 * (1 + np.cos(np.pi * dc / width)), 0.0)
        off = np.clip(share @ off, -cap, cap) - base.sample(tc)[:, cols] + traj.sample(tc)[:, cols]
    dq = np.zeros((len(tc), traj.values.shape[1]))
    dq[:, cols] = off
    adjusted = base.adjust(tc, dq)
    return adjusted.with_values(limits(adjusted.values, spec))


def lean(traj: Trajectory, joints: tuple[str, ...], offset: np.ndarray,
         robot: str | RobotSpec | None = None) -> Trajectory:
    """``traj`` with a constant ``offset`` (k,) [rad] on ``joints`` at every via point, t = 0
    included, within joint limits: a held posture change (``CorrectionConfig.lean``)."""
    spec = robot_spec(robot)
    values = traj.values.copy()
    values[:, [spec.index[j] for j in joints]] += offset
    return traj.with_values(limits(values, spec))


def to_motion(traj: Trajectory, spans, template: Motion) -> Motion:
    """A Figure 4.1 motion of ``traj`` for ``template``'s robot: one SEQ per played SEQ instance,
    all its joints, and a START_POSE for the joints whose t = 0 value is not the initial pose
    (a held lean); ``*`` where ``traj`` does not command a joint, and ``template``'s recorded
    interpolation."""
    spec = robot_spec(template.robot)
    names = spec.joint_names
    times = traj.times
    values = traj.values.astype(object)
    if traj.commanded is not None:
        values[~traj.commanded] = None
    seqs, play_ids = [], []
    count: dict[str, int] = {}
    for span in spans:
        count[span.seq] = count.get(span.seq, 0) + 1
        sid = played_id(span.seq, count[span.seq])
        sel = (times > span.t_start + 1e-9) & (times <= span.t_end + 1e-9)
        rel = tuple(float(round(t - span.t_start, 9)) for t in times[sel])
        vals = {name: tuple(values[sel, k]) for k, name in enumerate(names)}
        seqs.append(Sequence.explicit(sid, rel, vals, comment=template.sequence(span.seq).comment))
        play_ids.append(sid)
    q0 = spec.pose()
    start = {name: values[0, k] for k, name in enumerate(names) if values[0, k] is None or values[0, k] != q0[k]}
    return Motion(joints=names, sequences=tuple(seqs), play=tuple(PlayItem(s) for s in play_ids),
                  start_pose=start or None, robot=spec.name, interp=template.interp)


def played_id(seq: str, k: int) -> str:
    """The SEQ id :func:`to_motion` writes for the ``k``-th play (1, 2, ...) of SEQ ``seq``: the
    first keeps its id, a later one is "seq_k"."""
    return seq if k == 1 else f"{seq}_{k}"


_PLAYED_ID = re.compile(r"(.+)_([0-9]+)")


def played_seq(ids) -> list[str]:
    """The SEQ each id of a PLAY list plays, undoing :func:`played_id`: "S_k" (k >= 2) counts as
    "S" when "S" is played too, so that a corrected walk has the gait cycle of the walk it
    corrects (``sim.correct.curves.gait_cycle``) and can be optimised again. Other ids are their
    own."""
    played = set(ids)
    out = []
    for sid in ids:
        m = _PLAYED_ID.fullmatch(sid)
        out.append(m.group(1) if m and int(m.group(2)) >= 2 and m.group(1) in played else sid)
    return out


def as_played(traj: Trajectory, spans, template: Motion) -> tuple[Motion, Trajectory]:
    """The motion file of ``traj`` and the trajectory that file plays (read back from its XML).

    The loop plays the second, so a saved corrected motion reproduces its run exactly; the two
    differ from ``traj`` only by the file's via-point times, rounded to 1 ns."""
    motion = parse_motion(motion_to_bytes(to_motion(traj, spans, template)), source="<corrected>")
    played, _ = motion_trajectory(motion, traj.method)
    return motion, played
