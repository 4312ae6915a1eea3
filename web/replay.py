"""The replay of a finished job's trace: its arrays (``Replay``) and the view's playback of it
(``Playback``: play/pause, speed, time, the ghost run drawn in step), shared by every tab.

Each frame poses the robot at one row of the trace and draws its overlays, the pushes acting
and the ghost in one atomic update (``RobotScene.draw``); the replay's line names the job and,
when they change, the pushes acting.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from app.errors import AppError
from sim import trace_io
from sim.robots import DEFAULT_ROBOT, robot_spec
from web import overlays as ov
from web.scene import RobotScene

TRAIL_S = 2.0
"""Length of the ZMP trail drawn behind the current frame [s]."""
GHOST_REGULAR = "regular run of the job shown"
READ_PAUSE_S = 0.002
"""The pause after each chunk of a trace the view parses [s] (``sim.trace_io.read_columns``):
the view reads each ended job's traces in the server's process, and the API's event loop takes
the interpreter several times a request. With a mere hand-over, 50 pollers of the session and
the jobs list waited 31-106 ms at p99 while experiments ran (``python -m app.load --routes
session,jobs --job experiment``), with this pause 28-86 ms; a trace of walk.xml loads in 0.59 s
instead of 0.27 s."""


def read_trace(path) -> dict[str, np.ndarray]:
    """A job's trace CSV as columns, cached, read leaving the API's event loop room."""
    return trace_io.cached_arrays(path, pause_s=READ_PAUSE_S)


def push_spans(environment: dict) -> list[tuple[float, float, str, Sequence]]:
    """A job record's pushes as (start, end, body, force) [s, s, -, N]."""
    return [(float(p["start_s"]), float(p["start_s"]) + float(p["duration_s"]), p["body"], p["force"])
            for p in environment.get("pushes") or []]


def acting(pushes, t: float) -> list:
    """The (body, force) of the pushes (start, end, body, force) acting at ``t`` [s]."""
    return [(body, force) for start, end, body, force in pushes if start <= t < end]


class Replay:
    """A finished job's trace as arrays, for posing frames."""

    def __init__(self, job: dict[str, Any], columns: trace_io.Columns) -> None:
        self.robot = job.get("robot") or DEFAULT_ROBOT
        self.job = job
        self.columns = columns
        column = trace_io.column_array
        t = column(columns, "t")
        assert t is not None  # every trace has its times (sim.record.COLUMNS)
        self.t = t
        q = column(columns, "q_actual", tuple(robot_spec(self.robot).joint_names))
        if q is None:
            raise ValueError(f"the trace has no joint angles of {self.robot}'s joints")
        self.q = q
        self.trunk = column(columns, "trunk")
        self.base = column(columns, "base")  # None: a trace written before it was recorded
        zmp = column(columns, "zmp")
        assert zmp is not None  # every trace has the ZMP (sim.record.COLUMNS)
        self.zmp = zmp
        env = job.get("environment") or {}
        self.pushes = push_spans(env)
        self.wind = tuple(env.get("wind") or (0.0, 0.0, 0.0))
        self.wind_mode = env.get("wind_mode") or "force"
        self.slope = float(env.get("slope") or 0.0)

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def pushes_at(self, t: float) -> list[tuple[str, Sequence]]:
        """The pushes acting at time ``t`` [s]: (body, force)."""
        return acting(self.pushes, t)

    def index(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.t, t), 0, len(self.t) - 1))


def push_note(pushes: Sequence[tuple[str, Sequence]]) -> str:
    """The replay line's words for the pushes (body, force [N]) acting now ("" for none)."""
    return ", ".join(f"push on {body} ({', '.join(f'{f:+g}' for f in force)}) N" for body, force in pushes)


class Playback:
    """The view's replay, shown by every tab's replay controls (``TabControls.show_replay``).

    Args:
        session: The app's session (its jobs and their files).
        scene: The shared 3D scene.
        lock: The view's lock (one thread at a time in the scene and the tabs).
        each_tab: ``each_tab(show)`` calls ``show(tab)`` for every open tab.
        notify: The view's notifier.
        line: The replay's line (a markdown handle): which job, and the pushes acting.
        drawn: Called after each frame is drawn (the followed cameras move).
    """

    def __init__(self, service, scene: RobotScene, lock: threading.RLock,
                 each_tab: Callable[[Callable[[Any], Any]], None], notify: Callable[..., None],
                 line, drawn: Callable[[], None]) -> None:
        self.service, self.scene, self._lock = service, scene, lock
        self._each_tab, self._notify, self._line, self._drawn = each_tab, notify, line, drawn
        self.replay: Replay | None = None
        self.ghost: Replay | None = None  # another run drawn in step with the replay
        self._ghost_regular: Replay | None = None
        self.t = 0.0
        """The replay's time [s]."""
        self.playing, self.speed, self.ghost_on = False, 1.0, True
        self.ghost_options: tuple[str, ...] = (GHOST_REGULAR,)
        self.ghost_choice = GHOST_REGULAR
        self._title = ""  # the replay line: which job, and the pushes acting (_note)
        self._note: str | None = None

    def _show_tabs(self) -> None:
        self._each_tab(lambda tab: tab.show_replay())

    def load(self, job: dict[str, Any]) -> Replay:
        """Load a finished job's trace (its regular run, if any, as the ghost) and show its
        first frame."""
        path = self.service.job_file(job["id"], "trace.csv", job.get("files") or [])
        replay = Replay(job, read_trace(path))
        files = job.get("files") or []
        ghost = None
        if "regular.csv" in files:  # a correcting job: its regular run is the default ghost
            ghost = Replay(job, read_trace(self.service.job_file(job["id"], "regular.csv", files)))
        with self._lock:
            self.replay = replay
            self.ghost = ghost
            self._ghost_regular = ghost
            earlier = [f"job {j.id} ({j.kind}, {j.spec['motion']})" for j in self.service.jobs(limit=50)
                       if j.state == "done" and j.id != job["id"] and "trace.csv" in j.files
                       and (j.spec["robot"] or DEFAULT_ROBOT) == replay.robot]
            self.ghost_options, self.ghost_choice = (GHOST_REGULAR, *earlier), GHOST_REGULAR
            self.scene.set_robot(replay.robot)
            self.scene.set_slope(replay.slope)
            self.t = 0.0
            self._show_tabs()
            self._title = f"{job['kind']} job {job['id']} ({job['motion']}), {replay.duration:.2f} s"
            self._note = None
            self._line.content = self._title
        self.show_frame(0)
        return replay

    def set_replay(self, *, playing: bool | None = None, speed: float | None = None,
                   ghost_on: bool | None = None) -> None:
        """Play or pause the replay, set its speed, draw the ghost or not; every tab shows it."""
        with self._lock:
            self.playing = self.playing if playing is None else bool(playing)
            self.speed = self.speed if speed is None else float(speed)
            self.ghost_on = self.ghost_on if ghost_on is None else bool(ghost_on)
            self._show_tabs()
        if ghost_on is not None:
            self._redraw()

    def seek(self, t: float) -> None:
        """Show the replay's frame at time ``t`` [s]; every tab's scrubber shows the time."""
        if self.replay is None:
            return
        self.t = float(t)
        self.show_frame(self.replay.index(self.t))
        self._each_tab(lambda tab: tab.show_time(self.t))

    def advance(self, dt: float) -> None:
        """Play on by ``dt`` [s] of wall time at the replay's speed (from the start again after
        its end), if it plays; every tab's scrubber shows the time."""
        r = self.replay
        if r is None or not self.playing:
            return
        self.t += dt * self.speed
        if self.t > r.duration:
            self.t = 0.0
        self.show_frame(r.index(self.t))
        self._each_tab(lambda tab: tab.show_time(self.t))

    def choose_ghost(self, choice: str, event=None) -> None:
        """Another run as the ghost: the job's regular run (``GHOST_REGULAR``), or an earlier job's
        trace ("job <id> (...)"). A choice that cannot be drawn is refused with a notification."""
        try:
            if choice == GHOST_REGULAR:
                ghost = self._ghost_regular
            else:
                job = self.service.job(int(choice.split()[1])).to_dict()
                ghost = Replay(job, read_trace(self.service.job_file(job["id"], "trace.csv", job["files"])))
            if ghost is not None and self.replay is not None and ghost.robot != self.replay.robot:
                raise ValueError(f"it ran on {ghost.robot}, the replay on {self.replay.robot}: "
                                 "a ghost must be the same robot")
        except (AppError, OSError, ValueError, IndexError) as exc:
            self._notify("Ghost", f"{choice}: {exc}", event, color="red")
            self._show_tabs()  # the choice shown again
            return
        with self._lock:
            self.ghost, self.ghost_choice = ghost, choice
            self._show_tabs()
        self._redraw()

    def _redraw(self) -> None:
        if self.replay is not None:
            self.show_frame(self.replay.index(self.t))

    def show_frame(self, i: int) -> None:
        """Pose the robot at step ``i`` of the loaded replay and draw its overlays (one atomic
        update)."""
        r = self.replay
        if r is None:
            return
        row = ov.trace_row(r.columns, i)
        with self._lock:
            self.scene.pose(r.q[i], row["trunk"], None if r.base is None else r.base[i])
            g = self.ghost
            if g is not None and self.ghost_on and g.base is not None:
                j = g.index(r.t[i])  # in step: the ghost's row at this frame's time
                self.scene.set_ghost(g.q[j], g.base[j])
            else:
                self.scene.set_ghost(None)
            acting_now = r.pushes_at(float(r.t[i]))
            self.scene.set_pushes(acting_now)
            note = push_note(acting_now)
            if note != self._note:  # sent only when it changes, not with every frame
                self._note = note
                self._line.content = self._title + (f" — **{note}**" if note else "")
            contacts, polygon = self.scene.contacts(row["flat"])
            start = r.index(r.t[i] - TRAIL_S)
            self.scene.draw(r.zmp[start:i + 1:20], zmp=row["zmp"], com=row["com"], cop=row["cop"],
                            fzmp=row["fzmp"], flag=row["flag"], polygon=polygon, contacts=contacts,
                            wind=r.wind, wind_mode=r.wind_mode, trunk=row["trunk"],
                            zmp_simple=row["zmp_simple"])
            self._drawn()
