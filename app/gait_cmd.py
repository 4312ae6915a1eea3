"""``counterbalance gait``: generate a walk and write it as a motion file."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from sim.gait.plan import GaitParams

# (flag, GaitParams field, type, help)
_OPTIONS = (
    ("--step-length", "step_length", float, "distance between footprints [m]"),
    ("--period", "step_period", float, "duration of one step [s]"),
    ("--double-support", "double_support", float, "fraction of a step on both feet"),
    ("--step-height", "step_height", float, "swing-foot clearance [m]"),
    ("--sway", "sway", float, "lateral ZMP sway, fraction of the way to the sole centre (less: a lateral fault)"),
    ("--steps", "steps", int, "number of steps, closing step not counted"),
    ("--zmp-offset", "zmp_offset", float, "forward offset of the planned ZMP in the sole [m] (a sagittal fault)"),
    ("--com-height", "com_height", float, "CoM height [m] (default: the initial pose's)"),
    ("--via-dt", "via_dt", float, "spacing of the written via points [s]"),
)


def add_parser(sub) -> None:
    """Register the ``gait`` subcommand on an argparse subparsers object."""
    defaults = GaitParams()
    p = sub.add_parser("gait", help="generate a walk (footsteps, LIPM preview control, whole-body IK) as via points")
    for flag, field, typ, text in _OPTIONS:
        default = getattr(defaults, field)
        p.add_argument(flag, dest=field, type=typ, default=default, help=f"{text}; default {default}")
    p.add_argument("--no-preview", dest="preview", action="store_false",
                   help="plan the CoM as if balance were static (a dynamic fault)")
    p.add_argument("--no-torso", dest="torso", action="store_false", help="keep the torso joints at zero")
    p.add_argument("--out", required=True, help="motion file to write")


def params_from_args(args: argparse.Namespace) -> GaitParams:
    fields = {field: getattr(args, field) for _, field, _, _ in _OPTIONS}
    return GaitParams(**fields, preview=args.preview, torso=args.torso)


def command_line(params: GaitParams, out: str) -> str:
    """The ``counterbalance gait`` command that reproduces ``params``, for the file's comment."""
    defaults = GaitParams()
    parts = ["counterbalance", "gait"]
    for flag, field, _, _ in _OPTIONS:
        value = getattr(params, field)
        if value != getattr(defaults, field):
            parts += [flag, repr(value) if isinstance(value, float) else str(value)]
    if not params.preview:
        parts.append("--no-preview")
    if not params.torso:
        parts.append("--no-torso")
    parts += ["--out", out]
    return shlex.join(parts)


def run(args: argparse.Namespace) -> int:
    from sim.gait.generator import make_walk, walk_bytes
    from sim.motion import parse_motion

    params = params_from_args(args)  # ValueError names the parameter
    out = Path(args.out)
    print(f"planning {params.steps} steps of {params.step_length} m every {params.step_period} s ...",
          file=sys.stderr)
    walk = make_walk(params)
    data = walk_bytes(walk, command_line(params, out.name))
    parse_motion(data, source=str(out))  # what we write must pass the reader's validation
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_bytes(data)
    tmp.replace(out)
    print(f"wrote {out} ({len(data)} bytes, IK error {walk.ik_error * 1e3:.3f} mm)", file=sys.stderr)
    return 0
