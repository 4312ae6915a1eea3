"""Helpers shared by the API, session, storage and job tests (no tests of its own)."""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]
TEMPLATES = ROOT / "motions"
SUMMARY_KEYS = ["fzmp_episodes", "fzmp_steps", "fzmp_time_s", "min_margin_m", "fell",
                "distance_m", "duration_s", "steps", "steps_taken", "heading_drift_deg", "foot_slip_m",
                "edge_time_s", "edge_events", "max_sole_tilt_deg"]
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


# -- motions whose stored form is larger than what was sent (the write checks' inputs) ------------

QRIO_JOINTS = ("back_1", "back_2", "left_hip_1", "left_hip_2", "left_hip_3", "left_knee", "left_ankle_1",
               "left_ankle_2", "right_hip_1", "right_hip_2", "right_hip_3", "right_knee", "right_ankle_1",
               "right_ankle_2", "left_shoulder_1", "left_shoulder_2", "left_elbow", "right_shoulder_1",
               "right_shoulder_2", "right_elbow", "neck", "neck_tilt")


def compact_motion_xml(points: int, *, dt: float = 0.0005) -> bytes:
    """Every QRIO joint at 0 at ``points`` via points ``dt`` apart, each value written as "0":
    the reader's own serialization (``repr`` floats, "0.0") is about twice as long. With the
    default sub-millisecond ``dt`` it has no Webots export (times are not whole milliseconds)."""
    zeros = " ".join("0" for _ in range(points))
    joints = "".join(f'<JOINT_DEF number="{k}">{j}</JOINT_DEF>' for k, j in enumerate(QRIO_JOINTS))
    values = "".join(f'<JOINT id="{j}">{zeros}</JOINT>' for j in QRIO_JOINTS)
    times = " ".join(repr(round(dt * (k + 1), 6)) for k in range(points))
    return (f'<GLOBAL_DEF><DEFINE>{joints}</DEFINE><MOTION_DEF><SEQ id="S">{values}'
            f'<TIME_DEF type="explicit">{times}</TIME_DEF></SEQ></MOTION_DEF></GLOBAL_DEF>').encode()


def repeated_motion_xml(points: int = 500, repeat: int = 200) -> bytes:
    """A small file whose Webots export is large: one SEQ of ``points`` via points 1 ms apart on
    back_1, played ``repeat`` times (an export unrolls repeats: one line a via point)."""
    zeros = " ".join("0" for _ in range(points))
    times = " ".join(f"{(k + 1) / 1000:.3f}" for k in range(points))
    return (f'<GLOBAL_DEF><DEFINE><JOINT_DEF number="0">back_1</JOINT_DEF></DEFINE><MOTION_DEF>'
            f'<SEQ id="S"><JOINT id="back_1">{zeros}</JOINT><TIME_DEF type="explicit">{times}</TIME_DEF>'
            f'</SEQ></MOTION_DEF><PLAY><ITEM seq="S" repeat="{repeat}"/></PLAY></GLOBAL_DEF>').encode()


def starred_webots_motion(poses: int = 34_000) -> bytes:
    """The issue's upload: HOAP-2's Webots header, then ``poses`` poses 3 ms apart that command
    no motor (``*``): 1.97 MB that read as 34,000 via points of 25 joints (11.2 MB of XML)."""
    from sim.motion.webots import WEBOTS_HEADER, WEBOTS_VERSION
    from sim.robots import robot_spec

    spec = robot_spec("hoap2")
    motors = [spec.webots_motors.get(j, j) for j in spec.joint_names]
    stars = ",".join("*" * len(motors))
    rows = "\n".join(f"{3 * (i + 1)},P,{stars}" for i in range(poses))
    return (",".join([WEBOTS_HEADER, WEBOTS_VERSION, *motors]) + "\n" + rows + "\n").encode()
