"""``counterbalance bench``: what the physics step costs and what our code adds to it.

Measured in one process (the experiments in two worker processes), as ratios where a ratio fits:

- ``mj_step_per_s``: raw stepping of the default walk's targets (set ctrl, mj_step), the limit,
  on the project's model (its balance sensors, ``sim.sensors``, are evaluated in every step);
  ``mj_step_bare_per_s`` the same on the model less its sensors;
- ``regular_ratio``: a regular run of walk.xml (balance measures every step) over raw stepping
  of as many steps (settling included on both sides), fastest of 3; ``regular_ratio_bare`` over
  the raw stepping of the model without sensors;
- ``learning_ratio``: a learning run (3 selected joints) over the same raw stepping, per way of
  obtaining J (``analytic``, ``rollout``);
- ``batch_speedup``: 8 walks (head winds 0 to -1.75 N) by ``sim.engine.batch.run_batch`` on 2
  threads against 1, and ``batch_steps_per_s`` the recorded steps a second on 2;
- ``run_memory_mb``: the peak of Python-tracked memory (numpy's included) during a regular run,
  of walk.xml (13.5 s: ``walk``) and of a 60 s stand (``long_60s``);
- ``exp1_wall_s``, ``all_experiments_wall_s`` (exp1..exp4 on both cores);
- ``optimize_runs_per_s``: runs a second of the optimiser (``--method optimize``) on exp2 (the
  preset the thesis loop leaves as it was, so the search runs), everything it plays counted
  (regular, warm start, probe, generations, actual), over its wall time; ``optimize_wall_s``
  that time; ``optimize_population_speedup``: one population (13 candidates of exp2's curves)
  on 2 threads against 1; ``optimize_population_speedup_processes`` the same population on 2
  kept worker processes (``app.jobs.batch_runners.ProcessRunner``, started before) against 1
  thread; each the median of ``POPULATION_REPEATS`` timings, the three ways taken in turn (one
  timing of a few seconds swings by 20% on this machine);
- ``worker_start_ms``: from asking for a job-pool worker (``app.jobs.pool.Worker``) to the result
  of its first task, ``app.jobs.zygote.warm_up`` (the imports of a job and 20 steps: ready to
  run at full speed): ``forked`` by this process's zygote (started before; median of 5),
  ``plain`` a fresh interpreter (median of 3);
- ``view_fps``: scene updates per second the viser server sustains for our scene and overlays
  (pose + one ``server.atomic()`` with every overlay, no client connected, no frame pacing);
- ``api_p99_ms``: GET /api/jobs/{id} latency while a walk job runs (``python -m app.latency``);
- ``api_load``: the API and the view under load (``python -m app.load``): 50 clients polling a
  running job at 10 Hz for 30 s with SSE clients on its events and frames (``p50_ms``, ``p99_ms``,
  ``max_ms``, ``errors``, ``frames_per_s`` a client receives while a run streams,
  ``frames_per_s_job`` over the whole job with the pauses between its runs), and the same with 5
  pollers (``p99_ms_5``);
- ``api_view_load``: the poll mix of open views while experiments run (``python -m app.load
  --routes session,jobs --job experiment``): 50 clients at 10 Hz alternating ``GET /api/session``
  and ``GET /api/jobs`` (a history of 100 jobs) for 30 s, beside the events and frames clients
  (``p50_ms``, ``p99_ms``, ``max_ms``, ``errors``, ``served_share`` of the 500 requests a second
  offered, ``p99_ms_by_route``, ``frames_per_s``). Target: p99 <= 100 ms, >= 95 % served.
- ``robot``: the robot all of it ran on (``--robot``, QRIO by default).

``--quick`` shortens everything (a 2-step walk, one iteration, fewer frames and requests): a
smoke run whose figures are not the benchmark's. ``measure`` times, ``figures`` assembles.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from app.jsonsafe import dumps

if TYPE_CHECKING:  # mujoco and numpy are imported where they are used: `counterbalance --help`
    import numpy as np  # loads this module

ROOT = Path(__file__).resolve().parents[2]


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="measure the per-step cost, experiment wall times, view and API rates")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--quick", action="store_true", help="a reduced run that only checks the keys")
    from app.cli.common import add_robot_argument

    add_robot_argument(p)


def _motion(quick: bool, robot: str | None = None):
    from app.cli.common import default_motion
    from sim.motion import PlayItem, read_motion

    walk = read_motion(default_motion(robot))
    if quick:
        walk = replace(walk, play=(PlayItem("FIRST_STEP"), PlayItem("LAST_STEP")))
    return walk


def _raw_seconds(robot, q: np.ndarray, settle: int) -> float:
    import mujoco

    model = robot.model
    data = mujoco.MjData(model)
    robot.place(data, q[0])
    t0 = time.perf_counter()
    for _ in range(settle):
        mujoco.mj_step(model, data)
    for row in q:
        data.ctrl[:] = row
        mujoco.mj_step(model, data)
    return time.perf_counter() - t0


def _bare_raw_seconds(q: np.ndarray, settle: int, name: str | None = None) -> float:
    """:func:`_raw_seconds` on the model without its sensors."""
    import mujoco

    from sim.robot import Robot
    from sim.robots import robot_spec

    spec = mujoco.MjSpec.from_file(str(robot_spec(name).model_path))
    for sensor in list(spec.sensors):
        spec.delete(sensor)
    robot = Robot.load(0.0, name)
    robot.model = spec.compile()
    return _raw_seconds(robot, q, settle)


def _batch(motion, quick: bool) -> tuple[float, float]:
    """(speedup of 2 threads over 1, steps a second on 2) for 8 walks in head winds."""
    from sim.engine.batch import run_batch
    from sim.environment import Environment
    from sim.runner import RunConfig

    items = [(motion, RunConfig(environment=Environment(wind=(-0.25 * k, 0.0, 0.0)))) for k in range(8)]
    wall = {}
    for threads in (1, 2):
        t0 = time.perf_counter()
        results = run_batch(items, threads=threads)
        wall[threads] = time.perf_counter() - t0
    steps = sum(r.summary.steps for r in results)
    return wall[1] / wall[2], steps / wall[2]


def _peak_mb(motion) -> float:
    """Peak of tracemalloc-tracked memory [MB] while ``motion`` runs."""
    import tracemalloc

    from sim.runner import run

    tracemalloc.start()
    try:
        run(motion)
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def _experiment(args) -> float:
    from sim.counterbalance import CorrectionConfig
    from sim.experiments import preset, run_experiment

    name, iterations, robot = args
    t0 = time.perf_counter()
    run_experiment(preset(name, robot).spec(CorrectionConfig(iterations=iterations)))
    return time.perf_counter() - t0


POPULATION_REPEATS = 5


def _optimize(quick: bool, robot: str | None) -> dict:
    """The optimiser's figures of the module docstring."""
    import numpy as np

    from sim.correct import LocalRunner, correct
    from sim.correct.curves import OffsetCurves, choose_form
    from sim.counterbalance import CorrectionConfig
    from sim.counterbalance.shaping import as_played, motion_trajectory
    from sim.experiments import preset
    from sim.motion import read_motion

    p = preset("exp2", robot)
    motion = _motion(quick, robot) if quick else read_motion(p.motion_path)
    spec = p.spec(CorrectionConfig(method="optimize", budget=20 if quick else 300))
    t0 = time.perf_counter()
    res = correct(spec, motion)
    wall = time.perf_counter() - t0
    traj, spans = motion_trajectory(motion)
    curves = OffsetCurves(traj, spec.settings.joints, choose_form("auto", spans, float(traj.times[-1])), 8, motion.robot)
    xs = np.random.default_rng(0).normal(0.0, 0.005, (4 if quick else 13, curves.size))
    items = [(as_played(curves.trajectory(x), spans, motion)[0], spec.run_config()) for x in xs]
    from app.jobs.batch_runners import ProcessRunner

    def timed(runner) -> float:
        t0 = time.perf_counter()
        runner.scores(items)
        return time.perf_counter() - t0

    one, two, procs = [], [], []
    with ProcessRunner(2) as processes:
        processes.scores(items[:2])  # started and warm, as through an optimisation
        for _ in range(1 if quick else POPULATION_REPEATS):
            one.append(timed(LocalRunner(1)))
            two.append(timed(LocalRunner(2)))
            procs.append(timed(processes))
    speedup = [a / b for a, b in zip(one, two, strict=True)]
    in_processes = [a / b for a, b in zip(one, procs, strict=True)]
    return {"optimize_runs_per_s": round(res.runs / wall, 2), "optimize_wall_s": round(wall, 1),
            "optimize_population_speedup": round(float(np.median(speedup)), 2),
            "optimize_population_speedup_processes": round(float(np.median(in_processes)), 2)}


def _worker_start(quick: bool) -> dict[str, float]:
    """``worker_start_ms`` of the module docstring."""
    import statistics

    from app.jobs.pool import Worker

    def started(fork: bool) -> float:
        t0 = time.perf_counter()
        w = Worker("app.jobs.zygote:warm_up", fork=fork)
        try:
            w.hand(("warm", ()))
            while (msg := w.read())[0] != "result":
                pass
            if msg[3] is not None:
                raise RuntimeError(f"a worker's first task failed: {msg[3]}")
            return (time.perf_counter() - t0) * 1000.0
        finally:
            w.stop()

    started(True)  # this process's zygote started and warm
    forked = [started(True) for _ in range(2 if quick else 5)]
    plain = [started(False) for _ in range(1 if quick else 3)]
    return {"forked": round(statistics.median(forked), 1), "plain": round(statistics.median(plain), 1)}


def _view_fps(frames: int) -> float:
    from app.main import view_update_rate  # the composition root: the one app module that knows web

    return view_update_rate(frames)


def _api_p99(requests: int) -> float:
    out = subprocess.run([sys.executable, "-m", "app.latency", "--requests", str(requests)], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    if out.returncode != 0:
        raise RuntimeError(f"app.latency failed: {out.stderr.strip().splitlines()[-1:]}")
    return float(json.loads(out.stdout.strip().splitlines()[-1])["p99_ms"])


def _load(pollers: int, seconds: float, *extra: str) -> dict:
    out = subprocess.run([sys.executable, "-m", "app.load", "--pollers", str(pollers), "--seconds", str(seconds),
                          *extra], cwd=ROOT, capture_output=True, text=True, timeout=600)
    if out.returncode != 0:
        raise RuntimeError(f"app.load failed: {out.stderr.strip().splitlines()[-1:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _api_load(quick: bool) -> dict:
    many = _load(50, 3.0 if quick else 30.0)
    few = _load(5, 3.0 if quick else 15.0)
    return {"p50_ms": many["p50_ms"], "p99_ms": many["p99_ms"], "max_ms": many["max_ms"],
            "errors": many["errors"] + few["errors"], "frames_per_s": many["frames_per_s"],
            "frames_per_s_job": many["frames_per_s_job"], "p99_ms_5": few["p99_ms"]}


def _api_view_load(quick: bool) -> dict:
    mix = _load(50, 3.0 if quick else 30.0, "--routes", "session,jobs", "--job", "experiment")
    return {k: mix[k] for k in ("p50_ms", "p99_ms", "max_ms", "errors", "served_share", "p99_ms_by_route",
                                "frames_per_s")}


@dataclass(frozen=True)
class Timings:
    """What ``measure`` timed, before it is turned into figures (``figures``).

    Wall times in seconds; ``steps`` the physics steps of one raw stepping (settling included).
    """

    robot: str
    steps: int
    raw_s: float
    """Raw stepping of the walk's targets on the project's model (fastest of 2-3)."""
    bare_s: float
    """The same on the model less its sensors."""
    regular_s: float
    """A regular run of the walk (fastest of 3)."""
    learning_s: dict[str, float]
    """A learning run, per way of obtaining J ("analytic", "rollout")."""
    batch_speedup: float
    batch_steps_per_s: float
    memory_mb: dict[str, float]
    """Peak Python-tracked memory of a run ("walk", "long_60s") [MB]."""
    exp1_s: float
    all_experiments_s: float
    optimize: dict[str, float]
    """``_optimize``'s figures, as they come."""
    worker_start_ms: dict[str, float]
    view_fps: float
    api_p99_ms: float
    api_load: dict
    api_view_load: dict


def figures(t: Timings) -> dict:
    """The benchmark's figures (the module docstring's keys, in its order) from ``t``: rates and
    ratios rounded for printing."""
    return {
        "mj_step_per_s": round(t.steps / t.raw_s),
        "mj_step_bare_per_s": round(t.steps / t.bare_s),
        "regular_ratio": round(t.regular_s / t.raw_s, 2),
        "regular_ratio_bare": round(t.regular_s / t.bare_s, 2),
        "learning_ratio": {k: round(v / t.raw_s, 2) for k, v in t.learning_s.items()},
        "batch_speedup": round(t.batch_speedup, 2),
        "batch_steps_per_s": round(t.batch_steps_per_s),
        "run_memory_mb": {k: round(v, 1) for k, v in t.memory_mb.items()},
        "exp1_wall_s": round(t.exp1_s, 2),
        "all_experiments_wall_s": round(t.all_experiments_s, 2),
        **t.optimize,
        "worker_start_ms": t.worker_start_ms,
        "view_fps": round(t.view_fps, 1),
        "api_p99_ms": round(t.api_p99_ms, 2),
        "api_load": t.api_load,
        "api_view_load": t.api_view_load,
        "robot": t.robot,
    }


def measure(quick: bool = False, robot_name: str | None = None) -> Timings:
    """Time everything of the module docstring, on ``robot_name``'s walk (QRIO if None)."""
    from sim.counterbalance import CorrectionConfig, learn
    from sim.robot import Robot
    from sim.robots import robot_spec
    from sim.runner import RunConfig, motion_targets, run

    motion = _motion(quick, robot_name)
    config = RunConfig()
    robot = Robot.load(0.0, robot_name)
    desc = robot_spec(robot_name)
    learn_joints = desc.role("torso") + desc.role("hip_rolls")[:1]  # QRIO: back_1, back_2, left_hip_3
    dt = float(robot.model.opt.timestep)
    settle = int(round(config.settle_s / dt))
    _, q = motion_targets(motion, config, dt)
    raw = min(_raw_seconds(robot, q, settle) for _ in range(2 if quick else 3))
    bare = min(_bare_raw_seconds(q, settle, robot_name) for _ in range(2 if quick else 3))
    regular: list[float] = []
    for _ in range(3):
        t0 = time.perf_counter()
        run(motion, config, robot=robot)
        regular.append(time.perf_counter() - t0)
    learning = {}
    for source in ("analytic", "rollout"):
        t0 = time.perf_counter()
        learn(motion, config, CorrectionConfig(joints=learn_joints, jacobian=f"table-{source}"))
        learning[source] = time.perf_counter() - t0
    speedup, batch_rate = _batch(motion, quick)
    from sim.motion import parse_motion

    torso = desc.role("torso")[0]
    stand = parse_motion(_hold_xml(1.0 if quick else 60.0, torso, float(desc.pose()[desc.index[torso]])),
                         source="stand", robot=desc.name)
    memory = {"walk": _peak_mb(motion), "long_60s": _peak_mb(stand)}
    iterations = 1 if quick else 5
    names = BENCHED_PRESETS
    exp1 = _experiment(("exp1", iterations, desc.name))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=2) as pool:
        list(pool.map(_experiment, [(n, iterations, desc.name) for n in names]))
    all_wall = time.perf_counter() - t0
    return Timings(
        robot=desc.name, steps=len(q) + settle, raw_s=raw, bare_s=bare, regular_s=min(regular),
        learning_s=learning, batch_speedup=speedup, batch_steps_per_s=batch_rate, memory_mb=memory,
        exp1_s=exp1, all_experiments_s=all_wall, optimize=_optimize(quick, desc.name),
        worker_start_ms=_worker_start(quick), view_fps=_view_fps(60 if quick else 600),
        api_p99_ms=_api_p99(20 if quick else 200),
        api_load=_api_load(quick), api_view_load=_api_view_load(quick))


def _hold_xml(seconds: float, joint: str, angle: float) -> str:
    """A Figure 4.1 motion that holds the initial pose for ``seconds`` (two via points of
    ``joint`` at its initial ``angle`` [rad])."""
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<GLOBAL_DEF><DEFINE>'
            f'<JOINT_DEF number="0"> {joint} </JOINT_DEF></DEFINE><MOTION_DEF>'
            f'<SEQ id="HOLD" comment="hold"><JOINT id="{joint}"> {angle!r} {angle!r} </JOINT>'
            f'<TIME_DEF type="explicit"> {seconds / 2!r} {seconds!r} </TIME_DEF></SEQ>'
            '</MOTION_DEF></GLOBAL_DEF>\n')


BENCHED_PRESETS = ("exp1", "exp2", "exp3", "exp4")
"""The presets bench times (exp2's curves for the optimiser): a robot must have them all."""


def run(args: argparse.Namespace) -> int:
    from app.cli.common import UsageError
    from sim.experiments import presets
    from sim.robots import DEFAULT_ROBOT

    have = presets(args.robot)
    if any(name not in have for name in BENCHED_PRESETS):  # before minutes of timing, not after
        raise UsageError(f"bench times the presets {', '.join(BENCHED_PRESETS)}, and robot "
                         f"{args.robot or DEFAULT_ROBOT!r} has {', '.join(have) or 'none'}")
    out = figures(measure(quick=args.quick, robot_name=args.robot))
    if args.json:
        print(dumps(out, indent=2))
    else:
        for key, value in out.items():
            print(f"{key:<24} {value}")
    return 0
