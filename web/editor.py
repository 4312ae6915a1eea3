"""The via-point editor panel: choose a SEQ, joint and via point; change its value (bounded by the
joint's limits) and time, or make it a ``*`` (not commanded, as in a Webots .motion); add or
remove a via point; undo; save the motion under a new name; the joint's interpolated curve,
redrawn as the value is dragged; and the fastest the motion commands a joint against its motor.

Every edit goes through the session's storage, the same validated path as the API's
``/api/motions/...`` endpoints (``Motion.with_point``, ``with_point_added``, ``without_point``),
so what the API refuses the editor refuses with the same message. Undo restores the file as it
was before this view's last edit, on condition that nobody changed it since (the ETag the edit
produced must still be current; otherwise it is refused and nothing is written).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.errors import AppError, Conflict
from sim.errors import MotionError
from sim.robots import robot_spec
from web import plots

UNDO_DEPTH = 50
"""Edits this view can undo."""


@dataclass(frozen=True)
class _Edit:
    """One edit made from this view: the motion's bytes before and the ETag it left."""

    motion: str
    before: bytes
    etag_after: str
    what: str


class ViaPointEditor:
    """The "Via point" folder of one tab's controls (each tab has its own, and its own undo).

    Args:
        gui: The tab's viser GUI API (the folder is created by the caller).
        session: The app's ``Session``.
        guard: ``guard(event, fn)`` runs a user's edit, turns an error into a notification and
            re-reads the session; it refuses an edit from a tab without control (``View._guard``).
        notify: ``notify(title, body, event)`` tells the user what happened.
        lock: The view's lock (edits and the poller's refresh do not interleave).
    """

    def __init__(self, gui, service, guard: Callable, notify: Callable, lock: threading.RLock) -> None:
        self.service = service
        self._guard = guard
        self._notify = notify
        self._lock = lock
        self._undo: list[_Edit] = []
        self._enabled = True
        self.g_seq = gui.add_dropdown("Sequence", ["-"])
        self.g_joint = gui.add_dropdown("Joint", ["-"])
        self.g_index = gui.add_number("Via point", 0, min=0, step=1)
        self.g_value = gui.add_slider("Value [rad]", min=-1.0, max=1.0, step=0.01, initial_value=0.0)
        self.g_star = gui.add_checkbox("Not commanded (*)", False,
                                       hint="Webots' '*': the joint keeps its last target through the "
                                            "segments next to this via point (linear playback)")
        self.g_time = gui.add_number("Time [s]", 0.0, min=0.0, step=0.01)
        self.g_apply = gui.add_button("Apply via point")
        self.g_new_time = gui.add_number("New via point at [s]", 0.1, min=0.0, step=0.01,
                                         hint="time from the SEQ start of the via point to add")
        with gui.add_folder("Edit", expand_by_default=True):
            self.g_add = gui.add_button("Add via point")
            self.g_remove = gui.add_button("Remove via point")
            self.g_undo = gui.add_button("Undo", disabled=True)
        self.g_save_name = gui.add_text("Save as name", "my_walk")
        self.g_save = gui.add_button("Save as")
        self.g_curve = gui.add_uplot(*_empty(), title="joint curve", aspect=1.6,
                                     scales=plots.SCALES)
        self.g_speed = gui.add_markdown("")
        for handle in (self.g_seq, self.g_joint, self.g_index):
            handle.on_update(self._on_select)
        self.g_value.on_update(self._on_value)
        self.g_apply.on_click(self._on_apply)
        self.g_add.on_click(self._on_add)
        self.g_remove.on_click(self._on_remove)
        self.g_undo.on_click(self._on_undo)
        self.g_save.on_click(self._on_save_as)

    def set_enabled(self, enabled: bool) -> None:
        """Enable the panel's fields and buttons, or disable them (a tab that watches); Undo only
        while there is an edit to undo."""
        self._enabled = enabled
        for handle in (self.g_seq, self.g_joint, self.g_index, self.g_value, self.g_star, self.g_time,
                       self.g_apply, self.g_new_time, self.g_add, self.g_remove, self.g_save_name, self.g_save):
            handle.disabled = not enabled
        self._show_undo()

    def _show_undo(self) -> None:
        self.g_undo.disabled = not (self._enabled and self._undo)

    # -- reading the session's motion ------------------------------------------------------------

    def _motion(self):
        try:
            return self.service.read_motion(self.service.motion).motion
        except AppError:
            return None

    def load(self) -> None:
        """Fill the choices from the session's motion, keeping the selection where it exists."""
        motion = self._motion()
        if motion is None:
            return
        seqs = [s.id for s in motion.sequences] or ["-"]
        if tuple(self.g_seq.options) != tuple(seqs):
            keep = self.g_seq.value
            self.g_seq.options = seqs
            self.g_seq.value = keep if keep in seqs else seqs[0]
        self.show(motion)

    def show(self, motion=None) -> None:
        """Show the selected via point's value and time, and the joint's curve."""
        motion = motion or self._motion()
        if motion is None:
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
        index = min(max(int(self.g_index.value), 0), len(values) - 1)
        self.g_index.value = index
        robot = robot_spec(motion.robot)
        spec = robot.by_name[self.g_joint.value]  # the motion's robot's bounds
        self.g_value.min, self.g_value.max = spec.lower, spec.upper
        star = values[index] is None
        self.g_star.value = star
        shown = _held(motion, seq.id, index, spec.name) if star else values[index]
        self.g_value.value = float(np.clip(shown, spec.lower, spec.upper))
        self.g_time.value = float(seq.times[index])
        after = seq.times[index + 1] if index + 1 < len(seq.times) else seq.times[index] + 0.2
        self.g_new_time.value = round(0.5 * (seq.times[index] + after), 3)
        self._draw(motion, index)
        self._show_speed(motion)

    def _show_speed(self, motion) -> None:
        """The fastest the motion, played with the session's interpolation, commands a joint."""
        from app.motion_json import speed_of

        try:
            s = speed_of(motion, self.service.settings.interp)
        except (ValueError, MotionError):
            return
        verdict = (f"**over** its motor's {s['limit_rad_s']:g} rad/s ({s['over_joints']} joint(s) over theirs: "
                   "the motors lag there)" if s["over_joints"] else f"within its motor's {s['limit_rad_s']:g} rad/s")
        self.g_speed.content = (f"peak commanded speed ({s['interp']}): {s['speed_rad_s']:.2f} rad/s, "
                                f"{s['joint']} at {s['t_s']:.3f} s, {verdict}")

    def _draw(self, motion, index: int) -> None:
        try:
            chart = plots.curve_chart(motion, self.g_seq.value, self.g_joint.value, index,
                                      interp=self.service.settings.interp)
        except (ValueError, MotionError):
            return
        data, scales = chart.uplot()
        self.g_curve.title = chart.title
        self.g_curve.series = chart.series
        self.g_curve.scales = scales
        self.g_curve.data = data

    # -- edits ------------------------------------------------------------------------------------

    def _edit(self, event, change: Callable, what: str) -> None:
        """Apply ``change(motion) -> motion`` to the session's motion and remember how to undo it."""
        def go() -> None:
            name = self.service.motion
            with self._lock:
                before = self.service.read_motion(name).raw
                stored = self.service.update_motion(name, change)
                self._undo.append(_Edit(name, before, stored.etag, what))
                del self._undo[:-UNDO_DEPTH]
                self._show_undo()
            self._notify("Via point", what, event)

        self._guard(event, go)

    def _selection(self) -> tuple[str, str, int]:
        return self.g_seq.value, self.g_joint.value, int(self.g_index.value)

    def _on_select(self, event) -> None:
        if event.client is not None:
            with self._lock:
                self.show()

    def _on_value(self, event) -> None:
        """Redraw the curve with the dragged value (not saved until Apply). In a tab that watches,
        the value shown again (viser's slider keeps its number box enabled)."""
        if event.client is None:
            return
        if not self._enabled:
            with self._lock:
                self.show()
            return
        motion = self._motion()
        seq, joint, index = self._selection()
        try:
            preview = motion.with_point(seq, joint, index, value=float(self.g_value.value),
                                        uncommanded=False)
        except (MotionError, AttributeError):
            return
        self._draw(preview, index)

    def _on_apply(self, event) -> None:
        seq, joint, index = self._selection()
        value, t = float(self.g_value.value), float(self.g_time.value)
        if self.g_star.value:  # '*': not commanded at this via point
            self._edit(event, lambda m: m.with_point(seq, joint, index, time=t, uncommanded=True),
                       f"{seq} {joint}[{index}] = * (not commanded) at {t:.3f} s")
            return
        self._edit(event, lambda m: m.with_point(seq, joint, index, value=value, time=t),
                   f"{seq} {joint}[{index}] = {value:.3f} rad at {t:.3f} s")

    def _on_add(self, event) -> None:
        seq, t = self.g_seq.value, float(self.g_new_time.value)
        self._edit(event, lambda m: m.with_point_added(seq, t), f"{seq}: via point added at {t:.3f} s")

    def _on_remove(self, event) -> None:
        seq, _, index = self._selection()
        self._edit(event, lambda m: m.without_point(seq, index), f"{seq}: via point {index} removed")

    def _on_undo(self, event) -> None:
        def go() -> None:
            with self._lock:
                if not self._undo:
                    raise Conflict("nothing to undo")
                last = self._undo[-1]
                # refused (412) if the file changed since this edit: nothing is lost
                self.service.save_motion_xml(last.motion, last.before, if_match=last.etag_after)
                self._undo.pop()
                self._show_undo()
            self._notify("Undone", last.what, event)

        self._guard(event, go)

    def _on_save_as(self, event) -> None:
        to = self.g_save_name.value.strip()

        def go() -> None:
            self.service.copy_motion(self.service.motion, to)
            self.service.load_motion(to)
            self._notify("Saved as", f"{to} (now the session's motion)", event)

        self._guard(event, go)


def _held(motion, seq: str, index: int, joint: str) -> float:
    """The value a ``*`` holds at via point ``index`` of SEQ ``seq`` where the SEQ first plays
    (``Motion.keyframes``), what the slider shows for it."""
    robot = robot_spec(motion.robot)
    keys = motion.keyframes(robot.pose())
    row = 1
    for span in keys.spans:
        if span.seq == seq:
            return float(keys.q[row + index, robot.index[joint]])
        row += motion.sequence(span.seq).n_points
    return float(robot.pose()[robot.index[joint]])


def _empty() -> tuple[tuple[np.ndarray, ...], tuple[dict, ...]]:
    return (np.zeros(2), np.zeros(2)), ({"label": "t [s]"}, {"label": "-"})
