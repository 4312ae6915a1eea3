"""Shared fixtures: the real robot model, the shipped motions, and the view with one tab."""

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
