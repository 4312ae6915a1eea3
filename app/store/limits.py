"""How big a stored motion may be: what is written must be readable and sendable back, its
XML and its Webots export both within ``sim.motion.MAX_FILE_BYTES``."""

from __future__ import annotations

import math

from app.errors import TooLarge
from sim.errors import MotionError
from sim.motion import MAX_FILE_BYTES, Motion


def check_stored_size(name: str, raw: bytes, motion: Motion) -> None:
    """TooLarge (413) unless what would be stored can be read back and sent back: the file's
    bytes and the motion's Webots export (``GET .../webots``) both within ``MAX_FILE_BYTES``, the
    limit of every read and every upload. A serialization can be several times its source (a
    Webots file's ``*`` become values; repeats are unrolled in an export), so the bytes written
    are what is checked, not the request's."""
    if len(raw) > MAX_FILE_BYTES:
        raise TooLarge(f"motion {name!r} would be stored as {len(raw)} bytes of XML, over the "
                       f"{MAX_FILE_BYTES}-byte limit of every read (MAX_FILE_BYTES); nothing was written")
    from sim.errors import ExportTooLarge
    from sim.motion.webots_export import webots_motion_bytes

    if _webots_bound(motion) <= MAX_FILE_BYTES:
        return  # the export's longest possible size fits: no need to make it
    try:
        size = len(webots_motion_bytes(motion))
    except ExportTooLarge as exc:
        size = exc.size
    except MotionError:  # a motion Webots cannot express (e.g. sub-millisecond times): no export
        return
    if size > MAX_FILE_BYTES:
        raise TooLarge(f"motion {name!r}: its Webots export would be {size} bytes, over the "
                       f"{MAX_FILE_BYTES}-byte upload limit, so it could not be uploaded again; "
                       "nothing was written")


def _webots_bound(motion: Motion) -> int:
    """The most bytes ``webots_motion_bytes(motion)`` can be: a line per keyframe (the start
    pose and every played via point, repeats unrolled), each at most a time, a pose name and a
    ``repr`` float (<= 24 characters) per joint, under a header of motor names (<= 64 each)."""
    from sim.robots import robot_spec

    points = {s.id: s.n_points for s in motion.sequences}
    rows = 1 + sum(item.repeat * points.get(item.seq, 0) for item in motion.play_order())
    if (motion.interp or "simple") != "linear":  # sampled between the via points, at most every ms
        rows += int(math.ceil(motion.duration() * 1000.0)) + 1
    joints = len(robot_spec(motion.robot).joint_names)  # every motor is exported
    return 64 * (joints + 2) + rows * (len(f"99:59:999,Pose{rows},") + 25 * joints + 1)
