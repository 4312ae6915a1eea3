"""The command line's parser: every subcommand's module and its arguments."""

from __future__ import annotations

import argparse

from app.cli import bench, convert, experiment, gait, gc, robustness, serve, suggest, sweep
from app.cli import run as run_cmd
from app.cli.common import Parser

# Every subcommand module is imported above, so each must import only what its parser needs at
# the top (no MuJoCo, scipy or the engines): the help answers at once, and a subcommand loads the
# rest when it runs (tests/test_cli.py checks).

DESCRIPTION = "The ``counterbalance`` command line (also ``python -m app``)."

# subcommand -> its module (each has add_parser(sub) and run(args) -> exit status), in help order
COMMANDS = {"run": run_cmd, "serve": serve, "gait": gait, "convert": convert, "experiment": experiment,
            "bench": bench, "sweep": sweep, "robustness": robustness, "suggest": suggest, "gc": gc}


def build_parser() -> argparse.ArgumentParser:
    """The whole command line's parser (docs/reference/cli.md is generated from it)."""
    parser = Parser(prog="counterbalance", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in COMMANDS.values():
        module.add_parser(sub)
    return parser
