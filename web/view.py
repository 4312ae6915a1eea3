"""The browser view (viser): shows the session and forwards edits to it; the session does the work.

``View(service, host, port)`` binds a viser server to the app's ``app.service.Service`` (the
same one the API's routers call; the view calls nothing else of app). Edits made here go through
the service's validated paths (via points: the ``web.editor`` panel, on ``update_motion`` as
``/api/motions/...``; settings and environment: ``set_settings`` / ``set_environment``; jobs:
``submit``); a poller thread brings
changes made through the API back into the GUI, follows the jobs (``web.job_follower``: progress
bar, a notification when one ends) and, when a job ends, loads its trace for replay
(``web.replay``) and its files into the charts (``web.charts_panel``).

Tabs: any number of browser tabs watch the same session. What the view shows (status, progress,
charts, the replay's line, the results, the sweep's map) and the 3D scene are shared by every
tab; the controls are each tab's own (``web.controls``). The first tab to connect holds control;
another takes it with its "Take control" button; when the holder closes, the longest-open tab
left holds it. The other tabs watch: their controls that change something are disabled, and an
edit from them is refused. The poller shows every change of the session (from the API, the tab
in control, a job) in every tab's controls, within ``POLL_S``.

Frames: while a job runs, the frame thread shows the newest frame the worker streamed
(``web.live``); otherwise it replays the loaded trace (``web.replay.Playback``: play/pause,
speed, time scrubber). Either way each frame poses the robot and draws the overlays in one
``server.atomic()`` block (``RobotScene.draw``), sent to every connected tab, and moves the
cameras that follow the robot (``web.camera``). ``View.scene.updates`` counts them;
``View.frame_rate`` is the rate over the last second.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable
from typing import Any, Literal

import viser

from app.errors import AppError, Conflict
from app.service import CORRECTING_KINDS, Service
from sim.errors import MotionError
from web import camera
from web.charts_panel import ChartsPanel
from web.controls import SLOTS, TabControls, Tabs
from web.frame_loop import FrameLoop
from web.job_follower import JobFollower, apply_suggestion
from web.live import LiveStream
from web.replay import Playback, Replay
from web.results_panel import ResultsPanel
from web.scene import RobotScene
from web.sweep_panel import SweepPanel

POLL_S = 0.25
"""The poller's period [s]: session changes and the jobs' progress show within it."""


class View:
    """The viser view of ``session`` on ``host:port`` (port 0: the OS picks one).

    The GUI has two parts. What the view shows (status, progress, the replay's line, the results'
    numbers, the charts, the sweep's map) is one GUI on ``server.gui``, the same in every tab,
    like the 3D scene. Around it, each tab that connects gets its own controls
    (``web.controls.TabControls`` on its ``client.gui``); one tab holds control at a time
    (``tabs.holder``, shown in every tab), the others watch with their controls disabled.

    The view wires its parts: the replay (``playback``), the live frames (``live``), the jobs it
    follows (``follower``), the shared panels (``charts``, ``results``, ``sweeps``, ``optimize``).
    ``environment_map``: ``web.scene.RobotScene``'s (False: the default lights only).
    """

    def __init__(self, service: Service, host: str = "127.0.0.1", port: int = 8080, *,
                 environment_map: bool = True) -> None:
        self.service = service
        self.session = service.session  # the working state the service runs on (tests look at it)
        self.server = viser.ViserServer(host=host, port=port, label="counterbalance", verbose=False)
        self.server.gui.configure_theme(control_width="large")
        self.scene = RobotScene(self.server, slope=service.environment.slope, robot=service.robot,
                                environment_map=environment_map)
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._last_state: dict[str, Any] | None = None
        self._last_etag: str | None = None
        self._motions: tuple[str, ...] = ()
        self.tabs = Tabs()
        self.slots = self._build_shared()
        self.playback = Playback(service, self.scene, self._lock, self._each_tab, self._notify,
                                 self.g_replay_info, self._follow)
        self.live = LiveStream(service, self.scene, self._lock, self.g_replay_info, self.charts, self._follow)
        self.follower = JobFollower(service, self._lock, self.status, self.progress, self._notify,
                                seen=self._job_seen, ended=self._job_done)
        self.frames = FrameLoop(self.scene, self._frame_step, self.g_rate, self.status, self._stop)
        self._sync_from_session(force=True)
        self.server.initial_camera.position = camera.CAMERA_POSITION
        self.server.initial_camera.look_at = camera.CAMERA_LOOK_AT
        def connect(client: viser.ClientHandle) -> None:
            self.open_tab(client.gui, client.client_id)

        self.server.on_client_connect(connect)
        self.server.on_client_disconnect(lambda client: self.close_tab(client.client_id))
        self._threads = [threading.Thread(target=self._poll_loop, name="view-poll", daemon=True),
                         threading.Thread(target=self.frames.run, name="view-frames", daemon=True)]
        for th in self._threads:
            th.start()

    @property
    def frame_rate(self) -> float:
        """Scene updates sent per second over the last second (live frames or replay)."""
        return self.frames.rate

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
            self.results = ResultsPanel(gui, self.service)
        slots["Camera"] = gui.add_folder("Camera")
        with gui.add_folder("Replay") as slots["Replay"]:
            self.g_replay_info = gui.add_markdown("no run loaded")
            self.g_rate = gui.add_markdown("")
        with gui.add_folder("Plots"):
            self.charts = ChartsPanel(gui, self.service, self._notify)
            self.optimize = self.charts.optimize
            with self.charts.tabs.add_tab("Sweep"):
                slots["Sweep"] = gui.add_folder(None)
                self.sweeps = SweepPanel(gui, self.service)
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
            job = self.service.submit(kind, **options).to_dict()
            self.follower.watch(job)
            self._notify("Job queued", f"{kind} job {job['id']}", event)

        self._guard(event, go, tab=tab)

    def play_corrected(self, event, *, tab: TabControls | None = None) -> None:
        """Save the corrected motion of the newest correcting job as ``<motion>_corrected`` and
        play it (the Actual run button)."""
        def go() -> None:
            name, job = self.service.play_corrected()
            self.follower.watch(job.to_dict())
            self._notify("Job queued", f"actual run of {name} (job {job.id})", event)

        self._guard(event, go, tab=tab)

    def cancel_running(self, event, *, tab: TabControls | None = None) -> None:
        def go() -> None:
            running = self.service.running_job()
            if running is None:
                raise Conflict("no job is running")
            self.service.cancel(running)
            self._notify("Cancelling", f"job {running}", event)

        self._guard(event, go, tab=tab)

    # -- session -> GUI -------------------------------------------------------------------------

    def _sync_from_session(self, force: bool = False) -> None:
        """Show the session's state in every tab's controls when it changed (or ``force``), and
        the motion's via points when its file changed."""
        with self._lock:
            state = self.service.to_dict()
            try:
                etag = self.service.motion_etag(state["motion"])
            except AppError:
                etag = None
            changed = force or state != self._last_state
            if changed:
                self._last_state = state
                self._motions = tuple(m.name for m in self.service.motions())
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
        self.follower.follow()

    def _job_seen(self, job: dict[str, Any]) -> None:
        """A watched job at a poll: the panels that follow it while it runs."""
        if job["kind"] == "sweep":
            self.show_sweep(job)
        elif job["kind"] in CORRECTING_KINDS and job["state"] == "running":
            self.optimize.follow(job)  # the live cost per generation, if it optimises

    def show_sweep(self, job: dict[str, Any]) -> None:
        """Show a sweep job (running or ended): its map, and its cell buttons in every tab."""
        self.sweeps.follow(job)
        self._each_tab(lambda tab: tab.sweep.show_cells(self.sweeps.layout))

    def _job_done(self, job: dict[str, Any]) -> None:
        """A watched job has ended: a done one's results, downloads, suggestion and replay."""
        if job["state"] == "done":
            self.results.show(job)
            self._each_tab(lambda tab: tab.downloads.show())
        if job["state"] == "done" and job["kind"] == "suggest":
            apply_suggestion(self.service, job, self._notify)
        if job["state"] == "done" and "trace.csv" in (job.get("files") or []) and job["kind"] != "suggest":
            self.load_replay(job)

    # -- replay, live frames and cameras ----------------------------------------------------------

    @property
    def replay(self) -> Replay | None:
        """The loaded replay (``playback.replay``)."""
        return self.playback.replay

    @replay.setter
    def replay(self, replay: Replay | None) -> None:
        self.playback.replay = replay

    def load_replay(self, job: dict[str, Any]) -> None:
        """Load a finished job's trace, show its first frame, frame the robot and fill the charts."""
        replay = self.playback.load(job)
        self.frame_robot()  # frames the robot on load
        self.charts.show(job, replay.columns)

    def set_replay(self, **change: Any) -> None:
        """``Playback.set_replay``: play or pause, the speed, the ghost on or off."""
        self.playback.set_replay(**change)

    def show_frame(self, i: int) -> None:
        """Show step ``i`` of the loaded replay (``Playback.show_frame``)."""
        self.playback.show_frame(i)

    def _follow(self) -> None:
        """Move the camera of every tab that follows the robot."""
        camera.follow(self.server, self.tabs, self.scene.waist())

    def frame_robot(self, client=None) -> None:
        """Point the camera of ``client`` (None: every tab) at the robot as on load."""
        camera.frame([client] if client is not None else self.server.get_clients().values(), self.scene.waist())

    def _frame_step(self, dt: float) -> None:
        """One frame: the running job's newest frame, else the replay on by ``dt`` [s] if it plays."""
        running = self.service.running_job()
        frame = self.live.newest(running)
        if frame is not None:
            self.live.show(frame, ghost_on=self.playback.ghost_on)
        elif running is None:
            self.playback.advance(dt)


def start_view(service: Service, host: str = "127.0.0.1", port: int = 8080,
               default_motion: str | None = "walk", environment_map: bool = True) -> View:
    """Start the view on ``service`` and print its URL. A workspace whose saved session names no
    motion yet loads ``default_motion``; ``environment_map``: ``RobotScene``'s."""
    if default_motion and "motion" not in service.saved_state():
        try:
            service.load_motion(default_motion)
        except AppError:
            pass
    view = View(service, host=host, port=port, environment_map=environment_map)
    shown = f"[{host}]" if ":" in host else host
    print(f"counterbalance view: http://{shown}:{view.port}", flush=True)
    return view
