"""``counterbalance run``: play a motion headless and print its balance summary."""

from __future__ import annotations

import argparse
import sys

from app.cli.common import (
    DEFAULT_MOTION,
    UsageError,
    add_push_argument,
    add_robot_argument,
    default_motion,
    finite,
    motion_name,
    pushes_of,
    read_any_motion,
    speed_line,
)
from app.jsonsafe import dumps
from sim.interpolate import METHODS


def add_parser(sub) -> None:
    """Register the ``run`` subcommand on an argparse subparsers object."""
    run = sub.add_parser("run", help="play a motion headless and print its balance summary")
    run.add_argument("motion", nargs="?", default=None,
                     help=f"motion file (Figure 4.1 .xml or Webots .motion); default the robot's "
                          f"{DEFAULT_MOTION} (motions/{DEFAULT_MOTION} for QRIO)")
    add_robot_argument(run)
    run.add_argument("--wind", nargs=3, type=finite, metavar=("FX", "FY", "FZ"), default=(0.0, 0.0, 0.0),
                     help="constant force on the trunk, world frame [N]; with --wind-mode aero the "
                          "air's velocity [m/s]")
    run.add_argument("--wind-mode", choices=("force", "aero"), default="force",
                     help="force: a constant force on the trunk; aero: MuJoCo's fluid model, air "
                          "moving at --wind [m/s] on every link")
    run.add_argument("--slope", type=finite, default=0.0, help="ground slope [rad], downhill positive")
    add_push_argument(run)
    run.add_argument("--interp", default=None,
                     help=f"interpolation: {', '.join(METHODS)}; default the one the motion records "
                          "(a Webots .motion's: linear, as Webots plays it), else simple")
    run.add_argument("--json", action="store_true", help="print the summary as JSON")
    run.add_argument("--trace", metavar="CSV", help="also write the per-step trace as CSV")


def run(args: argparse.Namespace) -> int:
    """Play the motion headless, print its summary (and notes on stderr)."""
    from sim.counterbalance import CorrectionConfig
    from sim.environment import Environment
    from sim.robots import robot_spec
    from sim.runner import run
    from sim.spec import RunSpec
    from sim.trace_io import write_trace_csv

    if args.interp is not None and args.interp not in METHODS:
        raise UsageError(f"unknown interpolation {args.interp!r}; choose one of {', '.join(METHODS)}")
    path = args.motion or str(default_motion(args.robot))
    motion = read_any_motion(path, robot=args.robot)
    try:
        spec = RunSpec(motion=motion_name(path), robot=motion.robot,
                       environment=Environment(wind=tuple(args.wind), wind_mode=args.wind_mode, slope=args.slope,
                                               pushes=pushes_of(args.push)),
                       settings=CorrectionConfig(interp=args.interp or motion.interp or "simple",
                                                 joints=robot_spec(motion.robot).role("torso")))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    result = run(motion, spec.run_config())
    if args.trace:
        write_trace_csv(result.trace, args.trace)
    summary = result.summary.to_dict()
    if args.json:
        print(dumps(summary, indent=2))
    else:
        width = max(len(k) for k in summary)
        for key, value in summary.items():
            print(f"{key:<{width}}  {value}")
    if result.summary.over_speed_joints:  # the report a user must not miss, also beside --json
        print(f"counterbalance: note: {speed_line(result.summary)}", file=sys.stderr)
    for key, why in result.summary.notes.items():
        print(f"counterbalance: note: {key}: {why}", file=sys.stderr)
    return 0
