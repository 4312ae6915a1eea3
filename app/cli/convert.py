"""``counterbalance convert IN OUT``: convert a motion between Webots ``.motion`` and Figure 4.1
XML, the direction given by the file extensions (``sim.motion.webots`` has the mapping).

Errors are raised (MotionError / ValueError, with one line naming the problem) for the
command line's central handler, which prints them and exits with status 2. The output is
written atomically: on any failure an existing OUT is left as it was.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

_KINDS = {".motion": "motion", ".xml": "xml"}


def add_parser(sub) -> None:
    """Register the ``convert`` subcommand on an argparse subparsers object."""
    from sim.robots import ROBOT_NAMES

    p = sub.add_parser("convert", help="convert a motion between Webots .motion and Figure 4.1 "
                                       "XML (direction by extension)")
    p.add_argument("input", metavar="IN", help="motion to read: a Webots .motion or a Figure 4.1 .xml")
    p.add_argument("output", metavar="OUT", help="file to write: .motion or .xml (replaced atomically)")
    p.add_argument("--interp", default=None,
                   help="for a .motion output: the interpolation the motion plays with here (default the one "
                        "it records, else simple); Webots plays straight lines, so any other is written as its "
                        "via points and samples between them within 0.5 mrad of it")
    p.add_argument("--robot", help=f"robot of a .motion input ({', '.join(ROBOT_NAMES)}); default: "
                                   "the one whose Webots motor names the header uses. For an .xml "
                                   "input the file's own robot is used, and --robot must agree")


def _kind(path: str, what: str) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in _KINDS:
        shown = f"unknown extension {suffix!r}" if suffix else "no extension"
        raise ValueError(f"{path}: {shown} for {what}; use .motion (Webots) or .xml (Figure 4.1)")
    return _KINDS[suffix]


def run(args: argparse.Namespace) -> int:
    from sim.motion import motion_to_bytes, parse_motion, read_motion, write_motion
    from sim.motion.webots import parse_webots_motion, read_webots_motion
    from sim.motion.webots_export import webots_motion_bytes, write_webots_motion
    from sim.robots import robot_spec

    in_kind, out_kind = _kind(args.input, "IN"), _kind(args.output, "OUT")
    if args.robot is not None:
        robot_spec(args.robot)  # ValueError naming the known robots
    if in_kind == "motion":
        motion = read_webots_motion(args.input, robot=args.robot)
    else:
        motion = read_motion(args.input)
        if args.robot is not None and args.robot != motion.robot:
            raise ValueError(f"{args.input}: --robot {args.robot} disagrees with the file's robot "
                             f"{motion.robot} (GLOBAL_DEF robot attribute); leave --robot out "
                             "for an .xml input")
    out = args.output
    if out_kind == "motion":
        from sim.interpolate import METHODS

        interp = args.interp or motion.interp or "simple"
        if interp not in METHODS:
            raise ValueError(f"unknown interpolation {interp!r}; choose one of {', '.join(METHODS)}")
        data = webots_motion_bytes(motion, interp=interp)
        parse_webots_motion(data, robot=motion.robot, source=out)  # what we write must read back
        write_webots_motion(motion, out, interp=interp)
        rows = data.count(b"\n") - 1
        motors = data.split(b"\n", 1)[0].count(b",") - 1
        how = ("its via points" if interp == "linear" else
               f"{interp} sampled for Webots' straight lines")
        what = f"Webots .motion, {rows} poses ({how}), {motors} motors"
    else:
        parse_motion(motion_to_bytes(motion), source=out)  # what we write must read back
        write_motion(motion, out)
        points = sum(seq.n_points for seq in motion.sequences)
        start = " + START_POSE" if motion.start_pose else ""
        what = (f"Figure 4.1 XML, {len(motion.sequences)} SEQ{'s' if len(motion.sequences) != 1 else ''}, "
                f"{points} via points{start}")
    print(f"wrote {out} ({what}, {len(motion.joints)} joints, robot {motion.robot})",
          file=sys.stderr)
    return 0
