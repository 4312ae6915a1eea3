"""The view's Sweep tab: start a sweep job around the session's specification, watch its
robustness map fill in as cells finish, and load a cell's runs into the replay by clicking it.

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

from app.sweep_figures import robustness_map, tick
from sim import sweep as sw
from sim.spec import RunSpec

SWEEPABLE = ("slope", "wind_x", "wind_y", "alpha", "iterations")
DEFAULT_AXES = (("slope", "0:0.06:4"), ("wind_x", "-2:0:4"))


class SweepPanel:
    """The Sweep tab's handles and what they do.

    Args:
        gui: The viser GUI; called inside ``container``'s context.
        container: The tab the panel lives in (later buttons go into it too).
        session: The app session (jobs are submitted through it).
        submit: ``submit(event, kind, **options)`` of the view (queues and watches a job).
        notify: The view's notifier.
    """

    def __init__(self, gui, container, session, submit, notify) -> None:
        self.gui, self.container = gui, container
        self.session, self._submit, self._notify = session, submit, notify
        self._lock = threading.Lock()
        self.job: dict[str, Any] | None = None  # the sweep shown
        self._shown_rows = -1
        self.cells: dict[tuple[int, int], dict] = {}
        self.axes = []
        for k, (name, values) in enumerate(DEFAULT_AXES):
            axis = gui.add_dropdown(f"Axis {k + 1}", SWEEPABLE, initial_value=name)
            text = gui.add_text(f"Values {k + 1}", values, hint="comma list or start:stop:count")
            self.axes.append((axis, text))
        self.g_kind = gui.add_dropdown("Each cell", ("regular", "experiment"), initial_value="experiment")
        self.g_start = gui.add_button("Run sweep")
        self.g_start.on_click(self._on_start)
        self.g_info = gui.add_markdown("no sweep yet")
        self.g_map = gui.add_image(np.full((8, 8, 3), 255, dtype=np.uint8), label="robustness map")
        self.g_rows: list = []

    # -- start ----------------------------------------------------------------------------------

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

    # -- follow ---------------------------------------------------------------------------------

    def follow(self, job: dict[str, Any]) -> None:
        """Show ``job`` (a sweep job, running or ended): redraw the map when a cell has finished."""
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
            robustness_map(sweep, rows, buf)
            self.g_map.image = _decode(buf.getvalue())
        self._buttons(sweep, rows)

    def _read(self, job: dict[str, Any]) -> tuple[list[dict], dict | None]:
        from app.worker import STAGING

        folder = self.session.storage.job_dir(job["id"])
        if job["state"] not in ("done", "failed", "cancelled") and (folder / STAGING).is_dir():
            folder = folder / STAGING  # a running job writes there (the server moves it at the end)
        try:
            definition = json.loads((folder / "sweep.json").read_text())
        except (OSError, ValueError):
            return [], None
        rows = []
        try:
            for line in (folder / "journal.jsonl").read_text().splitlines():
                try:
                    rows.append(json.loads(line)["row"])
                except (ValueError, KeyError):
                    continue  # a line being written
        except OSError:
            pass
        return rows, definition

    def _buttons(self, sweep: sw.Sweep, rows: list[dict]) -> None:
        """One button group per value of the first axis; a button per value of the second."""
        by_cell = {int(r["cell"]): r for r in rows}
        first = sweep.axes[0]
        second = sweep.axes[1] if len(sweep.axes) > 1 else sw.Axis(first.name, (None,))
        labels = []
        for i, _ in enumerate(first.values):
            row = []
            for j, _ in enumerate(second.values):
                r = by_cell.get(i * len(second.values) + j if len(sweep.axes) > 1 else i)
                row.append(_label(r, sweep.kind, j))
            labels.append(row)
        if len(self.g_rows) != len(first.values) or any(len(g.options) != len(second.values) for g in self.g_rows):
            for g in self.g_rows:
                g.remove()
            self.g_rows = []
            with self.container:
                for i, v in enumerate(first.values):
                    g = self.gui.add_button_group(f"{first.name} {tick(v)}", labels[i])
                    g.on_click(lambda event, i=i: self._on_cell(event, i))
                    self.g_rows.append(g)
        else:
            for g, opts in zip(self.g_rows, labels):
                if tuple(g.options) != tuple(opts):
                    g.options = opts
        with self._lock:
            self.cells = {}
            for i in range(len(first.values)):
                for j in range(len(second.values)):
                    index = i * len(second.values) + j if len(sweep.axes) > 1 else i
                    self.cells[(i, labels[i][j])] = {"index": index, "row": by_cell.get(index)}

    def _on_cell(self, event, i: int) -> None:
        with self._lock:
            cell = self.cells.get((i, event.target.value))
            job = self.job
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
