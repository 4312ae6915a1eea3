"""``counterbalance suggest MOTION``: which joints to correct. Ranks joint sets by their score
(``sim.suggest``: the share of the flagged steps' ZMP corrections their Jacobian columns can
deliver within a step's clip and their joint limits), then verifies the best few and the
thesis' torso pair by running the whole counterbalance on each (a small sweep on this machine's
cores) and prints the predicted rank beside the measured one."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app.cli.common import UsageError, finite
from app.jsonsafe import dumps


def add_parser(sub) -> None:
    p = sub.add_parser("suggest", help="rank joint sets for correction, then verify the best by running them")
    p.add_argument("motion", help="motion file (Figure 4.1 XML)")
    p.add_argument("--wind", nargs=3, type=finite, metavar=("FX", "FY", "FZ"), default=(0.0, 0.0, 0.0),
                   help="constant force on the trunk [N]")
    p.add_argument("--slope", type=finite, default=0.0, help="ground slope [rad], downhill positive")
    p.add_argument("--max-joints", type=int, default=2, help="largest set size (default 2)")
    p.add_argument("--candidates", help="comma-separated joints to choose from (default every joint but the head's)")
    p.add_argument("--verify", type=int, default=4, help="best sets to verify by running (default 4; 0: none)")
    p.add_argument("--iterations", type=int, default=5, help="most compensation iterations when verifying")
    p.add_argument("--workers", type=int, help="processes for the verification (default: every core)")
    p.add_argument("--json", action="store_true", help="print the ranking and the verification as JSON")


def run(args: argparse.Namespace) -> int:
    """Rank the joint sets, verify the best, print both (a table, or JSON with ``--json``)."""
    from app.cli.common import motion_name
    from app.jobs.suggestions import progress_line, rank, report, verify_best

    motion, xml, env, settings, sets = _inputs(args)
    if args.verify < 0:
        raise UsageError("--verify must be 0 or more")
    need, ranked = rank(motion, env, settings, sets)
    if not ranked:
        print(f"no flagged steps: the run ({need.run.summary.fzmp_episodes} FZMP episodes, fell "
              f"{need.run.summary.fell}) asks for no correction, so there is nothing to rank")
        return 0
    print(f"{len(need.dp)} flagged steps ask for corrections; {len(sets)} joint sets scored", file=sys.stderr)
    found = verify_best(need, ranked, motion, xml, motion_name(args.motion), env, settings, verify=args.verify,
                        workers=args.workers, on_verified=progress_line)
    if found.verified:
        print(file=sys.stderr)
    out = {"motion": args.motion, "wind": list(args.wind), "slope": args.slope, **report(found, args.verify)}
    if args.json:
        print(dumps(out, indent=2))
        return 0
    _print_tables(found, out, args.iterations)
    return 0


def _inputs(args: argparse.Namespace) -> tuple:
    """The motion, its XML, the environment, the settings and the joint sets the flags give."""
    from sim import suggest as sg
    from sim.counterbalance import CorrectionConfig
    from sim.environment import Environment
    from sim.motion import parse_motion

    try:
        xml = Path(args.motion).read_text(encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"{args.motion}: {exc.strerror}") from None
    motion = parse_motion(xml, source=args.motion)
    try:
        env = Environment(wind=tuple(args.wind), slope=args.slope)
        settings = CorrectionConfig(iterations=args.iterations)
        candidates = tuple(j.strip() for j in args.candidates.split(",") if j.strip()) if args.candidates \
            else sg.default_candidates(motion.robot)
        sets = sg.candidate_sets(candidates, args.max_joints, motion.robot)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return motion, xml, env, settings, sets


def _print_tables(found, out: dict, iterations: int) -> None:
    """The ranking's best 10 and the verification as text tables."""
    reg = found.need.run.summary
    print(f"regular run: {reg.fzmp_episodes} FZMP episodes, fell {reg.fell}; score = share of the asked-for ZMP "
          "correction a set can deliver within max_step and its joint limits")
    print(f"{'rank':>4}  {'joints':<34} {'score':>6} {'resid':>6} {'cond':>6} {'room':>5}")
    for k, r in enumerate(found.ranked[:10], 1):
        print(f"{k:>4}  {','.join(r.joints):<34} {r.score:6.3f} {r.residual:6.3f} {r.conditioning:6.3f} {r.headroom:5.2f}")
    if found.verified:
        print(f"\nverified (the whole counterbalance, {iterations} iterations at most):")
        print(f"{'joints':<34} {'predicted':>9} {'measured':>8}  actual episodes, fell")
        for v in out["verified"]:
            m = v["measured_rank"] if v["measured_rank"] is not None else "failed"
            print(f"{','.join(v['joints']):<34} {v['predicted_rank']:>9} {m:>8}  "
                  f"{v['actual_fzmp_episodes']}, {v['actual_fell']}" + (f"  ({v['error']})" if v["error"] else ""))
