"""Live frames of a running job: worker process -> job manager -> API (real physics, real worker)."""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import replace

import pytest

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from app.errors import NotFound
from app.jobs.manager import JobManager, JobRequest
from app.jobs.reporting import FRAME_HZ
from app.main import create_app
from app.store.storage import Storage
from sim.motion import PlayItem, motion_to_bytes, read_motion
from sim.spec import RunSpec
from tests.test_api_support import LONG, SHORT, TEMPLATES, TERMINAL, read_events, wait_for, wait_job, wait_running


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    workspace = tmp_path_factory.mktemp("workspace")
    with TestClient(create_app(workspace, warm=True)) as c:
        assert c.put("/api/motions/short/xml", content=SHORT).status_code == 201
        assert c.put("/api/motions/long/xml", content=LONG).status_code == 201
        yield c


def _poll_frames(client, job_id: int, interval: float = 0.005) -> tuple[dict[int, dict], float, dict]:
    """GET /frame until the job ends: the frames seen by seq, the polling wall time, the job."""
    seen: dict[int, dict] = {}
    start = time.monotonic()
    while True:
        r = client.get(f"/api/jobs/{job_id}/frame")
        if r.status_code == 200:
            seen.setdefault(r.json()["seq"], r.json())
        else:
            assert r.status_code == 404 and r.json()["detail"] == f"job {job_id} has no frame yet", r.text
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["state"] in TERMINAL:
            return seen, time.monotonic() - start, job
        time.sleep(interval)


def _check_frame(f: dict) -> None:
    assert f["type"] == "frame" and len(f["q"]) == 22 and all(math.isfinite(v) for v in f["q"])
    assert len(f["base"]) == 7 and math.isclose(math.hypot(*f["base"][3:]), 1.0, abs_tol=1e-9)
    assert len(f["zmp"]) == 2 and len(f["com"]) == 3 and len(f["polygon"]) >= 3
    assert isinstance(f["flag"], bool) and len(f["wind"]) == 3


def test_the_job_manager_keeps_the_latest_frame_without_a_new_version(tmp_path):
    def no_worker():
        raise AssertionError("no worker in this test")

    storage = Storage(tmp_path)
    try:
        jobs = JobManager(storage, worker_factory=no_worker)  # not started: jobs stay queued
        snap = jobs.submit(JobRequest("regular", RunSpec(motion="short"), SHORT.encode()))
        job = jobs._jobs[snap["id"]]
        assert jobs.frame(snap["id"]) is None
        for seq in range(3):
            assert jobs._handle(job, {"type": "frame", "job": job.id, "seq": seq, "t": seq * 0.01}) is False
        assert jobs.frame(snap["id"])["seq"] == 2 and jobs.get(snap["id"])["version"] == snap["version"]
        assert "frame" not in jobs.get(snap["id"])  # not in the snapshot (nor in the SSE events)
        with pytest.raises(NotFound, match="job 999 not found"):
            jobs.frame(999)
    finally:
        storage.release()


def test_a_regular_job_streams_frames_at_most_frame_hz(client):
    job_id = client.post("/api/jobs", json={"kind": "regular", "motion": "stand"}).json()["id"]
    seen, wall, job = _poll_frames(client, job_id)
    assert job["state"] == "done", job
    last = client.get(f"/api/jobs/{job_id}/frame").json()  # kept after the end
    assert last["run"] == 0 and last["step"] > 5000 and last["seq"] >= max(seen, default=0)
    frames = [seen[k] for k in sorted(seen)] + ([last] if last["seq"] not in seen else [])
    assert len(frames) >= 3
    assert all(b["t"] > a["t"] and b["step"] > a["step"] for a, b in zip(frames, frames[1:]))
    for f in frames:
        _check_frame(f)
        assert f["job"] == job_id and f["run"] == 0 and f["wind"] == [0.0, 0.0, 0.0]
    # the worker sent seq + 1 frames while the job ran; polling saw some of them
    sent, ran = last["seq"] + 1, job["finished"] - job["started"]
    assert sent <= FRAME_HZ * ran * 1.1 + 2, (sent, ran)
    assert len(seen) <= FRAME_HZ * wall * 1.1 + 2, (len(seen), wall)


def test_frame_answers_404_until_a_job_runs_and_the_running_one_moves(client):
    r = client.get("/api/jobs/999999/frame")
    assert r.status_code == 404 and r.json()["detail"] == "job 999999 not found"
    running = client.post("/api/jobs", json={"kind": "regular", "motion": "long"}).json()["id"]
    queued = client.post("/api/jobs", json={"kind": "regular", "motion": "short"}).json()["id"]
    try:
        r = client.get(f"/api/jobs/{queued}/frame")
        assert r.status_code == 404 and r.json()["detail"] == f"job {queued} has no frame yet"
        wait_running(client, running)
        def newer(than: int):
            r = client.get(f"/api/jobs/{running}/frame")
            return r.status_code == 200 and r.json()["seq"] > than and r.json()

        first = wait_for(lambda: newer(-1))
        later = wait_for(lambda: newer(first["seq"]))
        _check_frame(later)
        assert later["t"] > first["t"] and later["run"] == 0 and later["iteration"] == 0
        assert later["job"] == running and later["slope"] == 0.0
    finally:
        client.post(f"/api/jobs/{queued}/cancel")
        client.post(f"/api/jobs/{running}/cancel")
    assert wait_job(client, running, timeout=10)["state"] == "cancelled"
    assert client.get(f"/api/jobs/{running}/frame").status_code == 200  # the last one is kept
    assert client.get(f"/api/jobs/{queued}/frame").status_code == 404


def test_the_frames_stream_sends_each_new_frame_then_ends(client):
    job_id = client.post("/api/jobs", json={"kind": "regular", "motion": "short"}).json()["id"]
    events = read_events(client, f"/api/jobs/{job_id}/frames")
    assert events[-1][0] == "end" and events[-1][1]["state"] == "done"
    frames = [e for name, e in events[:-1]]
    assert {name for name, _ in events[:-1]} == {"frame"} and frames
    seqs = [f["seq"] for f in frames]
    # the newest frame at each poll, in order (the job may have made some before the stream began)
    assert seqs == sorted(set(seqs))
    assert frames[-1] == client.get(f"/api/jobs/{job_id}/frame").json()  # the last one is not missed
    assert client.get("/api/jobs/999999/frames").status_code == 404


def test_a_pipeline_job_shows_frames_of_each_of_its_runs(client):
    walk = read_motion(TEMPLATES / "walk.xml")
    short = replace(walk, play=(PlayItem("FIRST_STEP"), PlayItem("WALK_LEFT"), PlayItem("LAST_STEP")))
    assert client.put("/api/motions/short_walk/xml", content=motion_to_bytes(short)).status_code == 201
    r = client.post("/api/jobs", json={"kind": "pipeline", "motion": "short_walk",
                                       "settings": {"iterations": 1, "joints": ["back_1", "back_2"]}})
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    seen, wall, job = _poll_frames(client, job_id, interval=0.02)
    assert job["state"] == "done", job
    last = client.get(f"/api/jobs/{job_id}/frame").json()
    frames = [seen[k] for k in sorted(seen)] + [last]
    runs = [f["run"] for f in frames]
    assert runs == sorted(runs) and runs[0] == 0 and last["run"] >= 1, runs
    for a, b in zip(frames, frames[1:]):  # time goes on within a run, and starts again with the next
        assert b["t"] > a["t"] or b["run"] > a["run"] or b["seq"] == a["seq"]
    _check_frame(last)
    assert (last["seq"] + 1) <= FRAME_HZ * (job["finished"] - job["started"]) * 1.1 + last["run"] + 2
