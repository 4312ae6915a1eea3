"""`counterbalance serve --no-view` as a user runs it: a real uvicorn process on a free port."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import httpx
import pytest

from app.probe import children
from tests.test_api_support import LONG, ROOT, SHORT, SUMMARY_KEYS, free_port, wait_job, wait_running


class Server:
    """One `python -m app serve --no-view` process and an HTTP client for it."""

    def __init__(self, workspace) -> None:
        self.port = free_port()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "app", "serve", "--no-view", "--api-port", str(self.port),
             "--workspace", str(workspace)],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.line = self.proc.stdout.readline().strip()
        assert self.line, self.proc.stderr.read()
        self.url = f"http://127.0.0.1:{self.port}"
        self.http = httpx.Client(base_url=self.url, timeout=10)

    def stop(self) -> bool:
        """SIGTERM; True if the server shut down cleanly: status 0, nothing on stderr (no leaked
        semaphores either) and its worker process gone."""
        worker = self.http.get("/api/health").json()["worker"]["pid"]
        self.http.close()
        self.proc.send_signal(signal.SIGTERM)
        code = self.proc.wait(20)
        self.proc.stdout.close()
        self.stderr = self.proc.stderr.read()
        self.proc.stderr.close()
        return code == 0 and (worker is None or _gone(worker)) and not self.stderr


def _gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as fh:
            return any(line.split()[1] in ("Z", "X") for line in fh if line.startswith("State:"))
    except FileNotFoundError:
        return True


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    return tmp_path_factory.mktemp("served")


@pytest.fixture(scope="module")
def server(workspace):
    s = Server(workspace)
    yield s
    if s.proc.poll() is None:
        s.stop()


def test_serve_prints_its_url_and_binds_loopback(server):
    assert server.line == f"counterbalance API: http://127.0.0.1:{server.port} (docs at /docs)"
    assert server.http.get("/api/health").json()["status"] == "ok"
    assert server.http.get("/docs").status_code == 200


def test_a_job_runs_through_the_real_server(server):
    assert server.http.put("/api/motions/short/xml", content=SHORT).status_code == 201
    r = server.http.post("/api/jobs", json={"kind": "regular", "motion": "short"})
    assert r.status_code == 202
    job = wait_job(server.http, r.json()["id"])
    assert job["state"] == "done" and list(job["summary"]) == SUMMARY_KEYS
    assert job["summary"]["fell"] is False and job["summary"]["fzmp_episodes"] == 0
    with server.http.stream("GET", f"/api/jobs/{job['id']}/events") as stream:
        assert [line for line in stream.iter_lines() if line][0] == "event: end"


def test_killing_the_worker_fails_the_job_and_the_server_keeps_serving(server):
    assert server.http.put("/api/motions/long/xml", content=LONG).status_code == 201
    job_id = server.http.post("/api/jobs", json={"kind": "regular", "motion": "long"}).json()["id"]
    wait_running(server.http, job_id)
    os.kill(server.http.get("/api/health").json()["worker"]["pid"], signal.SIGKILL)
    job = wait_job(server.http, job_id, timeout=10)
    assert job["state"] == "failed" and "killed by SIGKILL" in job["error"]
    assert server.http.get("/api/health").status_code == 200


def test_a_second_server_on_the_same_workspace_is_refused(server, workspace):
    out = subprocess.run([sys.executable, "-m", "app", "serve", "--no-view", "--api-port",
                          str(free_port()), "--workspace", str(workspace)],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "is in use by another server (pid" in lines[0]
    assert server.http.get("/api/health").status_code == 200


def test_an_edit_and_a_result_survive_a_restart(server, workspace):
    # its own motion and done job: pytest-xdist may have run the tests above on another worker
    for name, xml in (("short", SHORT), ("long", LONG)):
        assert server.http.put(f"/api/motions/{name}/xml", content=xml).status_code in (200, 201)
    done = wait_job(server.http, server.http.post("/api/jobs", json={"kind": "regular", "motion": "short"}).json()["id"])
    assert done["state"] == "done", done
    etag = server.http.get("/api/motions/short").headers["etag"]
    r = server.http.patch("/api/motions/short/sequences/HOLD/joints/back_1/points/0",
                          json={"value": 0.02}, headers={"If-Match": etag})
    assert r.status_code == 200
    # a job running, with a client watching its event stream, while the server is stopped
    running = server.http.post("/api/jobs", json={"kind": "regular", "motion": "long"}).json()["id"]
    wait_running(server.http, running)
    seen: list[str] = []

    def watch() -> None:
        with httpx.stream("GET", f"{server.url}/api/jobs/{running}/events", timeout=30) as stream:
            try:
                seen.extend(line for line in stream.iter_lines() if line)
            except httpx.HTTPError:
                seen.append("closed")
    watcher = threading.Thread(target=watch)
    watcher.start()
    time.sleep(0.3)
    start = time.monotonic()
    assert server.stop(), server.stderr
    assert time.monotonic() - start < 10
    watcher.join(10)
    assert not watcher.is_alive() and seen[0] == "event: progress" and seen[-2] == "event: close"
    again = Server(workspace)
    try:
        assert again.http.get("/api/motions/short").json()["sequences"][0]["values"]["back_1"][0] == 0.02
        job = again.http.get(f"/api/jobs/{done['id']}").json()
        assert job["state"] == "done" and job["summary"] == done["summary"]
        assert again.http.get(f"/api/jobs/{done['id']}/files/trace.csv").status_code == 200
        stopped = again.http.get(f"/api/jobs/{running}").json()
        assert stopped["state"] == "failed" and stopped["error"].startswith("interrupted")
    finally:
        assert again.stop(), again.stderr


def test_serve_refuses_a_bad_view_port():
    out = subprocess.run([sys.executable, "-m", "app", "serve", "--view-port", "99999"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "port" in lines[0]


def _wait_gone(pid: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if _gone(pid):
            return True
        time.sleep(0.05)
    return False


@pytest.mark.slow
def test_the_worker_of_a_killed_server_stops_and_leaves_no_output(tmp_path):
    s = Server(tmp_path)
    try:
        job = s.http.post("/api/jobs", json={"kind": "pipeline", "motion": "walk"}).json()["id"]
        wait_running(s.http, job)
        worker = s.http.get("/api/health").json()["worker"]["pid"]
        time.sleep(0.5)  # the regular run is under way
        s.proc.kill()  # kill -9 of the server mid-job
        s.proc.wait(10)
        # the worker notices its parent is gone and ends at once, mid-job (it used to finish
        # the job, write its files after the server had given up, and never exit)
        assert _wait_gone(worker, 3.0)
        folder = tmp_path / "jobs" / str(job)
        outputs = {p.name for p in folder.iterdir()} - {"motion.xml", ".run"}
        assert outputs == set(), outputs
    finally:
        s.http.close()
        for stream in (s.proc.stdout, s.proc.stderr):
            stream.close()
    again = Server(tmp_path)
    try:
        record = again.http.get(f"/api/jobs/{job}").json()
        assert record["state"] == "failed" and record["error"].startswith("interrupted")
        assert record["files"] == ["motion.xml"]
        assert sorted(p.name for p in (tmp_path / "jobs" / str(job)).iterdir()) == ["motion.xml"]
    finally:
        assert again.stop(), again.stderr


@pytest.mark.slow
def test_a_job_submitted_as_the_idle_worker_dies_still_runs(tmp_path):
    server = Server(tmp_path)
    try:
        _submit_as_the_worker_dies(server)
    finally:
        assert server.stop(), server.stderr


def _submit_as_the_worker_dies(server) -> None:
    assert server.http.put("/api/motions/short/xml", content=SHORT).status_code == 201
    for _ in range(3):
        deadline = time.monotonic() + 30
        while not (health := server.http.get("/api/health").json())["worker"]["alive"]:
            assert time.monotonic() < deadline, health
            server.http.post("/api/jobs", json={"kind": "regular", "motion": "short"})
            time.sleep(0.2)
        os.kill(health["worker"]["pid"], signal.SIGKILL)
        r = server.http.post("/api/jobs", json={"kind": "regular", "motion": "short"})
        job = wait_job(server.http, r.json()["id"], timeout=60)
        assert job["state"] == "done", job


def test_a_client_that_leaves_mid_upload_costs_one_log_line(tmp_path):
    import socket

    s = Server(tmp_path)
    try:
        with socket.create_connection(("127.0.0.1", s.port)) as sock:
            sock.sendall(b"PUT /api/motions/gone/xml HTTP/1.1\r\nHost: x\r\nContent-Length: 5000\r\n"
                         b"Content-Type: application/xml\r\n\r\n<GLOBAL_DEF>")
            time.sleep(0.3)
        time.sleep(0.5)
        assert s.http.get("/api/motions/gone").status_code == 404
    finally:
        s.stop()  # False here: stderr holds the one line
    assert "Traceback" not in s.stderr and "ClientDisconnect" not in s.stderr
    lines = [line for line in s.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "the client disconnected before the body arrived" in lines[0], s.stderr


def _sweep_cells(s: Server) -> tuple[int, list[int]]:
    """Queue a sweep of 60 s holds; (its worker's pid, its cell processes) once they run.

    More cells than cores (one cell process each): the cell processes still run when the first
    row has come (``wait_running``), however close together the first cells end."""
    assert s.http.put("/api/motions/long/xml", content=LONG).status_code in (200, 201)
    slopes = [0.001 * k for k in range(min(len(os.sched_getaffinity(0)) + 2, 100))]
    job = s.http.post("/api/jobs", json={"kind": "sweep", "motion": "long", "sweep": {"slope": slopes}})
    assert job.status_code == 202, job.text
    wait_running(s.http, job.json()["id"])
    worker = s.http.get("/api/health").json()["worker"]["pid"]
    deadline = time.monotonic() + 60
    while not (cells := children(worker)):
        assert time.monotonic() < deadline, "no cell process started"
        time.sleep(0.05)
    return worker, cells


@pytest.mark.slow
def test_a_sweeps_cells_end_with_a_killed_worker_and_with_a_stopped_server(tmp_path):
    s = Server(tmp_path)
    try:
        worker, cells = _sweep_cells(s)
        os.kill(worker, signal.SIGKILL)  # the job's worker dies: its cells see it and end
        assert all(_wait_gone(pid, 10.0) for pid in cells)
        worker, cells = _sweep_cells(s)  # the server goes on, with a fresh worker
    finally:
        # SIGTERM mid-sweep: an orderly stop, nothing in the log, no cell left behind
        assert s.stop(), s.stderr
    assert all(_wait_gone(pid, 10.0) for pid in cells)
