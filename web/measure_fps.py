"""Measure the frames per second a connected browser receives while the view replays a run.

    python -m web.measure_fps [--seconds 5] [--motion sway]

Starts ``counterbalance serve`` on free ports with a fresh workspace, runs a regular job of the
motion through the API, opens the view in headless Chromium (see ../shared/browser-testing.md),
ticks Play and counts, for ``--seconds``, the websocket messages the page receives and the
distinct robot poses it shows (the replay's "Time [s]" box changes once per frame sent).
"""

from __future__ import annotations

import argparse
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


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--motion", default="sway")
    parser.add_argument("--no-pose-counter", action="store_true",
                        help="do not run the page-side counter of shown frames")
    parser.add_argument("--size", type=int, nargs=2, default=(1280, 800), metavar=("W", "H"),
                        help="browser viewport [px] (software WebGL: smaller renders faster)")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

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
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
                page = browser.new_page(viewport={"width": args.size[0], "height": args.size[1]})
                frames = []
                page.on("websocket", lambda ws_: ws_.on("framereceived",
                                                      lambda _f: frames.append(time.monotonic())))
                page.goto(f"http://127.0.0.1:{view}/")
                page.get_by_text("Apply via point").wait_for(timeout=30000)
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
                if args.no_pose_counter:
                    page.evaluate("window.__skip = true")
                page.evaluate("""() => { window.__poses = 0;
                  if (window.__skip) return; let last = null;
                  const box = [...document.querySelectorAll('input')].filter(i => i.offsetParent)
                                .pop();  // the replay's Time [s] number box (last input)
                  const tick = () => { if (box.value !== last) { last = box.value; window.__poses++; }
                                       requestAnimationFrame(tick); };
                  requestAnimationFrame(tick); }""")
                start, n0 = time.monotonic(), len(frames)
                page.wait_for_timeout(int(args.seconds * 1000))
                elapsed = time.monotonic() - start
                ws_rate = (len(frames) - n0) / elapsed
                poses = page.evaluate("window.__poses") / elapsed
                sent = page.evaluate("""() => [...document.querySelectorAll('p')]
                    .map(e => e.textContent).find(t => t.startsWith('sending')) || '?'""")
                browser.close()
            print(f"server: {sent}; websocket messages received: {ws_rate:.1f}/s; replay frames shown: "
                  f"{poses:.1f}/s (over {elapsed:.1f} s, motion {args.motion}, viewport "
                  f"{args.size[0]}x{args.size[1]})")
        finally:
            proc.terminate()
            proc.wait(20)
    return 0


if __name__ == "__main__":
    sys.exit(main())
