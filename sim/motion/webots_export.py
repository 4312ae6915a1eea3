"""Export of a Motion to Webots' own ``.motion`` files (the text format:
``sim.motion.webots_format``; import: ``sim.motion.webots``).

Export (``webots_motion_bytes``) flattens the motion with ``Motion.keyframes`` from the robot's
initial pose, repeats unrolled (Webots has no repeat): one line a keyframe, the first at
``00:00:000`` (the start pose; left out when the first via point repeats it exactly, since
Webots holds the first pose from 0 anyway), ``*`` where the motion has one. The columns are
every motor of the robot: the DEFINEd joints in DEFINE order under their motor names, then
the robot's other joints in joint-table order at the value we hold them at (the START_POSE's,
else the initial pose), so that Webots commands every motor as we do. Values are written with
``repr`` (so reading them back gives the same floats), times as ``mm:ss:mmm``. Every keyframe
time must be a whole millisecond (within 1e-9 s) and at most ``99:59:999``. Reading an exported
``.motion`` file and exporting it again gives the same poses, values and ``*`` in the file's own
columns (the columns added are the robot's other motors).

Errors are ``sim.errors.MotionError`` with one line naming the file and, when it comes from a
line of the file, ``(line N)``.
"""

from __future__ import annotations

import os
import re

import numpy as np

from sim.errors import ExportTooLarge
from sim.files import atomic_write
from sim.motion.errors import _error
from sim.motion.model import Motion
from sim.motion.safe_input import MAX_FILE_BYTES
from sim.motion.webots_format import (
    _MAX_MS,
    WEBOTS_HEADER,
    WEBOTS_VERSION,
    _check_line_length,
    _format_ms,
)
from sim.robots import RobotSpec, robot_spec

__all__ = ["EXPORT_TOLERANCE", "SAMPLE_DECIMALS", "webots_motion_bytes", "write_webots_motion"]

_MOTOR_UNSAFE = re.compile("[,\r\n\x00]")

EXPORT_TOLERANCE = 5e-4
"""How far [rad] Webots' linear playback of an exported motion may be from the motion's own
interpolation at any millisecond, when that interpolation is not ``linear`` (the export then
adds poses between the via points until it is within this)."""

SAMPLE_DECIMALS = 6
"""Decimals of a sampled pose's values [rad] (5e-7 rad, far inside ``EXPORT_TOLERANCE``; the
via points of a ``linear`` motion are written exactly)."""


def webots_motion_bytes(motion: Motion, *, interp: str | None = None,
                        tolerance: float = EXPORT_TOLERANCE) -> bytes:
    """Serialize to a Webots ``.motion`` file (UTF-8, LF line ends); see the module docstring.

    Args:
        motion: The motion.
        interp: The interpolation the motion plays with here (``sim.interpolate.METHODS``);
            None: the one it records, else ``simple``. Webots plays straight lines between
            poses, so for ``linear`` the poses are the via points (with their ``*``), and for any
            other the via points and, between them, the fewest whole-millisecond samples of
            that interpolation with which Webots' straight lines stay within ``tolerance``
            [rad] of it at every millisecond (every motor commanded: such a playback commands
            every joint at every step).

    Raises:
        MotionError: a joint without a Webots motor, a keyframe time that is not a whole
            millisecond or is after 99:59:999, or a line too long for Webots' reader.
    """
    if not isinstance(motion, Motion):
        raise TypeError(f"webots_motion_bytes needs a Motion, got {type(motion).__name__}")
    spec = robot_spec(motion.robot)
    method = interp or motion.interp or "simple"
    joints, motors = _columns(motion, spec)
    keyframes = motion.keyframes(spec.pose())
    ms = _whole_milliseconds(motion, keyframes.times.tolist())
    columns = [spec.index[j] for j in joints]
    if method == "linear":
        assert keyframes.commanded is not None  # Keyframes.__post_init__ sets it
        q, commanded = keyframes.q[:, columns], keyframes.commanded[:, columns]
    else:
        ms, q = _sampled(keyframes.trajectory(method), ms, tolerance)
        q = np.round(q[:, columns], SAMPLE_DECIMALS) + 0.0  # ("+ 0.0": no "-0.0" written)
        commanded = np.ones(q.shape, dtype=bool)
    rows = list(range(len(ms)))
    if len(rows) > 1 and np.array_equal(q[0], q[1]) and np.array_equal(commanded[0], commanded[1]):
        rows = rows[1:]  # the start pose repeated by the first via point: Webots holds it from 0
    data = _text(motors, [(ms[row], q[row].tolist(), commanded[row].tolist()) for row in rows],
                 motion.source)
    if len(data) > MAX_FILE_BYTES:  # the readers' limit: what we write must read back
        raise ExportTooLarge(str(_error(
            motion.source, f"the .motion file would be {len(data)} bytes ({len(rows)} poses of {method}), over "
            f"the {MAX_FILE_BYTES}-byte limit (MAX_FILE_BYTES); export it as linear (its via points "
            "alone) or a shorter motion")), len(data))
    return data


def _columns(motion: Motion, spec: RobotSpec) -> tuple[list[str], list[str]]:
    """The exported joints (the DEFINEd ones, then the robot's others in joint-table order) and
    their Webots motor names, one a column; a MotionError for a joint without a writable one."""
    joints = list(motion.joints) + [j for j in spec.joint_names if j not in motion.joints]
    motors: list[str] = []
    for joint in joints:
        motor = spec.webots_motors.get(joint)
        if not motor:
            raise _error(motion.source, f"has no Webots motor for robot {spec.name}",
                         part="DEFINE" if joint in motion.joints else None, joint=joint)
        if _MOTOR_UNSAFE.search(motor) or motor in motors:
            raise _error(motion.source, f"Webots motor name {motor!r} cannot be written as a column",
                         part="DEFINE" if joint in motion.joints else None, joint=joint)
        motors.append(motor)
    return joints, motors


def _text(motors: list[str], poses: list[tuple[int, list[float], list[bool]]], source: str) -> bytes:
    """The file: the header, then one line per pose (ms, values [rad], commanded), ``Pose1``,
    ``Pose2``, ...; values ``repr``, ``*`` where not commanded. Lines are checked against
    ``MAX_LINE_BYTES`` in order."""
    lines = [",".join([WEBOTS_HEADER, WEBOTS_VERSION, *motors])]
    for k, (ms, values, commanded) in enumerate(poses, start=1):
        text = ",".join(repr(v) if c else "*" for v, c in zip(values, commanded))
        lines.append(f"{_format_ms(ms)},Pose{k},{text}")
    for number, line in enumerate(lines, start=1):
        _check_line_length(line, number, source)
    return ("\n".join(lines) + "\n").encode("utf-8")


def _whole_milliseconds(motion: Motion, times: list[float]) -> list[int]:
    """The keyframe times [s] as whole milliseconds, or a MotionError naming the via point."""
    out = []
    for row, t in enumerate(times):
        ms = round(t * 1000)
        if abs(t - ms / 1000) > 1e-9 or ms > _MAX_MS:
            seq_id, point = _point_of_row(motion, row)
            problem = (f"via point {point} is at {t!r} s from the motion start, not a whole "
                       "millisecond (Webots .motion times have 1 ms resolution)"
                       if abs(t - ms / 1000) > 1e-9 else
                       f"via point {point} is at {t!r} s from the motion start, after the "
                       f"latest time a .motion file can write ({_format_ms(_MAX_MS)})")
            raise _error(motion.source, problem, seq=seq_id)
        out.append(ms)
    return out


def _sampled(traj, knots_ms: list[int], tolerance: float) -> tuple[list[int], np.ndarray]:
    """Poses (ms, values (k, n)) of ``traj`` at ``knots_ms`` and at as few more whole
    milliseconds as keep straight lines between them within ``tolerance`` [rad] of ``traj``
    at every millisecond: each round adds, in every interval still off by more, its worst
    millisecond."""
    grid = np.arange(knots_ms[-1] + 1)
    target = traj.sample(grid / 1000.0)
    knots = np.unique(np.asarray(knots_ms))
    for _ in range(64):
        if len(knots) == len(grid):
            break
        a = np.clip(np.searchsorted(knots, grid, side="right") - 1, 0, len(knots) - 2)
        k0, k1 = knots[a], knots[a + 1]
        w = ((grid - k0) / (k1 - k0))[:, None]
        line = target[k0] + w * (target[k1] - target[k0])
        err = np.abs(line - target).max(axis=1)
        worst = np.maximum.reduceat(err, knots[:-1])
        if not (worst > tolerance).any():
            break
        add = [int(knots[i] + np.argmax(err[knots[i]:knots[i + 1]])) for i in np.flatnonzero(worst > tolerance)]
        knots = np.union1d(knots, add)
    return knots.tolist(), target[knots]


def _point_of_row(motion: Motion, row: int) -> tuple[str, int]:
    """Keyframe row (>= 1) -> (SEQ id, via point index), repeats unrolled."""
    by_id = {s.id: s for s in motion.sequences}
    first = 1
    for item in motion.play_order():
        seq = by_id[item.seq]
        for _r in range(item.repeat):
            if row < first + seq.n_points:
                return seq.id, row - first
            first += seq.n_points
    raise IndexError(row)


def write_webots_motion(motion: Motion, path: str | os.PathLike[str], *, interp: str | None = None) -> None:
    """Write a Webots ``.motion`` file atomically (``sim.files.atomic_write``: temp file, fsync,
    ``os.replace``; ``interp`` as in ``webots_motion_bytes``). On any error the previous file is
    untouched. OS errors are raised as MotionError naming the path."""
    target = os.fspath(path)
    data = webots_motion_bytes(motion, interp=interp)  # serialize first: a failure here touches no file at all
    try:
        atomic_write(target, data)
    except OSError as exc:
        raise _error(target, f"cannot write file: {exc.strerror or exc}") from None
