"""Live frames: the frames a running job streams (``JobManager.frame``: the running
simulation's pose and balance record, at most 60 a second), shown as they come.

``LiveState`` is what the view keeps of the job streaming: which job, run and frame it showed
last, the recent rows for the ZMP trail and the live chart, the job's record (robot, pushes,
wind mode), and its first run's poses, the ghost of its later runs.
"""

from __future__ import annotations

import bisect
import collections
import itertools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.errors import AppError
from sim import trace_io
from sim.robots import DEFAULT_ROBOT
from web.charts_panel import ChartsPanel
from web.replay import TRAIL_S, acting, push_spans
from web.scene import RobotScene

LIVE_CHART_S = 0.5
"""Period of the live ZMP chart's refresh while a job streams [s]."""
LIVE_ROWS = 20000
"""Rows of the current run kept for the trail and the live chart (``sim.trace_io.live_cells``)."""
_ZMP_CELLS = [trace_io.LIVE_CELLS.index("zmp_x"), trace_io.LIVE_CELLS.index("zmp_y")]
"""Where a live row (``sim.trace_io.live_cells``) has the ZMP, for the trail."""
_UNSEEN = object()
"""No job's robot looked up yet (``LiveState.robot_job``)."""


@dataclass
class LiveState:
    """What the view keeps of the job streaming frames."""

    job: Any = None
    """The job of the last frame shown (its id)."""
    seq: Any = None
    """The last frame's number (``JobManager.frame``'s ``seq``)."""
    run: Any = None
    """The run of the last frame shown (0: the job's first run)."""
    rows: collections.deque = field(default_factory=lambda: collections.deque(maxlen=LIVE_ROWS))
    """The current run's live rows (``sim.trace_io.live_cells``), oldest first."""
    drawn: float = 0.0
    """When the live chart was last refreshed (``time.monotonic``) [s]."""
    wind_mode: str = "force"
    pushes: list = field(default_factory=list)
    """The job's pushes as (start, end, body, force) [s, s, -, N]."""
    first_run: list = field(default_factory=list)
    """(t, q, base) of the job's first run, t increasing: the ghost of its later runs."""
    robot_job: Any = _UNSEEN
    """The job whose robot ``robot`` is."""
    robot: str = DEFAULT_ROBOT


def live_line(frame: dict[str, Any], values: dict[str, Any]) -> str:
    """The replay line while a job streams: job, run, iteration and time of ``frame``, whether a
    sole is on an edge and its tilt [deg]."""
    tilt = [v for v in values.get("sole_tilt", ()) if v == v]  # nan: not sent
    return (f"**live**: job {frame.get('job')}, run {frame.get('run')}, "
            f"iteration {frame.get('iteration')}, t = {frame['t']:.2f} s"
            + (" — **on an edge**" if values.get("edge") else "")
            + (f", sole tilt {max(tilt):.1f}°" if tilt else ""))


class LiveStream:
    """Shows the frames of the running job in the shared scene, the replay's line and the ZMP
    charts.

    Args:
        session: The app's session (the jobs' frames and records).
        scene: The shared 3D scene.
        lock: The view's lock.
        line: The replay's line (a markdown handle).
        charts: The shared charts (the live ZMP chart).
        drawn: Called after each frame is drawn (the followed cameras move).
    """

    def __init__(self, service, scene: RobotScene, lock: threading.RLock, line, charts: ChartsPanel,
                 drawn: Callable[[], None]) -> None:
        self.service, self.scene, self._lock = service, scene, lock
        self._line, self._charts, self._drawn = line, charts, drawn
        self.state = LiveState()
        self.frames = 0
        """Live frames of running jobs shown so far."""

    def _job_wind_mode(self, job_id: Any) -> str:
        """The wind mode a job ran with (its record), "force" if it cannot be read."""
        try:
            return (self.service.job(int(job_id)).spec["environment"] or {}).get("wind_mode", "force")
        except (AppError, TypeError, ValueError):
            return "force"

    def _job_pushes(self, job_id: Any) -> list:
        """A job's pushes as (start, end, body, force), from its record."""
        try:
            return push_spans(self.service.job(int(job_id)).spec["environment"] or {})
        except (AppError, TypeError, ValueError):
            return []

    def _job_robot(self, job_id: Any) -> str:
        try:
            return self.service.job(int(job_id)).spec["robot"] or DEFAULT_ROBOT
        except (AppError, TypeError, ValueError):
            return self.scene.robot_name

    def newest(self, running: int | None) -> dict[str, Any] | None:
        """Job ``running``'s newest frame if it is one not shown yet."""
        if running is None:
            return None
        frame = self.service.frame(running)
        if frame is None or (frame.get("job"), frame.get("seq")) == (self.state.job, self.state.seq):
            return None
        self.state.seq = frame.get("seq")
        return frame

    def _ghost(self, frame: dict[str, Any], ghost_on: bool) -> tuple:
        """The ghost of a live frame: in a job's later runs (a pipeline's compensation and actual
        runs), its first run (the regular one) as it was at the same time, from the frames it
        streamed; none in the first run, or with the ghost off."""
        first = self.state.first_run
        if not ghost_on or not frame.get("run") or len(first) < 2:
            return (None,)
        k = min(bisect.bisect_left(first, float(frame["t"]), key=lambda f: f[0]), len(first) - 1)
        return first[k][1], first[k][2]

    def _keep(self, frame: dict[str, Any]) -> None:
        """Note ``frame`` in the state: a new job's record, a new run's rows, the first run's poses."""
        live = self.state
        if frame.get("job") != live.job:
            live.wind_mode = self._job_wind_mode(frame.get("job"))
            live.pushes = self._job_pushes(frame.get("job"))
            live.first_run = []
        if frame.get("job") != live.job or frame.get("run") != live.run:
            live.job, live.run, live.drawn = frame.get("job"), frame.get("run"), 0.0
            live.rows.clear()
        if frame.get("run") == 0 and frame.get("base") and None not in frame["base"]:
            live.first_run.append((float(frame["t"]), frame["q"], frame["base"]))  # t increasing
        live.rows.append(trace_io.live_cells(frame))

    def show(self, frame: dict[str, Any], *, ghost_on: bool) -> None:
        """Show one frame streamed by a running job (``JobManager.frame``): pose and overlays in
        one atomic update, the ZMP trail of the current run, the live ZMP chart now and then;
        ``ghost_on``: draw the job's first run in step."""
        live = self.state
        self._keep(frame)
        values = trace_io.frame_values(frame)  # the step's live columns (sim.record.COLUMNS)
        with self._lock:
            if frame.get("job") != live.robot_job:
                live.robot_job = frame.get("job")
                live.robot = self._job_robot(frame.get("job"))
            self.scene.set_robot(live.robot)
            self.scene.set_slope(float(frame.get("slope") or 0.0))
            self.scene.pose(frame["q"], None, frame.get("base"))
            self.scene.set_ghost(*self._ghost(frame, ghost_on))
            self.scene.set_pushes(acting(live.pushes, float(frame["t"])))
            contacts, hull = self.scene.contacts()
            polygon = list(values.get("polygon") or ()) or hull
            recent = itertools.takewhile(lambda r: r[0] >= frame["t"] - TRAIL_S, reversed(live.rows))
            trail_xy = np.array([r[_ZMP_CELLS] for r in recent][::-1], dtype=float).reshape(-1, 2)
            nan2 = (np.nan, np.nan)
            self.scene.draw(trail_xy, zmp=values.get("zmp", nan2), com=values.get("com", (np.nan,) * 3),
                            cop=values.get("cop"), fzmp=values.get("fzmp", nan2), flag=bool(values.get("flag")),
                            polygon=polygon, contacts=contacts, wind=tuple(frame.get("wind") or (0, 0, 0)),
                            wind_mode=live.wind_mode, trunk=None, zmp_simple=values.get("zmp_simple", nan2))
            self._drawn()
            self.frames += 1
            self._line.content = live_line(frame, values)
        now = time.monotonic()
        if now - live.drawn >= LIVE_CHART_S and len(live.rows) >= 2:
            live.drawn = now
            cols = dict(zip(trace_io.LIVE_CELLS, np.array(live.rows).T))
            self._charts.show_live(cols, f"live, job {frame.get('job')} run {frame.get('run')}")
