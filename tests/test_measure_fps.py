"""`python -m web.measure_fps` without the bench extra: one line naming the package, status 2."""

from __future__ import annotations

import subprocess
import sys

from tests.test_api_support import ROOT
from web.measure_fps import missing_package

# hides a package from the import system (find_spec answers None for a None in sys.modules)
_WITHOUT = ("import runpy, sys; sys.modules[{name!r}] = None; sys.argv = ['measure_fps', *{argv!r}]; "
            "runpy.run_module('web.measure_fps', run_name='__main__', alter_sys=True)")


def _run_without(name: str, *argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _WITHOUT.format(name=name, argv=list(argv))], cwd=ROOT,
                          capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)


def test_missing_package_names_the_first_one_not_installed():
    assert missing_package(("json", "httpx")) is None
    assert missing_package(("json", "no_such_package_here", "also_not")) == "no_such_package_here"


def test_without_playwright_it_names_it_and_the_install_command():
    out = _run_without("playwright", "--seconds", "0.1")
    assert out.returncode == 2 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert "'playwright'" in lines[0] and "pip install -e '.[bench]'" in lines[0]


def test_the_no_browser_stream_checks_the_receive_only_clients_packages():
    out = _run_without("websockets", "--mode", "stream", "--no-browser", "--seconds", "0.1")
    assert out.returncode == 2 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "'websockets'" in lines[0] and "'.[bench]'" in lines[0], out.stderr


def test_tabs_must_be_at_least_one_and_one_without_a_browser():
    for argv in (("--tabs", "0"), ("--mode", "stream", "--no-browser", "--tabs", "3")):
        out = subprocess.run([sys.executable, "-m", "web.measure_fps", *argv], cwd=ROOT, capture_output=True,
                             text=True, timeout=60, stdin=subprocess.DEVNULL)
        assert out.returncode == 2 and "--tabs must be at least 1" in out.stderr, (argv, out.stderr)
        assert f"got {argv[-1]}" in out.stderr
