"""A run's summary: the yardstick's figures from its trace (the keys of ``counterbalance run --json``)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from sim.gait_metrics import gait_figures
from sim.motors import speed_peak
from sim.record import Trace
from sim.robot import Robot


@dataclass(frozen=True)
class Summary:
    """Summary of a run (the keys of ``counterbalance run --json``).

    Attributes:
        fzmp_episodes: Maximal runs of consecutive FZMP-flagged steps.
        fzmp_steps: Flagged steps.
        fzmp_time_s: Flagged time [s].
        min_margin_m: Smallest signed distance of the FZMP to the flat-sole polygon [m]
            (negative: outside, the worst imbalance of the run).
        fell: Whether the run ended in a fall.
        distance_m: Forward travel of the trunk along the ground's x axis [m].
        duration_s: Recorded time [s].
        steps: Recorded control steps.
        steps_taken: Foot touch-downs (``sim.gait_metrics``).
        heading_drift_deg: Heading change of the walk [deg] (``sim.gait_metrics``).
        foot_slip_m: Largest slide of a stance foot [m] (``sim.gait_metrics``).
        edge_time_s: Time the robot stood on an edge (the trace's ``edge``) in events of at
            least ``EDGE_EVENT_S`` [s].
        edge_events: Those events.
        max_sole_tilt_deg: Largest tilt from the ground of a sole whose foot carries load
            (``BalanceConfig.foot_load``) [deg].
        outcome: ``"completed"`` (played to the end), ``"fell"`` (a fall ended the run) or
            ``"fell_in_settle"`` (the robot fell while holding the start pose before the
            motion: the motion never started; ``fell`` is true too).
        peak_speed_rad_s: The fastest the run's targets command a joint [rad/s], relative to
            its motor's maxVelocity (``sim.motors.speed_peak``).
        peak_speed_joint: That joint.
        peak_speed_t_s: When [s].
        over_speed_joints: How many joints the targets command faster than their motor turns
            (0: the motion is within the robot's limits; the motors then lag behind).
        notes: Field -> why it has no value (null in JSON): ``min_margin_m`` when some step had
            no finite margin.
    """

    fzmp_episodes: int
    fzmp_steps: int
    fzmp_time_s: float
    min_margin_m: float | None
    fell: bool
    distance_m: float
    duration_s: float
    steps: int
    steps_taken: int = 0
    heading_drift_deg: float = 0.0
    foot_slip_m: float = 0.0
    edge_time_s: float = 0.0
    edge_events: int = 0
    max_sole_tilt_deg: float = 0.0
    outcome: str = "completed"
    peak_speed_rad_s: float = 0.0
    peak_speed_joint: str = ""
    peak_speed_t_s: float = 0.0
    over_speed_joints: int = 0
    notes: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The summary as strict JSON data (no NaN or infinity: a value that has none is None,
        its reason in ``notes``)."""
        return asdict(self)



def count_episodes(flag: np.ndarray) -> int:
    """Maximal runs of consecutive True values in a (steps,) bool array."""
    f = np.asarray(flag, dtype=bool)
    if f.size == 0:
        return 0
    return int(f[0]) + int(np.count_nonzero(f[1:] & ~f[:-1]))


EDGE_EVENT_S = 0.005
"""Shortest time on an edge that counts as an event [s]: the issue's yardstick; shorter ones are
the contact solver settling a corner."""


def runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The maximal runs of True in ``mask`` (steps,) bool: (r,) their first steps and (r,) their
    lengths [steps]."""
    e = np.asarray(mask, dtype=bool)
    change = np.flatnonzero(np.diff(np.concatenate(([False], e, [False])).astype(np.int8)))
    return change[::2], change[1::2] - change[::2]


def edge_events(edge: np.ndarray, dt: float) -> tuple[int, float]:
    """(events, time [s]) of maximal runs of ``edge`` (steps,) that last at least EDGE_EVENT_S."""
    if not np.asarray(edge).size:
        return 0, 0.0
    _, lengths = runs(edge)
    least = int(round(EDGE_EVENT_S / dt))
    kept = lengths[lengths >= least]
    return int(len(kept)), round(float(kept.sum()) * dt, 6)


def max_loaded_tilt(trace: Trace, foot_load_n: float) -> float:
    """Largest tilt [deg] of a sole whose foot carries more than ``foot_load_n`` [N]."""
    if not len(trace.t):
        return 0.0
    loaded = trace.foot_force > foot_load_n
    return round(float(np.max(np.where(loaded, trace.sole_tilt, 0.0))), 4)


OUTCOMES = ("completed", "fell", "fell_in_settle")
"""``Summary.outcome``'s values."""


def _min_margin(trace: Trace, notes: dict[str, str]) -> float | None:
    """The FZMP's smallest margin [m] (0 for no step; None, with its reason in ``notes``, when
    some step had no finite margin)."""
    steps = len(trace.t)
    margin = round(float(np.min(trace.fzmp_margin)), 12) if steps else 0.0
    if math.isfinite(margin):
        return margin
    unbounded = int(np.count_nonzero(~np.isfinite(trace.fzmp_margin)))
    notes["min_margin_m"] = (f"no finite value: at {unbounded} of {steps} steps no sole was to be flat "
                             "(the motion had both feet off the ground), so the FZMP had no polygon to be "
                             "measured against")
    return None


def summarize(trace: Trace, fell: bool, dt: float, robot: Robot | None = None,
              foot_load_n: float = 0.0, feet: np.ndarray | None = None, *,
              settle_fell: bool = False) -> Summary:
    """The run summary of a trace (with the gait figures when ``robot`` and ``trace.base`` are
    given; ``foot_load_n`` [N]: a foot carrying more is loaded, for the sole tilt; ``feet``:
    the sole sites' recorded positions, ``sim.gait_metrics.gait_figures``; ``settle_fell``:
    the robot fell before the motion started)."""
    steps = len(trace.t)
    notes: dict[str, str] = {}
    margin = _min_margin(trace, notes)
    if settle_fell:
        notes["outcome"] = ("the robot fell while holding the start pose for the settle before the motion; "
                            "the motion never started")
    speed: dict[str, Any] = {}  # the peak_speed_* fields
    if robot is not None and steps:
        peak = speed_peak(trace.t, trace.q_target, robot.spec.joint_names, robot.spec.motor_array("max_velocity"))
        speed = dict(peak_speed_rad_s=peak.speed_rad_s, peak_speed_joint=peak.joint, peak_speed_t_s=peak.t_s,
                     over_speed_joints=peak.over_joints)
    flagged = int(np.count_nonzero(trace.flag))
    events, edge_time = edge_events(trace.edge, dt)
    gait: dict[str, Any] = {}  # the gait figures' fields
    if robot is not None:
        fig = gait_figures(robot.model, trace, robot.qpos_index, robot.sole_sites, robot.frame.rotation, dt,
                           feet=feet)
        gait = dict(steps_taken=fig.steps_taken, heading_drift_deg=fig.heading_drift_deg,
                    foot_slip_m=fig.foot_slip_m)
    return Summary(
        fzmp_episodes=count_episodes(trace.flag),
        fzmp_steps=flagged,
        fzmp_time_s=round(flagged * dt, 6),
        # to 1e-12 m: the engines sum the wrenches in different orders (last-digit differences)
        min_margin_m=margin,
        fell=bool(fell or settle_fell),
        distance_m=float(trace.trunk[-1, 0] - trace.trunk[0, 0]) if steps else 0.0,
        duration_s=round(steps * dt, 6),
        steps=steps,
        **gait,
        edge_time_s=edge_time,
        edge_events=events,
        max_sole_tilt_deg=max_loaded_tilt(trace, foot_load_n),
        outcome="fell_in_settle" if settle_fell else "fell" if fell else "completed",
        **speed,
        notes=notes,
    )
