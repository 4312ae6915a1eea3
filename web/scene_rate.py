"""How fast the scene draws without a browser: the view's share of a frame's cost."""

from __future__ import annotations

import contextlib
import sys
import time

import numpy as np
import viser

from web import overlays as ov
from web.scene import RobotScene


def scene_update_rate(frames: int) -> float:
    """Frames per second [1/s] the scene draws: ``frames`` poses and overlays sent to a viser
    server with no client (``counterbalance bench``'s ``view_fps``)."""
    with contextlib.redirect_stdout(sys.stderr):  # viser prints a banner; keep stdout JSON
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = RobotScene(server)
        q = scene._initial()
        poly = [(-0.05, -0.08), (0.05, -0.08), (0.05, 0.08), (-0.05, 0.08)]
        t0 = time.perf_counter()
        for k in range(frames):
            qk = q.copy()
            qk[0] += 0.001 * (k % 50)
            scene.pose(qk)
            overlay = ov.build_overlay(zmp=(0.01, 0.0), com=(0.005, 0.0, 0.31), cop=(0.01, 0.0),
                                       fzmp=(0.01, 0.0), flag=bool(k % 2), polygon=poly,
                                       contacts=poly, wind=(-1.0, 0.0, 0.0), trunk=(0.0, 0.0, 0.42))
            scene.show(overlay, np.array([[0.0, 0.0], [0.01, 0.0]]))
        return frames / (time.perf_counter() - t0)
    finally:
        with contextlib.redirect_stdout(sys.stderr):
            server.stop()
