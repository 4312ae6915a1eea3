"""A motion as JSON-ready data and back (the API's and the view's representation).

``motion_to_data`` gives::

    {"robot": "qrio" | "hoap2" ...,             (the motion's robot; absent on input: QRIO)
     "interp": "linear" | ... | null,            (the interpolation it records; null: the run's)
     "joints": [...DEFINE order...],
     "sequences": [{"id", "comment", "time_type": "explicit" | "interval",
                    "times": [s, from the SEQ start], "intervals": [s] | null,
                    "values": {joint: [rad or null, one per via point]}}],  (null: Webots' '*')
     "play": [{"seq", "repeat"}] | null,        (as written; null: each SEQ once, in order)
     "start_pose": {joint: rad or null} | null,  (START_POSE: the pose at t = 0 for these joints)
     "play_order": [{"seq", "repeat"}],          (what is played)
     "duration_s": total played time,
     "speed": {"interp", "joint", "t_s", "speed_rad_s", "limit_rad_s", "over_joints"}}
                                                 (the fastest it commands a joint, played with
                                                 its interpolation, against that joint's motor)

``motion_from_data`` builds and validates a ``sim.motion.Motion`` from the same shape (``times``
is used for explicit SEQs, ``intervals`` for interval ones; ``play_order`` and ``duration_s`` are
ignored, as is ``speed``). Invalid content raises ``MotionError`` with the motion reader's
messages.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sim.errors import MotionError
from sim.motion import Motion, PlayItem, Sequence
from sim.robots import DEFAULT_ROBOT


def motion_to_data(motion: Motion) -> dict[str, Any]:
    return {
        "robot": motion.robot,
        "interp": motion.interp,
        "joints": list(motion.joints),
        "sequences": [{"id": s.id, "comment": s.comment, "time_type": s.time_type,
                       "times": list(s.times),
                       "intervals": list(s.intervals) if s.intervals is not None else None,
                       "values": {name: list(v) for name, v in s.values.items()}}
                      for s in motion.sequences],
        "play": ([{"seq": p.seq, "repeat": p.repeat} for p in motion.play]
                 if motion.play is not None else None),
        "start_pose": dict(motion.start_pose) if motion.start_pose else None,
        "play_order": [{"seq": p.seq, "repeat": p.repeat} for p in motion.play_order()],
        "duration_s": motion.duration(),
        "speed": speed_of(motion),
    }


def speed_of(motion: Motion, interp: str | None = None) -> dict[str, Any]:
    """The fastest ``motion`` commands a joint, played with ``interp`` (None: the one it
    records, else simple), against that joint's motor (``sim.motors.speed_peak``)."""
    from sim.motors import speed_peak
    from sim.robots import robot_spec
    from sim.runner import RunConfig, motion_targets

    interp = interp or motion.interp or "simple"
    spec = robot_spec(motion.robot)
    t, q = motion_targets(motion, RunConfig(interp=interp, tail_s=0.0), spec.timestep)
    peak = speed_peak(t, q, spec.joint_names, spec.motor_array("max_velocity"))
    return {"interp": interp, "joint": peak.joint, "t_s": peak.t_s, "speed_rad_s": peak.speed_rad_s,
            "limit_rad_s": peak.limit_rad_s, "over_joints": peak.over_joints}


def _zero(values):
    """The numbers of ``values`` with -0.0 as 0.0 (one zero, as the settings store it); anything
    else is left for the motion's own validation to name."""
    return [v + 0.0 if isinstance(v, float) else v for v in values] if isinstance(values, list) else values


def motion_from_data(data: Mapping[str, Any], *, source: str) -> Motion:
    """Build a validated Motion. Raises MotionError naming ``source``, the SEQ and the joint."""
    sequences = []
    for i, seq in enumerate(data["sequences"]):
        sid = seq["id"]
        comment = seq.get("comment") or ""
        values = {joint: _zero(v) for joint, v in seq["values"].items()}
        if seq.get("time_type", "explicit") == "interval":
            intervals = seq.get("intervals")
            if not intervals:
                raise MotionError(f"{source}: SEQ {sid!r}: an interval TIME_DEF needs 'intervals' "
                                  f"(sequences[{i}].intervals)")
            sequences.append(Sequence.interval(sid, intervals, values, comment))
        else:
            times = seq.get("times")
            if times is None:
                raise MotionError(f"{source}: SEQ {sid!r}: an explicit TIME_DEF needs 'times' "
                                  f"(sequences[{i}].times)")
            sequences.append(Sequence.explicit(sid, times, values, comment))
    play = data.get("play")
    items = None if play is None else tuple(PlayItem(p["seq"], p.get("repeat", 1)) for p in play)
    start = data.get("start_pose")
    start = {joint: v + 0.0 if isinstance(v, float) else v for joint, v in start.items()} if start else start
    return Motion(tuple(data["joints"]), tuple(sequences), items, source=source,
                  start_pose=dict(start) if start else None, robot=data.get("robot") or DEFAULT_ROBOT,
                  interp=data.get("interp"))
