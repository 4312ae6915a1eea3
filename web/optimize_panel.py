"""The view's "Per generation" tab: the optimiser's cost per generation, live while a job runs
(from the generations.jsonl its worker appends to, ``app.jobs.kinds.GENERATIONS_JOURNAL``, read by ``Service.generations``) and from
result.json once it ends, and the offset curves the search kept (adjustments.csv's ``best_``
columns). Shared by every tab, like the other charts.
"""

from __future__ import annotations

import json
import threading
from typing import Any

import numpy as np

from web import plots


def read_journal(text: str) -> list[dict]:
    """The generations of a journal's text (a line being written is skipped)."""
    out = []
    for line in text.splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return out


class OptimizePanel:
    """The tab's charts and what they show.

    Args:
        gui: The viser GUI shared by every tab (called inside the tab's context).
        session: The app session (the job's files are read through its storage).
        set_chart: ``set_chart(handle, chart)``, the view's way of filling a uPlot handle.
    """

    def __init__(self, gui, service, set_chart) -> None:
        self.service, self._set_chart = service, set_chart
        self._lock = threading.Lock()
        self._shown: tuple[int, int] | None = None  # (job id, generations shown)
        empty = ((np.zeros(2), np.zeros(2)), ({"label": "generation"}, {"label": "-"}))
        self.g_info = gui.add_markdown("no optimiser run yet (Counterbalance: method optimize)")
        self.g_cost = gui.add_uplot(*empty, title="cost per generation (log10)", aspect=1.5, scales=plots.SCALES)
        self.g_offsets = gui.add_uplot(*empty, title="offset curves (after the job)", aspect=1.3,
                                       scales=plots.SCALES)

    def _staged(self, job: dict[str, Any]) -> list[dict]:
        text = self.service.generations(job["id"])
        return read_journal(text) if text is not None else []

    def follow(self, job: dict[str, Any]) -> bool:
        """Show a running job's generations so far; False if it has none (not an optimiser's job)."""
        gens = self._staged(job)
        return self._show(job, gens, None) if gens else False

    def show(self, job: dict[str, Any], result: dict[str, Any]) -> bool:
        """Show a finished job's result.json (its generations and offsets); False if it is not the
        optimiser's."""
        if result.get("method") != "optimize":
            return False
        gens = result.get("generations") or []
        self._show(job, gens, result, force=True)
        files = job.get("files") or []
        if "adjustments.csv" in files:
            from sim.trace_io import cached_arrays as read_arrays

            columns = read_arrays(self.service.job_file(job["id"], "adjustments.csv", files))
            self._set_chart(self.g_offsets, plots.offsets_chart(columns))
        return True

    def _show(self, job, gens: list[dict], result: dict | None, force: bool = False) -> bool:
        with self._lock:
            if not force and self._shown == (job["id"], len(gens)):
                return True
            self._shown = (job["id"], len(gens))
        if gens:
            self._set_chart(self.g_cost, plots.generations_chart(gens, (result or {}).get("regular_cost")))
        if result is None:
            self.g_info.content = f"**{job['kind']} job {job['id']}**: optimising, {len(gens)} generations"
        else:
            added = result.get("added_joints") or []
            self.g_info.content = (f"**{job['kind']} job {job['id']}**: {len(gens)} generations, "
                                   f"{result.get('runs')} runs; joints {', '.join(result.get('joints') or [])}"
                                   + (f" (added {', '.join(added)})" if added else "")
                                   + f"; {result.get('curve', '')}; {result.get('stop', '')}")
        return True
