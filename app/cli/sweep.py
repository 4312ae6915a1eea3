"""``counterbalance sweep``: a grid (or a random sample) of runs or experiments, on this machine's
cores or a Ray cluster, resumable, with a robustness map.

    counterbalance sweep --motion motions/walk.xml --kind experiment \\
        --slope 0:0.06:10 --wind=-2:0:10 --joints back_1,back_2 --out sweeps/slope_wind

Swept flags take a comma list (``0,0.02``) or ``start:stop:count`` (both ends included); a flag
with one value fixes that field. ``--config FILE.toml`` gives the same as a file (flags win)::

    kind = "experiment"
    motion = "motions/walk.xml"
    [axes]
    slope = "0:0.06:10"
    wind_x = [-2.0, -1.0, 0.0]
    joints = "back_1,back_2;back_1"
"""

from __future__ import annotations

import argparse
import hashlib
import json
import signal
import sys
from pathlib import Path
from typing import Any

from app import extras
from app.cli.common import UsageError
from app.jobs.sweep_run import definition, execute
from app.jsonsafe import dumps
from sim import sweep as sw
from sim.robots import DEFAULT_ROBOT

# swept flag -> (axis, type)
_SCALARS = (("--slope", "slope", float), ("--wind", "wind_x", float), ("--wind-y", "wind_y", float),
            ("--alpha", "alpha", float), ("--iterations", "iterations", int), ("--zeta", "zeta", float),
            ("--step-length", "step_length", float), ("--step-period", "step_period", float),
            ("--sway", "sway", float), ("--zmp-offset", "zmp_offset", float))


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help="run a grid of runs or experiments (local cores or Ray) and map the results")
    p.add_argument("--config", metavar="FILE.toml", help="the sweep as a TOML file (flags override it)")
    p.add_argument("--motion", metavar="FILE", help="the motion every cell plays (Figure 4.1 XML)")
    p.add_argument("--gait", metavar="K=V,...", help="generate the walk instead (sim.gait.plan.GaitParams fields); "
                                                    "its step length, period, sway, ZMP offset can be swept")
    for flag, axis, _typ in _SCALARS:
        p.add_argument(flag, dest=axis, metavar="VALUES", help=f"{axis}: comma list or start:stop:count")
    p.add_argument("--wind-mode", choices=("force", "aero"), help="the wind's mode (default force)")
    p.add_argument("--joints", metavar="A,B;C", help="joint sets to correct, ';' between sets (default back_1,back_2)")
    p.add_argument("--jacobian", metavar="MODES", help="Jacobian mode(s), comma list (default table-analytic)")
    p.add_argument("--method", metavar="METHODS", help="corrector(s): thesis, optimize, or both as a comma list "
                                                       "(default thesis)")
    p.add_argument("--kind", choices=sw.KINDS, help="each cell a regular run or a whole experiment (default experiment)")
    p.add_argument("--sample", type=int, metavar="N", help="run N cells drawn at random from the grid")
    p.add_argument("--seed", type=int, default=None, help="the random sample's seed (default 0)")
    p.add_argument("--backend", choices=("local", "ray"), help="where the cells run (default local: every core)")
    p.add_argument("--workers", type=int, help="local worker processes (default: every core)")
    p.add_argument("--ray-address", default=None, help="Ray cluster address; 'auto' (default) joins one "
                                                      "running here or starts a local one")
    p.add_argument("--out", metavar="DIR", help="the sweep's folder (default workspace/sweeps/<digest>); "
                                                "the same folder again resumes the sweep")
    p.add_argument("--map", metavar="PNG", help="the robustness map's file (default DIR/map.png)")
    p.add_argument("--json", action="store_true", help="print the rows as JSON at the end")


def _load_toml(path: str) -> dict:
    import tomllib

    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise UsageError(f"{path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{path}: not TOML: {exc}") from None


def _axis_values(name: str, raw, typ) -> tuple:
    try:
        if name in ("jacobian", "interp", "wind_mode", "method"):  # names, not numbers
            values = tuple(v.strip() for v in (raw.split(",") if isinstance(raw, str) else raw) if v.strip())
            if not values:
                raise ValueError(f"{raw!r}: no values")
            return values
        if name == "joints":
            return sw.parse_joint_sets(raw if isinstance(raw, str) else ";".join(raw))
        if isinstance(raw, (list, tuple)):
            return sw.parse_values(",".join(str(v) for v in raw), typ)
        return sw.parse_values(str(raw), typ)
    except ValueError as exc:
        raise UsageError(f"{name}: {exc}") from None


def build_sweep(args: argparse.Namespace) -> tuple[sw.Sweep, dict]:
    """The sweep the flags (and ``--config``) describe, and the other options."""
    from sim.checks import SpecError
    from sim.counterbalance import CorrectionConfig
    from sim.environment import Environment
    from sim.spec import RunSpec

    conf = _load_toml(args.config) if args.config else {}
    unknown = sorted(set(conf) - {"kind", "motion", "gait", "axes", "settings", "wind_mode", "sample", "seed",
                                  "backend", "workers", "ray_address", "out", "map"})
    if unknown:
        raise UsageError(f"{args.config}: unknown key {unknown[0]!r}")
    opt = {k: conf.get(k) for k in ("backend", "workers", "ray_address", "out", "map")}
    for k in opt:
        if getattr(args, k, None) is not None:
            opt[k] = getattr(args, k)
    axes = _axes(args, conf)
    name, robot, motion_xml, gait = _played(args, conf)
    settings = dict(conf.get("settings", {}))
    try:
        from sim.robots import robot_spec

        defaults = CorrectionConfig(joints=robot_spec(robot).role("torso"))
        base = RunSpec(motion=name, robot=robot,
                       environment=Environment(wind_mode=args.wind_mode or conf.get("wind_mode", "force")),
                       settings=defaults.with_changes(settings) if settings else defaults)
        sweep = sw.Sweep(kind=args.kind or conf.get("kind", "experiment"), base=base, axes=tuple(axes),
                         motion_xml=motion_xml, gait=gait,
                         sample=args.sample if args.sample is not None else conf.get("sample"),
                         seed=args.seed if args.seed is not None else conf.get("seed", 0))
        cells = sweep.cells()  # every cell's spec is checked here
    except (SpecError, ValueError, TypeError) as exc:
        raise UsageError(str(exc)) from None
    return sweep, {**opt, "cells": cells}


def _axes(args: argparse.Namespace, conf: dict) -> list[sw.Axis]:
    """The swept axes: the config's ``[axes]`` with the flags' values over them."""
    axes_raw = dict(conf.get("axes", {}))
    types = {axis: typ for _, axis, typ in _SCALARS}
    for _, axis, _ in _SCALARS:
        if getattr(args, axis) is not None:
            axes_raw[axis] = getattr(args, axis)
    if args.joints is not None:
        axes_raw["joints"] = args.joints
    if args.jacobian is not None:
        axes_raw["jacobian"] = args.jacobian
    if args.method is not None:
        axes_raw["method"] = args.method
    axes = []
    for name, raw in axes_raw.items():
        if name not in sw.AXES:
            raise UsageError(f"axes: {name!r} is not a field a sweep can vary ({', '.join(sw.AXES)})")
        axes.append(sw.Axis(name, _axis_values(name, raw, types.get(name, float))))
    return axes


def _played(args: argparse.Namespace, conf: dict) -> tuple[str, str, str, dict | None]:
    """What every cell plays: (its name, the robot, the motion's XML or "", the gait's parameters
    or None): ``--motion`` (default motions/walk.xml) or ``--gait``."""
    motion_path = args.motion or conf.get("motion")
    gait_text = args.gait if args.gait is not None else conf.get("gait")
    if motion_path and gait_text is not None:
        raise UsageError("give --motion or --gait, not both")
    if gait_text is not None:
        return "gait", DEFAULT_ROBOT, "", _gait(gait_text)
    motion_path = motion_path or str(Path(__file__).resolve().parents[2] / "motions" / "walk.xml")
    try:
        motion_xml = Path(motion_path).read_text(encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"{motion_path}: {exc.strerror}") from None
    from app.cli.common import motion_name
    from sim.motion import parse_motion

    robot = parse_motion(motion_xml, source=motion_path).robot  # a bad file fails here, not in every cell
    return motion_name(motion_path), robot, motion_xml, None


def _gait(text) -> dict:
    from dataclasses import asdict

    from sim.gait.plan import GaitParams

    pairs = text if isinstance(text, dict) else dict(
        (kv.split("=", 1) if "=" in kv else (kv, ""))  # type: ignore[misc]  # a [key, value] list
        for kv in str(text).split(",") if kv.strip())
    fields = asdict(GaitParams())
    out: dict[str, Any] = {}
    for k, v in pairs.items():
        k = k.strip()
        if k not in fields:
            raise UsageError(f"gait: unknown parameter {k!r}; the parameters are {', '.join(fields)}")
        try:
            out[k] = type(fields[k])(v) if fields[k] is not None and not isinstance(fields[k], bool) else float(v)
        except ValueError:
            raise UsageError(f"gait: {k}={v!r} is not a number") from None
    try:
        GaitParams(**out)
    except (ValueError, TypeError) as exc:
        raise UsageError(f"gait: {exc}") from None
    return out


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    from app.jobs.backends import backend as make_backend

    sweep, opt = build_sweep(args)
    cells = opt["cells"]
    out = Path(opt["out"]) if opt["out"] else Path("workspace") / "sweeps" / hashlib.sha256(
        json.dumps(definition(sweep), sort_keys=True).encode()).hexdigest()[:12]
    try:
        from app.jobs.backends import cell_bytes

        per_cell = cell_bytes(sweep.kind, sweep.longest_s())
        backend = make_backend(opt["backend"] or "local", workers=opt["workers"],
                               address=opt["ray_address"] or "auto", cell_memory=per_cell)
    except RuntimeError as exc:
        raise UsageError(str(exc)) from None
    workers = (f" ({backend.workers} workers, up to {per_cell / 1e6:.0f} MB a cell)"
               if backend.name == "local" else "")
    print(f"sweep: {len(cells)} cells ({' x '.join(str(n) for n in sweep.shape) or '1'}), kind {sweep.kind}, "
          f"backend {backend.name}{workers}, folder {out}", file=sys.stderr)
    previous = signal.signal(signal.SIGTERM, _interrupt)  # a kill stops it as Ctrl-C does
    try:
        rows, complete = execute(sweep, cells, out, backend)
    finally:
        signal.signal(signal.SIGTERM, previous)
    failed = sum(r["status"] == "failed" for r in rows)
    if len([a for a in sweep.axes if len(a.values) > 1]) in (1, 2) and rows:
        from app.sweep_figures import robustness_map

        png = Path(opt["map"]) if opt["map"] else out / "map.png"
        if robustness_map(sweep, rows, png) is not None:
            print(f"map: {png}", file=sys.stderr)
        else:
            print(extras.skipped(extras.FIGURES, "map.png"), file=sys.stderr)
    if rows and not extras.has(extras.PARQUET):
        print(extras.skipped(extras.PARQUET, "results.parquet"), file=sys.stderr)
    if args.json:
        print(dumps(rows, indent=2))
    else:
        print(f"{len(rows)} of {len(cells)} cells in {out / 'results.csv'} ({failed} failed)")
    if not complete:
        print("counterbalance: stopped; the same command goes on where it stopped", file=sys.stderr)
        return 130
    return 0
