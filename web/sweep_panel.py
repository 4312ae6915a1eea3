"""The view's Sweep tab: start a sweep job around the session's specification, watch its
robustness map fill in as cells finish, and load a cell's runs into the replay by clicking it.
The map and its info line are shared by every tab (``SweepPanel``); the inputs and the cell
buttons are each tab's own (``SweepControls``).

The map is the command line's (``app.sweep_figures``), redrawn from the job's journal whenever a
cell has finished; below it one button group per value of the first axis, one button per value
of the second, labelled with the cell's FZMP episodes (regular -> actual; "F" for a fall). A
click queues the cell's own run (a pipeline for an experiment sweep, else a regular run) with the
cell's environment and settings: the physics is deterministic, so it is the run the sweep made,
and the view replays it when it ends.
"""

from __future__ import annotations

import io
import json
import threading
from typing import Any

import numpy as np

from app import extras
from app.sweep_figures import robustness_map, tick
from sim import sweep as sw
from sim.spec import RunSpec

SWEEPABLE = ("slope", "wind_x", "wind_y", "alpha", "iterations")
DEFAULT_AXES = (("slope", "0:0.06:4"), ("wind_x", "-2:0:4"))


class SweepPanel:
    """The Sweep tab's shared part: the sweep shown, its info line and robustness map (the same in
    every tab), and its cells, which each tab's cell buttons (``SweepControls``) queue.

    Args:
        gui: The viser GUI shared by every tab; called inside the Sweep tab's context.
        session: The app session (the sweep job's files are read through its storage).
    """

    def __init__(self, gui, service) -> None:
        self.service = service
        self._lock = threading.Lock()
        self._following = threading.Lock()  # held through a whole ``follow``
        self.job: dict[str, Any] | None = None  # the sweep shown
        self._shown_rows = -1
        self.cells: dict[tuple[int, str], dict] = {}
        self.layout: tuple[tuple[str, tuple[str, ...]], ...] = ()
        """The cell buttons: per value of the first axis, its label and one label per cell."""
        self.g_info = gui.add_markdown("no sweep yet")
        self.g_map = gui.add_image(np.full((8, 8, 3), 255, dtype=np.uint8), label="robustness map")

    def follow(self, job: dict[str, Any]) -> None:
        """Show ``job`` (a sweep job, running or ended): redraw the map when a cell has finished.

        One call at a time (the view's poll and a direct call): each reads the folder after the
        one before has drawn, so an older read never draws over a newer one."""
        with self._following:
            self._follow(job)

    def _follow(self, job: dict[str, Any]) -> None:
        rows, definition = self._read(job)
        if definition is None:
            return
        with self._lock:
            if self.job is not None and self.job["id"] == job["id"] and len(rows) == self._shown_rows:
                return
            self.job, self._shown_rows = job, len(rows)
        sweep = _sweep_of(definition, job)
        self.g_info.content = (f"**sweep job {job['id']}** ({job['state']}): {len(rows)} of "
                               f"{int(np.prod(sweep.shape))} cells, {sum(r['status'] == 'failed' for r in rows)} failed")
        varied = [a for a in sweep.axes if len(a.values) > 1]
        if rows and len(varied) in (1, 2):
            buf = io.BytesIO()
            if robustness_map(sweep, rows, buf) is not None:
                self.g_map.image = _decode(buf.getvalue())
            else:
                self.g_info.content += f" (the map needs matplotlib: pip install -e '.[{extras.FIGURES[1]}]')"
        self._cells(sweep, rows)

    def _read(self, job: dict[str, Any]) -> tuple[list[dict], dict | None]:
        progress = self.service.sweep_progress(job["id"], job["state"])
        return list(progress.rows), progress.definition

    def _cells(self, sweep: sw.Sweep, rows: list[dict]) -> None:
        """One button group per value of the first axis; a button per value of the second."""
        by_cell = {int(r["cell"]): r for r in rows}
        first = sweep.axes[0]
        second = sweep.axes[1] if len(sweep.axes) > 1 else sw.Axis(first.name, (None,))
        cells, layout = {}, []
        for i, v in enumerate(first.values):
            labels = []
            for j, _ in enumerate(second.values):
                index = i * len(second.values) + j if len(sweep.axes) > 1 else i
                labels.append(_label(by_cell.get(index), sweep.kind, j))
                cells[(i, labels[-1])] = {"index": index, "row": by_cell.get(index)}
            layout.append((f"{first.name} {tick(v)}", tuple(labels)))
        with self._lock:
            self.cells, self.layout = cells, tuple(layout)

    def cell(self, i: int, label: str) -> tuple[dict | None, dict | None]:
        """The sweep shown and its cell behind button ``label`` of group ``i`` (None: unknown)."""
        with self._lock:
            return self.job, self.cells.get((i, label))


class SweepControls:
    """One tab's part of the Sweep tab: the axes, their values, what each cell runs, Run sweep
    and the cell buttons (a click queues that cell's run).

    Args:
        gui: The tab's GUI; called inside the slot for the inputs.
        cells_slot: The shared container the cell buttons go in (below the map).
        panel: The shared ``SweepPanel``.
        submit: ``submit(event, kind, **options)`` (queues and follows a job; refused in a tab
            without control).
        notify: The view's notifier.
    """

    def __init__(self, gui, cells_slot, panel: SweepPanel, submit, notify) -> None:
        self.gui, self.cells_slot, self.panel = gui, cells_slot, panel
        self._submit, self._notify = submit, notify
        self.axes = []
        for k, (name, values) in enumerate(DEFAULT_AXES):
            axis = gui.add_dropdown(f"Axis {k + 1}", SWEEPABLE, initial_value=name)
            text = gui.add_text(f"Values {k + 1}", values, hint="comma list or start:stop:count")
            self.axes.append((axis, text))
        self.g_kind = gui.add_dropdown("Each cell", ("regular", "experiment"), initial_value="experiment")
        self.g_start = gui.add_button("Run sweep")
        self.g_start.on_click(self._on_start)
        self.g_rows: list = []

    def set_enabled(self, enabled: bool) -> None:
        """Enable the inputs and Run sweep, or disable them (a tab that watches; viser's button
        groups cannot be disabled: a watcher's cell click is refused by ``submit``)."""
        for handle in (*(h for pair in self.axes for h in pair), self.g_kind, self.g_start):
            handle.disabled = not enabled

    def sweep_body(self) -> dict[str, Any]:
        """The job options the tab's inputs describe (raises ValueError naming the problem)."""
        axes = {}
        for axis, text in self.axes:
            typ = int if axis.value == "iterations" else float
            if axis.value in axes:
                raise ValueError(f"{axis.value} is chosen twice")
            axes[axis.value] = list(sw.parse_values(text.value, typ))
        return {"kind": self.g_kind.value, "axes": axes}

    def _on_start(self, event) -> None:
        try:
            options = self.sweep_body()
        except ValueError as exc:
            self._notify("Sweep", str(exc), event, color="red")
            return
        self._submit(event, "sweep", options=options)

    def show_cells(self, layout: tuple[tuple[str, tuple[str, ...]], ...]) -> None:
        """The panel's cell buttons (``SweepPanel.layout``): rebuilt when the groups change, else
        relabelled. Called with the view's lock held (one thread in the slot at a time)."""
        if tuple((g.label, len(g.options)) for g in self.g_rows) != tuple((n, len(o)) for n, o in layout):
            for g in self.g_rows:
                g.remove()
            self.g_rows = []
            with self.cells_slot:
                for i, (name, labels) in enumerate(layout):
                    g = self.gui.add_button_group(name, labels)
                    g.on_click(lambda event, i=i: self._on_cell(event, i))
                    self.g_rows.append(g)
        for g, (_, labels) in zip(self.g_rows, layout):
            if tuple(g.options) != labels:
                g.options = labels

    def _on_cell(self, event, i: int) -> None:
        job, cell = self.panel.cell(i, event.target.value)
        if cell is None or cell["row"] is None or job is None:
            self._notify("Sweep", "that cell has not finished yet", event, color="yellow")
            return
        spec = RunSpec.from_dict(json.loads(cell["row"]["spec"]))
        kind = "pipeline" if cell["row"]["kind"] == "experiment" else "regular"
        self._submit(event, kind, motion=job["motion"], environment=spec.environment.to_dict(),
                     settings=spec.settings.to_dict())


def _label(row: dict | None, kind: str, j: int) -> str:
    """A cell's button: its episodes before -> after ("F" for a fall), unique within its group."""
    if row is None:
        text = "..."
    elif row["status"] != "done":
        text = "failed"
    else:
        def part(p):
            return "F" if row[f"{p}_fell"] else str(row[f"{p}_fzmp_episodes"])
        text = part("regular") + ("→" + part("actual") if kind == "experiment" else "")
    return f"{j + 1}: {text}"


def _sweep_of(definition: dict, job: dict) -> sw.Sweep:
    axes = tuple(sw.Axis(a["name"], tuple(tuple(v) if isinstance(v, list) else v for v in a["values"]))
                 for a in definition["axes"])
    return sw.Sweep(kind=definition["kind"], base=RunSpec(motion=job["motion"]), axes=axes, motion_xml="-")


def _decode(png: bytes) -> np.ndarray:
    import matplotlib.image as mpimg

    img = mpimg.imread(io.BytesIO(png), format="png")
    return (np.clip(img[..., :3], 0.0, 1.0) * 255).astype(np.uint8)
