"""The ``counterbalance`` command line (also ``python -m app``).

Bad input exits with status 2 and one line on stderr that names the problem. The parser and the
subcommands (``app.cli.parser``) are imported inside :func:`main`, so that a robot registered
from outside the tree that fails to load (``sim.robots``, read on first import) is such a line too.
"""

from __future__ import annotations

import argparse
import sys

from app.cli.common import UsageError, finite
from sim.errors import RobotRegistrationError, SimError


def build_parser() -> argparse.ArgumentParser:
    """The whole command line's parser (docs/reference/cli.md is generated from it)."""
    from app.cli import parser

    return parser.build_parser()


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit status."""
    try:
        from app.cli.parser import COMMANDS

        args = build_parser().parse_args(argv)
        if args.command not in COMMANDS:
            raise UsageError(f"unknown command {args.command!r}")
        return COMMANDS[args.command].run(args)
    except UsageError as exc:
        print(f"counterbalance: error: {exc}", file=sys.stderr)
        return 2
    except (SimError, ValueError, OSError) as exc:  # RobotRegistrationError among them
        print(f"counterbalance: error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2


__all__ = ["RobotRegistrationError", "UsageError", "build_parser", "finite", "main"]


if __name__ == "__main__":
    sys.exit(main())
