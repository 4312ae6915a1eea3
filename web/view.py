"""The browser view (viser): shows the session and forwards edits to it; the session does the work.

``View(session, host, port)`` binds a viser server to the app's ``Session`` (the same one the API
drives). Edits made here go through the session's own validated paths (via points:
``storage.update_motion`` with ``Motion.with_point``, as ``PATCH /api/motions/...``; settings and
environment: ``set_settings`` / ``set_environment``; jobs: ``submit``); a poller thread brings
changes made through the API back into the GUI, follows the jobs (progress bar, a notification
when one ends) and loads a finished job's ``trace.csv`` for replay.

Replay: play/pause, speed and a time scrubber; each frame poses the robot and draws the overlays
in one ``server.atomic()`` block (``RobotScene.show``). ``View.scene.updates`` counts them.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
import viser

from app.errors import AppError
from app.storage import TERMINAL_STATES
from sim.joints import BY_NAME, GROUPS, JOINTS
from web import overlays as ov
from web.scene import RobotScene

CAMERA_POSITION = (0.45, -0.6, 0.4)
CAMERA_LOOK_AT = (0.15, 0.0, 0.2)
POLL_S = 0.25
FRAME_S = 1.0 / 60.0
TRAIL_S = 2.0
"""Length of the ZMP trail drawn behind the current frame [s]."""


class Replay:
    """A finished job's trace as arrays, for posing frames."""

    def __init__(self, job: dict[str, Any], columns: dict[str, list]) -> None:
        from sim.joints import JOINT_NAMES

        def arr(name: str) -> np.ndarray:
            return np.array([np.nan if v is None else v for v in columns[name]], dtype=float)

        self.job = job
        self.columns = columns
        self.t = arr("t")
        self.q = np.stack([arr(f"actual_{n}") for n in JOINT_NAMES], axis=1)
        self.trunk = np.stack([arr("trunk_x"), arr("trunk_y"), arr("trunk_z")], axis=1)
        names = ("base_x", "base_y", "base_z", "base_qw", "base_qx", "base_qy", "base_qz")
        self.base = np.stack([arr(n) for n in names], axis=1) if all(n in columns for n in names) else None
        self.zmp = np.stack([arr("zmp_x"), arr("zmp_y")], axis=1)
        env = job.get("environment") or {}
        self.wind = tuple(env.get("wind") or (0.0, 0.0, 0.0))
        self.slope = float(env.get("slope") or 0.0)

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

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
        self._replay_t = 0.0
        self.frame_rate = 0.0
        """Scene updates sent per second over the last second (replay)."""
        self._build_gui()
        self._sync_from_session(force=True)
        self.server.initial_camera.position = CAMERA_POSITION
        self.server.initial_camera.look_at = CAMERA_LOOK_AT
        self._threads = [threading.Thread(target=self._poll_loop, name="view-poll", daemon=True),
                         threading.Thread(target=self._replay_loop, name="view-replay", daemon=True)]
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
            self.g_seq = gui.add_dropdown("Sequence", ["-"])
            self.g_joint = gui.add_dropdown("Joint", ["-"])
            self.g_index = gui.add_number("Via point", 0, min=0, step=1)
            self.g_value = gui.add_slider("Value [rad]", min=-1.0, max=1.0, step=0.01, initial_value=0.0)
            self.g_time = gui.add_number("Time [s]", 0.0, min=0.0, step=0.01)
            self.g_apply = gui.add_button("Apply via point")
            for handle in (self.g_seq, self.g_joint, self.g_index):
                handle.on_update(self._on_point_select)
            self.g_apply.on_click(self._on_apply_point)
        with gui.add_folder("Correction joints"):
            self.g_joints: dict[str, Any] = {}
            for group in GROUPS:
                with gui.add_folder(group.replace("_", " "), expand_by_default=group == "torso"):
                    for spec in JOINTS:
                        if spec.group == group:
                            box = gui.add_checkbox(spec.name, False, hint=spec.motion)
                            box.on_update(self._on_joint_box)
                            self.g_joints[spec.name] = box
        with gui.add_folder("Environment"):
            self.g_wind = gui.add_vector3("Wind [N]", (0.0, 0.0, 0.0), step=0.1)
            self.g_slope = gui.add_number("Slope [rad]", 0.0, min=-0.3, max=0.3, step=0.001)
            self.g_wind.on_update(self._on_environment)
            self.g_slope.on_update(self._on_environment)
        with gui.add_folder("Counterbalance"):
            self.g_alpha = gui.add_number("Alpha", 0.5, min=0.01, max=1.0, step=0.01)
            self.g_iterations = gui.add_number("Iterations", 5, min=1, max=50, step=1)
            self.g_alpha.on_update(self._on_settings)
            self.g_iterations.on_update(self._on_settings)
            self.g_regular = gui.add_button("Regular run")
            self.g_pipeline = gui.add_button("Compensation iterations")
            self.g_regular.on_click(lambda e: self._submit(e, "regular"))
            self.g_pipeline.on_click(lambda e: self._submit(e, "pipeline"))
        with gui.add_folder("Replay"):
            self.g_replay_info = gui.add_markdown("no run loaded")
            self.g_play = gui.add_checkbox("Play", False)
            self.g_rate = gui.add_markdown("")
            self.g_speed = gui.add_slider("Speed", min=0.1, max=4.0, step=0.1, initial_value=1.0)
            self.g_scrub = gui.add_slider("Replay time [s]", min=0.0, max=1.0, step=0.001, initial_value=0.0)
            self.g_scrub.on_update(self._on_scrub)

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
        except AppError as exc:
            self._notify("Refused", str(exc), event, color="red")
        self._sync_from_session(force=True)

    # -- edits ----------------------------------------------------------------------------------

    def _on_motion(self, event) -> None:
        self._guard(event, lambda: self.session.load_motion(self.g_motion.value))

    def _on_joint_box(self, event) -> None:
        joints = [n for n, box in self.g_joints.items() if box.value]
        self._guard(event, lambda: self.session.set_settings({"joints": joints}))

    def _on_environment(self, event) -> None:
        changes = {"wind": [float(w) for w in self.g_wind.value], "slope": float(self.g_slope.value)}
        self._guard(event, lambda: self.session.set_environment(changes))

    def _on_settings(self, event) -> None:
        changes = {"alpha": float(self.g_alpha.value), "iterations": int(self.g_iterations.value)}
        self._guard(event, lambda: self.session.set_settings(changes))

    def _on_point_select(self, event) -> None:
        if event.client is not None:
            self._show_point()

    def _on_apply_point(self, event) -> None:
        seq, joint, index = self.g_seq.value, self.g_joint.value, int(self.g_index.value)
        value, t = float(self.g_value.value), float(self.g_time.value)

        def apply() -> None:
            # the same validated edit path as PATCH /api/motions/{name}/sequences/.../points/{i}
            self.session.storage.update_motion(
                self.session.motion, lambda m: m.with_point(seq, joint, index, value=value, time=t))
            self._notify("Via point", f"{seq} {joint}[{index}] = {value:.3f} rad at {t:.3f} s", event)

        if event.client is not None:
            self._guard(event, apply)

    def _submit(self, event, kind: str) -> None:
        def go() -> None:
            job = self.session.submit(kind)
            with self._lock:
                self._watched[job["id"]] = job["state"]
            self._notify("Job queued", f"{kind} job {job['id']}", event)

        self._guard(event, go)

    # -- session -> GUI -------------------------------------------------------------------------

    def _sync_from_session(self, force: bool = False) -> None:
        with self._lock:
            state = self.session.to_dict()
            try:
                etag = self.session.storage.current_etag(state["motion"])
            except AppError:
                etag = None
            if force or state != self._last_state:
                self._last_state = state
                names = [m.name for m in self.session.storage.list_motions()]
                if tuple(names) != tuple(self.g_motion.options):
                    self.g_motion.options = names
                self.g_motion.value = state["motion"]
                chosen = set(state["settings"]["joints"])
                for name, box in self.g_joints.items():
                    box.value = name in chosen
                env = state["environment"]
                self.g_wind.value = tuple(float(w) for w in env["wind"])
                self.g_slope.value = float(env["slope"])
                self.g_alpha.value = float(state["settings"]["alpha"])
                self.g_iterations.value = int(state["settings"]["iterations"])
                if self.replay is None:
                    self.scene.set_slope(float(env["slope"]))
            if force or etag != self._last_etag:
                self._last_etag = etag
                self._load_editor()

    def _load_editor(self) -> None:
        """Fill the via-point editor's choices from the session's motion, keeping the selection."""
        try:
            motion = self.session.storage.read_motion(self.session.motion).motion
        except AppError:
            return
        seqs = [s.id for s in motion.sequences] or ["-"]
        if tuple(self.g_seq.options) != tuple(seqs):
            keep = self.g_seq.value
            self.g_seq.options = seqs
            self.g_seq.value = keep if keep in seqs else seqs[0]
        self._show_point(motion)

    def _show_point(self, motion=None) -> None:
        if motion is None:
            try:
                motion = self.session.storage.read_motion(self.session.motion).motion
            except AppError:
                return
        seq = next((s for s in motion.sequences if s.id == self.g_seq.value), None)
        if seq is None:
            return
        joints = list(seq.values) or ["-"]
        if tuple(self.g_joint.options) != tuple(joints):
            keep = self.g_joint.value
            self.g_joint.options = joints
            self.g_joint.value = keep if keep in joints else joints[0]
        values = seq.values.get(self.g_joint.value)
        if not values:
            return
        self.g_index.max = len(values) - 1
        index = min(int(self.g_index.value), len(values) - 1)
        self.g_index.value = index
        spec = BY_NAME[self.g_joint.value]
        self.g_value.min, self.g_value.max = spec.lower, spec.upper
        self.g_value.value = float(np.clip(values[index], spec.lower, spec.upper))
        self.g_time.value = float(seq.times[index])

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
            body = f"FZMP episodes {summary.get('fzmp_episodes', '?')}, fell {summary.get('fell', '?')}"
        else:
            body = job.get("error") or job["state"]
        self.status.content = f"**{job['kind']} job {job['id']}**: {job['state']} — {body}"
        self._notify(f"Job {job['id']} {job['state']}", f"{job['kind']}: {body}",
                     color="green" if job["state"] == "done" else "red")
        if job["state"] == "done" and "trace.csv" in (job.get("files") or []):
            self.load_replay(job)

    # -- replay ---------------------------------------------------------------------------------

    def load_replay(self, job: dict[str, Any]) -> None:
        """Load a finished job's trace and show its first frame."""
        from app.traces import read_trace

        path = self.session.storage.job_file(job["id"], "trace.csv", job.get("files") or [])
        replay = Replay(job, read_trace(path))
        with self._lock:
            self.replay = replay
            self.scene.set_slope(replay.slope)
            self._replay_t = 0.0
            self.g_scrub.max = max(replay.duration, 0.001)
            self.g_scrub.value = 0.0
            self.g_replay_info.content = (f"{job['kind']} job {job['id']} ({job['motion']}), "
                                          f"{replay.duration:.2f} s")
        self.show_frame(0)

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
            contacts, polygon = self.scene.contacts(row["flat"])
            rot = self.scene.rotation
            overlay = ov.build_overlay(zmp=row["zmp"], com=row["com"], cop=row["cop"],
                                       fzmp=row["fzmp"], flag=row["flag"], polygon=polygon,
                                       contacts=contacts, wind=r.wind, trunk=row["trunk"],
                                       rotation=rot)
            start = r.index(r.t[i] - TRAIL_S)
            pts = r.zmp[start:i + 1:20]
            trail = None
            if len(pts) >= 2:
                trail = np.column_stack([pts, np.full(len(pts), ov.LIFT)]) @ rot.T
            self.scene.show(overlay, trail)

    def _replay_loop(self) -> None:
        last = time.monotonic()
        rate_t, rate_n = last, self.scene.updates
        while not self._stop.is_set():
            if last - rate_t >= 1.0:
                self.frame_rate = (self.scene.updates - rate_n) / (last - rate_t)
                rate_t, rate_n = last, self.scene.updates
                if self.replay is not None and self.g_play.value:
                    self.g_rate.content = f"sending {self.frame_rate:.0f} frames/s"
            now = time.monotonic()
            dt, last = now - last, now
            r = self.replay
            if r is not None and self.g_play.value:
                self._replay_t += dt * float(self.g_speed.value)
                if self._replay_t > r.duration:
                    self._replay_t = 0.0
                self.show_frame(r.index(self._replay_t))
                self.g_scrub.value = round(self._replay_t, 3)
            spent = time.monotonic() - now
            self._stop.wait(max(0.0, FRAME_S - spent))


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
