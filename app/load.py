"""The API and the live frames under load, against a real ``counterbalance serve`` (API and view).

    python -m app.load [--pollers 50] [--hz 10] [--seconds 30] [--sse 2] [--routes job]
                       [--job pipeline|experiment] [--url URL]

Without ``--url`` it starts ``counterbalance serve`` (the API and the browser view in one process,
as a user runs it) on free loopback ports with a temporary workspace, and keeps a job running all
along (``--job``: pipeline jobs of a long walk, or exp1 experiments, queued back to back).
Meanwhile ``--pollers`` clients each send ``--hz`` requests a second, ``--sse`` clients follow the
running job's progress events (``/events``) and one client receives its live frames (``/frames``).
What the pollers ask (``--routes``, a comma list each poller goes through in turn, poller k
starting at the k-th): ``job`` (``GET /api/jobs/{id}`` of the running job), ``session``
(``GET /api/session``), ``jobs`` (``GET /api/jobs``, the default 100 jobs) -- a view polls
``session,jobs``. It prints one JSON line: the pollers' p50, p99 and max latency [ms] (and p99
per route), errors, the requests a second offered (pollers x hz) and served, and the frames per
second the frames client received while a run streams (frames a second within each run of a
job; the pauses between the runs of a pipeline job, where nothing is simulated, are left out)
and its longest gap within a run [ms], and the frames a second over the whole job
(``frames_per_s_job``, the pauses included). Only loopback addresses are accepted; every loop is
bounded by ``--seconds``.
"""

from __future__ import annotations

import argparse
import asyncio
import re
import subprocess
import sys
import tempfile
import time
import urllib.parse
from pathlib import Path

import httpx

from app.jsonsafe import dumps
from app.latency import _free_port, _percentile

ROOT = Path(__file__).resolve().parents[1]
_RUN = re.compile(r'"run": (\d+)')
LONG_WALK = "load_walk"
"""A motion the command stores: walk.xml with its steady steps twice as often (about 25 s)."""


def _long_walk_xml() -> bytes:
    from dataclasses import replace

    from sim.motion import PlayItem, motion_to_bytes, read_motion

    walk = read_motion(ROOT / "motions" / "walk.xml")
    order = walk.play_order()
    steady = [p for p in order if p.seq not in ("FIRST_STEP", "LAST_STEP")]
    play = ([PlayItem("FIRST_STEP")] + [PlayItem(p.seq, p.repeat * 2) for p in steady]
            + [PlayItem("LAST_STEP")])
    return motion_to_bytes(replace(walk, play=tuple(play)))


JOBS = {"pipeline": {"kind": "pipeline", "motion": LONG_WALK,
                     "settings": {"joints": ["left_elbow", "right_elbow"], "iterations": 10}},
        "experiment": {"kind": "experiment", "preset": "exp1"}}
"""What ``--job`` keeps running: pipeline jobs of the long walk correcting the elbows (which
cannot help, so every iteration runs: one job streams for tens of seconds), or exp1."""
ROUTES = ("job", "session", "jobs")


HISTORY = 100
"""Ended jobs the command's own workspace starts with (``--history``): a lab's history, so that
``GET /api/jobs`` answers its default 100 jobs (about 90 kB) as it does after a day's work."""


def seed_history(workspace: str | Path, jobs: int = HISTORY) -> None:
    """Record ``jobs`` ended pipeline jobs of walk.xml in ``workspace``'s run history (the rows a
    server lists; their files are not made), before a server opens it."""
    from app.store.history import History
    from sim.runner import Summary
    from sim.spec import RunSpec

    request = RunSpec(motion="walk").to_dict()
    summary = Summary(fzmp_episodes=17, fzmp_steps=17, fzmp_time_s=0.0125, min_margin_m=0.0125, fell=False,
                      distance_m=0.0125, duration_s=0.0125, steps=17, steps_taken=17).to_dict()
    files = ["motion.xml", "trace.csv", "result.json", "summary.json", "corrected.xml", "corrections.csv",
             "regular.csv", "actual.csv", "adjustments.csv"]
    history = History(Path(workspace) / "history.sqlite3")
    try:
        for _ in range(jobs):
            job = history.insert(kind="pipeline", motion="walk", preset=None, request=request)
            now = time.time()
            history.update(job, state="done", summary=summary, files=files, started=now, finished=now,
                           progress={"fraction": 1.0, "iteration": 5, "fzmp_count": 17})
    finally:
        history.close()


async def _keep_running(http: httpx.AsyncClient, state: dict, stop: float, job: str = "pipeline") -> None:
    """Keep a job of ``JOBS[job]`` running, one more always queued."""
    body = JOBS[job]
    while time.monotonic() < stop:
        health = (await http.get("/api/health")).json()
        state["running"] = health.get("running")
        if health.get("waiting", 0) < 1:
            r = await http.post("/api/jobs", json=body)
            if r.status_code != 202:
                raise SystemExit(f"cannot queue the load's job: {r.status_code} {r.text[:200]}")
        await asyncio.sleep(0.2)


class _Connection:
    """One keep-alive HTTP/1.1 connection for GETs, on asyncio streams.

    The pollers use this rather than httpx: on this 2-core machine httpx's own cost at 500
    requests a second took most of a core (measured: the load process at 80-93% CPU), which is
    the core the server needs while the worker holds the other; a request here costs a few tens
    of microseconds of the client's time, so the figures are the server's."""

    def __init__(self, host: str, port: int) -> None:
        self.host, self.port = host, port
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def get(self, path: str) -> tuple[int, bytes]:
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        assert self.reader is not None  # opened with the writer
        self.writer.write(f"GET {path} HTTP/1.1\r\nHost: {self.host}\r\n\r\n".encode())
        head = await self.reader.readuntil(b"\r\n\r\n")
        status = int(head.split(b" ", 2)[1])
        length = 0
        for line in head.split(b"\r\n"):
            if line[:15].lower() == b"content-length:":
                length = int(line[15:])
        return status, await self.reader.readexactly(length)

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def _path(route: str, job: int) -> str:
    return {"job": f"/api/jobs/{job}", "session": "/api/session", "jobs": "/api/jobs"}[route]


async def _poller(url: str, state: dict, stop: float, period: float, phase: float,
                  out: dict[str, list[float]], errors: list[str], routes: tuple[str, ...] = ("job",),
                  first: int = 0) -> None:
    """One client: a GET every ``period`` seconds, the first after ``phase`` seconds, going
    through ``routes`` in turn from ``routes[first]``; each latency [ms] into ``out[route]``."""
    parts = urllib.parse.urlsplit(url)
    conn = _Connection(parts.hostname or "127.0.0.1", parts.port or 80)
    next_t = time.monotonic() + phase
    turn = first
    await asyncio.sleep(phase)
    try:
        while time.monotonic() < stop:
            job = state.get("running")
            if job is not None:
                route = routes[turn % len(routes)]
                turn += 1
                t0 = time.perf_counter()
                try:
                    status, _ = await conn.get(_path(route, job))
                    if status != 200:
                        errors.append(str(status))
                except (OSError, asyncio.IncompleteReadError, ValueError) as exc:
                    errors.append(type(exc).__name__)
                    await conn.close()
                    conn = _Connection(conn.host, conn.port)
                else:
                    out.setdefault(route, []).append((time.perf_counter() - t0) * 1000.0)
            next_t += period
            await asyncio.sleep(max(0.0, next_t - time.monotonic()))
    finally:
        await conn.close()


async def _stream(http: httpx.AsyncClient, state: dict, stop: float, what: str,
                  stamps: list[list[tuple[float, str]]] | None, errors: list[str]) -> None:
    """Follow the running job's ``what`` stream (events or frames), job after job; ``stamps``
    gets, per job followed, the (arrival time, run) of each frame."""
    while time.monotonic() < stop:
        job = state.get("running")
        if job is None:
            await asyncio.sleep(0.05)
            continue
        try:
            async with http.stream("GET", f"/api/jobs/{job}/{what}",
                                   timeout=httpx.Timeout(5.0, read=max(1.0, stop - time.monotonic()))) as r:
                mine: list[tuple[float, str]] = []  # (arrival time, run) of each frame
                if stamps is not None:
                    stamps.append(mine)
                frame_next = False
                async for line in r.aiter_lines():
                    if line.startswith("event: frame"):
                        frame_next = True
                        continue
                    if frame_next and line.startswith("data: "):
                        frame_next = False
                        found = _RUN.search(line)
                        mine.append((time.monotonic(), found.group(1) if found else ""))
                    if line.startswith("event: end") or time.monotonic() >= stop:
                        break
        except httpx.ReadTimeout:
            break
        except httpx.HTTPError as exc:
            errors.append(f"{what}: {type(exc).__name__}")
            await asyncio.sleep(0.1)


async def measure(url: str, *, pollers: int, hz: float, seconds: float, sse: int,
                  in_step: bool = False, routes: tuple[str, ...] = ("job",), job: str = "pipeline") -> dict:
    """Load the server at ``url`` for ``seconds`` and return the figures."""
    limits = httpx.Limits(max_connections=pollers + sse + 8, max_keepalive_connections=pollers + sse + 8)
    async with httpx.AsyncClient(base_url=url, timeout=10, limits=limits) as http:
        r = await http.put(f"/api/motions/{LONG_WALK}/xml", content=_long_walk_xml())
        if r.status_code not in (200, 201):
            raise SystemExit(f"cannot store the long walk: {r.status_code} {r.text[:200]}")
        listing = len((await http.get("/api/jobs")).content)
        state: dict = {"running": None}
        warm_stop = time.monotonic() + 60
        feeder = asyncio.create_task(_keep_running(http, state, warm_stop + seconds + 5, job))
        while state["running"] is None and time.monotonic() < warm_stop:
            await asyncio.sleep(0.05)
        if state["running"] is None:
            raise SystemExit("no job started within 60 s")
        stop = time.monotonic() + seconds
        by_route: dict[str, list[float]] = {}
        errors: list[str] = []
        stamps: list[list[tuple[float, str]]] = []
        # independent clients: their phases spread evenly over the period (all in step, 50 of
        # them arrive as one burst 10 times a second, and the last waits for the other 49)
        tasks = [asyncio.create_task(_poller(url, state, stop, 1.0 / hz, 0.0 if in_step else k / (pollers * hz),
                                             by_route, errors, routes, k))
                 for k in range(pollers)]
        tasks += [asyncio.create_task(_stream(http, state, stop, "events", None, errors)) for _ in range(sse)]
        tasks.append(asyncio.create_task(_stream(http, state, stop, "frames", stamps, errors)))
        await asyncio.gather(*tasks)
        feeder.cancel()
        for left in (await http.get("/api/jobs", params={"limit": 20})).json():
            if left["state"] in ("queued", "running"):
                await http.post(f"/api/jobs/{left['id']}/cancel")
    latencies = sorted(v for values in by_route.values() for v in values)
    # per run of a job: between two runs of a pipeline (the loop computing the next motion) and
    # between jobs nothing is simulated, so nothing streams; per job: those pauses included
    runs: dict[tuple[int, str], list[float]] = {}
    for k, followed in enumerate(stamps):
        for t, run in followed:
            runs.setdefault((k, run), []).append(t)
    gaps = [b - a for ts in runs.values() for a, b in zip(ts, ts[1:])]
    span = sum(ts[-1] - ts[0] for ts in runs.values() if len(ts) > 1)
    received = sum(len(ts) - 1 for ts in runs.values() if len(ts) > 1)
    job_span = sum(f[-1][0] - f[0][0] for f in stamps if len(f) > 1)
    job_received = sum(len(f) - 1 for f in stamps if len(f) > 1)
    if not latencies:
        raise SystemExit("no request was timed")
    offered = pollers * hz
    return {"pollers": pollers, "hz": hz, "seconds": seconds, "in_step": in_step, "routes": ",".join(routes),
            "job": job, "jobs_list_bytes": listing, "requests": len(latencies), "errors": len(errors),
            "offered_per_s": round(offered, 1), "served_per_s": round(len(latencies) / seconds, 1),
            "served_share": round(len(latencies) / (offered * seconds), 3),
            "p50_ms": round(_percentile(latencies, 50), 1),
            "p99_ms": round(_percentile(latencies, 99), 1), "max_ms": round(latencies[-1], 1),
            "p99_ms_by_route": {r: round(_percentile(sorted(v), 99), 1) for r, v in by_route.items()},
            "frames_per_s": round(received / span, 1) if span > 0 else 0.0,
            "frame_gap_max_ms": round(max(gaps) * 1000.0, 1) if gaps else None,
            "frames_per_s_job": round(job_received / job_span, 1) if job_span > 0 else 0.0}


def serve(view: bool = True, history: int = 0):
    """Start ``counterbalance serve`` on free loopback ports, on a temporary workspace holding
    ``history`` ended jobs (``seed_history``); returns (process, url, workspace)."""
    api, view_port = _free_port(), _free_port()
    workspace = tempfile.TemporaryDirectory()
    if history:
        seed_history(workspace.name, history)
    cmd = [sys.executable, "-m", "app", "serve", "--api-port", str(api), "--view-port", str(view_port),
           "--workspace", workspace.name] + ([] if view else ["--no-view"])
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    url = f"http://127.0.0.1:{api}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(url + "/api/health", timeout=1).json()["worker"]["alive"]:
                break
        except (httpx.HTTPError, KeyError, ValueError):
            pass
        if proc.poll() is not None:
            raise SystemExit("counterbalance serve exited at start")
        time.sleep(0.1)
    return proc, url, workspace


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m app.load", description=__doc__.splitlines()[0])
    parser.add_argument("--pollers", type=int, default=50)
    parser.add_argument("--hz", type=float, default=10.0)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--sse", type=int, default=2, help="clients on the progress events")
    parser.add_argument("--no-view", action="store_true", help="serve the API alone")
    parser.add_argument("--in-step", action="store_true",
                        help="all pollers in the same phase (a burst of --pollers requests each period)")
    parser.add_argument("--routes", default="job",
                        help=f"what each poller asks, in turn (comma list of {', '.join(ROUTES)}; a view: "
                             "session,jobs)")
    parser.add_argument("--job", choices=tuple(JOBS), default="pipeline",
                        help="the job kept running: the long walk's pipeline, or exp1")
    parser.add_argument("--history", type=int, default=HISTORY,
                        help=f"ended jobs the command's own server starts with (default {HISTORY})")
    parser.add_argument("--url", help="an already running server (loopback only)")
    args = parser.parse_args(argv)
    if not (1 <= args.pollers <= 500 and 0 < args.hz <= 100 and 0 < args.seconds <= 600 and 0 <= args.sse <= 50):
        parser.error("pollers 1..500, hz (0, 100], seconds (0, 600], sse 0..50")
    routes = tuple(r.strip() for r in args.routes.split(",") if r.strip())
    if not routes or any(r not in ROUTES for r in routes):
        parser.error(f"--routes: a comma list of {', '.join(ROUTES)}, got {args.routes!r}")
    kw = dict(pollers=args.pollers, hz=args.hz, seconds=args.seconds, sse=args.sse, in_step=args.in_step,
              routes=routes, job=args.job)
    if args.url:
        host = urllib.parse.urlsplit(args.url).hostname or ""
        if host not in ("127.0.0.1", "localhost", "::1") and not host.startswith("127."):
            parser.error("only loopback servers are measured")
        print(dumps(asyncio.run(measure(args.url, **kw))))
        return 0
    if not 0 <= args.history <= 10_000:
        parser.error("history 0..10000")
    proc, url, workspace = serve(view=not args.no_view, history=args.history)
    try:
        print(dumps(asyncio.run(measure(url, **kw))))
    finally:
        proc.terminate()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
        proc.stdout.close()
        workspace.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
