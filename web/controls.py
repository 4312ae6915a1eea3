"""One tab's controls: every browser tab on the view gets its own (on its ``client.gui``, placed in
the slots of the GUI all tabs share), so that one tab holds control while the others watch.

``Tabs`` keeps the open tabs, oldest first, and the one holding control: the first tab to open;
any tab that presses "Take control"; when the holder closes, the longest-open tab left.
``TabControls`` builds one tab's handles and binds them: each edit goes through the view's guard
(``View._guard``), which refuses it from a tab without control; the view shows the session, the
replay and the files of the job shown in every tab's controls (the ``show_*`` methods). In a tab
that watches, every control that changes something is disabled; the camera (each tab's own) and
the downloads are not.
"""

from __future__ import annotations

import functools
from collections.abc import Hashable, Iterator
from typing import Any

from app.errors import AppError
from sim.counterbalance import JACOBIAN_MODES, CorrectionConfig
from sim.counterbalance.config import CORRECTORS
from sim.environment import WIND_MODES, Environment
from sim.errors import MotionError
from sim.interpolate import METHODS
from sim.robots import ROBOT_NAMES, robot_spec
from web.editor import ViaPointEditor
from web.motion_files import FORMATS, motion_download, store_upload
from web.push_panel import PushControls, timeline_marks
from web.results_panel import Downloads
from web.sweep_panel import SweepControls

SLOTS = ("control", "Motion", "Via point", "Correction joints", "Environment", "Counterbalance",
         "Run", "Results", "Camera", "Replay", "Sweep", "Sweep cells")
"""The containers of the shared GUI that each tab fills with its own controls."""


class Tabs:
    """The tabs open on the view, oldest first, and the one that holds control (None: no tab)."""

    def __init__(self) -> None:
        self._open: dict[Hashable, Any] = {}
        self.opened = 0
        """Tabs opened so far (the next tab's number is one more)."""
        self.holder: Any = None

    def __iter__(self) -> Iterator[Any]:
        return iter(list(self._open.values()))

    def __len__(self) -> int:
        return len(self._open)

    def get(self, key: Hashable) -> Any:
        return self._open.get(key)

    def open(self, key: Hashable, tab: Any) -> None:
        """Add ``tab``; the first one holds control."""
        self.opened += 1
        self._open[key] = tab
        if self.holder is None:
            self.holder = tab

    def close(self, key: Hashable) -> None:
        """Drop a tab; if it held control, the longest-open tab left holds it."""
        tab = self._open.pop(key, None)
        if tab is not None and tab == self.holder:
            self.holder = next(iter(self._open.values()), None)

    def take(self, tab: Any) -> None:
        """``tab`` (an open one) holds control."""
        if tab in self._open.values():
            self.holder = tab


class TabControls:
    """One tab's controls and what they do.

    Args:
        view: The ``View`` (its session, guard, shared panels and replay, ``View.playback``).
        gui: The tab's GUI (``client.gui``; without a browser, ``server.gui`` will do).
        slots: The shared GUI's containers, by the names in ``SLOTS`` (``View.slots``).
        number: The tab's number, in the order the tabs opened (1: the first).
    """

    def __init__(self, view, gui, slots: dict[str, Any], number: int) -> None:
        self.view, self.service, self.number = view, view.service, number
        self.in_control = False
        self._changing: list = []  # the handles disabled while this tab watches
        self._guard = functools.partial(view._guard, tab=self)
        self._submit = functools.partial(view._submit, tab=self)
        with slots["control"]:
            self.g_who = gui.add_markdown("")
            self.g_take = gui.add_button("Take control", hint="edits, settings and runs from this tab; "
                                                              "the tab that had control watches")
            self.g_take.on_click(lambda e: view.take_control(self, e))
        with slots["Motion"]:
            self._build_motion(gui)
        with slots["Via point"]:
            self.editor = ViaPointEditor(gui, self.service, self._guard, view._notify, view._lock)
        with slots["Correction joints"]:
            self._build_joints(gui)
        with slots["Environment"]:
            self._build_environment(gui)
        with slots["Counterbalance"]:
            self._build_settings(gui)
        with slots["Run"]:
            self._build_run(gui)
        with slots["Results"]:
            self.downloads = Downloads(gui, view.results, view._notify)
        with slots["Camera"]:
            self.g_follow = gui.add_checkbox("Follow the robot", True, hint="the camera moves with the waist")
            self.g_reset_view = gui.add_button("Reset view", hint="frame the robot as on load")
            self.g_reset_view.on_click(lambda e: view.frame_robot(e.client))
        with slots["Replay"]:
            self._build_replay(gui)
        with slots["Sweep"]:
            self.sweep = SweepControls(gui, slots["Sweep cells"], view.sweeps, self._submit, view._notify)

    def _changes(self, handle):
        """``handle`` changes something: it is disabled while this tab watches."""
        self._changing.append(handle)
        return handle

    # -- building -------------------------------------------------------------------------------

    def _build_motion(self, gui) -> None:
        hint = "; ".join(f"{r}: {robot_spec(r).title}" for r in ROBOT_NAMES)
        self.g_robot = self._changes(gui.add_dropdown("Robot", ROBOT_NAMES, initial_value=self.service.robot,
                                                      hint=hint))
        self.g_robot.on_update(self._on_robot)
        self.g_motion = self._changes(gui.add_dropdown("Motion", [self.service.motion],
                                                       initial_value=self.service.motion))
        self.g_motion.on_update(self._on_motion)
        self.g_format = gui.add_dropdown("File format", tuple(FORMATS), initial_value=next(iter(FORMATS)))
        self.g_download = gui.add_button("Download motion", hint="the session's motion, as a file")
        self.g_download.on_click(self._on_download)
        self.g_upload = self._changes(gui.add_upload_button(
            "Upload motion", hint="a Figure 4.1 .xml or a Webots .motion file: stored under its name "
                                  "and loaded", mime_type="*/*"))
        self.g_upload.on_upload(self._on_upload)

    def _build_joints(self, gui) -> None:
        self.g_suggest = self._changes(gui.add_button(
            "Suggest joints", hint="rank joint sets on the motion and environment (counterbalance "
                                   "suggest) and tick the best"))
        self.g_suggest.on_click(lambda e: self._submit(e, "suggest"))
        # one box per joint name of any robot; the session's robot's are shown (show_session)
        self.g_joints: dict[str, Any] = {}
        groups = dict.fromkeys(g for r in ROBOT_NAMES for g in robot_spec(r).groups)
        for group in groups:
            with gui.add_folder(group.replace("_", " "), expand_by_default=group == "torso"):
                for r in ROBOT_NAMES:
                    for spec in robot_spec(r).joints:
                        if spec.group == group and spec.name not in self.g_joints:
                            box = self._changes(gui.add_checkbox(spec.name, False, hint=spec.motion))
                            box.on_update(self._on_joint_box)
                            self.g_joints[spec.name] = box

    def _build_environment(self, gui) -> None:
        self.g_wind = gui.add_vector3(wind_label("force"), (0.0, 0.0, 0.0), step=0.1)
        self.g_wind_mode = gui.add_dropdown("Wind mode", WIND_MODES, initial_value="force",
                                            hint="force: the vector is a constant force on the trunk "
                                                 "[N]; aero: MuJoCo's fluid model, the vector is the "
                                                 "air's velocity [m/s]")
        self.g_slope = gui.add_number("Slope [rad]", 0.0, min=-0.3, max=0.3, step=0.001)
        for handle in (self.g_wind, self.g_wind_mode, self.g_slope):
            self._changes(handle).on_update(self._on_environment)
        self.pushes = PushControls(gui, self.service, self._guard, self.service.body_names, self._changes)

    def _build_settings(self, gui) -> None:
        self.g_alpha = gui.add_number("Alpha", 0.5, min=0.01, max=1.0, step=0.01)
        self.g_zeta = gui.add_number("Zeta [m]", CorrectionConfig().zeta, min=0.0, max=0.1, step=0.001,
                                     hint="below this |dp| the full correction is applied")
        self.g_iterations = gui.add_number("Iterations", 5, min=1, max=50, step=1)
        self.g_interp = gui.add_dropdown("Interpolation", METHODS, initial_value="simple")
        self.g_jacobian = gui.add_dropdown("Jacobian mode", JACOBIAN_MODES, initial_value="table-analytic")
        self.g_method = gui.add_dropdown("Method", CORRECTORS, initial_value="thesis",
                                         hint="thesis: Figure 4.5's loop; optimize: CMA-ES over offset "
                                              "curves of the whole motion (its cost per generation: "
                                              "Plots, Per generation)")
        self.g_budget = gui.add_number("Budget [runs]", CorrectionConfig().budget, min=10, max=5000, step=10,
                                       hint="optimize: most runs of the search")
        for handle in (self.g_alpha, self.g_zeta, self.g_iterations, self.g_interp, self.g_jacobian,
                       self.g_method, self.g_budget):
            self._changes(handle).on_update(self._on_settings)

    def _build_run(self, gui) -> None:
        view = self.view
        for attr, label, kind in (("g_regular", "Regular run", "regular"), ("g_learn", "Learning run", "learn"),
                                  ("g_compensate", "Compensation iterations", "compensate")):
            button = self._changes(gui.add_button(label))
            button.on_click(lambda e, kind=kind: self._submit(e, kind))
            setattr(self, attr, button)
        self.g_actual = self._changes(gui.add_button("Actual run", hint="plays the corrected motion MG' "
                                                                        "of the last correcting job"))
        self.g_actual.on_click(lambda e: view.play_corrected(e, tab=self))
        self.g_pipeline = self._changes(gui.add_button("Full pipeline"))
        self.g_pipeline.on_click(lambda e: self._submit(e, "pipeline"))
        presets = self.service.presets() or ("exp1",)
        self.g_preset = self._changes(gui.add_dropdown("Experiment", presets, initial_value=presets[0]))
        self.g_experiment = self._changes(gui.add_button("Run experiment"))
        self.g_experiment.on_click(lambda e: self._submit(e, "experiment", preset=self.g_preset.value))
        self.g_cancel = self._changes(gui.add_button("Cancel job", color="red"))
        self.g_cancel.on_click(lambda e: view.cancel_running(e, tab=self))

    def _build_replay(self, gui) -> None:
        """Play, speed, time and ghost: the replay is the view's (the scene is shared), so these
        show its state in every tab and change it from the tab holding control."""
        self.g_play = self._changes(gui.add_checkbox("Play", False))
        self.g_speed = self._changes(gui.add_slider("Speed", min=0.1, max=4.0, step=0.1, initial_value=1.0))
        self.g_scrub = self._changes(gui.add_slider("Replay time [s]", min=0.0, max=1.0, step=0.001,
                                                    initial_value=0.0))
        self.g_ghost_on = self._changes(gui.add_checkbox("Ghost", True, hint="draw another run as a stick "
                                                                             "figure, in step"))
        playback = self.view.playback
        self.g_ghost = self._changes(gui.add_dropdown("Ghost run", (playback.ghost_choice,),
                                                      initial_value=playback.ghost_choice,
                                                      hint="the regular run of the job shown, or an earlier job"))
        self.g_play.on_update(lambda e: self._replay(e, lambda: playback.set_replay(playing=self.g_play.value)))
        self.g_speed.on_update(lambda e: self._replay(e, lambda: playback.set_replay(speed=float(self.g_speed.value))))
        self.g_scrub.on_update(lambda e: self._replay(e, lambda: playback.seek(float(self.g_scrub.value))))
        self.g_ghost_on.on_update(lambda e: self._replay(
            e, lambda: playback.set_replay(ghost_on=self.g_ghost_on.value)))
        self.g_ghost.on_update(lambda e: self._replay(e, lambda: playback.choose_ghost(self.g_ghost.value, e)))

    # -- edits ----------------------------------------------------------------------------------

    def _replay(self, event, change) -> None:
        """A user's change of the replay, made if this tab holds control."""
        if event.client is not None and self.view.allowed(self, event):
            change()

    def _on_motion(self, event) -> None:
        self._guard(event, lambda: self.service.load_motion(self.g_motion.value))

    def _on_download(self, event) -> None:
        if event.client is None:
            return
        try:
            name, data = motion_download(self.service, self.service.motion, self.g_format.value,
                                         interp=self.service.settings.interp)
        except (AppError, MotionError) as exc:
            self.view._notify("Download", str(exc), event, color="red")
            return
        event.client.send_file_download(name, data, save_immediately=True)

    def _on_upload(self, event) -> None:
        upload = self.g_upload.value
        self._guard(event, lambda: self.service.load_motion(
            store_upload(self.service, upload.name, upload.content)))

    def _on_robot(self, event) -> None:
        self._guard(event, lambda: self.service.set_robot(self.g_robot.value))

    def _on_joint_box(self, event) -> None:
        table = robot_spec(self.service.robot).by_name
        joints = [n for n, box in self.g_joints.items() if box.value and n in table]
        self._guard(event, lambda: self.service.set_settings({"joints": joints}))

    def _on_environment(self, event) -> None:
        changes = {"wind": [float(w) for w in self.g_wind.value], "wind_mode": self.g_wind_mode.value,
                   "slope": float(self.g_slope.value)}
        self._guard(event, lambda: self.service.set_environment(changes))

    def _on_settings(self, event) -> None:
        changes = {"alpha": float(self.g_alpha.value), "zeta": float(self.g_zeta.value),
                   "iterations": int(self.g_iterations.value), "interp": self.g_interp.value,
                   "jacobian": self.g_jacobian.value, "method": self.g_method.value,
                   "budget": int(self.g_budget.value)}
        self._guard(event, lambda: self.service.set_settings(changes))

    # -- the view's state -> this tab -------------------------------------------------------------

    def show_control(self, holder) -> None:
        """Who holds control (``holder``, a ``TabControls`` or None); this tab's controls enabled
        if it is this tab, else disabled."""
        self.in_control = holder is self
        if self.in_control:
            self.g_who.content = f"**You have control** (tab {self.number})"
        else:
            self.g_who.content = f"Watching — tab {holder.number} has control" if holder else "Watching"
        self.g_take.disabled = self.in_control
        for handle in self._changing:
            handle.disabled = not self.in_control
        self.editor.set_enabled(self.in_control)
        self.sweep.set_enabled(self.in_control)

    def show_session(self, state: dict[str, Any], motions) -> None:
        """The session's state (``Session.to_dict()``) and the stored motions' names."""
        if motions and tuple(motions) != tuple(self.g_motion.options):
            self.g_motion.options = tuple(motions)
        self.g_motion.value = state["motion"]
        self.g_robot.value = state["robot"]
        table = robot_spec(state["robot"]).by_name  # the boxes of other robots' joints hidden
        chosen = set(state["settings"]["joints"])
        for name, box in self.g_joints.items():
            box.visible = name in table
            if name in table:
                box.hint = table[name].motion
            box.value = name in chosen
        env, cfg = state["environment"], state["settings"]
        self.g_wind.value = tuple(float(w) for w in env["wind"])
        self.g_wind_mode.value = env["wind_mode"]
        self.g_wind.label = wind_label(env["wind_mode"])
        self.g_slope.value = float(env["slope"])
        self.pushes.show(env, state["robot"])
        self.g_alpha.value = float(cfg["alpha"])
        self.g_zeta.value = float(cfg["zeta"])
        self.g_iterations.value = int(cfg["iterations"])
        self.g_interp.value = cfg["interp"]
        self.g_jacobian.value = cfg["jacobian"]
        self.g_method.value = cfg.get("method", "thesis")
        self.g_budget.value = int(cfg.get("budget", CorrectionConfig().budget))

    def show_replay(self) -> None:
        """The view's replay: whether it plays, its speed, its length and time, the ghost."""
        playback = self.view.playback
        self.g_play.value = playback.playing
        self.g_speed.value = playback.speed
        duration = playback.replay.duration if playback.replay is not None else 1.0
        self.g_scrub.max = max(duration, 0.001)
        # the replayed job's pushes as marks on its timeline
        env = (playback.replay.job.get("environment") or {}) if playback.replay is not None else {}
        marks = _slider_marks(timeline_marks(env.get("pushes") or []))
        if self.g_scrub._marks != marks:
            # viser sets a slider's marks only when it is made; its synced prop is ``_marks``
            self.g_scrub._marks = marks
        self.show_time(playback.t)
        self.g_ghost_on.value = playback.ghost_on
        if tuple(self.g_ghost.options) != tuple(playback.ghost_options):
            self.g_ghost.options = playback.ghost_options
        self.g_ghost.value = playback.ghost_choice

    def show_time(self, t: float) -> None:
        """The replay's time [s] on the scrubber."""
        self.g_scrub.value = round(float(t), 3)


def _slider_marks(marks):
    """viser's form of a slider's marks (``add_slider(marks=...)`` builds the same)."""
    from viser._gui_api import _build_slider_marks

    return _build_slider_marks(marks)


def wind_label(mode: str) -> str:
    """The wind vector's label: a force [N] or the air's velocity [m/s]."""
    return f"Wind [{Environment(wind_mode=mode).wind_unit}]"
