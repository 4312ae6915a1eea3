"""The browser view (viser): shows the session and forwards edits to it; the session does the work.

``View(session, host, port)`` binds a viser server to the app's ``Session`` (the same one the API
drives). Edits made here go through the session's own validated paths (via points: the
``web.editor`` panel, on ``storage.update_motion`` as ``/api/motions/...``; settings and
environment: ``set_settings`` / ``set_environment``; jobs: ``submit``); a poller thread brings
changes made through the API back into the GUI, follows the jobs (progress bar, a notification
when one ends) and, when a job ends, loads its trace for replay and its files into the charts
(``web.plots``).

Tabs: any number of browser tabs watch the same session. What the view shows (status, progress,
charts, the replay's line, the results, the sweep's map) and the 3D scene are shared by every
tab; the controls are each tab's own (``web.controls``). The first tab to connect holds control;
another takes it with its "Take control" button; when the holder closes, the longest-open tab
left holds it. The other tabs watch: their controls that change something are disabled, and an
edit from them is refused. The poller shows every change of the session (from the API, the tab
in control, a job) in every tab's controls, within ``POLL_S``.

Frames: while a job runs, the frame thread shows the newest frame the worker streamed
(``JobManager.frame``: pose and balance record of the running simulation, at most 60 a second);
otherwise it replays the loaded trace (play/pause, speed, time scrubber). Either way each frame
poses the robot and draws the overlays in one ``server.atomic()`` block (``RobotScene.show``),
sent to every connected tab. ``View.scene.updates`` counts them; ``View.frame_rate`` is the rate
over the last second.
"""

from __future__ import annotations

import bisect
import collections
import itertools
import json
import threading
import time
from collections.abc import Callable, Hashable, Sequence
from typing import Any, Literal

import numpy as np
import viser

from app.errors import AppError, Conflict
from app.jobs import kinds
from app.store.storage import TERMINAL_STATES
from sim import trace_io
from sim.errors import MotionError
from sim.robots import DEFAULT_ROBOT, robot_spec
from web import overlays as ov
from web import plots
from web.controls import SLOTS, TabControls, Tabs
from web.optimize_panel import OptimizePanel
from web.results_panel import ResultsPanel, outcome_text, speed_text
from web.scene import RobotScene
from web.sweep_panel import SweepPanel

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
POLL_S = 0.25
FRAME_S = 1.0 / 60.0
"""The frame loop's period when a frame takes less [s]: at most 60 scene updates a second."""
TRAIL_S = 2.0
"""Length of the ZMP trail drawn behind the current frame [s]."""
LIVE_CHART_S = 0.5
"""Period of the live ZMP chart's refresh while a job streams [s]."""
_ZMP_CELLS = [trace_io.LIVE_CELLS.index("zmp_x"), trace_io.LIVE_CELLS.index("zmp_y")]
"""Where a live row (``sim.trace_io.live_cells``) has the ZMP, for the trail."""
CORRECTING_KINDS = tuple(name for name, k in kinds.KINDS.items() if k.corrects)
"""Job kinds whose folder holds a corrected motion (corrected.xml) for the actual run."""


GHOST_REGULAR = "regular run of the job shown"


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


class View:
    """The viser view of ``session`` on ``host:port`` (port 0: the OS picks one).

    The GUI has two parts. What the view shows (status, progress, the replay's line, the results'
    numbers, the charts, the sweep's map) is one GUI on ``server.gui``, the same in every tab,
    like the 3D scene. Around it, each tab that connects gets its own controls
    (``web.controls.TabControls`` on its ``client.gui``); one tab holds control at a time
    (``tabs.holder``, shown in every tab), the others watch with their controls disabled.
    """

    def __init__(self, session, host: str = "127.0.0.1", port: int = 8080) -> None:
        self.session = session
        self.server = viser.ViserServer(host=host, port=port, label="counterbalance", verbose=False)
        self.server.gui.configure_theme(control_width="large")
        self.scene = RobotScene(self.server, slope=session.environment.slope, robot=session.robot)
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._watched: dict[int, str] = {}
        self._last_state: dict[str, Any] | None = None
        self._last_etag: str | None = None
        self._motions: tuple[str, ...] = ()
        self.replay: Replay | None = None
        self._replay_title = ""  # the replay line: which job, and the pushes acting (_replay_note)
        self._replay_note: str | None = None
        self.ghost: Replay | None = None  # another run drawn in step with the replay
        self._ghost_regular: Replay | None = None
        # the replay's state, shown by every tab's replay controls (TabControls.show_replay)
        self.replay_t = 0.0
        self.playing, self.speed, self.ghost_on = False, 1.0, True
        self.ghost_options: tuple[str, ...] = (GHOST_REGULAR,)
        self.ghost_choice = GHOST_REGULAR
        self.frame_rate = 0.0
        """Scene updates sent per second over the last second (live frames or replay)."""
        self.live_frames = 0
        """Live frames of running jobs shown so far."""
        self._live: dict[str, Any] = {"job": None, "seq": None, "run": None,
                                      "rows": collections.deque(maxlen=20000), "drawn": 0.0}
        self.tabs = Tabs()
        self.slots = self._build_shared()
        self._sync_from_session(force=True)
        self.server.initial_camera.position = CAMERA_POSITION
        self.server.initial_camera.look_at = CAMERA_LOOK_AT
        def connect(client: viser.ClientHandle) -> None:
            self.open_tab(client.gui, client.client_id)

        self.server.on_client_connect(connect)
        self.server.on_client_disconnect(lambda client: self.close_tab(client.client_id))
        self._threads = [threading.Thread(target=self._poll_loop, name="view-poll", daemon=True),
                         threading.Thread(target=self._frame_loop, name="view-frames", daemon=True)]
        for th in self._threads:
            th.start()

    @property
    def port(self) -> int:
        return self.server.get_port()

    def close(self) -> None:
        self._stop.set()
        for th in self._threads:
            th.join(timeout=2.0)
        self.server.stop()

    # -- the shared GUI -------------------------------------------------------------------------

    def _build_shared(self) -> dict[str, Any]:
        """The GUI every tab shares: what the view shows, around the empty containers each tab
        fills with its own controls (returned by name, ``controls.SLOTS``)."""
        gui = self.server.gui
        self.status = gui.add_markdown("**counterbalance** — idle")
        self.progress = gui.add_progress_bar(0.0, animated=False)
        slots = {"control": gui.add_folder(None)}
        for name in ("Motion", "Via point", "Correction joints", "Environment", "Counterbalance", "Run"):
            slots[name] = gui.add_folder(name)
        with gui.add_folder("Results") as slots["Results"]:
            self.results = ResultsPanel(gui, self.session)
        slots["Camera"] = gui.add_folder("Camera")
        with gui.add_folder("Replay") as slots["Replay"]:
            self.g_replay_info = gui.add_markdown("no run loaded")
            self.g_rate = gui.add_markdown("")
        with gui.add_folder("Plots"):
            tabs = gui.add_tab_group()
            empty: tuple[Any, Any] = ((np.zeros(2), np.zeros(2)), ({"label": "t [s]"}, {"label": "-"}))
            opts: dict[str, Any] = {"scales": plots.SCALES}
            with tabs.add_tab("ZMP"):
                self.g_zmp_x = gui.add_uplot(*empty, title="ZMP x (run a job)", aspect=1.5, **opts)
                self.g_zmp_y = gui.add_uplot(*empty, title="ZMP y (run a job)", aspect=1.5, **opts)
            with tabs.add_tab("Three ZMPs"):
                self.g_three = gui.add_uplot(*empty, title="ZMP, CoP, simplified ZMP (run a job)", aspect=1.5, **opts)
                self.g_three_gap = gui.add_uplot(*empty, title="their gaps to the CoP", aspect=1.5, **opts)
            with tabs.add_tab("Joints"):
                self.g_joint_plot = gui.add_uplot(*empty, title="corrected joints (run a pipeline)",
                                                  aspect=1.3, **opts)
            with tabs.add_tab("Per iteration"):
                self.g_adjust_plot = gui.add_uplot(*empty, title="adjustments (run a pipeline)",
                                                   aspect=1.3, **opts)
                self.g_iter_plot = gui.add_uplot(*empty, title="FZMP per iteration", aspect=1.5, **opts)
            with tabs.add_tab("Per generation"):  # the optimiser's (method optimize)
                self.optimize = OptimizePanel(gui, self.session, self._set_chart)
            with tabs.add_tab("Sweep"):
                slots["Sweep"] = gui.add_folder(None)
                self.sweeps = SweepPanel(gui, self.session)
                slots["Sweep cells"] = gui.add_folder(None)
        assert tuple(slots) == SLOTS
        return slots

    def _notify(self, title: str, body: str, event=None,
                color: Literal["green", "yellow", "red"] | None = None) -> None:
        clients = [event.client] if event is not None and event.client is not None else \
            list(self.server.get_clients().values())
        for client in clients:
            try:
                client.add_notification(title, body, auto_close_seconds=6.0, color=color)
            except Exception:  # a client that just left
                pass

    # -- tabs and control -----------------------------------------------------------------------

    def open_tab(self, gui, key: Hashable) -> TabControls:
        """Give a new tab its controls on ``gui`` (its ``client.gui``) and show it the view's
        state; the first tab open holds control. ``key`` names the tab (its client id)."""
        with self._lock:  # one thread at a time in the shared containers
            tab = TabControls(self, gui, self.slots, number=self.tabs.opened + 1)
            self.tabs.open(key, tab)
            self._show_tab(tab)
        return tab

    def close_tab(self, key: Hashable) -> None:
        """A tab has gone; if it held control, the longest-open tab left holds it."""
        with self._lock:
            holder = self.tabs.holder
            self.tabs.close(key)
            if self.tabs.holder is not holder:
                self._show_control()

    def take_control(self, tab: TabControls, event=None) -> None:
        """``tab`` holds control from now on (from its "Take control" button)."""
        if event is not None and event.client is None:
            return
        with self._lock:
            self.tabs.take(tab)
            self._show_control()
        self._notify("Control", f"tab {tab.number} has control")

    @property
    def controls(self) -> TabControls | None:
        """The controls of the tab holding control (None: no tab is open)."""
        return self.tabs.holder

    def allowed(self, tab: TabControls | None, event) -> bool:
        """Whether an edit from ``tab`` may go ahead (it holds control). If not, the user is told
        and the tab shows the view's state again (its change undone there)."""
        holder = self.tabs.holder
        if tab is None or tab is holder:
            return True
        who = f"tab {holder.number} has control" if holder is not None else "no tab has control"
        self._notify("Watching", f"{who}: press Take control to change things", event, color="yellow")
        with self._lock:
            self._show_tab(tab)
        return False

    def _each_tab(self, show: Callable[[TabControls], Any]) -> None:
        """``show(tab)`` for every open tab."""
        with self._lock:
            for tab in self.tabs:
                try:
                    show(tab)
                except RuntimeError:  # viser refuses writes to a closed tab's handles
                    pass

    def _show_control(self) -> None:
        self._each_tab(lambda tab: tab.show_control(self.tabs.holder))

    def _show_tab(self, tab: TabControls) -> None:
        """Everything the view shows in a tab's controls."""
        if self._last_state is not None:
            tab.show_session(self._last_state, self._motions)
        tab.editor.load()
        tab.show_replay()
        tab.downloads.show()
        tab.sweep.show_cells(self.sweeps.layout)
        tab.show_control(self.tabs.holder)

    # -- edits ----------------------------------------------------------------------------------

    def _guard(self, event, fn, *, tab: TabControls | None = None) -> None:
        """Run an edit from a client (from ``tab``: refused unless it holds control); an invalid
        one is refused with a notification; then every tab shows the session's state."""
        if event.client is None:  # our own assignment, not a user's edit
            return
        if not self.allowed(tab, event):
            return
        try:
            fn()
        except (AppError, MotionError) as exc:
            self._notify("Refused", str(exc), event, color="red")
        self._sync_from_session(force=True)

    def _submit(self, event, kind: str, *, tab: TabControls | None = None, **options) -> None:
        def go() -> None:
            job = self.session.submit(kind, **options)
            with self._lock:
                self._watched[job["id"]] = job["state"]
            self._notify("Job queued", f"{kind} job {job['id']}", event)

        self._guard(event, go, tab=tab)

    def play_corrected(self, event, *, tab: TabControls | None = None) -> None:
        """Save the corrected motion of the newest correcting job as ``<motion>_corrected`` and
        play it (the Actual run button)."""
        def go() -> None:
            for job in self.session.jobs.list(limit=200):
                files = job.get("files") or []
                if job["state"] == "done" and job["kind"] in CORRECTING_KINDS and "corrected.xml" in files:
                    break
            else:
                raise Conflict("no corrected motion yet: run compensation iterations, the "
                               "pipeline or an experiment first")
            raw = self.session.storage.job_file(job["id"], "corrected.xml", files).read_bytes()
            name = f"{job['motion']}_corrected"[:60]
            self.session.storage.save_motion_xml(name, raw)
            job = self.session.submit("actual", motion=name)
            with self._lock:
                self._watched[job["id"]] = job["state"]
            self._notify("Job queued", f"actual run of {name} (job {job['id']})", event)

        self._guard(event, go, tab=tab)

    def cancel_running(self, event, *, tab: TabControls | None = None) -> None:
        def go() -> None:
            running = self.session.jobs.status().get("running")
            if running is None:
                raise Conflict("no job is running")
            self.session.jobs.cancel(running)
            self._notify("Cancelling", f"job {running}", event)

        self._guard(event, go, tab=tab)

    # -- session -> GUI -------------------------------------------------------------------------

    def _sync_from_session(self, force: bool = False) -> None:
        """Show the session's state in every tab's controls when it changed (or ``force``), and
        the motion's via points when its file changed."""
        with self._lock:
            state = self.session.to_dict()
            try:
                etag = self.session.storage.current_etag(state["motion"])
            except AppError:
                etag = None
            changed = force or state != self._last_state
            if changed:
                self._last_state = state
                self._motions = tuple(m.name for m in self.session.storage.list_motions())
                if self.replay is None or self.replay.robot == state["robot"]:
                    self.scene.set_robot(state["robot"])
                if self.replay is None:
                    self.scene.set_slope(float(state["environment"]["slope"]))
                self._each_tab(lambda tab: tab.show_session(state, self._motions))
            if changed or etag != self._last_etag:  # a setting (interp) changes the curve too
                self._last_etag = etag
                self._each_tab(lambda tab: tab.editor.load())

    # -- jobs -----------------------------------------------------------------------------------

    def _poll_loop(self) -> None:
        while not self._stop.wait(POLL_S):
            try:
                self._sync_from_session()
                self._follow_jobs()
            except Exception as exc:  # keep the view alive; show what went wrong
                self.status.content = f"**view error:** {type(exc).__name__}: {exc}"

    def _follow_jobs(self) -> None:
        running = self.session.jobs.status().get("running")
        with self._lock:
            if running is not None and running not in self._watched:
                self._watched[running] = "running"
            watched = dict(self._watched)
        shown = None
        for job_id in sorted(watched):
            job = self.session.jobs.get(job_id)
            if job["kind"] == "sweep":
                self.show_sweep(job)
            elif job["kind"] in CORRECTING_KINDS and job["state"] == "running":
                self.optimize.follow(job)  # the live cost per generation, if it optimises
            if job["state"] in TERMINAL_STATES:
                with self._lock:
                    self._watched.pop(job_id, None)
                self._job_ended(job)
            elif shown is None or job["state"] == "running":
                shown = job
        if shown is not None:
            p = shown["progress"]
            # (type: ignore: viser's value has a setter, defined apart from its getter: mypy misses it)
            self.progress.value = 100.0 * float(p.get("fraction", 0.0))  # type: ignore[misc]
            self.status.content = (f"**{shown['kind']} job {shown['id']}**: {shown['state']}, "
                                   f"iteration {p.get('iteration', 0)}, FZMP {p.get('fzmp_count', 0)}")

    def show_sweep(self, job: dict[str, Any]) -> None:
        """Show a sweep job (running or ended): its map, and its cell buttons in every tab."""
        self.sweeps.follow(job)
        self._each_tab(lambda tab: tab.sweep.show_cells(self.sweeps.layout))

    def _job_ended(self, job: dict[str, Any]) -> None:
        # (type: ignore: viser's value has a setter, defined apart from its getter: mypy misses it)
        self.progress.value = 100.0 if job["state"] == "done" else 0.0  # type: ignore[misc]
        summary = job.get("summary") or {}
        if job["state"] == "done":
            body = (f"FZMP episodes {summary.get('fzmp_episodes', '?')}, on an edge "
                    f"{summary.get('edge_time_s', '?')} s ({summary.get('edge_events', '?')} events), "
                    f"sole tilt {summary.get('max_sole_tilt_deg', '?')}°, {outcome_text(summary)}")
            if summary.get("over_speed_joints"):
                body += f"; commanded faster than the motors: {speed_text(summary)}"
        else:
            body = job.get("error") or job["state"]
        self.status.content = f"**{job['kind']} job {job['id']}**: {job['state']} — {body}"
        self._notify(f"Job {job['id']} {job['state']}", f"{job['kind']}: {body}",
                     color="green" if job["state"] == "done" else "red")
        if job["state"] == "done":
            self.results.show(job)
            self._each_tab(lambda tab: tab.downloads.show())
        if job["state"] == "done" and job["kind"] == "suggest":
            self._apply_suggestion(job)
        if job["state"] == "done" and "trace.csv" in (job.get("files") or []) and job["kind"] != "suggest":
            self.load_replay(job)

    def _apply_suggestion(self, job: dict[str, Any]) -> None:
        """Tick the best joint set of a finished suggest job."""
        path = self.session.storage.job_file(job["id"], "result.json", job.get("files") or [])
        ranking = json.loads(path.read_text()).get("ranking") or []
        if not ranking:
            self._notify("Suggest joints", "the run has no flagged step: nothing to correct", color="yellow")
            return
        best = ranking[0]
        self.session.set_settings({"joints": best["joints"]})
        self._notify("Suggest joints", f"{', '.join(best['joints'])} (score {best['score']:.3f}; "
                     f"next {', '.join('+'.join(r['joints']) for r in ranking[1:3])})", color="green")

    # -- charts ---------------------------------------------------------------------------------

    @staticmethod
    def _set_chart(handle, chart: plots.Chart) -> None:
        data, scales = chart.uplot()
        handle.title = chart.title
        handle.series = chart.series
        handle.scales = scales
        handle.data = data

    def show_charts(self, job: dict[str, Any], columns: trace_io.Columns) -> None:
        """Fill the charts from a finished job: its trace and, for a correcting job, its regular
        run, adjustments and result."""

        files = job.get("files") or []
        path = lambda name: self.session.storage.job_file(job["id"], name, files)  # noqa: E731
        label = f"{job['kind']} job {job['id']}"
        for handle, axis in ((self.g_zmp_x, "x"), (self.g_zmp_y, "y")):
            chart = plots.zmp_chart(columns, axis)
            self._set_chart(handle, plots.Chart(f"{label}: {chart.title}", chart.data, chart.series))
        if "zmp_simple_x" in columns and "cop_x" in columns:
            points, gaps = plots.three_zmps_chart(columns, "x")
            self._set_chart(self.g_three, plots.Chart(f"{label}: {points.title}", points.data, points.series))
            self._set_chart(self.g_three_gap, gaps)
        joints = list((job.get("settings") or {}).get("joints") or [])
        try:
            if "regular.csv" in files:
                if "result.json" in files:
                    joints = json.loads(path("result.json").read_text()).get("joints", joints)
                self._set_chart(self.g_joint_plot,
                                plots.joints_chart(_read_trace(path("regular.csv")), columns, joints))
            result = json.loads(path("result.json").read_text()) if "result.json" in files else {}
            if self.optimize.show(job, result):  # the optimiser's: generations, not iterations
                return
            if "adjustments.csv" in files:
                self._set_chart(self.g_adjust_plot, plots.adjustments_chart(_read_trace(path("adjustments.csv"))))
            if "iterations" in result:
                self._set_chart(self.g_iter_plot, plots.iterations_chart(result))
        except (ValueError, KeyError, OSError, AppError) as exc:
            self._notify("Charts", f"{label}: {exc}", color="yellow")

    # -- replay ---------------------------------------------------------------------------------

    def load_replay(self, job: dict[str, Any]) -> None:
        """Load a finished job's trace, show its first frame and fill the charts."""

        path = self.session.storage.job_file(job["id"], "trace.csv", job.get("files") or [])
        replay = Replay(job, _read_trace(path))
        files = job.get("files") or []
        ghost = None
        if "regular.csv" in files:  # a correcting job: its regular run is the default ghost
            ghost = Replay(job, _read_trace(self.session.storage.job_file(job["id"], "regular.csv", files)))
        with self._lock:
            self.replay = replay
            self.ghost = ghost
            self._ghost_regular = ghost
            earlier = [f"job {j['id']} ({j['kind']}, {j['motion']})" for j in self.session.jobs.list(limit=50)
                       if j["state"] == "done" and j["id"] != job["id"] and "trace.csv" in (j.get("files") or [])
                       and j.get("robot", DEFAULT_ROBOT) == replay.robot]
            self.ghost_options, self.ghost_choice = (GHOST_REGULAR, *earlier), GHOST_REGULAR
            self.scene.set_robot(replay.robot)
            self.scene.set_slope(replay.slope)
            self.replay_t = 0.0
            self._each_tab(lambda tab: tab.show_replay())
            self._replay_title = f"{job['kind']} job {job['id']} ({job['motion']}), {replay.duration:.2f} s"
            self._replay_note = None
            self.g_replay_info.content = self._replay_title
        self.show_frame(0)
        self.frame_robot()  # frames the robot on load
        self.show_charts(job, replay.columns)

    def set_replay(self, *, playing: bool | None = None, speed: float | None = None,
                   ghost_on: bool | None = None) -> None:
        """Play or pause the replay, set its speed, draw the ghost or not; every tab shows it."""
        with self._lock:
            self.playing = self.playing if playing is None else bool(playing)
            self.speed = self.speed if speed is None else float(speed)
            self.ghost_on = self.ghost_on if ghost_on is None else bool(ghost_on)
            self._each_tab(lambda tab: tab.show_replay())
        if ghost_on is not None:
            self._redraw()

    def seek(self, t: float) -> None:
        """Show the replay's frame at time ``t`` [s]; every tab's scrubber shows the time."""
        if self.replay is None:
            return
        self.replay_t = float(t)
        self.show_frame(self.replay.index(self.replay_t))
        self._each_tab(lambda tab: tab.show_time(self.replay_t))

    def choose_ghost(self, choice: str, event=None) -> None:
        """Another run as the ghost: the job's regular run (``GHOST_REGULAR``), or an earlier job's
        trace ("job <id> (...)"). A choice that cannot be drawn is refused with a notification."""

        try:
            if choice == GHOST_REGULAR:
                ghost = self._ghost_regular
            else:
                job = self.session.jobs.get(int(choice.split()[1]))
                ghost = Replay(job, _read_trace(self.session.storage.job_file(job["id"], "trace.csv", job["files"])))
            if ghost is not None and self.replay is not None and ghost.robot != self.replay.robot:
                raise ValueError(f"it ran on {ghost.robot}, the replay on {self.replay.robot}: "
                                 "a ghost must be the same robot")
        except (AppError, OSError, ValueError, IndexError) as exc:
            self._notify("Ghost", f"{choice}: {exc}", event, color="red")
            self._each_tab(lambda tab: tab.show_replay())  # the choice shown again
            return
        with self._lock:
            self.ghost, self.ghost_choice = ghost, choice
            self._each_tab(lambda tab: tab.show_replay())
        self._redraw()

    def _redraw(self) -> None:
        if self.replay is not None:
            self.show_frame(self.replay.index(self.replay_t))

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
            note = ", ".join(f"push on {body} ({', '.join(f'{f:+g}' for f in force)}) N"
                             for body, force in acting_now)
            if note != self._replay_note:  # sent only when it changes, not with every frame
                self._replay_note = note
                self.g_replay_info.content = self._replay_title + (f" — **{note}**" if note else "")
            contacts, polygon = self.scene.contacts(row["flat"])
            start = r.index(r.t[i] - TRAIL_S)
            self._draw(r.zmp[start:i + 1:20], zmp=row["zmp"], com=row["com"], cop=row["cop"],
                       fzmp=row["fzmp"], flag=row["flag"], polygon=polygon, contacts=contacts,
                       wind=r.wind, wind_mode=r.wind_mode, trunk=row["trunk"], zmp_simple=row["zmp_simple"])

    def _draw(self, trail_xy, **overlay) -> None:
        """Send the posed robot, the overlays (``overlays.build_overlay``'s ground-frame inputs)
        and the ZMP trail (k, 2) [m] in one atomic update."""
        rot = self.scene.rotation
        trail = None
        if len(trail_xy) >= 2:
            trail = np.column_stack([trail_xy, np.full(len(trail_xy), ov.LIFT)]) @ rot.T
        self.scene.show(ov.build_overlay(rotation=rot, **overlay), trail)
        self._follow()

    def _waist(self) -> np.ndarray:
        return self.scene.data.xpos[self.scene.robot.base].copy()

    def _follow(self) -> None:
        """Move the camera of every tab that follows the robot (once it has gone ``FOLLOW_STEP_M``)."""
        target = self._waist()
        for client in self.server.get_clients().values():
            tab = self.tabs.get(client.client_id)
            if tab is None or not tab.g_follow.value:
                continue
            cam = client.camera
            if np.hypot(*(np.asarray(cam.look_at)[:2] - target[:2])) < FOLLOW_STEP_M:
                continue
            position, look_at = follow_camera(cam.position, cam.look_at, target)
            with client.atomic():
                cam.position, cam.look_at = tuple(position), tuple(look_at)

    def frame_robot(self, client=None) -> None:
        """Point the camera of ``client`` (None: every tab) at the robot as on load."""
        position, look_at = framing(self._waist())
        for c in [client] if client is not None else self.server.get_clients().values():
            with c.atomic():
                c.camera.position, c.camera.look_at = tuple(position), tuple(look_at)

    # -- live frames ----------------------------------------------------------------------------

    def _job_wind_mode(self, job_id: Any) -> str:
        """The wind mode a job ran with (its record), "force" if it cannot be read."""
        try:
            return (self.session.jobs.get(int(job_id)).get("environment") or {}).get("wind_mode", "force")
        except (AppError, TypeError, ValueError):
            return "force"

    def _job_pushes(self, job_id: Any) -> list:
        """A job's pushes as (start, end, body, force), from its record."""
        try:
            return push_spans(self.session.jobs.get(int(job_id)).get("environment") or {})
        except (AppError, TypeError, ValueError):
            return []

    def _job_robot(self, job_id: Any) -> str:
        try:
            return self.session.jobs.get(int(job_id)).get("robot") or DEFAULT_ROBOT
        except (AppError, TypeError, ValueError):
            return self.scene.robot_name

    def _live_ghost(self, frame: dict[str, Any]) -> tuple:
        """The ghost of a live frame: in a job's later runs (a pipeline's compensation and actual
        runs), its first run (the regular one) as it was at the same time, from the frames it
        streamed; none in the first run, or with the ghost off."""
        first = self._live.get("first_run") or []
        if not self.ghost_on or not frame.get("run") or len(first) < 2:
            return (None,)
        k = min(bisect.bisect_left(first, float(frame["t"]), key=lambda f: f[0]), len(first) - 1)
        return first[k][1], first[k][2]

    def show_live(self, frame: dict[str, Any]) -> None:
        """Show one frame streamed by a running job (``JobManager.frame``): pose and overlays in
        one atomic update, the ZMP trail of the current run, the live ZMP chart now and then."""
        live = self._live
        if frame.get("job") != live["job"]:
            live["wind_mode"] = self._job_wind_mode(frame.get("job"))
            live["pushes"] = self._job_pushes(frame.get("job"))
        if frame.get("job") != live["job"]:
            live["first_run"] = []  # (t, q, base) of the job's first run: the ghost of its later runs
        if frame.get("job") != live["job"] or frame.get("run") != live["run"]:
            live.update(job=frame.get("job"), run=frame.get("run"), drawn=0.0)
            live["rows"].clear()
        if frame.get("run") == 0 and frame.get("base") and None not in frame["base"]:
            live["first_run"].append((float(frame["t"]), frame["q"], frame["base"]))  # t increasing
        values = trace_io.frame_values(frame)  # the step's live columns (sim.record.COLUMNS)
        live["rows"].append(trace_io.live_cells(frame))
        with self._lock:
            if frame.get("job") != live.get("robot_job"):
                live["robot_job"] = frame.get("job")
                live["robot"] = self._job_robot(frame.get("job"))
            self.scene.set_robot(live["robot"])
            self.scene.set_slope(float(frame.get("slope") or 0.0))
            self.scene.pose(frame["q"], None, frame.get("base"))
            self.scene.set_ghost(*self._live_ghost(frame))
            self.scene.set_pushes(acting(live.get("pushes") or [], float(frame["t"])))
            contacts, hull = self.scene.contacts()
            polygon = list(values.get("polygon") or ()) or hull
            recent = itertools.takewhile(lambda r: r[0] >= frame["t"] - TRAIL_S, reversed(live["rows"]))
            trail_xy = np.array([r[_ZMP_CELLS] for r in recent][::-1], dtype=float).reshape(-1, 2)
            nan2 = (np.nan, np.nan)
            self._draw(trail_xy, zmp=values.get("zmp", nan2), com=values.get("com", (np.nan,) * 3),
                       cop=values.get("cop"), fzmp=values.get("fzmp", nan2), flag=bool(values.get("flag")),
                       polygon=polygon, contacts=contacts, wind=tuple(frame.get("wind") or (0, 0, 0)),
                       wind_mode=live.get("wind_mode", "force"), trunk=None,
                       zmp_simple=values.get("zmp_simple", nan2))
            self.live_frames += 1
            tilt = [v for v in values.get("sole_tilt", ()) if v == v]  # nan: not sent
            self.g_replay_info.content = (f"**live**: job {frame.get('job')}, run {frame.get('run')}, "
                                          f"iteration {frame.get('iteration')}, t = {frame['t']:.2f} s"
                                          + (" — **on an edge**" if values.get("edge") else "")
                                          + (f", sole tilt {max(tilt):.1f}°" if tilt else ""))
        now = time.monotonic()
        if now - live["drawn"] >= LIVE_CHART_S and len(live["rows"]) >= 2:
            live["drawn"] = now
            cols = dict(zip(trace_io.LIVE_CELLS, np.array(live["rows"]).T))
            for handle, axis in ((self.g_zmp_x, "x"), (self.g_zmp_y, "y")):
                chart = plots.zmp_chart(cols, axis, dt=0.0)
                self._set_chart(handle, plots.Chart(f"live, job {frame.get('job')} run "
                                                    f"{frame.get('run')}: {chart.title}",
                                                    chart.data, chart.series))

    def _newest_frame(self, running: int | None) -> dict[str, Any] | None:
        """Job ``running``'s newest frame if it is one not shown yet."""
        if running is None:
            return None
        frame = self.session.jobs.frame(running)
        if frame is None or (frame.get("job"), frame.get("seq")) == (self._live["job"], self._live["seq"]):
            return None
        self._live["seq"] = frame.get("seq")
        return frame

    def _frame_loop(self) -> None:
        last = time.monotonic()
        rate_t, rate_n = last, self.scene.updates
        while not self._stop.is_set():
            now = time.monotonic()
            if now - rate_t >= 1.0:
                self.frame_rate = (self.scene.updates - rate_n) / (now - rate_t)
                rate_t, rate_n = now, self.scene.updates
                self.g_rate.content = (f"sending {self.frame_rate:.0f} frames/s"
                                       if self.frame_rate > 0 else "")
            dt, last = now - last, now
            try:
                running = self.session.jobs.status().get("running")
                frame = self._newest_frame(running)
                if frame is not None:
                    self.show_live(frame)
                elif (r := self.replay) is not None and self.playing and running is None:
                    self.replay_t += dt * self.speed
                    if self.replay_t > r.duration:
                        self.replay_t = 0.0
                    self.show_frame(r.index(self.replay_t))
                    self._each_tab(lambda tab: tab.show_time(self.replay_t))
            except Exception as exc:  # keep streaming; show what went wrong
                self.status.content = f"**view error (frames):** {type(exc).__name__}: {exc}"
            spent = time.monotonic() - now
            self._stop.wait(frame_pause(spent))


READ_PAUSE_S = 0.002
"""The pause after each chunk of a trace the view parses [s] (``sim.trace_io.read_columns``):
the view reads each ended job's traces in the server's process, and the API's event loop takes
the interpreter several times a request. With a mere hand-over, 50 pollers of the session and
the jobs list waited 31-106 ms at p99 while experiments ran (``python -m app.load --routes
session,jobs --job experiment``), with this pause 28-86 ms; a trace of walk.xml loads in 0.59 s
instead of 0.27 s."""


def _read_trace(path) -> dict[str, np.ndarray]:
    """A job's trace CSV as columns, cached, read leaving the API's event loop room."""
    from sim.trace_io import cached_arrays

    return cached_arrays(path, pause_s=READ_PAUSE_S)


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


def start_view(session, host: str = "127.0.0.1", port: int = 8080,
               default_motion: str | None = "walk") -> View:
    """Start the view on ``session`` and print its URL. A workspace whose saved session names no
    motion yet loads ``default_motion``."""
    if default_motion and "motion" not in session.storage.load_session_state():
        try:
            session.load_motion(default_motion)
        except AppError:
            pass
    view = View(session, host=host, port=port)
    shown = f"[{host}]" if ":" in host else host
    print(f"counterbalance view: http://{shown}:{view.port}", flush=True)
    return view
