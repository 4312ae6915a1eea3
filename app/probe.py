"""What the API probes measure a running server with: ``GET /api/health``'s worst answer time
while a case runs, a process's peak memory and children (from /proc), timed calls and waits."""

from __future__ import annotations

import os
import threading
import time

import httpx


class Health:
    """Polls ``GET /api/health`` every 20 ms on its own thread; ``worst()`` [ms] since ``reset()``."""

    def __init__(self, url: str) -> None:
        self._http = httpx.Client(base_url=url, timeout=30)
        self._worst = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            t0 = time.perf_counter()
            try:
                self._http.get("/api/health")
            except httpx.HTTPError:
                pass
            self._worst = max(self._worst, (time.perf_counter() - t0) * 1000.0)
            self._stop.wait(0.02)

    def reset(self) -> None:
        self._worst = 0.0

    def worst(self) -> float:
        return round(self._worst, 1)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self._http.close()


def rss_peak_mb(pid: int | None) -> float | None:
    """The process's peak resident memory [MB] (VmHWM), None if it cannot be read."""
    if pid is None:
        return None
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def timed(fn):
    t0 = time.perf_counter()
    r = fn()
    return r, round((time.perf_counter() - t0) * 1000.0, 1)


def wait_for(predicate, timeout: float, every: float = 0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    raise SystemExit(f"timed out waiting for {predicate}")


def job_end(http: httpx.Client, job: int, timeout: float = 600) -> dict:
    return wait_for(lambda: (j := http.get(f"/api/jobs/{job}").json())["state"] in ("done", "failed", "cancelled") and j,
                 timeout, 0.1)


def children(pid: int) -> list[int]:
    """The processes ``pid`` started (from /proc; the tests use it too): its children, and in
    place of its workers' zygote (``app.jobs.zygote``) the workers the zygote forked for it."""
    out = []
    for child in _kids(pid):
        try:
            with open(f"/proc/{child}/cmdline", "rb") as fh:
                zygote = b"app.jobs.zygote" in fh.read()
        except OSError:
            continue
        out.extend(_kids(child) if zygote else [child])
    return out


def _kids(pid: int) -> list[int]:
    """The processes whose parent is ``pid``."""
    out = []
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{entry}/stat") as fh:
                if int(fh.read().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(entry))
        except OSError:
            pass
    return out


def gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True
