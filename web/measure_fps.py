"""Measure the frames per second a connected browser receives while the view replays a finished
run, or while it streams a running job's frames.

    python -m web.measure_fps [--mode replay|stream] [--seconds 5] [--motion walk] [--tabs 1]

Starts ``counterbalance serve`` on free ports with a fresh workspace and opens the view in
headless Chromium (see ../shared/browser-testing.md). Needs the bench extra
(``pip install -e '.[bench]'``); without it, it names the missing package and exits with 2.

* ``replay``: runs a regular job of the motion through the API, ticks Play and counts, for
  ``--seconds``, the websocket messages the page receives and the distinct robot poses it shows
  (the replay's "Replay time [s]" box changes once per frame sent).
* ``stream``: after a regular run of the motion (each page draws the overlays once), starts a
  5-iteration pipeline job of it with live corrections (default walk for this mode: long enough
  to measure) and counts, from its first frames and while it runs, the websocket
  messages and the distinct live frames the page shows (the live line "live: job ..., t = ...
  s" changes once per frame).

``--tabs N`` opens the view in N pages of the one Chromium (N tabs watching the same session: the
first holds control, the others watch) and reports what each receives and shows.
"""

from __future__ import annotations

import argparse
import contextlib
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx

from app.extras import missing as missing_package  # the bench extra's packages, checked first

ROOT = Path(__file__).resolve().parents[1]
ARGS = ["--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--no-first-run",
        # every tab counts, not only the one in front: no throttling of pages in the background
        "--disable-renderer-backgrounding", "--disable-background-timer-throttling",
        "--disable-backgrounding-occluded-windows"]


BENCH_INSTALL = "pip install -e '.[bench]'"
STREAM_SETTINGS = {"iterations": 5, "live": True}
"""The streaming job's settings: live corrections run the compensation runs step by step, so the
job streams for its whole length (open-loop runs on mujoco.rollout end within a second or two)."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def scene_frames(payload: bytes | str) -> int:
    """1 if a viser websocket message moves the robot, else 0.

    Viser sends windows of messages (at most 60 a second) and, within a window, keeps only the
    newest update of each property; so a window that moves the robot's bodies delivers one new
    pose, however many frames the server made meanwhile. Layout: [8 B inner size][8 B
    compressed size][zstd msgpack][binary buffers]."""
    import msgspec
    import zstandard

    data = payload if isinstance(payload, bytes) else payload.encode()
    if len(data) < 16:
        return 0
    n = int.from_bytes(data[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(data[16:16 + n],
                                                     max_output_size=int.from_bytes(data[:8], "little"))
    if b"/bodies/" not in inner:
        return 0
    messages = msgspec.msgpack.decode(inner).get("messages", ())
    return int(any(m.get("type") == "SceneNodeUpdateMessage"
                   and str(m.get("name", "")).startswith("/bodies/") for m in messages))


class Listener:
    """A second client beside the browser: a Python websocket client that only receives, so
    its count is what the server delivers, not what software WebGL manages to render."""

    def __init__(self, url: str) -> None:
        import threading

        self.url = url
        self.counts: list[int] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        import asyncio

        import viser
        import websockets
        from websockets.typing import Subprotocol

        async def go() -> None:
            async with websockets.connect(self.url, subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
                                          max_size=None) as conn:
                while not self._stop.is_set():
                    try:
                        msg = await asyncio.wait_for(conn.recv(), 0.2)
                    except TimeoutError:
                        continue
                    self.counts.append(scene_frames(msg))

        asyncio.run(go())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)


def _seq(http, job_id: int) -> int:
    r = http.get(f"/api/jobs/{job_id}/frame")
    return int(r.json()["seq"]) if r.status_code == 200 else 0


def _stream_without_browser(http, ws_url: str, args) -> str:
    listener = Listener(ws_url)
    time.sleep(1.0)
    job = http.post("/api/jobs", json={"kind": "pipeline", "motion": args.motion,
                                       "settings": STREAM_SETTINGS}).json()
    while http.get(f"/api/jobs/{job['id']}/frame").status_code != 200:
        time.sleep(0.05)
    start, l0, seq0 = time.monotonic(), len(listener.counts), _seq(http, job["id"])
    time.sleep(args.seconds)
    elapsed = time.monotonic() - start
    made = (_seq(http, job["id"]) - seq0) / elapsed
    got = sum(listener.counts[l0:]) / elapsed
    listener.close()
    state = http.get(f"/api/jobs/{job['id']}").json()["state"]
    return (f"stream (no browser): the worker streamed {made:.1f} frames/s; a receive-only websocket "
            f"client got {got:.1f} robot poses/s (over {elapsed:.1f} s, motion {args.motion}; job "
            f"{state} at the end)")


_TICK_PLAY_JS = """() => {
  const all = [...document.querySelectorAll('p, label, span, div')];
  const t = all.find(e => e.textContent.trim() === 'Play' && e.offsetParent);
  for (let e = t; e; e = e.parentElement) {
    const b = e.querySelector('input[type=checkbox]'); if (b) { b.click(); return; } }
}"""

_COUNT_JS = """mode => { window.__poses = 0;
  if (window.__skip) return; let last = null;
  const read = mode === 'replay'
    ? (() => { const label = [...document.querySelectorAll('label')]
                 .find(l => l.textContent.trim() === 'Replay time [s]');  // the slider's number box
               const box = document.getElementById(label.htmlFor).parentElement
                 .querySelector("input:not([type='hidden'])");
               return () => box.value; })()
    : () => { const p = [...document.querySelectorAll('p')]
                .find(e => e.textContent.startsWith('live: job'));
              return p ? p.textContent : null; };
  const tick = () => { const v = read();
                       if (v !== null && v !== last) { last = v; window.__poses++; }
                       requestAnimationFrame(tick); };
  requestAnimationFrame(tick); }"""


class BrowserTab:
    """One Chromium page on the view, and what it receives: the websocket messages, the robot
    poses they carry, and (``start``) how often its frame text changes (the frames it shows)."""

    def __init__(self, browser, url: str, size) -> None:
        self.page = browser.new_page(viewport={"width": size[0], "height": size[1]})
        self.frames: list[float] = []
        self.poses_in: list[int] = []
        self.page.on("websocket", lambda ws_: ws_.on("framereceived", self._received))
        self.page.goto(url)
        self.page.get_by_text("Apply via point").wait_for(timeout=30000)

    def _received(self, payload) -> None:
        self.frames.append(time.monotonic())
        self.poses_in.append(scene_frames(payload))

    def start(self, mode: str, count: bool = True) -> None:
        """Count from now on; ``count=False``: no page-side counter of the frames shown."""
        if not count:
            self.page.evaluate("window.__skip = true")
        self.page.evaluate(_COUNT_JS, mode)
        self._n0, self._p0 = len(self.frames), len(self.poses_in)

    def rates(self, elapsed: float) -> tuple[float, float, float]:
        """Since ``start``: websocket messages/s, robot poses/s in them, frame text changes/s."""
        return ((len(self.frames) - self._n0) / elapsed, sum(self.poses_in[self._p0:]) / elapsed,
                self.page.evaluate("window.__poses") / elapsed)


def _parse_args() -> argparse.Namespace:
    """The command line, checked (``parser.error``: status 2)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--mode", choices=("replay", "stream"), default="replay")
    parser.add_argument("--motion", default=None, help="default: walk")
    parser.add_argument("--no-pose-counter", action="store_true",
                        help="do not run the page-side counter of shown frames")
    parser.add_argument("--no-browser", action="store_true",
                        help="stream mode only: no Chromium, just the receive-only client (as when "
                             "the browser runs on another machine)")
    parser.add_argument("--size", type=int, nargs=2, default=(1280, 800), metavar=("W", "H"),
                        help="browser viewport [px] (software WebGL: smaller renders faster)")
    parser.add_argument("--tabs", type=int, default=1,
                        help="pages open on the view (the first holds control, the others watch)")
    args = parser.parse_args()
    if args.motion is None:
        args.motion = "walk"
    if args.no_browser and args.mode != "stream":
        parser.error("--no-browser needs --mode stream (a replay is started from the page)")
    if args.tabs < 1 or (args.no_browser and args.tabs != 1):
        parser.error(f"--tabs must be at least 1, and 1 with --no-browser; got {args.tabs}")
    return args


@contextlib.contextmanager
def _serve(api: int, view: int) -> Iterator[None]:
    """``counterbalance serve`` on a fresh workspace, its API on port ``api`` and its view on
    ``view``, from when both are up (it prints their URLs) to the end of the block."""
    with tempfile.TemporaryDirectory() as ws:
        proc = subprocess.Popen([sys.executable, "-m", "app", "serve", "--api-port", str(api),
                                 "--view-port", str(view), "--workspace", ws], cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        assert proc.stdout is not None  # a pipe (Popen above)
        try:
            seen = 0
            while seen < 2:
                line = proc.stdout.readline()
                if not line:
                    raise SystemExit("serve ended early")
                seen += line.startswith("counterbalance ")
            yield
        finally:
            proc.terminate()
            proc.wait(20)


def _start_job(http, tabs: list[BrowserTab], args) -> dict:
    """Start what is measured, from when the pages show it: ``replay``, a regular run ticked to
    Play in the first page; ``stream``, after a warm-up run, a pipeline job's first frames."""
    page = tabs[0].page  # the tab holding control
    if args.mode == "replay":
        job = http.post("/api/jobs", json={"kind": "regular", "motion": args.motion}).json()
        page.get_by_text(f"regular job {job['id']} ({args.motion})").wait_for(timeout=120000)
        page.wait_for_timeout(1000)
        page.evaluate(_TICK_PLAY_JS)
        page.wait_for_timeout(1000)
        return job
    # a short run first: each page draws the overlays once (software WebGL stalls a page for
    # seconds on their first frame)
    warm = http.post("/api/jobs", json={"kind": "regular", "motion": args.motion}).json()
    for tab in tabs:
        tab.page.get_by_text(f"regular job {warm['id']} ({args.motion})").wait_for(timeout=120000)
    page.wait_for_timeout(1000)
    job = http.post("/api/jobs", json={"kind": "pipeline", "motion": args.motion,
                                       "settings": STREAM_SETTINGS}).json()
    # from its first frames (the pages may show them later: software WebGL)
    while _seq(http, job["id"]) < 2:
        time.sleep(0.05)
    return job


@dataclass
class Counts:
    """What was measured over ``elapsed`` [s]."""

    elapsed: float
    made: float
    """Frames the worker streamed [1/s] (``stream``)."""
    ws_client: float
    """Robot poses the receive-only client got [1/s]."""
    tabs: list[tuple[float, float, float]]
    """Each page's ``BrowserTab.rates``."""
    sent: str
    """The view's own line on what it sends ("sending N frames/s")."""


def _count(http, tabs: list[BrowserTab], listener: Listener, job: dict, args) -> Counts:
    """Count for ``--seconds`` (a stream: while its job runs) what each page and the listener get."""
    page = tabs[0].page
    for tab in tabs:
        tab.start(args.mode, count=not args.no_pose_counter)
    start, l0 = time.monotonic(), len(listener.counts)
    seq0 = _seq(http, job["id"])
    while time.monotonic() - start < args.seconds and (
            args.mode == "replay" or http.get(f"/api/jobs/{job['id']}").json()["state"] == "running"):
        page.wait_for_timeout(100)  # a stream is counted while its job runs
    elapsed = time.monotonic() - start
    made = (_seq(http, job["id"]) - seq0) / elapsed
    ws_client = sum(listener.counts[l0:]) / elapsed
    listener.close()
    got = [tab.rates(elapsed) for tab in tabs]
    sent = page.evaluate("""() => [...document.querySelectorAll('p')]
        .map(e => e.textContent).find(t => t.startsWith('sending')) || '?'""")
    return Counts(elapsed, made, ws_client, got, sent)


def _in_browser(http, view: int, args) -> tuple[dict, Counts]:
    """Open ``--tabs`` pages on the view and a listener beside them, start the job and count."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        url = f"http://127.0.0.1:{view}/"
        tabs = [BrowserTab(browser, url, args.size) for _ in range(args.tabs)]
        listener = Listener(f"ws://127.0.0.1:{view}/")
        job = _start_job(http, tabs, args)
        counts = _count(http, tabs, listener, job, args)
        browser.close()
    return job, counts


def _report(http, job: dict, c: Counts, args) -> None:
    """Print what the server sent, what the listener got and what each page received and showed."""
    sent = c.sent
    if args.mode == "stream":
        state = http.get(f"/api/jobs/{job['id']}").json()["state"]
        sent += f" (the worker streamed {c.made:.1f} frames/s; job {state} at the end)"
    print(f"{args.mode}: server: {sent}; a receive-only websocket client got {c.ws_client:.1f} "
          f"robot poses/s (over {c.elapsed:.1f} s, motion {args.motion}, {args.tabs} tab(s) of "
          f"{args.size[0]}x{args.size[1]})")
    for k, (ws_rate, in_rate, poses) in enumerate(c.tabs):
        role = "holds control" if k == 0 else "watches"
        print(f"  tab {k + 1} ({role}): {ws_rate:.1f} websocket messages/s carrying {in_rate:.1f} "
              f"robot poses/s; its frame text changed {poses:.1f} times/s")


def main() -> int:
    args = _parse_args()
    # the bench extra: the receive-only client always, the browser unless --no-browser
    needed = ("msgspec", "zstandard", "websockets") + (() if args.no_browser else ("playwright",))
    missing = missing_package(needed)
    if missing:
        print(f"python -m web.measure_fps needs the package {missing!r}, which is not installed: "
              f"{BENCH_INSTALL}", file=sys.stderr)
        return 2
    api, view = _free_port(), _free_port()
    with _serve(api, view):
        http = httpx.Client(base_url=f"http://127.0.0.1:{api}", timeout=10)
        if args.no_browser:
            print(_stream_without_browser(http, f"ws://127.0.0.1:{view}/", args))
            return 0
        job, counts = _in_browser(http, view, args)
        _report(http, job, counts, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
