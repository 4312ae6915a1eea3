"""Shared fixtures: the real robot model, the shipped motions, and the view with one tab."""

import contextlib
import fcntl
from collections.abc import Iterator
from pathlib import Path

import pytest

from sim.robot import Robot

ROOT = Path(__file__).resolve().parents[1]
MOTIONS = ROOT / "motions"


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
