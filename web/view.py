"""The browser view (viser): shows the session and forwards edits to it; the session does the work.

``View(session, host, port)`` binds a viser server to the app's ``Session`` (the same one the API
drives). Edits made here go through the session's own validated paths (via points: the
``web.editor`` panel, on ``storage.update_motion`` as ``/api/motions/...``; settings and
environment: ``set_settings`` / ``set_environment``; jobs: ``submit``); a poller thread brings
changes made through the API back into the GUI, follows the jobs (progress bar, a notification
when one ends) and, when a job ends, loads its trace for replay and its files into the charts
(``web.plots``).

Frames: while a job runs, the frame thread shows the newest frame the worker streamed
(``JobManager.frame``: pose and balance record of the running simulation, at most 60 a second);
otherwise it replays the loaded trace (play/pause, speed, time scrubber). Either way each frame
poses the robot and draws the overlays in one ``server.atomic()`` block (``RobotScene.show``),
sent to every connected tab. ``View.scene.updates`` counts them; ``View.frame_rate`` is the rate
over the last second.
"""

from __future__ import annotations

import collections
import itertools
import json
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import viser

from app import kinds
from sim.counterbalance import JACOBIAN_MODES, CorrectionConfig
from sim.environment import WIND_MODES, Environment
from app.errors import AppError, Conflict
from app.storage import TERMINAL_STATES
from sim.errors import MotionError
from sim.interpolate import METHODS
from sim.joints import GROUPS, JOINTS
from web import overlays as ov
from web import plots
from web.editor import ViaPointEditor
from web.results_panel import ResultsPanel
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
TRAIL_S = 2.0
"""Length of the ZMP trail drawn behind the current frame [s]."""
LIVE_CHART_S = 0.5
"""Period of the live ZMP chart's refresh while a job streams [s]."""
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

    def __init__(self, job: dict[str, Any], columns: dict[str, list]) -> None:
        from sim.joints import JOINT_NAMES

        def arr(name: str) -> np.ndarray:
            values = columns[name]
            if isinstance(values, np.ndarray):
                return values.astype(float, copy=False)
            return np.array([np.nan if v is None else v for v in values], dtype=float)

        self.job = job
        self.columns = columns
        self.t = arr("t")
        self.q = np.stack([arr(f"actual_{n}") for n in JOINT_NAMES], axis=1)
        self.trunk = np.stack([arr("trunk_x"), arr("trunk_y"), arr("trunk_z")], axis=1)
        names = ("base_x", "base_y", "base_z", "base_qw", "base_qx", "base_qy", "base_qz")
        self.base = np.stack([arr(n) for n in names], axis=1) if all(n in columns for n in names) else None
        self.zmp = np.stack([arr("zmp_x"), arr("zmp_y")], axis=1)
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
    """The viser view of ``session`` on ``host:port`` (port 0: the OS picks one)."""

    def __init__(self, session, host: str = "127.0.0.1", port: int = 8080) -> None:
        self.session = session
        self.server = viser.ViserServer(host=host, port=port, label="counterbalance", verbose=False)
        self.server.gui.configure_theme(control_width="large")
        self.scene = RobotScene(self.server, slope=session.environment.slope)
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._watched: dict[int, str] = {}
        self._last_state: dict[str, Any] | None = None
        self._last_etag: str | None = None
        self.replay: Replay | None = None
        self.ghost: Replay | None = None  # another run drawn in step with the replay
        self._ghost_regular: Replay | None = None
        self._replay_t = 0.0
        self.frame_rate = 0.0
        """Scene updates sent per second over the last second (live frames or replay)."""
        self.live_frames = 0
        """Live frames of running jobs shown so far."""
        self._live: dict[str, Any] = {"job": None, "seq": None, "run": None,
                                      "rows": collections.deque(maxlen=20000), "drawn": 0.0}
        self._build_gui()
        self._sync_from_session(force=True)
        self.server.initial_camera.position = CAMERA_POSITION
        self.server.initial_camera.look_at = CAMERA_LOOK_AT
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

    # -- GUI ------------------------------------------------------------------------------------

    def _build_gui(self) -> None:
        gui = self.server.gui
        self.status = gui.add_markdown("**counterbalance** — idle")
        self.progress = gui.add_progress_bar(0.0, animated=False)
        with gui.add_folder("Motion"):
            names = [m.name for m in self.session.storage.list_motions()] or [self.session.motion]
            self.g_motion = gui.add_dropdown("Motion", names, initial_value=self.session.motion)
            self.g_motion.on_update(self._on_motion)
        with gui.add_folder("Via point"):
            self.editor = ViaPointEditor(gui, self.session, self._guard, self._notify, self._lock)
        with gui.add_folder("Correction joints"):
            self.g_suggest = gui.add_button("Suggest joints", hint="rank joint sets on the motion and "
                                            "environment (counterbalance suggest) and tick the best")
            self.g_suggest.on_click(lambda e: self._submit(e, "suggest"))
            self.g_joints: dict[str, Any] = {}
            for group in GROUPS:
                with gui.add_folder(group.replace("_", " "), expand_by_default=group == "torso"):
                    for spec in JOINTS:
                        if spec.group == group:
                            box = gui.add_checkbox(spec.name, False, hint=spec.motion)
                            box.on_update(self._on_joint_box)
                            self.g_joints[spec.name] = box
        with gui.add_folder("Environment"):
            self.g_wind = gui.add_vector3(_wind_label("force"), (0.0, 0.0, 0.0), step=0.1)
            self.g_wind_mode = gui.add_dropdown("Wind mode", WIND_MODES, initial_value="force",
                                                hint="force: the vector is a constant force on the "
                                                     "trunk [N]; aero: MuJoCo's fluid model, the "
                                                     "vector is the air's velocity [m/s]")
            self.g_slope = gui.add_number("Slope [rad]", 0.0, min=-0.3, max=0.3, step=0.001)
            for handle in (self.g_wind, self.g_wind_mode, self.g_slope):
                handle.on_update(self._on_environment)
        with gui.add_folder("Counterbalance"):
            self.g_alpha = gui.add_number("Alpha", 0.5, min=0.01, max=1.0, step=0.01)
            self.g_zeta = gui.add_number("Zeta [m]", CorrectionConfig().zeta, min=0.0, max=0.1, step=0.001,
                                         hint="below this |dp| the full correction is applied")
            self.g_iterations = gui.add_number("Iterations", 5, min=1, max=50, step=1)
            self.g_interp = gui.add_dropdown("Interpolation", METHODS, initial_value="simple")
            self.g_jacobian = gui.add_dropdown("Jacobian mode", JACOBIAN_MODES,
                                               initial_value="table-analytic")
            for handle in (self.g_alpha, self.g_zeta, self.g_iterations, self.g_interp,
                           self.g_jacobian):
                handle.on_update(self._on_settings)
        with gui.add_folder("Run"):
            self.g_regular = gui.add_button("Regular run")
            self.g_learn = gui.add_button("Learning run")
            self.g_compensate = gui.add_button("Compensation iterations")
            self.g_actual = gui.add_button("Actual run", hint="plays the corrected motion MG' of "
                                                              "the last correcting job")
            self.g_pipeline = gui.add_button("Full pipeline")
            self.g_regular.on_click(lambda e: self._submit(e, "regular"))
            self.g_learn.on_click(lambda e: self._submit(e, "learn"))
            self.g_compensate.on_click(lambda e: self._submit(e, "compensate"))
            self.g_actual.on_click(self._on_actual)
            self.g_pipeline.on_click(lambda e: self._submit(e, "pipeline"))
            presets = kinds.presets() or ("exp1",)
            self.g_preset = gui.add_dropdown("Experiment", presets, initial_value=presets[0])
            self.g_experiment = gui.add_button("Run experiment")
            self.g_experiment.on_click(self._on_experiment)
            self.g_cancel = gui.add_button("Cancel job", color="red")
            self.g_cancel.on_click(self._on_cancel)
        with gui.add_folder("Results"):
            self.results = ResultsPanel(gui, self.session, self._notify)
        with gui.add_folder("Camera"):
            self.g_follow = gui.add_checkbox("Follow the robot", True, hint="the camera moves with the waist")
            self.g_reset_view = gui.add_button("Reset view", hint="frame the robot as on load")
            self.g_reset_view.on_click(lambda e: self.frame_robot())
        with gui.add_folder("Replay"):
            self.g_replay_info = gui.add_markdown("no run loaded")
            self.g_play = gui.add_checkbox("Play", False)
            self.g_rate = gui.add_markdown("")
            self.g_speed = gui.add_slider("Speed", min=0.1, max=4.0, step=0.1, initial_value=1.0)
            self.g_scrub = gui.add_slider("Replay time [s]", min=0.0, max=1.0, step=0.001, initial_value=0.0)
            self.g_scrub.on_update(self._on_scrub)
            self.g_ghost_on = gui.add_checkbox("Ghost", True, hint="draw another run as a stick figure, in step")
            self.g_ghost = gui.add_dropdown("Ghost run", (GHOST_REGULAR,), initial_value=GHOST_REGULAR,
                                            hint="the regular run of the job shown, or an earlier job")
            self.g_ghost_on.on_update(lambda e: self._redraw())
            self.g_ghost.on_update(self._on_ghost_choice)
        with gui.add_folder("Plots"):
            tabs = gui.add_tab_group()
            empty = ((np.zeros(2), np.zeros(2)), ({"label": "t [s]"}, {"label": "-"}))
            opts = {"scales": plots.SCALES}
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
            sweep_tab = tabs.add_tab("Sweep")
            with sweep_tab:
                self.sweeps = SweepPanel(gui, sweep_tab, self.session, self._submit, self._notify)

    def _notify(self, title: str, body: str, event=None, color: str | None = None) -> None:
        clients = [event.client] if event is not None and event.client is not None else \
            list(self.server.get_clients().values())
        for client in clients:
            try:
                client.add_notification(title, body, auto_close_seconds=6.0, color=color)
            except Exception:  # a client that just left
                pass

    def _guard(self, event, fn) -> None:
        """Run an edit from a client; an invalid one is refused with a notification and the GUI
        shows the session's state again."""
        if event.client is None:  # our own assignment, not a user's edit
            return
        try:
            fn()
        except (AppError, MotionError) as exc:
            self._notify("Refused", str(exc), event, color="red")
        self._sync_from_session(force=True)

    # -- edits ----------------------------------------------------------------------------------

    def _on_motion(self, event) -> None:
        self._guard(event, lambda: self.session.load_motion(self.g_motion.value))

    def _on_joint_box(self, event) -> None:
        joints = [n for n, box in self.g_joints.items() if box.value]
        self._guard(event, lambda: self.session.set_settings({"joints": joints}))

    def _on_environment(self, event) -> None:
        changes = {"wind": [float(w) for w in self.g_wind.value], "wind_mode": self.g_wind_mode.value,
                   "slope": float(self.g_slope.value)}
        self._guard(event, lambda: self.session.set_environment(changes))

    def _on_settings(self, event) -> None:
        changes = {"alpha": float(self.g_alpha.value), "zeta": float(self.g_zeta.value),
                   "iterations": int(self.g_iterations.value), "interp": self.g_interp.value,
                   "jacobian": self.g_jacobian.value}
        self._guard(event, lambda: self.session.set_settings(changes))

    def _submit(self, event, kind: str, **options) -> None:
        def go() -> None:
            job = self.session.submit(kind, **options)
            with self._lock:
                self._watched[job["id"]] = job["state"]
            self._notify("Job queued", f"{kind} job {job['id']}", event)

        self._guard(event, go)

    def _on_experiment(self, event) -> None:
        self._submit(event, "experiment", preset=self.g_preset.value)

    def _on_actual(self, event) -> None:
        """Save the corrected motion of the newest correcting job as ``<motion>_corrected`` and
        play it."""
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

        self._guard(event, go)

    def _on_cancel(self, event) -> None:
        def go() -> None:
            running = self.session.jobs.status().get("running")
            if running is None:
                raise Conflict("no job is running")
            self.session.jobs.cancel(running)
            self._notify("Cancelling", f"job {running}", event)

        self._guard(event, go)

    # -- session -> GUI -------------------------------------------------------------------------

    def _sync_from_session(self, force: bool = False) -> None:
        with self._lock:
            state = self.session.to_dict()
            try:
                etag = self.session.storage.current_etag(state["motion"])
            except AppError:
                etag = None
            changed = force or state != self._last_state
            if changed:
                self._last_state = state
                names = [m.name for m in self.session.storage.list_motions()]
                if tuple(names) != tuple(self.g_motion.options):
                    self.g_motion.options = names
                self.g_motion.value = state["motion"]
                chosen = set(state["settings"]["joints"])
                for name, box in self.g_joints.items():
                    box.value = name in chosen
                env, cfg = state["environment"], state["settings"]
                self.g_wind.value = tuple(float(w) for w in env["wind"])
                self.g_wind_mode.value = env["wind_mode"]
                self.g_wind.label = _wind_label(env["wind_mode"])
                self.g_slope.value = float(env["slope"])
                self.g_alpha.value = float(cfg["alpha"])
                self.g_zeta.value = float(cfg["zeta"])
                self.g_iterations.value = int(cfg["iterations"])
                self.g_interp.value = cfg["interp"]
                self.g_jacobian.value = cfg["jacobian"]
                if self.replay is None:
                    self.scene.set_slope(float(env["slope"]))
            if changed or etag != self._last_etag:  # a setting (interp) changes the curve too
                self._last_etag = etag
                self.editor.load()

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
                self.sweeps.follow(job)
            if job["state"] in TERMINAL_STATES:
                with self._lock:
                    self._watched.pop(job_id, None)
                self._job_ended(job)
            elif shown is None or job["state"] == "running":
                shown = job
        if shown is not None:
            p = shown["progress"]
            self.progress.value = 100.0 * float(p.get("fraction", 0.0))
            self.status.content = (f"**{shown['kind']} job {shown['id']}**: {shown['state']}, "
                                   f"iteration {p.get('iteration', 0)}, FZMP {p.get('fzmp_count', 0)}")

    def _job_ended(self, job: dict[str, Any]) -> None:
        self.progress.value = 100.0 if job["state"] == "done" else 0.0
        summary = job.get("summary") or {}
        if job["state"] == "done":
            body = (f"FZMP episodes {summary.get('fzmp_episodes', '?')}, on an edge "
                    f"{summary.get('edge_time_s', '?')} s ({summary.get('edge_events', '?')} events), "
                    f"sole tilt {summary.get('max_sole_tilt_deg', '?')}°, fell {summary.get('fell', '?')}")
        else:
            body = job.get("error") or job["state"]
        self.status.content = f"**{job['kind']} job {job['id']}**: {job['state']} — {body}"
        self._notify(f"Job {job['id']} {job['state']}", f"{job['kind']}: {body}",
                     color="green" if job["state"] == "done" else "red")
        if job["state"] == "done":
            self.results.show(job)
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

    def show_charts(self, job: dict[str, Any], columns: dict[str, list]) -> None:
        """Fill the charts from a finished job: its trace and, for a correcting job, its regular
        run, adjustments and result."""
        from app.traces import read_arrays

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
                                plots.joints_chart(read_arrays(path("regular.csv")), columns, joints))
            if "adjustments.csv" in files:
                self._set_chart(self.g_adjust_plot, plots.adjustments_chart(read_arrays(path("adjustments.csv"))))
            if "result.json" in files:
                result = json.loads(path("result.json").read_text())
                if "iterations" in result:
                    self._set_chart(self.g_iter_plot, plots.iterations_chart(result))
        except (ValueError, KeyError, OSError, AppError) as exc:
            self._notify("Charts", f"{label}: {exc}", color="yellow")

    # -- replay ---------------------------------------------------------------------------------

    def load_replay(self, job: dict[str, Any]) -> None:
        """Load a finished job's trace, show its first frame and fill the charts."""
        from app.traces import read_arrays

        path = self.session.storage.job_file(job["id"], "trace.csv", job.get("files") or [])
        replay = Replay(job, read_arrays(path))
        files = job.get("files") or []
        ghost = None
        if "regular.csv" in files:  # a correcting job: its regular run is the default ghost
            ghost = Replay(job, read_arrays(self.session.storage.job_file(job["id"], "regular.csv", files)))
        with self._lock:
            self.replay = replay
            self.ghost = ghost
            self._ghost_regular = ghost
            earlier = [f"job {j['id']} ({j['kind']}, {j['motion']})" for j in self.session.jobs.list(limit=50)
                       if j["state"] == "done" and j["id"] != job["id"] and "trace.csv" in (j.get("files") or [])]
            self.g_ghost.options = (GHOST_REGULAR, *earlier)
            self.g_ghost.value = GHOST_REGULAR
            self.scene.set_slope(replay.slope)
            self._replay_t = 0.0
            self.g_scrub.max = max(replay.duration, 0.001)
            self.g_scrub.value = 0.0
            self.g_replay_info.content = (f"{job['kind']} job {job['id']} ({job['motion']}), "
                                          f"{replay.duration:.2f} s")
        self.show_frame(0)
        self.frame_robot()  # frames the robot on load
        self.show_charts(job, replay.columns)

    def _on_ghost_choice(self, event) -> None:
        """Another run as the ghost: the job's regular run, or an earlier job's trace."""
        from app.traces import read_arrays

        choice = self.g_ghost.value
        try:
            if choice == GHOST_REGULAR:
                ghost = self._ghost_regular
            else:
                job = self.session.jobs.get(int(choice.split()[1]))
                ghost = Replay(job, read_arrays(self.session.storage.job_file(job["id"], "trace.csv", job["files"])))
        except (AppError, OSError, ValueError, IndexError) as exc:
            self._notify("Ghost", f"{choice}: {exc}", event, color="red")
            return
        with self._lock:
            self.ghost = ghost
        self._redraw()

    def _redraw(self) -> None:
        if self.replay is not None:
            self.show_frame(self.replay.index(self._replay_t))

    def _on_scrub(self, event) -> None:
        if event.client is not None and self.replay is not None:
            self._replay_t = float(self.g_scrub.value)
            self.show_frame(self.replay.index(self._replay_t))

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
            if g is not None and self.g_ghost_on.value and g.base is not None:
                j = g.index(r.t[i])  # in step: the ghost's row at this frame's time
                self.scene.set_ghost(g.q[j], g.base[j])
            else:
                self.scene.set_ghost(None)
            self.scene.set_pushes(r.pushes_at(float(r.t[i])))
            contacts, polygon = self.scene.contacts(row["flat"])
            start = r.index(r.t[i] - TRAIL_S)
            self._draw(r.zmp[start:i + 1:20], zmp=row["zmp"], com=row["com"], cop=row["cop"],
                       fzmp=row["fzmp"], flag=row["flag"], polygon=polygon, contacts=contacts,
                       wind=r.wind, wind_mode=r.wind_mode, trunk=row["trunk"])

    def _draw(self, trail_xy, **overlay) -> None:
        """Send the posed robot, the overlays (``overlays.build_overlay``'s ground-frame inputs)
        and the ZMP trail (k, 2) [m] in one atomic update."""
        rot = self.scene.rotation
        trail = None
        if len(trail_xy) >= 2:
            trail = np.column_stack([trail_xy, np.full(len(trail_xy), ov.LIFT)]) @ rot.T
        self.scene.show(ov.build_overlay(rotation=rot, **overlay), trail)
        if self.g_follow.value:
            self._follow()

    def _waist(self) -> np.ndarray:
        return self.scene.data.xpos[self.scene.robot.base].copy()

    def _follow(self) -> None:
        """Move every tab's camera with the robot (once it has gone ``FOLLOW_STEP_M``)."""
        target = self._waist()
        for client in self.server.get_clients().values():
            cam = client.camera
            if np.hypot(*(np.asarray(cam.look_at)[:2] - target[:2])) < FOLLOW_STEP_M:
                continue
            position, look_at = follow_camera(cam.position, cam.look_at, target)
            with client.atomic():
                cam.position, cam.look_at = tuple(position), tuple(look_at)

    def frame_robot(self) -> None:
        """Point every tab's camera at the robot as on load."""
        position, look_at = framing(self._waist())
        for client in self.server.get_clients().values():
            with client.atomic():
                client.camera.position, client.camera.look_at = tuple(position), tuple(look_at)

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

    def show_live(self, frame: dict[str, Any]) -> None:
        """Show one frame streamed by a running job (``JobManager.frame``): pose and overlays in
        one atomic update, the ZMP trail of the current run, the live ZMP chart now and then."""
        live = self._live
        if frame.get("job") != live["job"]:
            live["wind_mode"] = self._job_wind_mode(frame.get("job"))
            live["pushes"] = self._job_pushes(frame.get("job"))
        if frame.get("job") != live["job"] or frame.get("run") != live["run"]:
            live.update(job=frame.get("job"), run=frame.get("run"), drawn=0.0)
            live["rows"].clear()
        nan2 = (np.nan, np.nan)
        zmp = tuple(np.nan if v is None else v for v in (frame.get("zmp") or nan2))
        com = tuple(np.nan if v is None else v for v in (frame.get("com") or (np.nan,) * 3))
        fzmp = tuple(np.nan if v is None else v for v in (frame.get("fzmp") or nan2))
        flat = frame.get("flat_polygon") or []
        ext = ((min(p[0] for p in flat), max(p[0] for p in flat), min(p[1] for p in flat),
                max(p[1] for p in flat)) if flat else (np.nan,) * 4)
        live["rows"].append((float(frame["t"]), *zmp, *com[:2], *fzmp, bool(frame.get("flag")), *ext,
                             bool(frame.get("edge"))))
        with self._lock:
            self.scene.set_slope(float(frame.get("slope") or 0.0))
            self.scene.pose(frame["q"], None, frame.get("base"))
            self.scene.set_ghost(None)
            self.scene.set_pushes(acting(live.get("pushes") or [], float(frame["t"])))
            contacts, hull = self.scene.contacts()
            polygon = [tuple(p) for p in frame.get("polygon") or []] or hull
            recent = itertools.takewhile(lambda r: r[0] >= frame["t"] - TRAIL_S, reversed(live["rows"]))
            trail_xy = np.array([r[1:3] for r in recent][::-1], dtype=float).reshape(-1, 2)
            self._draw(trail_xy, zmp=zmp, com=com, cop=frame.get("cop"), fzmp=fzmp,
                       flag=bool(frame.get("flag")), polygon=polygon, contacts=contacts,
                       wind=tuple(frame.get("wind") or (0, 0, 0)),
                       wind_mode=live.get("wind_mode", "force"), trunk=None)
            self.live_frames += 1
            tilt = [v for v in (frame.get("sole_tilt") or []) if v is not None]
            self.g_replay_info.content = (f"**live**: job {frame.get('job')}, run {frame.get('run')}, "
                                          f"iteration {frame.get('iteration')}, t = {frame['t']:.2f} s"
                                          + (" — **on an edge**" if frame.get("edge") else "")
                                          + (f", sole tilt {max(tilt):.1f}°" if tilt else ""))
        now = time.monotonic()
        if now - live["drawn"] >= LIVE_CHART_S and len(live["rows"]) >= 2:
            live["drawn"] = now
            cols = dict(zip(("t", "zmp_x", "zmp_y", "com_x", "com_y", "fzmp_x", "fzmp_y", "flag",
                             "flat_xmin", "flat_xmax", "flat_ymin", "flat_ymax", "edge"),
                            (list(c) for c in zip(*live["rows"]))))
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
                elif (r := self.replay) is not None and self.g_play.value and running is None:
                    self._replay_t += dt * float(self.g_speed.value)
                    if self._replay_t > r.duration:
                        self._replay_t = 0.0
                    self.show_frame(r.index(self._replay_t))
                    self.g_scrub.value = round(self._replay_t, 3)
            except Exception as exc:  # keep streaming; show what went wrong
                self.status.content = f"**view error (frames):** {type(exc).__name__}: {exc}"
            spent = time.monotonic() - now
            self._stop.wait(max(0.0, FRAME_S - spent))


def _wind_label(mode: str) -> str:
    """The wind vector's label: a force [N] or the air's velocity [m/s]."""
    return f"Wind [{Environment(wind_mode=mode).wind_unit}]"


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
