"""``counterbalance experiment``: the chapter 5 experiments (or a custom one), from one command."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from app import extras
from app.cli.common import UsageError, finite
from app.jsonsafe import dumps
from sim.counterbalance import JACOBIAN_MODES
from sim.robots import DEFAULT_ROBOT


def add_parser(sub) -> None:
    from sim.experiments import PRESETS

    p = sub.add_parser("experiment", help="run the ZMP Jacobian Counterbalance on a chapter 5 preset or a motion")
    p.add_argument("name", nargs="?", help=f"preset: {', '.join(PRESETS)}, or 'all' for the four of chapter 5")
    p.add_argument("--iterations", type=int, default=5, help="most compensation iterations (default 5)")
    p.add_argument("--alpha", type=finite, default=0.5, help="fraction of each correction taken (default 0.5)")
    p.add_argument("--jacobian", default="table-analytic", help=f"one of {', '.join(JACOBIAN_MODES)}")
    p.add_argument("--method", default="thesis", help="the corrector: thesis (Figure 4.5's loop) or optimize "
                                                      "(CMA-ES over offset curves of the whole motion)")
    p.add_argument("--budget", type=int, help="optimize: most runs of the search (default 300)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="any other correction setting (GET /api/settings), e.g. --set curve=time; repeatable")
    p.add_argument("--backend", choices=("local", "processes", "ray"), default="local",
                   help="optimize: where each population runs (local threads; local worker processes, "
                        "kept for the whole search: faster on several cores; or Ray: --ray-address)")
    p.add_argument("--ray-address", default="auto", help="optimize --backend ray: the cluster ('auto': here)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--out", metavar="DIR", help="write the corrected motion, corrections, CSVs and figures here")
    p.add_argument("--motion", help="a motion file instead of a preset (Figure 4.1 .xml or Webots .motion)")
    p.add_argument("--joints", help="comma-separated joints to correct (with --motion)")
    p.add_argument("--wind", nargs=3, type=finite, metavar=("FX", "FY", "FZ"), default=(0.0, 0.0, 0.0))
    p.add_argument("--slope", type=finite, default=0.0)
    from app.cli.common import add_push_argument, add_robot_argument

    add_push_argument(p)
    add_robot_argument(p)


def _settings(args: argparse.Namespace) -> dict:
    """``--budget`` and every ``--set FIELD=VALUE`` as settings changes (values read as JSON,
    else as text: ``--set curve=time``, ``--set knots=6``, ``--set warm_start=false``)."""
    import json

    changes = {} if args.budget is None else {"budget": args.budget}
    for item in args.set:
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            raise UsageError(f"--set {item!r}: give FIELD=VALUE")
        try:
            value = json.loads(text)
        except ValueError:
            value = text
        changes[name.strip()] = value
    return changes


def _line(d: dict) -> str:
    reg, act = d["regular"], d["actual"]
    robot = "" if d.get("robot", DEFAULT_ROBOT) == DEFAULT_ROBOT else f" ({d['robot']})"
    steps = (f"{len(d['generations'])} generations, {d['runs']} runs" if "generations" in d
             else f"{len(d['iterations'])} iterations")
    added = f", joints added {','.join(d['added_joints'])}" if d.get("added_joints") else ""
    line = (f"{d['name']}{robot}: {reg['fzmp_episodes']} -> {act['fzmp_episodes']} FZMP episodes "
            f"({reg['fzmp_steps']} -> {act['fzmp_steps']} steps), edge {reg['edge_time_s']} -> "
            f"{act['edge_time_s']} s, tilt {reg['max_sole_tilt_deg']} -> {act['max_sole_tilt_deg']} deg, "
            f"fell {act['fell']}, {steps}{added}, {d['wall_time_s']:.1f} s")
    held = {k: v for k, v in (d.get("held_offset_rad") or {}).items() if v}
    if held:
        line += "; held lean " + ", ".join(f"{k} {v:+.3f} rad" for k, v in held.items())
    for joint, c in (d.get("held_clipped") or {}).items():
        line += (f"; {joint}'s lean cut at its limit {c['limit_rad']:+.4f} rad "
                 f"(asked {c['requested_rad']:+.3f})")
    return line


def run(args: argparse.Namespace) -> int:
    """Play the preset(s) or the motion as experiments; print each result's line (or JSON)."""
    from app.jobs.batch_runners import ProcessRunner
    from sim.counterbalance import CorrectionConfig

    if args.jacobian not in JACOBIAN_MODES:
        raise UsageError(f"unknown Jacobian mode {args.jacobian!r}; choose one of {', '.join(JACOBIAN_MODES)}")
    changes = _settings(args)
    try:
        base = CorrectionConfig(iterations=args.iterations, alpha=args.alpha, jacobian=args.jacobian,
                                method=args.method).with_changes(changes)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    batches = _batches(args)
    runs = _runs(args, base, changes)
    results: list[dict] = []
    if args.out and not extras.has(extras.FIGURES):
        print(extras.skipped(extras.FIGURES, "the figures (PNG)"), file=sys.stderr)
    try:
        _run_all(runs, args, batches, results)
    finally:
        if isinstance(batches, ProcessRunner):
            batches.close()
    if args.json:
        print(dumps(results[0] if len(results) == 1 else results, indent=2))
    else:
        for d in results:
            print(_line(d))
    return 0


def _batches(args: argparse.Namespace) -> Any:
    """Where the optimiser's populations run (``--backend``; None: this machine's threads)."""
    from app.jobs.batch_runners import ProcessRunner

    if args.backend == "processes":
        return ProcessRunner()  # its workers start with the first population
    if args.backend == "ray":
        from app.jobs.batch_runners import RayRunner

        try:
            return RayRunner(args.ray_address)
        except RuntimeError as exc:
            raise UsageError(str(exc)) from None
    return None


def _runs(args: argparse.Namespace, base, changes: dict) -> list[tuple]:
    """The (spec, motion) pairs to play: ``--motion`` with ``--joints``, or the named preset(s)
    on the ``base`` settings, the user's ``changes`` (``--set``, ``--budget``) on top of what the
    preset or the motion sets: an explicit ``--set interp`` wins over the interpolation the motion
    records (HOAP-2's walks, a Webots .motion: linear), as the API's overrides do."""
    from dataclasses import replace

    from sim.environment import Environment
    from sim.experiments import CHAPTER5, presets
    from sim.motion import read_motion
    from sim.spec import RunSpec

    if args.motion:
        if args.name:
            raise UsageError("give a preset name or --motion, not both")
        if not args.joints:
            raise UsageError("--motion needs --joints a,b,...")
        from app.cli.common import motion_name, pushes_of, read_any_motion

        motion = read_any_motion(args.motion, robot=args.robot)  # .xml or a Webots .motion
        try:
            spec = RunSpec(motion=motion_name(args.motion), robot=motion.robot,
                           environment=Environment(wind=tuple(args.wind), slope=args.slope,
                                                   pushes=pushes_of(args.push)),
                           settings=base.with_changes(
                               {"joints": [j.strip() for j in args.joints.split(",") if j.strip()],
                                "interp": changes.get("interp") or motion.interp or base.interp}))
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        return [(spec, motion)]
    if args.push:
        raise UsageError("--push goes with --motion (a preset plays its own environment)")
    if args.joints or any(item.partition("=")[0].strip() == "joints" for item in args.set):
        # a preset's joints are its experiment's (Preset.spec): a user's would be dropped unseen
        raise UsageError("a preset corrects its own joints: --joints and --set joints go with --motion")
    table = presets(args.robot)
    names: tuple[str, ...]
    if args.name == "all":
        names = CHAPTER5
    elif args.name in table:
        names = (args.name,)
    else:
        raise UsageError(f"unknown experiment {args.name!r}; presets are {', '.join(table)}, or 'all'")
    try:
        specs = [table[n].spec(base) for n in names]  # its joints and recorded interpolation
        specs = [replace(sp, settings=sp.settings.with_changes(changes)) for sp in specs]
        return [(sp, read_motion(table[n].motion_path)) for sp, n in zip(specs, names, strict=True)]
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _run_all(runs, args, batches, results: list) -> None:
    """Play each (spec, motion) of ``runs``, saving it as ``args.out`` says; its result appended
    to ``results``."""
    from app.experiment_files import run_and_save

    for spec, motion in runs:
        name = spec.preset or spec.motion
        out = Path(args.out) / name if args.out and len(runs) > 1 else (Path(args.out) if args.out else None)

        def progress(fraction, iteration=0, fzmp_count=0, _name=name):
            print(f"\r{_name}: {fraction * 100:5.1f}%  iteration {iteration}  FZMP episodes {fzmp_count}   ",
                  end="", file=sys.stderr, flush=True)

        exp = run_and_save(spec, motion, out_dir=out, progress=progress, runs=batches)
        print(file=sys.stderr)
        results.append(exp.to_dict())
