"""The optimiser's corrections: per joint a smooth offset curve (cubic-spline knots) plus a constant
lean, sampled at the motion's own via points, added to the motion and clipped to the joints'
ranges (and motor speed limits where the robot has them).

Two forms of curve (``CorrectionConfig.curve``):

- ``phase``: periodic over the gait cycle (the PLAY list's repeating pattern of SEQs, e.g.
  WALK_LEFT + WALK_RIGHT = 2 s), phase 0 where the first cycle starts, extended periodically over
  the whole motion: every step of a periodic walk gets the same correction, so a few knots
  describe the whole walk;
- ``time``: over the motion's time, either across the whole motion (free ends) or, for one-off
  events such as pushes, over a window around them (zero at the window's ends and outside it);
- ``via``: periodic over the gait cycle like ``phase``, but each parameter moves one via point of
  the cycle alone (the same via point of every cycle): the via point at or just before a phase
  where the regular run had an FZMP episode or stood on an edge. A kink or a jolt at one via point
  of a linear walk is what a smooth curve cannot undo (HOAP-2's walk, docs/results.md).

The offsets are linear in the parameters (``basis @ x``), so the basis is computed once and a
candidate costs one matrix product; the clip and the speed limit act on the sum afterwards.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from sim.counterbalance.shaping import played_seq
from sim.interpolate import Trajectory
from sim.robots import robot_spec
from sim.summary import runs

RAMP_S = 0.5
"""Every offset grows from 0 at t = 0 to its full value at this time [s] (a smoothstep): the run
starts from the motion's own first pose (a pose changed at t = 0 is where the robot is placed and
settles, and a lean there felled it), and the correction comes in without a jump."""
PUSH_LEAD_S = 0.3
"""A push's time window starts this long before its first push [s] (a posture to meet it)."""
PUSH_AFTER_S = 1.5
"""... and ends this long after its last push ends [s] (about a gait cycle of recovery)."""


@dataclass(frozen=True)
class Cycle:
    """A periodic part of a motion: ``start`` [s] of its first cycle, ``period`` [s], how many
    cycles are played back to back, and the SEQ ids of one cycle."""

    start: float
    period: float
    count: int
    seqs: tuple[str, ...]


def gait_cycle(spans) -> Cycle | None:
    """The longest run of a repeating pattern of played SEQs (``Keyframes.spans``): at least two
    repeats, each repeat of equal duration; None if the motion has no repeating pattern.

    Among patterns covering equally much time the shortest wins (L R L R: the cycle is L R).
    A corrected motion's later plays of a SEQ count as that SEQ (``shaping.played_seq``)."""
    ids = played_seq([s.seq for s in spans])
    best: tuple[float, int, Cycle] | None = None
    for p in range(1, len(ids) // 2 + 1):
        for start in range(len(ids) - 2 * p + 1):
            pattern = ids[start:start + p]
            count = 1
            while ids[start + count * p:start + (count + 1) * p] == pattern:
                count += 1
            if count < 2:
                continue
            durations = [spans[start + (c + 1) * p - 1].t_end - spans[start + c * p].t_start for c in range(count)]
            if max(durations) - min(durations) > 1e-6 * max(1.0, max(durations)):
                continue
            covered = sum(durations)
            key = (round(covered, 9), -p)
            if best is None or key > best[:2]:
                best = (key[0], key[1], Cycle(spans[start].t_start, durations[0], count, tuple(pattern)))
    return best[2] if best else None


@dataclass(frozen=True)
class CurveForm:
    """Where the curves live: ``kind`` "phase" (``cycle``) or "time" (``window`` (a, b) [s],
    ``local``: zero at the window's ends and outside it)."""

    kind: str
    cycle: Cycle | None = None
    window: tuple[float, float] = (0.0, 0.0)
    local: bool = False
    points: tuple[float, ...] = ()
    """``via``: the via points' phases in the cycle [s] (0 <= phase < period)."""

    def describe(self) -> str:
        if self.kind == "via":
            c = self.cycle
            assert c is not None  # a via form has its cycle (via_form)
            return (f"via: {len(self.points)} via points of the {c.period:g} s cycle {'+'.join(c.seqs)} "
                    f"(phases {', '.join(f'{p:g}' for p in self.points)} s)")
        if self.kind == "phase":
            c = self.cycle
            assert c is not None  # a phase form has its cycle (choose_form)
            return f"phase: periodic over the {c.period:g} s cycle {'+'.join(c.seqs)} from {c.start:g} s"
        a, b = self.window
        return f"time: {'local to' if self.local else 'over'} {a:g}..{b:g} s"


def choose_form(curve: str, spans, duration: float, pushes: Sequence = ()) -> CurveForm:
    """The curve form of ``CorrectionConfig.curve`` for a motion of ``spans`` lasting ``duration``
    [s], played with ``pushes`` (``sim.environment.Push``). "auto": a window around the pushes if
    there are any, else the gait cycle if the motion has one, else the whole motion's time."""
    cycle = gait_cycle(spans)
    if curve == "phase" or (curve == "auto" and not pushes and cycle is not None):
        if cycle is None:
            raise ValueError("curve 'phase': the motion has no repeating pattern of SEQs (a gait cycle)")
        return CurveForm("phase", cycle=cycle)
    if curve == "auto" and pushes:
        a = max(0.0, min(p.start_s for p in pushes) - PUSH_LEAD_S)
        b = min(duration, max(p.start_s + p.duration_s for p in pushes) + PUSH_AFTER_S)
        if b > a:
            return CurveForm("time", window=(a, b), local=True)
    return CurveForm("time", window=(0.0, duration))


def stands(times: np.ndarray, mask: np.ndarray, least_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The runs of true in ``mask`` (n,) bool at ``times`` (n,) [s] that last at least ``least_s``
    [s]: (e,) their onsets [s] and (e,) their durations [s] (steps of ``times[1] - times[0]``)."""
    t = np.asarray(times, dtype=float)
    first, length = runs(mask)
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    keep = length * dt >= least_s - 1e-12
    return t[first[keep]], length[keep] * dt


def via_form(spans, via_times: np.ndarray, events: np.ndarray, weights: np.ndarray, count: int) -> CurveForm:
    """The ``via`` form: the ``count`` via points of the gait cycle (of ``via_times`` (m,) [s],
    the motion's) with the most weight of events that each is the last one at or before (if
    fewer carry any weight, the rest are their neighbours: :func:`_neighbours`);
    ``events`` (e,) [s] and ``weights`` (e,) [s]: onsets and durations of the regular run's FZMP
    episodes and edge stands (:func:`stands`). Ties go to the earlier phase.

    Raises:
        ValueError: if the motion has no gait cycle, or no event falls in its cycles.
    """
    cycle = gait_cycle(spans)
    if cycle is None:
        raise ValueError("curve 'via': the motion has no repeating pattern of SEQs (a gait cycle)")
    t = np.asarray(via_times, dtype=float)
    end = cycle.start + cycle.count * cycle.period
    phases = np.unique(np.round(np.mod(t[(t >= cycle.start) & (t < end)] - cycle.start, cycle.period), 9))
    weight: dict[float, float] = {}
    for e, w in zip(np.asarray(events, dtype=float), np.asarray(weights, dtype=float), strict=True):
        if not cycle.start <= e < end:
            continue
        u = (e - cycle.start) % cycle.period
        before = phases[phases <= u + 1e-9]
        p = float(before[-1]) if len(before) else float(phases[-1])  # before the first: the cycle's last
        weight[p] = weight.get(p, 0.0) + float(w)
    if not weight:
        raise ValueError("curve 'via': the regular run has no episode or edge stand within the gait cycles")
    chosen = sorted(weight, key=lambda p: (-round(weight[p], 9), p))[:count]
    return CurveForm("via", cycle=cycle, points=tuple(sorted(chosen + _neighbours(phases, weight, count - len(chosen)))))


def _neighbours(phases: np.ndarray, weight: dict[float, float], count: int) -> list[float]:
    """``count`` via points of ``phases`` (sorted, the cycle's) next to the weighted ones: a via
    point ``d`` places before or after a weighted one scores its weight / (1 + d) (the best of
    them if several), so the heaviest event gets the most of its neighbours; ties go to the
    earlier phase. How an event develops over the via points around it (the landing before a
    stand, the push-off after it) is then searched too, where the events alone name fewer via
    points than ``count``."""
    if count <= 0:
        return []
    n, index = len(phases), {float(p): i for i, p in enumerate(phases)}
    score: dict[float, float] = {}
    for p, w in weight.items():
        i = index[p]
        for d in range(1, n):
            for j in ((i - d) % n, (i + d) % n):
                q = float(phases[j])
                if q not in weight:
                    score[q] = max(score.get(q, 0.0), w / (1 + d))
    return sorted(score, key=lambda q: (-round(score[q], 9), q))[:count]


def ramp(times: np.ndarray, ramp_s: float = RAMP_S) -> np.ndarray:
    """(m,) the smoothstep 0 -> 1 over [0, ``ramp_s``] [s] every offset is multiplied by."""
    u = np.clip(np.asarray(times, dtype=float) / ramp_s, 0.0, 1.0) if ramp_s > 0 else np.ones(len(times))
    return u * u * (3.0 - 2.0 * u)


def basis(times: np.ndarray, form: CurveForm, knots: int) -> np.ndarray:
    """(m, knots + 1) the offset at each time of ``times`` (m,) [s] per unit of each knot value,
    the last column the constant lean; every column ramped in (:func:`ramp`)."""
    t = np.asarray(times, dtype=float)
    return _shapes(t, form, knots) * ramp(t)[:, None]


def _shapes(t: np.ndarray, form: CurveForm, knots: int) -> np.ndarray:
    cols = np.zeros((len(t), knots + 1))
    cols[:, -1] = 1.0
    eye = np.eye(knots)
    if form.kind == "via":
        c = form.cycle
        assert c is not None and len(form.points) == knots  # via_form, and OffsetCurves' knots
        cols[:, -1] = 0.0  # no lean: a constant lean of the leg joints tipped every candidate
        u = np.mod(t - c.start, c.period)
        for k, p in enumerate(form.points):  # that via point of every cycle, nothing between
            cols[:, k] = np.isclose(u, p, atol=1e-6) | np.isclose(u, p + c.period, atol=1e-6)
        return cols
    if form.kind == "phase":
        c = form.cycle
        assert c is not None  # a phase form has its cycle (choose_form)
        u = np.mod((t - c.start) / c.period, 1.0)
        x = np.arange(knots + 1) / knots
        for k in range(knots):
            y = np.append(eye[k], eye[k, 0])  # periodic: the last knot is the first
            cols[:, k] = CubicSpline(x, y, bc_type="periodic")(u)
        return cols
    a, b = form.window
    if form.local:  # interior knots; zero value and slope at both ends, nothing outside
        x = np.linspace(a, b, knots + 2)
        inside = (t >= a) & (t <= b)
        for k in range(knots):
            y = np.concatenate(([0.0], eye[k], [0.0]))
            cols[inside, k] = CubicSpline(x, y, bc_type="clamped")(t[inside])
        return cols
    x = np.linspace(a, b, knots)
    for k in range(knots):
        cols[:, k] = CubicSpline(x, eye[k], bc_type="natural")(np.clip(t, a, b))
    return cols


def speed_limits(robot: str) -> np.ndarray | None:
    """(n,) the robot's motor speed limits [rad/s], joint-table order (``RobotSpec.motors``:
    ``maxVelocity``), or None if its description gives no motors."""
    spec = robot_spec(robot)
    if not getattr(spec, "motors", None):
        return None
    return np.array(spec.motor_array("max_velocity"), dtype=float)


def limit_speed(times: np.ndarray, base: np.ndarray, values: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """``values`` (m, k) [rad] at ``times`` (m,) with each interval's speed held to ``vmax`` (k,)
    [rad/s], or to the speed of ``base`` (m, k) (the motion without offsets) where that is faster:
    a correction never makes a joint faster than its motor or than the motion already was."""
    out = values.copy()
    dt = np.diff(times)
    cap = np.maximum(vmax[None, :] * dt[:, None], np.abs(np.diff(base, axis=0)))  # (m - 1, k)
    for i in range(1, len(out)):  # forward, then backward: within the cap both ways
        out[i] = np.clip(out[i], out[i - 1] - cap[i - 1], out[i - 1] + cap[i - 1])
    for i in range(len(out) - 2, -1, -1):
        out[i] = np.clip(out[i], out[i + 1] - cap[i], out[i + 1] + cap[i])
    return out


class OffsetCurves:
    """The offsets of ``joints`` on a trajectory: parameters -> the corrected trajectory.

    A parameter vector is ``len(joints)`` blocks of ``knots`` spline values and one lean [rad]
    each. ``traj`` is the motion as it plays (``motion_trajectory``); offsets are added at its
    via points (ramped in from t = 0, :data:`RAMP_S`)."""

    def __init__(self, traj: Trajectory, joints: Sequence[str], form: CurveForm, knots: int, robot: str) -> None:
        spec = robot_spec(robot)
        self.traj, self.joints, self.form, self.knots, self.robot = traj, tuple(joints), form, int(knots), spec.name
        self.columns = np.array([spec.index[j] for j in self.joints], dtype=int)
        self.basis = basis(traj.times, form, self.knots)  # (m, knots + 1)
        self.lower, self.upper = spec.lower[self.columns], spec.upper[self.columns]
        vmax = speed_limits(spec.name)
        self.vmax = None if vmax is None else vmax[self.columns]

    @property
    def size(self) -> int:
        return len(self.joints) * (self.knots + 1)

    def blocks(self, x: np.ndarray) -> np.ndarray:
        """(k, knots + 1) the parameters per joint."""
        return np.asarray(x, dtype=float).reshape(len(self.joints), self.knots + 1)

    def requested(self, x: np.ndarray) -> np.ndarray:
        """(m, k) the offsets before any clip [rad]."""
        return self.basis @ self.blocks(x).T

    def values(self, x: np.ndarray) -> np.ndarray:
        """(m, k) the corrected joints' values [rad]: the motion's plus the offsets, clipped to the
        joints' ranges and speeds."""
        base = self.traj.values[:, self.columns]
        new = np.clip(base + self.requested(x), self.lower, self.upper)
        if self.vmax is not None:
            new = np.clip(limit_speed(self.traj.times, base, new, self.vmax), self.lower, self.upper)
        return new

    def applied(self, x: np.ndarray) -> np.ndarray:
        """(m, k) the offsets the corrected motion holds [rad] (``values`` less the motion's)."""
        return self.values(x) - self.traj.values[:, self.columns]

    def trajectory(self, x: np.ndarray) -> Trajectory:
        """The corrected trajectory (whole body) of parameters ``x``."""
        values = self.traj.values.copy()
        values[:, self.columns] = self.values(x)
        return Trajectory(self.traj.times, values, method=self.traj.method)

    def extend(self, x: np.ndarray, joints: Sequence[str]) -> tuple[OffsetCurves, np.ndarray]:
        """Curves over ``joints`` (a superset) and ``x`` with zero blocks for the new joints."""
        new = OffsetCurves(self.traj, joints, self.form, self.knots, self.robot)
        carried = self.carry(x, new)
        if carried is None:
            raise ValueError(f"joints {list(joints)} do not hold every joint of {list(self.joints)}")
        return new, carried

    def carry(self, x: np.ndarray, other: OffsetCurves) -> np.ndarray | None:
        """``x`` as parameters of ``other`` (same form and knots): each joint's block where
        ``other`` has the joint, zeros for its other joints; None if ``x`` moves a joint that
        ``other`` does not have (then no parameters of ``other`` make the same motion)."""
        blocks = np.zeros((len(other.joints), self.knots + 1))
        for i, block in enumerate(self.blocks(x)):
            name = self.joints[i]
            if name in other.joints:
                blocks[other.joints.index(name)] = block
            elif np.any(block != 0.0):
                return None
        return blocks.reshape(-1)
