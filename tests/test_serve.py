"""`counterbalance serve` through the installed console script, as the README's first command runs
it: both ports answer, the API has motions/walk.xml loaded, and SIGTERM ends it cleanly."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import httpx

from tests.test_api_support import free_port, wait_for

SCRIPT = Path(sys.executable).parent / "counterbalance"
"""The entry point `pip install -e .` put beside this interpreter (not one found on PATH)."""


def test_the_installed_script_serves_the_api_and_the_view(tmp_path):
    assert SCRIPT.is_file(), f"no {SCRIPT}: run `pip install -e .` in this environment"
    api, view = free_port(), free_port()
    out, err = tmp_path / "stdout.txt", tmp_path / "stderr.txt"
    with open(out, "w") as stdout, open(err, "w") as stderr:
        # cwd outside the clone: the installed package finds its motions and model by itself
        proc = subprocess.Popen([str(SCRIPT), "serve", "--api-port", str(api), "--view-port", str(view),
                                 "--workspace", str(tmp_path / "ws")],
                                cwd=tmp_path, stdout=stdout, stderr=stderr, stdin=subprocess.DEVNULL)
    try:
        with httpx.Client(timeout=10) as http:
            def get(url: str) -> httpx.Response | None:
                assert proc.poll() is None, f"serve exited with {proc.returncode}: {err.read_text()}"
                try:
                    r = http.get(url)
                except httpx.TransportError:
                    return None
                return r if r.status_code == 200 else None

            session = wait_for(lambda: get(f"http://127.0.0.1:{api}/api/session"), timeout=60, interval=0.2)
            page = wait_for(lambda: get(f"http://127.0.0.1:{view}/"), timeout=60, interval=0.2)
        assert session.json()["motion"] == "walk"
        assert page.headers["content-type"].startswith("text/html")
        assert "<html" in page.text.lower() and "viser" in page.text.lower()
    finally:
        proc.terminate()
        try:
            code = proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
            raise AssertionError("serve did not exit within 30 s of SIGTERM") from None
    lines = out.read_text().splitlines()
    assert f"counterbalance API: http://127.0.0.1:{api} (docs at /docs)" in lines
    assert f"counterbalance view: http://127.0.0.1:{view}" in lines
    assert code == 0, err.read_text()
    assert "Traceback" not in err.read_text(), err.read_text()
