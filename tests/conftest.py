"""Shared fixtures: the real robot model and the shipped motions."""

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
