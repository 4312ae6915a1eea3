"""The browser view in a real headless Chromium against `counterbalance serve` run as a process.

Needs Python Playwright (the driver only, never `playwright install`) and Debian's chromium at
/usr/bin/chromium (`.ci/run` installs it); see ../shared/browser-testing.md.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

pytest.importorskip("playwright")
from playwright.sync_api import sync_playwright  # noqa: E402

from tests.test_api_support import free_port  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# The screenshots in docs/screenshots/ are re-made only when asked (COUNTERBALANCE_SCREENSHOTS=1):
# a test run leaves the working tree as it found it.
SAVE_SHOTS = os.environ.get("COUNTERBALANCE_SCREENSHOTS") == "1"
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--no-first-run",
        # every tab is served, not only the one in front (as web.measure_fps): a page in the
        # background is otherwise throttled and stops reading its websocket
        "--disable-renderer-backgrounding", "--disable-background-timer-throttling",
        "--disable-backgrounding-occluded-windows"]

pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not os.path.exists(CHROMIUM),
                                 reason=f"no Chromium at {CHROMIUM} (apt-get install chromium)")]


# Software WebGL (SwiftShader) draws every pixel on the CPU, beside the suite's other tests: an
# 800x600 page costs about half the CPU of a 1280x900 one (measured: the four tests alone, 276 ->
# 171 CPU-s). The docs' screenshots keep their 1280x900, and so does the ghost test, which
# measures the robot's move in the 3D view's pixels (``FULL``).
FULL = {"width": 1280, "height": 900}
VIEWPORT = FULL if SAVE_SHOTS else {"width": 800, "height": 600}
# viser's own URL option (``fixedDpr``): the 3D view drawn at half the page's resolution each way
# and scaled up; the GUI keeps the page's. The ghost test's 3D view stays whole (its pixels are
# what it measures). Measured, the four tests alone: 180-184 -> 155 CPU-s; an idle open view
# 0.30 -> 0.13 cores.
LOW_DPR = "" if SAVE_SHOTS else "?fixedDpr=0.5"
# The server lights the scene without its environment map (``serve --no-environment-map``): with
# SwiftShader the map cost 7-8 CPU-s after each of the six page loads, the rest of a page under 1
# (the four tests alone: 137 -> 89 CPU-s). The docs' screenshots keep it.
SERVE_FLAGS = [] if SAVE_SHOTS else ["--no-environment-map"]

SLOW_S = 240.0
"""The longest a step of these tests waits for what it expects to see [s]. Every step waits for
an event (a text shown, a state reached, a record in the API), never a fixed time; this bound
only ends a wait that would never end. On a quiet machine each comes within a few seconds; on a
busy one (CI beside other jobs, or this suite beside a CPU-bound process) a tab took more than
30 s to come up and a click 10 s to reach the server."""
SLOW_MS = SLOW_S * 1000


def _wait(predicate, timeout: float, what: str, every: float = 0.2, why=None):
    """``predicate()``'s first true value, asked every ``every`` s for up to ``timeout`` s; on
    a timeout, an AssertionError naming ``what`` and, given ``why``, what ``why()`` says of the
    state it was in."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"timed out waiting for {what}" + (f": {why()}" if why else ""))


_LINES_JS = """words => [...document.querySelectorAll('p')].map(e => e.textContent)
  .filter(t => words.some(w => t.includes(w))).slice(0, 12)"""


def _tab_state(http, tabs, job_id: int) -> str:
    """What the server and each tab say, for a failed wait on a job's frames in ``tabs``."""
    job = http.get(f"/api/jobs/{job_id}").json()
    lines = [f"job {job_id} {job.get('state')} progress {job.get('progress')}",
             f"frame {http.get(f'/api/jobs/{job_id}/frame').status_code}"]
    for i, tab in enumerate(tabs, 1):
        lines.append(f"tab {i}: {tab.ws_received[0]} websocket messages received in all, "
                     f"live lines received {tab.evaluate('window.__live.slice(-3)')!r}, hidden "
                     f"{tab.evaluate('document.hidden')}, lines "
                     f"{tab.evaluate(_LINES_JS, ['live', 'job', 'error', 'control', 'Watching'])}")
    server_err = getattr(http, "server_err", None)
    if server_err is not None:
        lines.append(f"server stderr: {server_err.read_text()[-2000:]!r}")
    return "; ".join(lines)


@pytest.fixture()
def served(tmp_path):
    api, view = free_port(), free_port()
    # the server's output goes to files, not pipes: a pipe nobody reads fills up and blocks the
    # thread that writes next (the view's frames, say)
    out, err = tmp_path / "server.out", tmp_path / "server.err"
    with out.open("w") as out_fh, err.open("w") as err_fh:
        proc = subprocess.Popen(
            [sys.executable, "-m", "app", "serve", "--api-port", str(api), "--view-port", str(view),
             "--workspace", str(tmp_path / "ws"), *SERVE_FLAGS],
            cwd=ROOT, stdout=out_fh, stderr=err_fh, text=True)
    try:
        def announced() -> list[str]:
            if proc.poll() is not None:
                pytest.fail(f"the server ended (status {proc.returncode}): {err.read_text()}")
            urls = [x for x in out.read_text().splitlines() if x.startswith("counterbalance ")]
            return urls if len(urls) >= 2 else []

        urls = _wait(announced, SLOW_S, "the server's two URLs", every=0.1)
        assert any(f":{view}" in x and "view" in x for x in urls), urls
        assert any(f":{api}" in x and "API" in x for x in urls), urls
        http = httpx.Client(base_url=f"http://127.0.0.1:{api}", timeout=10)
        http.server_err = err  # for the diagnostics of a failed wait
        yield http, f"http://127.0.0.1:{view}/{LOW_DPR}"  # the ghost test takes the query off
        http.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def _control(page, label: str):
    """The element a viser GUI label names (its `for` target)."""
    target = page.locator(f"label:text-is('{label}')").first.get_attribute("for")
    return page.locator(f"[id='{target}']")


_TICK_JS = """label => {
  const all = [...document.querySelectorAll('p, label, span, div')];
  const text = all.find(e => e.textContent.trim() === label && e.offsetParent !== null
                             && !e.closest('[role=option]'));
  for (let e = text; e; e = e.parentElement) {
    const box = e.querySelector('input[type=checkbox]');
    if (box) { box.click(); return true; }
  }
  return false;
}"""


def _tick(page, label: str) -> None:
    """Click the checkbox of the GUI row labelled ``label``."""
    assert page.evaluate(_TICK_JS, label), f"no checkbox row {label!r}"


_LIVE_JS = """() => {
  // viser's websocket lives in a worker, which hands each decoded batch of messages to the page:
  // keep every live line (web.live.LiveStream.show) the page was given, as it arrives.
  const Native = window.Worker;
  window.__live = [];
  window.Worker = function (...args) {
    const worker = new Native(...args);
    worker.addEventListener("message", event => {
      const data = event.data;
      if (!data || data.type !== "message_batch") return;
      for (const m of data.messages) {
        const text = m && m.updates && m.updates._markdown;  // a markdown handle's content
        if (typeof text === "string" && text.startsWith("**live**: job ")) window.__live.push(text);
      }
    });
    return worker;
  };
  window.Worker.prototype = Native.prototype;
}"""
"""An init script: ``window.__live`` holds the live lines a page received, in order."""


_TWO_FRAMES_JS = "() => new Promise(done => requestAnimationFrame(() => requestAnimationFrame(done)))"


def _new_page(browser, **viewport):
    """A new page whose every locator action waits up to ``SLOW_S`` for its element."""
    page = browser.new_page(viewport=viewport or VIEWPORT)
    page.set_default_timeout(SLOW_MS)
    page.add_init_script(f"({_LIVE_JS})()")
    received = page.ws_received = [0]  # websocket messages from the view, for a failed wait's report

    def count(ws) -> None:
        ws.on("framereceived", lambda _payload: received.__setitem__(0, received[0] + 1))

    page.on("websocket", count)
    return page


def _open_view(browser, url: str, **viewport):
    """A new page (``VIEWPORT`` unless given) on the view, once its GUI is up and drawn."""
    page = _new_page(browser, **viewport)
    page.goto(url)
    page.get_by_text("Apply via point").wait_for(timeout=SLOW_MS)
    page.evaluate(_TWO_FRAMES_JS)
    return page


def _until(done, act, what: str, every_s: float = 5.0):
    """``act()`` until ``done()``: again every ``every_s`` s while it is not (an action the view
    may take a moment to be ready for, and that does the same again: a click of Apply)."""
    deadline = time.monotonic() + SLOW_S
    while time.monotonic() < deadline:
        act()
        try:
            return _wait(done, every_s, what)
        except AssertionError:
            continue
    raise AssertionError(f"timed out waiting for {what}")


def _hold_control(page) -> None:
    """Make ``page`` the tab holding control if it is not (a tab whose connection dropped under
    load comes back as a new tab, watching)."""
    mine = page.get_by_text(re.compile(r"^You have control \(tab \d+\)$"))
    if not mine.count():
        page.get_by_role("button", name="Take control", exact=True).click()
        mine.first.wait_for(timeout=SLOW_MS)


def _job_from_click(page, http, label: str, kind: str) -> dict:
    """Click the button ``label`` (from the tab holding control) until a ``kind`` job of it is
    queued (a click can be lost while the view is still drawing a tab that just opened); the
    first job, any other cancelled."""
    before = {j["id"] for j in http.get("/api/jobs").json()}

    def new() -> list[int]:
        return sorted(j["id"] for j in http.get("/api/jobs").json() if j["kind"] == kind and j["id"] not in before)

    def click() -> None:
        _hold_control(page)
        page.get_by_text(label, exact=True).click()

    ids = _until(new, click, f"a {kind} job from {label!r}", every_s=30)
    for extra in ids[1:]:
        http.post(f"/api/jobs/{extra}/cancel")
    return http.get(f"/api/jobs/{ids[0]}").json()


def _job_end(http, job_id: int, timeout: float) -> dict:
    """Job ``job_id``'s snapshot once it has ended (done, failed or cancelled)."""
    return _wait(lambda: (j := http.get(f"/api/jobs/{job_id}").json())["state"]
                 in ("done", "failed", "cancelled") and j, timeout, "the job to end", every=1)


def _type(locator, text: str) -> None:
    locator.click()
    locator.press("Control+a")
    locator.fill(text)
    locator.press("Enter")
    locator.blur()


def test_view_drives_the_session_in_a_real_browser(served, tmp_path):
    http, url = served
    assert http.get("/api/settings").status_code == 200
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = _open_view(browser, url)
            # a short run first: the page draws the overlays once (software WebGL stalls a page
            # for seconds on their first frame, long enough to miss the live frames checked below)
            warm = http.post("/api/jobs", json={"kind": "regular", "motion": "walk"}).json()
            page.get_by_text(f"regular job {warm['id']} (walk)").wait_for(timeout=SLOW_MS)

            # a via point: FIRST_STEP back_1[0] of walk, through the slider's number box
            before = http.get("/api/motions/walk").json()
            seq = next(s for s in before["sequences"] if s["id"] == "FIRST_STEP")
            old = seq["values"]["back_1"][0]
            new = round(old + 0.1, 2)
            value_box = _control(page, "Value [rad]").locator("xpath=..").locator(
                "input:not([type='hidden'])").first
            _type(value_box, f"{new}")

            def edited():
                data = http.get("/api/motions/walk").json()
                s = next(s for s in data["sequences"] if s["id"] == "FIRST_STEP")
                return abs(s["values"]["back_1"][0] - new) < 1e-6
            # Apply once the value has reached the server (again if the click came first)
            _until(edited, page.get_by_text("Apply via point").click, "the via point edit to reach the API")

            # a joint for correction
            page.get_by_text("left leg", exact=True).click()
            _wait(lambda: page.evaluate(_TICK_JS, "left_hip_3"), SLOW_S, "left_hip_3's box shown and ticked")
            _wait(lambda: "left_hip_3" in http.get("/api/settings").json()["joints"], SLOW_S,
                  "left_hip_3 in /api/settings")

            # wind
            _type(_control(page, "Wind [N]"), "-0.2")  # the label names the x box
            _wait(lambda: http.get("/api/environment").json()["wind"][0] == -0.2, SLOW_S,
                  "the wind in /api/environment")

            # one compensation iteration, from the GUI
            _type(_control(page, "Iterations"), "1")
            _wait(lambda: http.get("/api/settings").json()["iterations"] == 1, SLOW_S, "iterations=1")
            other = _new_page(browser, width=720, height=540)  # a second tab, of another size
            other.goto(url)
            other.get_by_text("Apply via point").wait_for(timeout=SLOW_MS)
            other.get_by_text("Watching — tab 1 has control").wait_for(timeout=SLOW_MS)  # set up in full
            other.evaluate(_TWO_FRAMES_JS)  # its first frames drawn before the job (as above)
            job = _job_from_click(page, http, "Compensation iterations", "compensate")
            # while it runs, the view sends the frames it streams to every open tab: each page is
            # handed the live lines. (What the page draws of them is not asserted: the client applies
            # messages once per animation frame, and with software WebGL a frame can outlast this
            # 6 s job, so its live lines and its end came in one batch and the DOM never held a live
            # line: 2 CI runs in about 10, both tabs, on a quiet machine. Nor Playwright's websocket
            # events: its sync API delivers them only inside its own calls, and it missed a tab's.)
            mine = f"**live**: job {job['id']}, run "
            seen = _wait(lambda: all(t.evaluate("p => window.__live.some(x => x.startsWith(p))", mine)
                                     for t in (page, other)),
                         SLOW_S, "live frames sent to both tabs",
                         why=lambda: _tab_state(http, (page, other), job["id"]))
            assert seen
            live = http.get(f"/api/jobs/{job['id']}/frame")
            done = _job_end(http, job["id"], SLOW_S)
            assert done["state"] == "done", done
            assert done["kind"] == "compensate"
            assert done["settings"]["joints"][-1] == "left_hip_3"
            assert done["environment"]["wind"][0] == -0.2
            assert live.status_code == 200 and len(live.json()["q"]) == 22
            result = http.get(f"/api/jobs/{job['id']}/files/result.json").json()
            assert 1 <= len(result["iterations"]) <= 1, result["iterations"]  # the GUI's limit
            assert result["actual"]["steps"] > 0
            # the view loads the run for replay and tells the user
            for tab in (page, other):
                tab.get_by_text(f"compensate job {job['id']} (walk)").wait_for(timeout=SLOW_MS)
            other.close()
            # the results panel shows the job's numbers, equal to its result.json
            page.get_by_text(f"job {job['id']}: compensate of walk").first.wait_for(timeout=SLOW_MS)
            for label, key in (("FZMP episodes", "fzmp_episodes"), ("flagged steps", "fzmp_steps")):
                row = page.locator("tr", has_text=label).first.inner_text().split()
                assert row[-2:] == [str(result["regular"][key]), str(result["actual"][key])], (label, row)
            # and its corrected motion downloads from the browser as a motion file
            with page.expect_download(timeout=SLOW_MS) as download:
                page.get_by_text("Download", exact=True).click()
            saved = tmp_path / "downloaded.xml"
            download.value.save_as(saved)
            assert download.value.suggested_filename == "corrected.xml"
            from sim.motion import read_motion

            assert read_motion(saved).sequences
            # and draws its charts: the FZMP count per iteration, from result.json
            page.get_by_text("Per iteration", exact=True).click()
            title = f"FZMP episodes per iteration (actual: {result['actual']['fzmp_episodes']})"
            page.get_by_text(title).wait_for(timeout=SLOW_MS)
            page.wait_for_timeout(500)
            page.screenshot(path=str(tmp_path / "view_iterations.png"))
            page.get_by_text("ZMP", exact=True).click()  # the Fig. 5.4 charts in the screenshot
            # scrub the replay to mid-walk through the slider's number box
            scrub = _control(page, "Replay time [s]").locator("xpath=..").locator(
                "input:not([type='hidden'])").first
            _type(scrub, "3.3")
            page.wait_for_timeout(2500)
            shot = tmp_path / "view.png"
            page.screenshot(path=str(shot))
            assert shot.stat().st_size > 10_000
            if SAVE_SHOTS:
                out = ROOT / "docs" / "screenshots"
                out.mkdir(parents=True, exist_ok=True)
                shutil.copy(shot, out / "view.png")
                shutil.copy(tmp_path / "view_iterations.png", out / "view_iterations.png")
        finally:
            browser.close()


_VISIBLE_JS = """label => [...document.querySelectorAll('p, label, span, div')].some(
  e => e.textContent.trim() === label && e.offsetParent !== null && !e.closest('[role=option]'))"""


def test_the_robot_selector_switches_the_scene_joints_and_jobs_to_hoap2(served, tmp_path):
    http, url = served
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = _open_view(browser, url)
            _control(page, "Robot").click()
            page.get_by_role("option", name="hoap2", exact=True).click()
            _wait(lambda: http.get("/api/session").json()["robot"] == "hoap2", SLOW_S, "the session on hoap2")
            state = http.get("/api/session").json()
            assert state["motion"] == "hoap2_stand" and state["settings"]["joints"] == ["back_1"]
            # the joint lists follow: HOAP-2's gripper joint shows, QRIO's torso roll does not
            page.get_by_text("left arm", exact=True).click()
            _wait(lambda: page.evaluate(_VISIBLE_JS, "left_hand_1"), SLOW_S, "left_hand_1 in the joint list")
            assert not page.evaluate(_VISIBLE_JS, "back_2")
            # the editor's bounds are HOAP-2's: its knee stops at 2.26893 rad (QRIO's at 2.5)
            assert http.get("/api/motions/hoap2_stand").json()["robot"] == "hoap2"
            # a regular run from the GUI plays HOAP-2 and streams its 25 joints
            job = _job_from_click(page, http, "Regular run", "regular")
            done = _job_end(http, job["id"], SLOW_S)
            assert done["state"] == "done" and done["robot"] == "hoap2", done
            assert len(http.get(f"/api/jobs/{job['id']}/frame").json()["q"]) == 25
            page.get_by_text(f"regular job {job['id']} (hoap2_stand)").wait_for(timeout=SLOW_MS)
            page.wait_for_timeout(2500)
            shot = tmp_path / "view_hoap2.png"
            page.screenshot(path=str(shot))
            assert shot.stat().st_size > 10_000
            if SAVE_SHOTS:
                shutil.copy(shot, ROOT / "docs" / "screenshots" / "view_hoap2.png")
        finally:
            browser.close()


def _disabled(page, label: str) -> bool:
    """Whether the GUI button labelled ``label`` is disabled."""
    return page.get_by_role("button", name=label, exact=True).is_disabled()


def _slider_disabled(page, label: str) -> bool:
    """Whether the slider labelled ``label`` is disabled (its thumb says so)."""
    return _control(page, label).locator("[role=slider]").get_attribute("aria-disabled") == "true"


def _number_box(page, label: str):
    """The number box of the slider labelled ``label``."""
    return _control(page, label).locator("xpath=..").locator("input:not([type='hidden'])").first


def test_one_tab_holds_control_the_others_watch_and_take_it_over(served, tmp_path):
    http, url = served
    ms = SLOW_MS
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            a = _new_page(browser)
            a.goto(url)
            a.get_by_text("You have control (tab 1)").wait_for(timeout=ms)
            b = _new_page(browser)
            b.goto(url)
            b.get_by_text("Watching — tab 1 has control").wait_for(timeout=ms)
            # the watcher's controls that change something are disabled, the holder's are not
            # (each state is waited for: a tab's controls are drawn after its first line)
            _wait(lambda: _disabled(b, "Regular run") and _slider_disabled(b, "Value [rad]"), SLOW_S,
                  "tab 2's Regular run and value slider disabled")
            _wait(lambda: _control(b, "Alpha").is_disabled() and not _disabled(b, "Take control"), SLOW_S,
                  "tab 2's Alpha disabled, its Take control enabled")
            _wait(lambda: _disabled(b, "Apply via point") and _control(b, "Sequence").is_disabled(), SLOW_S,
                  "tab 2's via-point editor disabled")
            assert not _disabled(b, "Download")  # a download changes nothing
            assert not _disabled(a, "Regular run") and not _slider_disabled(a, "Value [rad]")
            assert not _disabled(a, "Apply via point") and _disabled(a, "Take control")
            # viser leaves a slider's number box enabled: what the watcher types there is undone
            shown = _number_box(b, "Value [rad]").input_value()
            _type(_number_box(b, "Value [rad]"), str(round(float(shown) + 0.1, 2)))
            _wait(lambda: _number_box(b, "Value [rad]").input_value() == shown, SLOW_S, "the watcher's value undone")
            # an edit through the API shows in both tabs (at the view's next poll, web.view.POLL_S)
            assert http.put("/api/settings", json={"alpha": 0.3}).status_code == 200
            _wait(lambda: all(_control(t, "Alpha").input_value() == "0.3" for t in (a, b)), SLOW_S,
                  "alpha 0.3 in both tabs", every=0.05)
            shot = tmp_path / "view_watcher.png"
            b.screenshot(path=str(shot))
            assert shot.stat().st_size > 10_000
            # the watcher takes control at once: its controls enabled, the other tab's disabled
            b.get_by_role("button", name="Take control", exact=True).click()
            a.get_by_text("Watching — tab 2 has control").wait_for(timeout=ms)
            b.get_by_text("You have control (tab 2)").wait_for(timeout=ms)
            _wait(lambda: _disabled(a, "Regular run") and not _disabled(b, "Regular run"), SLOW_S,
                  "Regular run enabled in tab 2 only")
            _wait(lambda: _slider_disabled(a, "Value [rad]") and not _slider_disabled(b, "Value [rad]"), SLOW_S,
                  "the value slider enabled in tab 2 only")
            assert not _disabled(a, "Take control") and _disabled(b, "Take control")
            _type(_control(b, "Alpha"), "0.4")  # now tab 2 edits
            _wait(lambda: http.get("/api/settings").json()["alpha"] == 0.4, SLOW_S, "alpha 0.4 from tab 2")
            _wait(lambda: _control(a, "Alpha").input_value() == "0.4", SLOW_S, "alpha 0.4 in tab 1")
            # the holder closes: control passes back to the tab left
            b.close()
            a.get_by_text("You have control (tab 1)").wait_for(timeout=ms)
            _wait(lambda: not _disabled(a, "Regular run"), SLOW_S, "Regular run enabled in tab 1 again")
            if SAVE_SHOTS:
                out = ROOT / "docs" / "screenshots"
                out.mkdir(parents=True, exist_ok=True)
                shutil.copy(shot, out / "view_watcher.png")
        finally:
            browser.close()


def _steady_shot(page, box, *, unlike: bytes | None = None, pixels: int = 0) -> bytes:
    """A screenshot once the view in ``box`` has settled (two in a row alike there) and, given
    ``unlike``, differs from it in more than ``pixels`` pixels: the update it waits for has been
    drawn (software WebGL takes from a frame to seconds, as the machine allows)."""
    deadline = time.monotonic() + SLOW_S
    last = None
    while time.monotonic() < deadline:
        page.evaluate(_TWO_FRAMES_JS)
        shot = page.screenshot()
        if last is not None and not _ghost_mask(last, shot, box).any() and (
                unlike is None or _ghost_mask(unlike, shot, box).sum() > pixels):
            return shot
        last = shot
    raise AssertionError("timed out waiting for the view to settle" + (" changed" if unlike else ""))


def _ghost_mask(on_png: bytes, off_png: bytes, box) -> np.ndarray:
    """(h, w) bool: the pixels of the 3D view (``box``: x0, y0, x1, y1) that change when the ghost
    is drawn, i.e. the ghost."""
    import io

    import matplotlib.image as mpimg

    on, off = (mpimg.imread(io.BytesIO(b), format="png")[..., :3] for b in (on_png, off_png))
    x0, y0, x1, y1 = box
    return np.abs(on[y0:y1, x0:x1] - off[y0:y1, x0:x1]).sum(axis=2) > 0.15


def test_a_push_added_in_the_view_marks_the_timeline_acts_at_its_time_and_the_ghost_walks_in_step(
        served, tmp_path):
    http, url = served
    push = {"start_s": 3.3, "body": "body", "force": [2.0, 0.0, 0.0], "duration_s": 0.1}  # walk.xml takes it
    assert http.put("/api/settings", json={"iterations": 1}).status_code == 200
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            # the pixel box below is this page's 3D view, drawn at the page's resolution
            page = _open_view(browser, url.split("?")[0], **FULL)
            # the push, in the Environment folder's push editor
            page.get_by_text("Pushes", exact=True).click()
            page.get_by_text("Start [s]", exact=True).wait_for(timeout=SLOW_MS)
            _type(_control(page, "Start [s]"), "3.3")
            _type(_control(page, "Force [N]"), "2")  # the label names the x box
            _type(_control(page, "Duration [s]"), "0.1")
            page.get_by_text("Add push", exact=True).click()
            _wait(lambda: http.get("/api/environment").json()["pushes"] == [push], SLOW_S, "the push in the API")
            _control(page, "Push").click()  # the push list offers it
            page.get_by_role("option", name="1: body (+2, +0, +0) N, 3.3-3.4 s").wait_for(timeout=SLOW_MS)
            page.keyboard.press("Escape")
            # a job plays it, and its record carries it
            job = _job_from_click(page, http, "Compensation iterations", "compensate")
            done = _job_end(http, job["id"], SLOW_S)
            assert done["state"] == "done" and done["environment"]["pushes"] == [push], done
            assert done["summary"]["duration_s"] > 9.0, done["summary"]  # it walks on past the push
            page.get_by_text(f"compensate job {job['id']} (walk)").first.wait_for(timeout=SLOW_MS)
            # the timeline marks the push
            page.get_by_text("push 1", exact=True).wait_for(timeout=SLOW_MS)
            _tick(page, "Follow the robot")  # a still camera: the ghost's move shows on screen
            masks, shots = {}, {}
            box = (0, 0, 870, 900)  # the 3D view
            for t in (3.35, 9.0):
                _type(_number_box(page, "Replay time [s]"), f"{t}")
                note = page.get_by_text("push on body (+2, +0, +0) N")
                if t < 9:  # the push acts at its time ...
                    note.first.wait_for(timeout=SLOW_MS)
                else:  # ... and not after it
                    _wait(lambda note=note: note.count() == 0, SLOW_S, "the push to stop acting")
                # at 9 s the scene must have moved on from 3.35 s: the push's note (a GUI message)
                # can go before the scene's update is drawn
                shots[t] = _steady_shot(page, box, unlike=shots.get(3.35), pixels=200)
                _tick(page, "Ghost")  # off: the view changes where the ghost was (it is drawn)
                off = _steady_shot(page, box, unlike=shots[t], pixels=200)
                _tick(page, "Ghost")  # on again
                _steady_shot(page, box, unlike=off, pixels=200)
                masks[t] = _ghost_mask(shots[t], off, box)
            for t, mask in masks.items():
                assert mask.sum() > 200, (t, int(mask.sum()))  # the ghost is drawn
            centre = {t: np.argwhere(m)[:, 1].mean() for t, m in masks.items()}
            # it walks: between 3.35 s and 9 s the regular run moved about 0.25 m forward
            assert abs(centre[9.0] - centre[3.35]) > 20, centre
            shot = tmp_path / "view_push_ghost.png"
            shot.write_bytes(shots[3.35])
            if SAVE_SHOTS:
                shutil.copy(shot, ROOT / "docs" / "screenshots" / "view_push_ghost.png")
        finally:
            browser.close()
