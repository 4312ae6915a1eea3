"""Measure the frames per second a connected browser receives while the view replays a finished
run, or while it streams a running job's frames.

    python -m web.measure_fps [--mode replay|stream] [--seconds 5] [--motion walk]

Starts ``counterbalance serve`` on free ports with a fresh workspace and opens the view in
headless Chromium (see ../shared/browser-testing.md). Needs the bench extra
(``pip install -e '.[bench]'``); without it, it names the missing package and exits with 2.

* ``replay``: runs a regular job of the motion through the API, ticks Play and counts, for
  ``--seconds``, the websocket messages the page receives and the distinct robot poses it shows
  (the replay's "Replay time [s]" box changes once per frame sent).
* ``stream``: starts a 5-iteration pipeline job of the motion (default walk for this mode: long
  enough to measure) and counts, while it runs, the websocket messages and the distinct live
  frames the page shows (the live line "live: job ..., t = ... s" changes once per frame).
"""

from __future__ import annotations

import argparse
import importlib.util
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
ARGS = ["--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--no-first-run"]


BENCH_INSTALL = "pip install -e '.[bench]'"


def missing_package(modules) -> str | None:
    """The first of ``modules`` (top-level names, as their PyPI packages are named) that is not
    installed, or None."""
    for name in modules:
        if importlib.util.find_spec(name) is None:
            return name
    return None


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

        async def go() -> None:
            async with websockets.connect(self.url, subprotocols=[f"viser-v{viser.__version__}"],
                                          max_size=None) as conn:
                while not self._stop.is_set():
                    try:
                        msg = await asyncio.wait_for(conn.recv(), 0.2)
                    except asyncio.TimeoutError:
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
                                       "settings": {"iterations": 5}}).json()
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


def main() -> int:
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
    args = parser.parse_args()
    if args.motion is None:
        args.motion = "walk"
    if args.no_browser and args.mode != "stream":
        parser.error("--no-browser needs --mode stream (a replay is started from the page)")
    # the bench extra: the receive-only client always, the browser unless --no-browser
    needed = ("msgspec", "zstandard", "websockets") + (() if args.no_browser else ("playwright",))
    missing = missing_package(needed)
    if missing:
        print(f"python -m web.measure_fps needs the package {missing!r}, which is not installed: "
              f"{BENCH_INSTALL}", file=sys.stderr)
        return 2

    api, view = _free_port(), _free_port()
    with tempfile.TemporaryDirectory() as ws:
        proc = subprocess.Popen([sys.executable, "-m", "app", "serve", "--api-port", str(api),
                                 "--view-port", str(view), "--workspace", ws], cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        try:
            seen = 0
            while seen < 2:
                line = proc.stdout.readline()
                if not line:
                    raise SystemExit("serve ended early")
                seen += line.startswith("counterbalance ")
            http = httpx.Client(base_url=f"http://127.0.0.1:{api}", timeout=10)
            if args.no_browser:
                print(_stream_without_browser(http, f"ws://127.0.0.1:{view}/", args))
                return 0
            from playwright.sync_api import sync_playwright

            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
                page = browser.new_page(viewport={"width": args.size[0], "height": args.size[1]})
                frames, poses_in = [], []

                def received(payload) -> None:
                    frames.append(time.monotonic())
                    poses_in.append(scene_frames(payload))

                page.on("websocket", lambda ws_: ws_.on("framereceived", received))
                page.goto(f"http://127.0.0.1:{view}/")
                page.get_by_text("Apply via point").wait_for(timeout=30000)
                listener = Listener(f"ws://127.0.0.1:{view}/")
                if args.mode == "replay":
                    job = http.post("/api/jobs", json={"kind": "regular", "motion": args.motion}).json()
                    page.get_by_text(f"regular job {job['id']} ({args.motion})").wait_for(timeout=120000)
                    page.wait_for_timeout(1000)
                    page.evaluate("""() => {
                      const all = [...document.querySelectorAll('p, label, span, div')];
                      const t = all.find(e => e.textContent.trim() === 'Play' && e.offsetParent);
                      for (let e = t; e; e = e.parentElement) {
                        const b = e.querySelector('input[type=checkbox]'); if (b) { b.click(); return; } }
                    }""")
                    page.wait_for_timeout(1000)
                else:
                    job = http.post("/api/jobs", json={"kind": "pipeline", "motion": args.motion,
                                                       "settings": {"iterations": 5}}).json()
                    page.get_by_text(f"live: job {job['id']}").first.wait_for(timeout=120000)
                if args.no_pose_counter:
                    page.evaluate("window.__skip = true")
                page.evaluate("""mode => { window.__poses = 0;
                  if (window.__skip) return; let last = null;
                  const read = mode === 'replay'
                    ? (() => { const box = [...document.querySelectorAll('input')]
                                 .filter(i => i.offsetParent).pop();  // Replay time [s] (last input)
                               return () => box.value; })()
                    : () => { const p = [...document.querySelectorAll('p')]
                                .find(e => e.textContent.startsWith('live: job'));
                              return p ? p.textContent : null; };
                  const tick = () => { const v = read();
                                       if (v !== null && v !== last) { last = v; window.__poses++; }
                                       requestAnimationFrame(tick); };
                  requestAnimationFrame(tick); }""", args.mode)
                start, n0, p0 = time.monotonic(), len(frames), len(poses_in)
                l0 = len(listener.counts)
                seq0 = _seq(http, job["id"])
                page.wait_for_timeout(int(args.seconds * 1000))
                elapsed = time.monotonic() - start
                made = (_seq(http, job["id"]) - seq0) / elapsed
                ws_rate = (len(frames) - n0) / elapsed
                in_rate = sum(poses_in[p0:]) / elapsed
                ws_client = sum(listener.counts[l0:]) / elapsed
                listener.close()
                poses = page.evaluate("window.__poses") / elapsed
                sent = page.evaluate("""() => [...document.querySelectorAll('p')]
                    .map(e => e.textContent).find(t => t.startsWith('sending')) || '?'""")
                browser.close()
            if args.mode == "stream":
                state = http.get(f"/api/jobs/{job['id']}").json()["state"]
                sent += f" (the worker streamed {made:.1f} frames/s; job {state} at the end)"
            print(f"{args.mode}: server: {sent}; a receive-only websocket client got {ws_client:.1f} "
                  f"robot poses/s; the browser got {ws_rate:.1f} websocket messages/s carrying "
                  f"{in_rate:.1f} robot poses/s and updated its frame text {poses:.1f} times/s (over {elapsed:.1f} s, motion {args.motion}, "
                  f"viewport {args.size[0]}x{args.size[1]})")
        finally:
            proc.terminate()
            proc.wait(20)
    return 0


if __name__ == "__main__":
    sys.exit(main())
