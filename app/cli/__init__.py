"""The ``counterbalance`` command line (also ``python -m app``).

Bad input exits with status 2 and one line on stderr that names the problem.
"""

from __future__ import annotations

import argparse
import sys

from app.cli import bench, convert, experiment, gait, gc, robustness, serve, suggest, sweep
from app.cli import run as run_cmd
from app.cli.common import Parser, UsageError, finite
from sim.errors import SimError

# Every subcommand module is imported above, so each must import only what its parser needs at
# the top (no MuJoCo, scipy or the engines): the help answers at once, and a subcommand loads the
# rest when it runs (tests/test_cli.py checks).

# subcommand -> its module (each has add_parser(sub) and run(args) -> exit status), in help order
COMMANDS = {"run": run_cmd, "serve": serve, "gait": gait, "convert": convert, "experiment": experiment,
            "bench": bench, "sweep": sweep, "robustness": robustness, "suggest": suggest, "gc": gc}


def build_parser() -> argparse.ArgumentParser:
    """The whole command line's parser (docs/reference/cli.md is generated from it)."""
    parser = Parser(prog="counterbalance", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in COMMANDS.values():
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit status."""
    try:
        args = build_parser().parse_args(argv)
        if args.command not in COMMANDS:
            raise UsageError(f"unknown command {args.command!r}")
        return COMMANDS[args.command].run(args)
    except UsageError as exc:
        print(f"counterbalance: error: {exc}", file=sys.stderr)
        return 2
    except (SimError, ValueError, OSError) as exc:
        print(f"counterbalance: error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2


__all__ = ["UsageError", "build_parser", "finite", "main"]


if __name__ == "__main__":
    sys.exit(main())
