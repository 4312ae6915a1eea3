"""The jobs the view follows: those it submitted and the one running (whoever started it). The
status line and the progress bar show the running one (else the oldest still waiting); when one
ends, every tab is told (a notification) and the view shows its results.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from typing import Any

from app.service import TERMINAL_STATES
from web.results_panel import outcome_text, speed_text


def ended_text(job: dict[str, Any]) -> str:
    """What an ended job's line and notification say: a done job's summary (FZMP, edge, tilt,
    outcome, over-speed joints), else its error or state."""
    if job["state"] != "done":
        return job.get("error") or job["state"]
    summary = job.get("summary") or {}
    body = (f"FZMP episodes {summary.get('fzmp_episodes', '?')}, on an edge "
            f"{summary.get('edge_time_s', '?')} s ({summary.get('edge_events', '?')} events), "
            f"sole tilt {summary.get('max_sole_tilt_deg', '?')}°, {outcome_text(summary)}")
    if summary.get("over_speed_joints"):
        body += f"; commanded faster than the motors: {speed_text(summary)}"
    return body


def apply_suggestion(service, job: dict[str, Any], notify: Callable[..., None]) -> None:
    """Tick the best joint set of a finished suggest job."""
    path = service.job_file(job["id"], "result.json", job.get("files") or [])
    ranking = json.loads(path.read_text()).get("ranking") or []
    if not ranking:
        notify("Suggest joints", "the run has no flagged step: nothing to correct", color="yellow")
        return
    best = ranking[0]
    service.set_settings({"joints": best["joints"]})
    notify("Suggest joints", f"{', '.join(best['joints'])} (score {best['score']:.3f}; "
           f"next {', '.join('+'.join(r['joints']) for r in ranking[1:3])})", color="green")


class JobFollower:
    """Follows the watched jobs at each poll (``follow``).

    Args:
        session: The app's session (its jobs).
        lock: The view's lock (the watched jobs are changed by the GUI's threads too).
        status: The status line (a markdown handle).
        progress: The progress bar.
        notify: The view's notifier.
        seen: ``seen(job)`` for each watched job at each poll (its panels follow it).
        ended: ``ended(job)`` once a watched job has ended, after its line and notification.
    """

    def __init__(self, service, lock: threading.RLock, status, progress, notify: Callable[..., None],
                 seen: Callable[[dict[str, Any]], None], ended: Callable[[dict[str, Any]], None]) -> None:
        self.service, self._lock = service, lock
        self._status, self._progress, self._notify = status, progress, notify
        self._seen, self._ended = seen, ended
        self._watched: dict[int, str] = {}

    def watch(self, job: dict[str, Any]) -> None:
        """Follow ``job`` (a job record just submitted) until it ends."""
        with self._lock:
            self._watched[job["id"]] = job["state"]

    def follow(self) -> None:
        """Show the watched jobs' progress; those that ended are shown so and no longer watched."""
        running = self.service.running_job()
        with self._lock:
            if running is not None and running not in self._watched:
                self._watched[running] = "running"
            watched = dict(self._watched)
        shown = None
        for job_id in sorted(watched):
            job = self.service.job(job_id).to_dict()
            self._seen(job)
            if job["state"] in TERMINAL_STATES:
                with self._lock:
                    self._watched.pop(job_id, None)
                self._job_ended(job)
            elif shown is None or job["state"] == "running":
                shown = job
        if shown is not None:
            p = shown["progress"]
            self._progress.value = 100.0 * float(p.get("fraction", 0.0))
            self._status.content = (f"**{shown['kind']} job {shown['id']}**: {shown['state']}, "
                                    f"iteration {p.get('iteration', 0)}, FZMP {p.get('fzmp_count', 0)}")

    def _job_ended(self, job: dict[str, Any]) -> None:
        self._progress.value = 100.0 if job["state"] == "done" else 0.0
        body = ended_text(job)
        self._status.content = f"**{job['kind']} job {job['id']}**: {job['state']} — {body}"
        self._notify(f"Job {job['id']} {job['state']}", f"{job['kind']}: {body}",
                     color="green" if job["state"] == "done" else "red")
        self._ended(job)
