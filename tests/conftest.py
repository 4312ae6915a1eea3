"""Shared fixtures: the real robot model, the shipped motions, and the view with one tab."""

import contextlib
import fcntl
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from sim.robot import Robot

ROOT = Path(__file__).resolve().parents[1]
MOTIONS = ROOT / "motions"

# The test run caches its bytecode even where PYTHONDONTWRITEBYTECODE says not to (our
# development machines set it): else each of the 200-odd Python processes a run starts (its
# workers, the servers and commands the tests run, their zygotes and job workers) compiled sim,
# app and web from source again, and each worker the tests, their asserts rewritten. Measured,
# the suite without any cache: 630 -> 602 CPU-s. The cache is Python's own (``__pycache__``,
# which git ignores); the installed packages have theirs from pip.
if os.environ.pop("PYTHONDONTWRITEBYTECODE", None) is not None:  # the processes started from here
    sys.dont_write_bytecode = False  # and this one

WARMED = "COUNTERBALANCE_TEST_KERNELS_DONE"
"""The file that says sim's numba kernels are compiled into their on-disk cache (the
environment variable names it for the test processes)."""
_WARM = ("import sys; from pathlib import Path\n"
         "try:\n    from app.jobs.zygote import warm_up; warm_up()\n"
         "finally:\n    Path(sys.argv[1]).write_text('')\n")


def pytest_configure(config) -> None:
    """The run's first process compiles sim's numba kernels once, in a process of its own, while
    the test processes collect. In a clean clone they are not in their cache yet, and every process
    that played a run before one had written them compiled them again: 12.5 CPU-s each (measured),
    the suite's two workers and the servers their first tests start."""
    if hasattr(config, "workerinput") or WARMED in os.environ:
        return
    folder = Path(tempfile.mkdtemp(prefix="counterbalance-kernels-"))
    os.environ[WARMED] = str(folder / "done")  # the workers xdist starts inherit it
    config._kernels = (subprocess.Popen([sys.executable, "-c", _WARM, os.environ[WARMED]], cwd=ROOT), folder)


def pytest_collection_modifyitems(items) -> None:
    """The browser tests first, in their own order, then the rest in theirs. They are the suite's
    longest (4 tests, 70-100 s) and use a core and a half at most, waiting on pages: begun first,
    the other worker's tests fill the cores beside them. Collected last (alphabetically), they
    ended the run, one worker on them alone and the other done (the last 37 s of 303 s; with them
    first, 290 s). The order is the same in every process, as pytest-xdist requires."""
    items.sort(key=lambda item: item.get_closest_marker("browser") is None)  # sort() is stable


def pytest_unconfigure(config) -> None:
    proc, folder = getattr(config, "_kernels", (None, None))
    if proc is not None:
        proc.kill()
        proc.wait()
        shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(scope="session", autouse=True)
def _kernels_compiled(request) -> None:
    """Every test process starts its tests once the kernels are compiled (or after 5 minutes: a
    warm-up that died leaves each process to compile them itself, as before)."""
    proc, _ = getattr(request.config, "_kernels", (None, None))
    if proc is not None:  # a run without workers: the warm-up is this process's own child
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(300)
        return
    done = os.environ.get(WARMED)
    deadline = time.monotonic() + 300
    while done and not os.path.exists(done) and time.monotonic() < deadline:
        time.sleep(0.05)


@pytest.fixture(scope="session")
def robot() -> Robot:
    return Robot.load()


@pytest.fixture(scope="session")
def motions_dir() -> Path:
    return MOTIONS


@contextlib.contextmanager
def one_ray(tmp_path_factory) -> Iterator[None]:
    """Hold the machine's one local Ray: a Ray started with address "auto" joins a Ray another test
    process started, which can shut it down under it (the suite runs on pytest-xdist's workers)."""
    # the parent of the base temp folder is shared by the xdist workers of one run
    lock = tmp_path_factory.getbasetemp().parent / "ray.lock"
    with lock.open("a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


@pytest.fixture
def view(tmp_path):
    """The browser view on a fresh workspace's session (jobs never started: no worker process),
    with one tab's controls made without a browser; that tab holds control."""
    from app.service import Service
    from app.session import Session
    from app.store.storage import Storage
    from web.view import View

    session = Session(Storage(tmp_path / "ws"))
    session.storage.acquire()
    v = View(Service(session), port=0)
    v.open_tab(v.server.gui, "no browser")
    yield v
    v.close()
    session.storage.release()
