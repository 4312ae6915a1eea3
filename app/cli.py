"""The ``counterbalance`` command line (also ``python -m app``).

Bad input exits with status 2 and one line on stderr that names the problem.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from sim.errors import SimError
from sim.interpolate import METHODS

MOTIONS_DIR = Path(__file__).resolve().parents[1] / "motions"
DEFAULT_MOTION = "stand.xml"


class UsageError(Exception):
    """Bad command-line input."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not argparse's usage block
        raise UsageError(message)


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="counterbalance", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="play a motion headless and print its balance summary")
    run.add_argument("motion", nargs="?", default=str(MOTIONS_DIR / DEFAULT_MOTION),
                     help=f"motion file (Figure 4.1 XML); default motions/{DEFAULT_MOTION}")
    run.add_argument("--wind", nargs=3, type=_finite, metavar=("FX", "FY", "FZ"), default=(0.0, 0.0, 0.0),
                     help="constant force on the trunk, world frame [N]")
    run.add_argument("--slope", type=_finite, default=0.0, help="ground slope [rad], downhill positive")
    run.add_argument("--interp", default="simple", help=f"interpolation: {', '.join(METHODS)}")
    run.add_argument("--json", action="store_true", help="print the summary as JSON")
    run.add_argument("--trace", metavar="CSV", help="also write the per-step trace as CSV")
    return parser


def _cmd_run(args: argparse.Namespace) -> int:
    from sim.motion import read_motion
    from sim.runner import RunConfig, run
    from sim.trace_io import write_trace_csv

    if args.interp not in METHODS:
        raise UsageError(f"unknown interpolation {args.interp!r}; choose one of {', '.join(METHODS)}")
    try:
        config = RunConfig(wind=tuple(args.wind), slope=args.slope, interp=args.interp)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    motion = read_motion(args.motion)
    result = run(motion, config)
    if args.trace:
        write_trace_csv(result.trace, args.trace)
    summary = result.summary.to_dict()
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        width = max(len(k) for k in summary)
        for key, value in summary.items():
            print(f"{key:<{width}}  {value}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit status."""
    try:
        args = build_parser().parse_args(argv)
        if args.command == "run":
            return _cmd_run(args)
        raise UsageError(f"unknown command {args.command!r}")
    except UsageError as exc:
        print(f"counterbalance: error: {exc}", file=sys.stderr)
        return 2
    except (SimError, ValueError, OSError) as exc:
        print(f"counterbalance: error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
