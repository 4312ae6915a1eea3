"""What the command line's subcommands share: the usage error, number and port arguments, the
robot and push flags, and reading a motion file of either format.

Each helper imports only what the parser needs at the top (tests/test_cli.py checks that the
help loads no physics).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import NoReturn

DEFAULT_MOTION = "walk.xml"


class UsageError(Exception):
    """Bad command-line input."""


class Parser(argparse.ArgumentParser):
    """An argparse parser whose errors are a UsageError (one line on stderr, status 2)."""

    def error(self, message: str) -> NoReturn:  # one line, not argparse's usage block
        raise UsageError(message)


def finite(text: str) -> float:
    """An argparse type: a finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


def port(text: str) -> int:
    """An argparse type: a TCP port number, 0..65535 (0: the OS picks one)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"port must be 0..65535, got {value}")
    return value


def read_any_motion(path: str, robot: str | None = None):
    """A motion file by its extension: a Webots ``.motion`` (it plays as Webots plays it) or
    Figure 4.1 XML (any other name)."""
    if Path(path).suffix.lower() == ".motion":
        from sim.motion.webots import read_webots_motion

        return read_webots_motion(path, robot=robot)
    from sim.motion import read_motion

    return read_motion(path, robot=robot)


def add_robot_argument(parser) -> None:
    """``--robot NAME``: which robot (``sim.robots``); a motion file is read for it."""
    from sim.robots import ROBOT_NAMES

    parser.add_argument("--robot", choices=ROBOT_NAMES, default=None,
                        help="the robot (default: the motion file's, QRIO for a file that names none)")


def default_motion(robot: str | None, name: str = DEFAULT_MOTION) -> Path:
    """The shipped motion ``name`` of ``robot`` (QRIO if None): in ``RobotSpec.motions``."""
    from sim.robots import robot_spec

    return robot_spec(robot).motions / name


def add_push_argument(parser) -> None:
    """``--push T BODY FX FY FZ DURATION`` (repeatable): a scheduled push."""
    parser.add_argument("--push", nargs=6, action="append", default=[],
                        metavar=("T", "BODY", "FX", "FY", "FZ", "DURATION"),
                        help="push BODY's centre of mass with the world-frame force (FX, FY, FZ) [N] "
                             "from T [s] (motion time) for DURATION [s]; repeatable")


def pushes_of(items) -> tuple:
    """The ``--push`` values as ``sim.environment.Push`` objects (UsageError naming a bad one)."""
    from sim.environment import Push

    out = []
    for k, (t, body, fx, fy, fz, duration) in enumerate(items or ()):
        try:
            out.append(Push(start_s=finite(t), body=body, force=(finite(fx), finite(fy), finite(fz)),
                            duration_s=finite(duration)))
        except (argparse.ArgumentTypeError, ValueError) as exc:
            raise UsageError(f"--push {k + 1}: {exc}") from None
    return tuple(out)


def motion_name(path: str) -> str:
    """A motion name for the run specification from a file's stem (any character outside the
    name pattern becomes '_')."""
    import re

    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", Path(path).stem)[:64] or "motion"
    return stem if stem[0].isalnum() else "m" + stem[:63]


def speed_line(summary) -> str:
    """The summary's commanded-speed report as one line (joint, time, speed)."""
    s = summary
    if not s.over_speed_joints:
        return (f"peak commanded speed {s.peak_speed_rad_s:.2f} rad/s ({s.peak_speed_joint} at "
                f"{s.peak_speed_t_s:.3f} s): within the motors' limits")
    return (f"the motion commands {s.over_speed_joints} joint(s) faster than their motors turn: "
            f"{s.peak_speed_joint} at {s.peak_speed_t_s:.3f} s at {s.peak_speed_rad_s:.2f} rad/s "
            "(the motors lag behind there)")
