"""One tab's push editor: the session's scheduled pushes as a list, and fields to add, change or
remove one (``sim.environment.Push``: start [s], body, world-frame force [N], duration [s]).

Every change goes through the tab's guard as one ``Session.set_environment({"pushes": [...]})``,
so the session checks it (a body the robot lacks, a force beyond the limit) and every tab shows
the result; the pushes of the job on screen are marked on the replay's timeline by the view
(``timeline_marks``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

NEW = "(new push)"
"""The list's first entry: the fields describe a push to add."""


def push_label(k: int, push: dict[str, Any]) -> str:
    """A push as one line of the list: its number, body, force and time span."""
    fx, fy, fz = (float(f) for f in push["force"])
    start, duration = float(push["start_s"]), float(push["duration_s"])
    return (f"{k + 1}: {push['body']} ({fx:+g}, {fy:+g}, {fz:+g}) N, "
            f"{start:g}-{start + duration:g} s")


def timeline_marks(pushes: Sequence[dict[str, Any]]) -> tuple[tuple[float, str], ...] | None:
    """The replay slider's marks: each push's start, labelled with its number (None: no push)."""
    marks = tuple((round(float(p["start_s"]), 3), f"push {k + 1}") for k, p in enumerate(pushes))
    return marks or None


class PushControls:
    """The push list and its fields in one tab.

    Args:
        gui: The tab's GUI.
        session: The session (its ``environment`` and ``robot``).
        guard: ``guard(event, change)``: makes ``change()`` if the tab holds control, telling the
            user what was refused otherwise.
        bodies: ``bodies(robot)``: the robot's body names (what a push may name).
        changes: Registers a handle as one that changes something (disabled while watching).
    """

    def __init__(self, gui, service, guard: Callable, bodies: Callable[[str], Sequence[str]],
                 changes: Callable[[Any], Any]) -> None:
        self.service, self._guard, self._bodies = service, guard, bodies
        self._pushes: list[dict[str, Any]] = []
        with gui.add_folder("Pushes", expand_by_default=False):
            self.g_list = changes(gui.add_dropdown("Push", (NEW,), initial_value=NEW,
                                                   hint="a scheduled push to change or remove, or a new one"))
            self.g_start = changes(gui.add_number("Start [s]", 3.0, min=0.0, max=120.0, step=0.01,
                                                  hint="in the motion's time"))
            bodies_now = tuple(bodies(service.robot))
            self.g_body = changes(gui.add_dropdown("Body", bodies_now, initial_value=_default_body(bodies_now),
                                                   hint="the body pushed, at its centre of mass"))
            self.g_force = changes(gui.add_vector3("Force [N]", (5.0, 0.0, 0.0), step=0.01,
                                                   hint="world frame: +x is the walking direction"))
            self.g_duration = changes(gui.add_number("Duration [s]", 0.2, min=0.001, max=120.0, step=0.01))
            self.g_add = changes(gui.add_button("Add push"))
            self.g_update = changes(gui.add_button("Change push"))
            self.g_remove = changes(gui.add_button("Remove push", color="red"))
        self.g_list.on_update(self._on_pick)
        self.g_add.on_click(lambda e: self._write(e, self._pushes + [self._fields()]))
        self.g_update.on_click(lambda e: self._edit(e, replace=True))
        self.g_remove.on_click(lambda e: self._edit(e, replace=False))

    # -- edits ------------------------------------------------------------------------------------

    def _fields(self) -> dict[str, Any]:
        return {"start_s": float(self.g_start.value), "body": self.g_body.value,
                "force": [float(f) for f in self.g_force.value], "duration_s": float(self.g_duration.value)}

    def _chosen(self) -> int | None:
        labels = list(self.g_list.options)
        k = labels.index(self.g_list.value) - 1 if self.g_list.value in labels else -1
        return k if 0 <= k < len(self._pushes) else None

    def _edit(self, event, *, replace: bool) -> None:
        k = self._chosen()
        if k is None:
            self._guard(event, _refuse("choose a push in the list first"))
            return
        pushes = list(self._pushes)
        if replace:
            pushes[k] = self._fields()
        else:
            del pushes[k]
        self._write(event, pushes)

    def _write(self, event, pushes: list[dict[str, Any]]) -> None:
        self._guard(event, lambda: self.service.set_environment({"pushes": pushes}))

    def _on_pick(self, event) -> None:
        k = self._chosen()
        if event.client is None or k is None:
            return
        p = self._pushes[k]
        self.g_start.value = float(p["start_s"])
        if p["body"] in self.g_body.options:
            self.g_body.value = p["body"]
        self.g_force.value = tuple(float(f) for f in p["force"])
        self.g_duration.value = float(p["duration_s"])

    # -- the session -> this tab ------------------------------------------------------------------

    def show(self, environment: dict[str, Any], robot: str) -> None:
        """The session's pushes (``Environment.to_dict()["pushes"]``) and its robot's bodies."""
        pushes = [dict(p) for p in environment.get("pushes") or []]
        bodies = tuple(self._bodies(robot))
        if tuple(self.g_body.options) != bodies:
            keep = self.g_body.value
            self.g_body.options = bodies
            self.g_body.value = keep if keep in bodies else _default_body(bodies)
        if pushes == self._pushes:
            return
        chosen = self.g_list.value
        self._pushes = pushes
        labels = (NEW, *(push_label(k, p) for k, p in enumerate(pushes)))
        self.g_list.options = labels
        self.g_list.value = chosen if chosen in labels else NEW


def _default_body(bodies: Sequence[str]) -> str:
    """The trunk ("body") where the robot has one, else its first body."""
    return "body" if "body" in bodies else (bodies[0] if bodies else "body")


def _refuse(message: str) -> Callable[[], None]:
    def change() -> None:
        from app.errors import InvalidInput

        raise InvalidInput(message, field="pushes")
    return change
