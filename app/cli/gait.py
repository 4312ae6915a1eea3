"""``counterbalance gait``: generate a walk and write it as a motion file."""

from __future__ import annotations

import argparse
import shlex
import sys
from dataclasses import replace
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
    ("--foot-y", "foot_y", float, "lateral offset of each foot from the midline [m]"),
    ("--via-dt", "via_dt", float, "spacing of the written via points [s]"),
)


def robot_defaults(robot: str | None = None) -> GaitParams:
    """The gait defaults of ``robot`` (QRIO if None): ``GaitParams`` with its description's
    overrides."""
    from sim.robots import robot_spec

    return GaitParams(**robot_spec(robot).gait)


def add_parser(sub) -> None:
    """Register the ``gait`` subcommand on an argparse subparsers object."""
    from app.cli.common import add_robot_argument

    defaults = GaitParams()
    p = sub.add_parser("gait", help="generate a walk (footsteps, LIPM preview control, whole-body IK) as via points")
    add_robot_argument(p)
    for flag, field, typ, text in _OPTIONS:
        default = getattr(defaults, field)
        p.add_argument(flag, dest=field, type=typ, default=None,
                       help=f"{text}; default {default} (QRIO; the robot's own otherwise)")
    p.add_argument("--no-preview", dest="preview", action="store_false",
                   help="plan the CoM as if balance were static (a dynamic fault)")
    p.add_argument("--no-torso", dest="torso", action="store_false", help="keep the torso joints at zero")
    p.add_argument("--interp", choices=("simple", "linear"), default=None,
                   help="how the walk plays (it records linear; joint speeds stay within the motors' "
                        "limits played so); default simple (QRIO; the robot's own otherwise: HOAP-2's linear)")
    p.add_argument("--out", help="motion file to write (default: the robot's motions/.../walk_tuned.xml)")


def params_from_args(args: argparse.Namespace) -> GaitParams:
    given = {field: getattr(args, field) for _, field, _, _ in _OPTIONS if getattr(args, field) is not None}
    if getattr(args, "interp", None) is not None:
        given["interp"] = args.interp
    return replace(robot_defaults(getattr(args, "robot", None)), **given, preview=args.preview,
                   torso=args.torso)


def command_line(params: GaitParams, out: str, robot: str | None = None) -> str:
    """The ``counterbalance gait`` command that reproduces ``params``, for the file's comment."""
    defaults = robot_defaults(robot)
    parts = ["counterbalance", "gait"] + (["--robot", robot] if robot else [])
    for flag, field, _, _ in _OPTIONS:
        value = getattr(params, field)
        if value != getattr(defaults, field):
            parts += [flag, repr(value) if isinstance(value, float) else str(value)]
    if not params.preview:
        parts.append("--no-preview")
    if not params.torso:
        parts.append("--no-torso")
    if params.interp != defaults.interp:
        parts += ["--interp", params.interp]
    parts += ["--out", out]
    return shlex.join(parts)


def run(args: argparse.Namespace) -> int:
    from app.cli.common import default_motion
    from sim.gait.generator import make_walk, walk_bytes
    from sim.motion import parse_motion

    params = params_from_args(args)  # ValueError names the parameter
    out = Path(args.out) if args.out else default_motion(args.robot, "walk_tuned.xml")
    print(f"planning {params.steps} steps of {params.step_length} m every {params.step_period} s ...",
          file=sys.stderr)
    walk = make_walk(params, args.robot)
    data = walk_bytes(walk, command_line(params, out.name, args.robot))
    parse_motion(data, source=str(out))  # what we write must pass the reader's validation
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_bytes(data)
    tmp.replace(out)
    print(f"wrote {out} ({len(data)} bytes, IK error {walk.ik_error * 1e3:.3f} mm)", file=sys.stderr)
    return 0
