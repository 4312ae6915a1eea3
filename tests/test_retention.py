"""app.jobs.retention: the oldest jobs' files go first, the newest and the active ones stay, and it
says so; ``counterbalance gc`` and ``serve --quota-mb`` (a real server's jobs)."""

from __future__ import annotations

import subprocess
import sys
import warnings

import pytest

from app.jobs.retention import KEPT, Policy, collect, plan
from app.store.storage import Storage
from tests.test_api_support import ROOT, SHORT, wait_job


def _job(storage: Storage, finished: float | None, size: int, state: str = "done") -> int:
    """A job recorded as ended at ``finished`` with ``size`` bytes of files beside its motion."""
    job = storage.history.insert(kind="regular", motion="m", preset=None, request={})
    folder = storage.job_dir(job)
    (folder / KEPT).write_bytes(b"<GLOBAL_DEF/>")
    (folder / "trace.csv").write_bytes(b"x" * size)
    storage.history.update(job, state=state, finished=finished, files=[KEPT, "trace.csv"])
    return job


@pytest.fixture
def storage(tmp_path):
    s = Storage(tmp_path / "ws")
    yield s
    s.release()


def test_the_oldest_jobs_files_go_first_until_the_rest_fit(storage):
    a, b, c, d = (_job(storage, t, 1000) for t in (300.0, 100.0, 200.0, 400.0))  # b ended first
    running = _job(storage, None, 5000, state="running")
    found = plan(storage, Policy(max_bytes=2500))
    assert [j.id for j in found.remove] == [b, c] and found.total_bytes == 4000 and found.left_bytes == 2000
    lines: list[str] = []
    collect(storage, Policy(max_bytes=2500), say=lines.append, now=500.0)
    for job in (b, c):
        assert sorted(p.name for p in storage.job_dir(job).iterdir()) == [KEPT]
        assert storage.history.get(job)["files"] == [KEPT]
    for job in (a, d, running):
        assert (storage.job_dir(job) / "trace.csv").is_file() and storage.history.get(job)["files"] == [KEPT, "trace.csv"]
    assert lines[0].startswith(f"removed the files of job {b} (regular, ended ") and lines[0].endswith("0.0 MB")
    assert lines[-1] == "job files: 0.0 MB, removed 2 jobs' (0.0 MB), 0.0 MB left"
    assert len(lines) == 3


def test_the_newest_keep_theirs_and_old_ones_go_by_age(storage):
    jobs = [_job(storage, t, 10_000) for t in (100.0, 200.0, 300.0)]
    assert [j.id for j in plan(storage, Policy(max_bytes=0)).remove] == jobs[:2]  # the newest stays
    assert [j.id for j in plan(storage, Policy(max_bytes=0, keep_last=0)).remove] == jobs
    assert [j.id for j in plan(storage, Policy(older_than_s=150.0), now=400.0).remove] == jobs[:2]
    dry: list[str] = []
    collect(storage, Policy(max_bytes=0), dry_run=True, say=dry.append)
    assert dry[0].startswith(f"would remove the files of job {jobs[0]}")
    assert all((storage.job_dir(j) / "trace.csv").is_file() for j in jobs)
    with pytest.raises(ValueError, match="max_bytes: must be >= 0"):
        Policy(max_bytes=-1)


def _gc(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app", "gc", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)


def test_gc_says_what_it_removed_and_never_works_beside_a_server(tmp_path):
    storage = Storage(tmp_path / "ws")
    old, new = _job(storage, 100.0, 3_000_000), _job(storage, 200.0, 3_000_000)
    storage.release()
    out = _gc("--workspace", str(tmp_path / "ws"), "--max-mb", "4")
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[0].startswith(f"removed the files of job {old} (regular, ended ")
    assert out.stdout.splitlines()[-1] == "job files: 6.0 MB, removed 1 jobs' (3.0 MB), 3.0 MB left"
    assert not (tmp_path / "ws" / "jobs" / str(old) / "trace.csv").exists()
    assert (tmp_path / "ws" / "jobs" / str(new) / "trace.csv").exists()
    held = Storage(tmp_path / "ws")
    held.acquire()
    try:
        busy = _gc("--workspace", str(tmp_path / "ws"), "--max-mb", "0")
        assert busy.returncode == 2 and "is in use by another server" in busy.stderr, busy.stderr
        assert len(busy.stderr.strip().splitlines()) == 1
    finally:
        held.release()
    for args, why in ((("--workspace", str(tmp_path / "ws")), "give --max-mb and/or --older-than-days"),
                      (("--workspace", str(tmp_path / "nowhere"), "--max-mb", "1"), "no such workspace"),
                      (("--workspace", str(tmp_path / "ws"), "--max-mb", "-1"), "max_bytes: must be >= 0")):
        bad = _gc(*args)
        assert bad.returncode == 2 and why in bad.stderr, bad.stderr


def test_a_server_with_a_quota_removes_the_oldest_jobs_files_after_each_job(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from fastapi.testclient import TestClient
    from app.main import create_app

    with TestClient(create_app(tmp_path, quota_bytes=1)) as client:
        assert client.put("/api/motions/short/xml", content=SHORT).status_code == 201
        ids = []
        for _ in range(3):
            job = client.post("/api/jobs", json={"kind": "regular", "motion": "short"}).json()["id"]
            assert wait_job(client, job)["state"] == "done"
            ids.append(job)
        # the retention runs once a job has ended: wait until the one before the last has lost its files
        from tests.test_api_support import wait_for

        wait_for(lambda: client.get(f"/api/jobs/{ids[1]}").json()["files"] == [KEPT])
        for job in ids[:2]:
            assert client.get(f"/api/jobs/{job}").json()["files"] == [KEPT]
            assert client.get(f"/api/jobs/{job}/trace").status_code == 404
            assert client.get(f"/api/jobs/{job}/files/motion.xml").status_code == 200
        last = client.get(f"/api/jobs/{ids[2]}").json()
        assert "trace.csv" in last["files"] and client.get(f"/api/jobs/{ids[2]}/trace").status_code == 200
        listed = {j["id"]: j["files"] for j in client.get("/api/jobs").json()}
        assert listed[ids[0]] == [KEPT] and "trace.csv" in listed[ids[2]]
