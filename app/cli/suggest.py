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


def _measured_key(row: dict) -> tuple:
    """Better first: did not fall, fewer FZMP episodes, fewer flagged steps."""
    return (bool(row["actual_fell"]), row["actual_fzmp_episodes"], row["actual_fzmp_steps"])


def run(args: argparse.Namespace) -> int:
    from app.cli.common import motion_name
    from app.jobs.backends import LocalBackend
    from sim import suggest as sg
    from sim import sweep as sw
    from sim.counterbalance import CorrectionConfig
    from sim.environment import Environment
    from sim.motion import parse_motion
    from sim.runner import RunConfig
    from sim.spec import RunSpec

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
    if args.verify < 0:
        raise UsageError("--verify must be 0 or more")
    need = sg.demand(motion, RunConfig(environment=env), settings)
    ranked = sg.rank(need, sets, settings.max_step, settings.legs)
    if not ranked:
        print(f"no flagged steps: the run ({need.run.summary.fzmp_episodes} FZMP episodes, fell "
              f"{need.run.summary.fell}) asks for no correction, so there is nothing to rank")
        return 0
    print(f"{len(need.dp)} flagged steps ask for corrections; {len(sets)} joint sets scored", file=sys.stderr)
    verify = [r.joints for r in ranked[:args.verify]]
    from sim.robots import robot_spec

    thesis = robot_spec(motion.robot).role("torso")  # the thesis' choice: the torso's joints
    if args.verify and thesis not in verify:
        verify.append(thesis)
    measured: dict[tuple, dict] = {}
    if verify:
        base = RunSpec(motion=motion_name(args.motion), environment=env, robot=motion.robot,
                       settings=settings.with_changes({"joints": thesis}))
        sweep = sw.Sweep("experiment", base, (sw.Axis("joints", tuple(verify)),), motion_xml=xml)
        cells = sweep.cells()
        by_key = {c.key("experiment", xml): c for c in cells}
        tasks = [(k, ("experiment", c.spec.to_dict(), None, xml)) for k, c in by_key.items()]

        def done(key, result, error):
            cell = by_key[key]
            measured[cell.values["joints"]] = sw.row(cell, "experiment", result, error)
            print(f"\rverified {len(measured)}/{len(cells)}", end="", file=sys.stderr, flush=True)

        LocalBackend(args.workers).map(tasks, done)
        print(file=sys.stderr)
    ok = [s for s in verify if measured.get(s, {}).get("status") == "done"]
    order = sorted(ok, key=lambda s: _measured_key(measured[s]))
    predicted = {r.joints: k + 1 for k, r in enumerate(ranked)}
    scores = {r.joints: r for r in ranked}
    report = {
        "motion": args.motion, "wind": list(args.wind), "slope": args.slope, "flagged_steps": len(need.dp),
        "regular": need.run.summary.to_dict(),
        "ranking": [{"joints": list(r.joints), "score": round(r.score, 4), "residual": round(r.residual, 4),
                     "conditioning": round(r.conditioning, 4), "headroom": round(r.headroom, 4)}
                    for r in ranked[:max(10, args.verify)]],
        "verified": [{"joints": list(s), "predicted_rank": predicted[s], "score": round(scores[s].score, 4),
                      "measured_rank": order.index(s) + 1 if s in order else None,
                      "actual_fzmp_episodes": measured[s].get("actual_fzmp_episodes"),
                      "actual_fell": measured[s].get("actual_fell"), "error": measured[s].get("error") or None}
                     for s in verify if s in measured],
    }
    if args.json:
        print(dumps(report, indent=2))
        return 0
    reg = need.run.summary
    print(f"regular run: {reg.fzmp_episodes} FZMP episodes, fell {reg.fell}; score = share of the asked-for ZMP "
          "correction a set can deliver within max_step and its joint limits")
    print(f"{'rank':>4}  {'joints':<34} {'score':>6} {'resid':>6} {'cond':>6} {'room':>5}")
    for k, r in enumerate(ranked[:10], 1):
        print(f"{k:>4}  {','.join(r.joints):<34} {r.score:6.3f} {r.residual:6.3f} {r.conditioning:6.3f} {r.headroom:5.2f}")
    if verify:
        print(f"\nverified (the whole counterbalance, {args.iterations} iterations at most):")
        print(f"{'joints':<34} {'predicted':>9} {'measured':>8}  actual episodes, fell")
        for v in report["verified"]:
            m = v["measured_rank"] if v["measured_rank"] is not None else "failed"
            print(f"{','.join(v['joints']):<34} {v['predicted_rank']:>9} {m:>8}  "
                  f"{v['actual_fzmp_episodes']}, {v['actual_fell']}" + (f"  ({v['error']})" if v["error"] else ""))
    return 0
