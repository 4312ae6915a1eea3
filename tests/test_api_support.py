"""Helpers shared by the API, session, storage and job tests (no tests of its own)."""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
TEMPLATES = ROOT / "motions"
SUMMARY_KEYS = ["fzmp_episodes", "fzmp_steps", "fzmp_time_s", "min_margin_m", "fell",
                "distance_m", "duration_s", "steps", "steps_taken", "heading_drift_deg", "foot_slip_m",
                "edge_time_s", "edge_events", "max_sole_tilt_deg", "outcome", "peak_speed_rad_s",
                "peak_speed_joint", "peak_speed_t_s", "over_speed_joints", "notes"]
TERMINAL = ("done", "failed", "cancelled")


def hold_motion(seconds: float, seq: str = "HOLD") -> str:
    """A motion that holds the initial pose for ``seconds`` (two via points)."""
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<GLOBAL_DEF><DEFINE>'
            '<JOINT_DEF number="0"> back_1 </JOINT_DEF></DEFINE><MOTION_DEF>'
            f'<SEQ id="{seq}" comment="hold"><JOINT id="back_1"> 0 0 </JOINT>'
            f'<TIME_DEF type="explicit"> {seconds / 2!r} {seconds!r} </TIME_DEF></SEQ>'
            '</MOTION_DEF></GLOBAL_DEF>\n')


SHORT = hold_motion(0.5)       # about 0.5 s of wall time per job
LONG = hold_motion(60.0)       # only ever cancelled or killed


def free_port() -> int:
    """A loopback port that was free a moment ago (for a server started as a process)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate: Callable[[], Any], timeout: float = 30.0, interval: float = 0.05) -> Any:
    """Poll until ``predicate()`` is truthy; return its value, or fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {predicate}")
        time.sleep(interval)


def wait_job(client: Any, job_id: int, states: tuple[str, ...] = TERMINAL,
             timeout: float = 60.0) -> dict:
    """Poll GET /api/jobs/{id} until its state is one of ``states``; return the job."""
    def check() -> dict | None:
        job = client.get(f"/api/jobs/{job_id}").json()
        return job if job["state"] in states else None
    return wait_for(check, timeout)


def wait_running(client: Any, job_id: int, timeout: float = 60.0) -> dict:
    """Wait until the job runs and has reported progress."""
    def check() -> dict | None:
        job = client.get(f"/api/jobs/{job_id}").json()
        assert job["state"] in ("queued", "running"), job
        return job if job["state"] == "running" and job["progress"]["fraction"] > 0 else None
    return wait_for(check, timeout)


def read_events(client, path: str) -> list[tuple[str | None, Any]]:
    """Read a server-sent-events endpoint to its end: (event name, decoded data) pairs. Checks
    the content type."""
    events = []
    with client.stream("GET", path) as stream:
        assert stream.headers["content-type"].startswith("text/event-stream")
        name = None
        for line in stream.iter_lines():
            if line.startswith("event: "):
                name = line[7:]
            elif line.startswith("data: "):
                events.append((name, json.loads(line[6:])))
    return events



# the write checks' inputs: motions whose stored form is larger than what was sent (app.bounds)
from app.bounds import QRIO_JOINTS, compact_motion_xml, repeated_motion_xml, starred_webots_motion  # noqa: E402,F401
