"""The view's results at a glance: for the job shown, its regular run against its actual run
(FZMP episodes, flagged steps, edge time and events, the smallest margin, a fall), the episodes of
each iteration and the wall time (``ResultsPanel``, shared by every tab); and every file of the
job, downloadable from the browser (``Downloads``, one per tab)."""

from __future__ import annotations

import json
from typing import Any

ROWS = (("FZMP episodes", "fzmp_episodes"), ("flagged steps", "fzmp_steps"), ("edge time [s]", "edge_time_s"),
        ("edge events", "edge_events"), ("min margin [mm]", "min_margin_m"), ("fell", "fell"),
        ("outcome", "outcome"), ("peak commanded speed", "peak_speed_rad_s"))


def outcome_text(summary: dict[str, Any]) -> str:
    """A run's outcome in words: completed, fell, or fell in the settle (the motion never started)."""
    words: dict[Any, str] = {"fell_in_settle": "fell in the settle, before the motion started",
                             "fell": "fell", "completed": "completed"}
    return words.get(summary.get("outcome"), str(summary.get("outcome", "?")))


def speed_text(summary: dict[str, Any]) -> str:
    """The run's peak commanded joint speed (joint, time, speed) and whether the motors could follow."""
    if summary.get("peak_speed_joint") is None:
        return "-"
    text = (f"{float(summary.get('peak_speed_rad_s', 0.0)):.2f} rad/s, {summary['peak_speed_joint']} at "
            f"{float(summary.get('peak_speed_t_s', 0.0)):.3f} s")
    over = int(summary.get("over_speed_joints", 0) or 0)
    return text + (f" (**{over} joint(s) over their motors' limit**)" if over else "")


def table(job: dict[str, Any], result: dict[str, Any] | None) -> str:
    """The panel's markdown for a finished job and its result.json (None: it has none)."""
    head = f"**job {job['id']}**: {job['kind']} of {job['motion']}"
    regular = (result or {}).get("regular")
    actual = (result or {}).get("actual")
    if isinstance(regular, dict) and isinstance(actual, dict):
        assert result is not None  # they are its
        lines = [head, "", "| | regular | actual |", "|---|---|---|"]
        lines += [f"| {label} | {_cell(regular, key)} | {_cell(actual, key)} |" for label, key in ROWS]
        its = result.get("iterations") or []
        if result.get("method") == "optimize":  # the optimiser's generations (sim.correct)
            gens = result.get("generations") or []
            added = result.get("added_joints") or []
            lines += ["", f"optimize: {len(gens)} generations, {result.get('runs')} runs, joints "
                          f"{', '.join(result.get('joints') or [])}" + (f" (added {', '.join(added)})" if added else "")
                      + f"; {result.get('stop', '')}"]
        else:
            lines += ["", "iterations: " + (", ".join(f"{it.get('iteration', k + 1)}: {it.get('fzmp_episodes')}"
                                                      + (" (fell)" if it.get("fell") else "")
                                                      for k, it in enumerate(its)) or "none needed")]
        lines += _lean_lines(result)
    elif job.get("summary"):
        lines = [head, "", "| | run |", "|---|---|"]
        lines += [f"| {label} | {_cell(job['summary'], key)} |" for label, key in ROWS]
    else:
        lines = [head, "", "no run summary (a sweep: see its map)" if job["kind"] == "sweep" else "no summary"]
    wall = (result or {}).get("wall_time_s")
    if wall is None and job.get("started") and job.get("finished"):
        wall = float(job["finished"]) - float(job["started"])
    if wall is not None:
        lines.append(f"\nwall time {float(wall):.1f} s")
    return "\n".join(lines)


def _lean_lines(result: dict[str, Any]) -> list[str]:
    """The lean the corrected motion holds from t = 0, and which joint limit cut it."""
    held = {k: float(v) for k, v in (result.get("held_offset_rad") or {}).items() if abs(float(v)) > 0.0}
    clipped = result.get("held_clipped") or {}
    if not held and not clipped:
        return []
    parts = []
    for joint in dict.fromkeys(list(held) + list(clipped)):
        text = f"{joint} {held.get(joint, 0.0):+.3f}"
        if joint in clipped:
            c = clipped[joint]
            text += f" (asked {float(c['requested_rad']):+.3f}, cut at its limit {float(c['limit_rad']):+.4f})"
        parts.append(text)
    return ["", "held lean [rad]: " + ", ".join(parts)]


def _cell(summary: dict, key: str) -> str:
    v = summary.get(key)
    if key == "outcome":
        return outcome_text(summary)
    if key == "peak_speed_rad_s":
        return speed_text(summary)
    if v is None:
        return "-"
    if key == "min_margin_m":
        return f"{1e3 * float(v):.1f}"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:g}" if isinstance(v, float) else str(v)


class ResultsPanel:
    """The results folder's shared part: the numbers of the job shown, the same in every tab.

    Args:
        gui: The viser GUI shared by every tab (called inside the folder's context).
        session: The app session (the job's files are read through its storage).
    """

    def __init__(self, gui, service) -> None:
        self.service = service
        self.job: dict[str, Any] | None = None
        self.g_table = gui.add_markdown("no job finished yet")

    def show(self, job: dict[str, Any]) -> None:
        """Show a finished job."""
        result = None
        if "result.json" in self.files(job):
            try:
                result = json.loads(self.service.job_file(job["id"], "result.json",
                                                                  job["files"]).read_text())
            except (OSError, ValueError):
                result = None
        self.job = job
        self.g_table.content = table(job, result)

    @staticmethod
    def files(job: dict[str, Any] | None) -> list[str]:
        return [f for f in (job or {}).get("files") or [] if f]

    def file_bytes(self, name: str) -> bytes:
        """The content of one of the shown job's files."""
        if self.job is None:
            raise ValueError("no job shown")
        return self.service.job_file(self.job["id"], name, self.job.get("files") or []).read_bytes()


class Downloads:
    """One tab's choice of a file of the job shown and its Download button (enabled in every
    tab: a download changes nothing).

    Args:
        gui: The tab's GUI (called inside the results folder's context).
        panel: The shared ``ResultsPanel``.
        notify: The view's notifier.
    """

    def __init__(self, gui, panel: ResultsPanel, notify) -> None:
        self.panel, self._notify = panel, notify
        self._shown: Any = None  # the id of the job whose files are offered
        self.g_file = gui.add_dropdown("File", ("-",), initial_value="-")
        self.g_download = gui.add_button("Download", hint="the chosen file of the job shown, to this browser")
        self.g_download.on_click(self._on_download)

    def show(self) -> None:
        """Offer the files of the panel's job (the corrected motion chosen), once per job."""
        job = self.panel.job
        if job is None or job["id"] == self._shown:
            return
        self._shown = job["id"]
        files = self.panel.files(job)
        self.g_file.options = tuple(files) or ("-",)
        self.g_file.value = "corrected.xml" if "corrected.xml" in files else (files[0] if files else "-")

    def _on_download(self, event) -> None:
        name = self.g_file.value
        try:
            data = self.panel.file_bytes(name)
        except Exception as exc:  # noqa: BLE001 - shown to the user
            self._notify("Download", f"{name}: {exc}", event, color="red")
            return
        if event.client is not None:
            event.client.send_file_download(name, data, save_immediately=True)
