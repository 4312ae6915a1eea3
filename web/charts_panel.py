"""The Plots folder's charts, shared by every tab: a finished job's ZMP, its three ZMPs, its
corrected joints, adjustments and FZMP per iteration (``web.plots`` makes their data), the
optimiser's cost per generation (``web.optimize_panel``), and the live ZMP while a job streams.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import numpy as np

from app.errors import AppError
from sim import trace_io
from web import plots
from web.optimize_panel import OptimizePanel
from web.replay import read_trace


def set_chart(handle, chart: plots.Chart) -> None:
    """Show ``chart`` in a uPlot handle (``gui.add_uplot``)."""
    data, scales = chart.uplot()
    handle.title = chart.title
    handle.series = chart.series
    handle.scales = scales
    handle.data = data


class ChartsPanel:
    """The chart tabs, made in a new tab group on ``gui`` (``tabs``: more tabs may follow).

    Args:
        gui: The shared GUI (``server.gui``), inside the Plots folder.
        session: The app's session (a job's files).
        notify: The view's notifier (a job whose charts cannot be drawn).
    """

    def __init__(self, gui, service, notify: Callable[..., None]) -> None:
        self.service, self._notify = service, notify
        self.tabs = gui.add_tab_group()
        empty: tuple[Any, Any] = ((np.zeros(2), np.zeros(2)), ({"label": "t [s]"}, {"label": "-"}))
        opts: dict[str, Any] = {"scales": plots.SCALES}
        with self.tabs.add_tab("ZMP"):
            self.g_zmp_x = gui.add_uplot(*empty, title="ZMP x (run a job)", aspect=1.5, **opts)
            self.g_zmp_y = gui.add_uplot(*empty, title="ZMP y (run a job)", aspect=1.5, **opts)
        with self.tabs.add_tab("Three ZMPs"):
            self.g_three = gui.add_uplot(*empty, title="ZMP, CoP, simplified ZMP (run a job)", aspect=1.5, **opts)
            self.g_three_gap = gui.add_uplot(*empty, title="their gaps to the CoP", aspect=1.5, **opts)
        with self.tabs.add_tab("Joints"):
            self.g_joint_plot = gui.add_uplot(*empty, title="corrected joints (run a pipeline)",
                                              aspect=1.3, **opts)
        with self.tabs.add_tab("Per iteration"):
            self.g_adjust_plot = gui.add_uplot(*empty, title="adjustments (run a pipeline)",
                                               aspect=1.3, **opts)
            self.g_iter_plot = gui.add_uplot(*empty, title="FZMP per iteration", aspect=1.5, **opts)
        with self.tabs.add_tab("Per generation"):  # the optimiser's (method optimize)
            self.optimize = OptimizePanel(gui, service, set_chart)

    def show_live(self, columns: trace_io.Columns, label: str) -> None:
        """The ZMP charts of a streaming run's live columns (``sim.trace_io.LIVE_CELLS``)."""
        for handle, axis in ((self.g_zmp_x, "x"), (self.g_zmp_y, "y")):
            chart = plots.zmp_chart(columns, axis, dt=0.0)
            set_chart(handle, plots.Chart(f"{label}: {chart.title}", chart.data, chart.series))

    def show(self, job: dict[str, Any], columns: trace_io.Columns) -> None:
        """Fill the charts from a finished job: its trace and, for a correcting job, its regular
        run, adjustments and result."""
        files = job.get("files") or []
        path = lambda name: self.service.job_file(job["id"], name, files)  # noqa: E731
        label = f"{job['kind']} job {job['id']}"
        for handle, axis in ((self.g_zmp_x, "x"), (self.g_zmp_y, "y")):
            chart = plots.zmp_chart(columns, axis)
            set_chart(handle, plots.Chart(f"{label}: {chart.title}", chart.data, chart.series))
        if "zmp_simple_x" in columns and "cop_x" in columns:
            points, gaps = plots.three_zmps_chart(columns, "x")
            set_chart(self.g_three, plots.Chart(f"{label}: {points.title}", points.data, points.series))
            set_chart(self.g_three_gap, gaps)
        joints = list((job.get("settings") or {}).get("joints") or [])
        try:
            if "regular.csv" in files:
                if "result.json" in files:
                    joints = json.loads(path("result.json").read_text()).get("joints", joints)
                set_chart(self.g_joint_plot, plots.joints_chart(read_trace(path("regular.csv")), columns, joints))
            result = json.loads(path("result.json").read_text()) if "result.json" in files else {}
            if self.optimize.show(job, result):  # the optimiser's: generations, not iterations
                return
            if "adjustments.csv" in files:
                set_chart(self.g_adjust_plot, plots.adjustments_chart(read_trace(path("adjustments.csv"))))
            if "iterations" in result:
                set_chart(self.g_iter_plot, plots.iterations_chart(result))
        except (ValueError, KeyError, OSError, AppError) as exc:
            self._notify("Charts", f"{label}: {exc}", color="yellow")
