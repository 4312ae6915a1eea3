"""Latency of ``GET /api/jobs/{id}`` while a job runs, against a real ``counterbalance serve``.

    python -m app.latency [--requests 200] [--motion walk] [--url http://127.0.0.1:8000]

Without ``--url`` it starts ``counterbalance serve --no-view`` on a free loopback port with a
temporary workspace and stops it afterwards. It queues a regular job of the motion, waits until
the job runs, then sends the requests one after another (each timed from send to full response)
while the job is still running; requests after the job ended are not counted. It prints p50, p90,
p99 and max in milliseconds. Only loopback addresses are accepted.
"""

from __future__ import annotations

import argparse
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.parse
from pathlib import Path

import httpx

from app.jsonsafe import dumps

ROOT = Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _percentile(sorted_ms: list[float], q: float) -> float:
    index = min(len(sorted_ms) - 1, max(0, round(q / 100 * (len(sorted_ms) - 1))))
    return sorted_ms[index]


def measure(url: str, *, requests: int, motion: str) -> dict:
    """Run one job of ``motion`` on the server at ``url`` and time GETs of it while it runs."""
    with httpx.Client(base_url=url, timeout=10) as http:
        job = http.post("/api/jobs", json={"kind": "regular", "motion": motion}).json()
        job_id = job["id"]
        deadline = time.monotonic() + 60
        while http.get(f"/api/jobs/{job_id}").json()["state"] == "queued":
            if time.monotonic() > deadline:
                raise SystemExit("the job did not start within 60 s")
            time.sleep(0.01)
        times_ms: list[float] = []
        for _ in range(requests):
            start = time.perf_counter()
            r = http.get(f"/api/jobs/{job_id}")
            elapsed = (time.perf_counter() - start) * 1000.0
            if r.json()["state"] != "running":
                break
            times_ms.append(elapsed)
        final = http.get(f"/api/jobs/{job_id}").json()
        while final["state"] == "running":
            time.sleep(0.05)
            final = http.get(f"/api/jobs/{job_id}").json()
    times_ms.sort()
    if not times_ms:
        raise SystemExit("the job ended before any request was timed")
    return {"requests": len(times_ms), "p50_ms": round(_percentile(times_ms, 50), 2),
            "p90_ms": round(_percentile(times_ms, 90), 2),
            "p99_ms": round(_percentile(times_ms, 99), 2), "max_ms": round(times_ms[-1], 2),
            "mean_ms": round(statistics.fmean(times_ms), 2), "job_state": final["state"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m app.latency", description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=200)
    parser.add_argument("--motion", default="walk")
    parser.add_argument("--url", help="an already running server (loopback only)")
    args = parser.parse_args(argv)
    if args.url:
        host = urllib.parse.urlsplit(args.url).hostname or ""
        if host not in ("127.0.0.1", "localhost", "::1") and not host.startswith("127."):
            parser.error("only loopback servers are measured")
        print(dumps(measure(args.url, requests=args.requests, motion=args.motion)))
        return 0
    port = _free_port()
    with tempfile.TemporaryDirectory() as workspace:
        proc = subprocess.Popen([sys.executable, "-m", "app", "serve", "--no-view", "--api-port",
                                 str(port), "--workspace", workspace], cwd=ROOT,
                                stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None  # a pipe (Popen above)
        try:
            if not proc.stdout.readline():
                return 1
            url = f"http://127.0.0.1:{port}"
            with httpx.Client(base_url=url, timeout=10) as http:  # let the worker warm up
                deadline = time.monotonic() + 30
                while not http.get("/api/health").json()["worker"]["alive"]:
                    if time.monotonic() > deadline:
                        break
                    time.sleep(0.05)
            print(dumps(measure(url, requests=args.requests, motion=args.motion)))
        finally:
            proc.terminate()
            proc.wait(20)
            proc.stdout.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
