"""The view's frame thread: at most 60 frames a second (a live frame or the replay's), paced so
that viser's sender gets to send each of them, and the rate it sends them at.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from web.scene import RobotScene

FRAME_S = 1.0 / 60.0
"""The frame loop's period when a frame takes less [s]: at most 60 scene updates a second."""


def frame_pause(spent: float) -> float:
    """How long the frame loop waits after a frame that took ``spent`` s [s]: the rest of the
    frame period, and never less than the frame took.

    viser sends nothing while any thread is inside a ``server.atomic()`` block, and each frame
    is one. A loop that starts the next frame as soon as one ends (a frame longer than
    ``FRAME_S``: a busy machine) leaves the sender almost no moment to run in. Measured by
    ``python -m web.atomic_probe`` with viser 1.1.1 beside two CPU-bound processes (6 s, one
    client): 20 ms blocks back to back let 9-37 websocket messages out for 285-303 updates,
    50 ms blocks 4 for 119; with a pause as long as the block, 144 for 138 and 60 for 59 (the
    client's first messages included). So a slow machine gets fewer frames a second, and each
    of them is sent."""
    return max(FRAME_S - spent, spent)


class FrameLoop:
    """Calls ``step(dt)`` (dt: the wall time since the last frame [s]) until ``stop`` is set,
    pausing ``frame_pause`` after each, and shows the scene's update rate once a second.

    Args:
        scene: The shared scene (its ``updates`` count the frames sent).
        step: One frame.
        rate_line: The markdown handle showing the rate ("sending N frames/s").
        status: The status line, where an error in a frame is shown (the loop goes on).
        stop: Set to end the loop.
    """

    def __init__(self, scene: RobotScene, step: Callable[[float], None], rate_line, status,
                 stop: threading.Event) -> None:
        self.scene, self._step, self._rate_line, self._status, self._stop = scene, step, rate_line, status, stop
        self.rate = 0.0
        """Scene updates sent per second over the last second."""

    def run(self) -> None:
        last = time.monotonic()
        rate_t, rate_n = last, self.scene.updates
        while not self._stop.is_set():
            now = time.monotonic()
            if now - rate_t >= 1.0:
                self.rate = (self.scene.updates - rate_n) / (now - rate_t)
                rate_t, rate_n = now, self.scene.updates
                self._rate_line.content = f"sending {self.rate:.0f} frames/s" if self.rate > 0 else ""
            dt, last = now - last, now
            try:
                self._step(dt)
            except Exception as exc:  # keep streaming; show what went wrong
                self._status.content = f"**view error (frames):** {type(exc).__name__}: {exc}"
            spent = time.monotonic() - now
            self._stop.wait(frame_pause(spent))
