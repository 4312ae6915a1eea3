"""The tabs' cameras: the initial view, "Reset view" (the robot framed as on load) and the
cameras of the tabs that follow the robot as it walks."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import viser

from web.controls import Tabs

CAMERA_POSITION = (0.75, -0.95, 0.55)
CAMERA_LOOK_AT = (0.25, 0.0, 0.15)
FOLLOW_STEP_M = 0.01
"""The followed camera moves once the robot has gone this far [m] (fewer camera messages)."""


def follow_camera(position, look_at, target) -> tuple[np.ndarray, np.ndarray]:
    """The camera moved along the ground so that it looks at ``target`` (x, y; its height and
    its offset from what it looks at are kept): (position, look_at) [m], world frame."""
    position, look_at = np.asarray(position, dtype=float), np.asarray(look_at, dtype=float)
    delta = np.array((target[0] - look_at[0], target[1] - look_at[1], 0.0))
    return position + delta, look_at + delta


def framing(target) -> tuple[np.ndarray, np.ndarray]:
    """The default view of a robot whose waist is at ``target``: (position, look_at) [m]."""
    t = np.array((target[0], target[1], 0.0))
    offset = np.array(CAMERA_LOOK_AT) - np.array((CAMERA_LOOK_AT[0], CAMERA_LOOK_AT[1], 0.0))
    return t + np.array(CAMERA_POSITION) - np.array(CAMERA_LOOK_AT) + offset, t + offset


def follow(server: viser.ViserServer, tabs: Tabs, target) -> None:
    """Move the camera of every tab that follows the robot (its "Follow" box) to look at
    ``target`` (the waist, world frame [m]), once it has gone ``FOLLOW_STEP_M``."""
    for client in server.get_clients().values():
        tab = tabs.get(client.client_id)
        if tab is None or not tab.g_follow.value:
            continue
        cam = client.camera
        if np.hypot(*(np.asarray(cam.look_at)[:2] - target[:2])) < FOLLOW_STEP_M:
            continue
        position, look_at = follow_camera(cam.position, cam.look_at, target)
        with client.atomic():
            cam.position, cam.look_at = tuple(position), tuple(look_at)


def frame(clients: Iterable[viser.ClientHandle], target) -> None:
    """Point the cameras of ``clients`` at a robot whose waist is at ``target`` [m], as on load."""
    position, look_at = framing(target)
    for c in clients:
        with c.atomic():
            c.camera.position, c.camera.look_at = tuple(position), tuple(look_at)
