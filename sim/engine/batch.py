"""Many runs at once on every core: a batch of (motion, run settings) played by threads.

Each run is the ordinary open-loop run (``sim.runner.run``, the rollout engine), so a batch gives
exactly the results of playing its runs one by one, whatever the number of threads. Threads,
not processes: ``mujoco.rollout`` steps in C with the GIL released and the compiled geometry
(``sim.engine.geometry``) releases it too, so one run's physics overlaps another's
post-processing, and runs on one slope share one loaded model (a run only reads it; runs in the
"aero" wind mode write its ``opt.wind`` and get a model of their own).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

from sim.motion import Motion
from sim.robot import Robot
from sim.runner import RunConfig, RunResult, run


def default_threads() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def run_batch(items: Sequence[tuple[Motion, RunConfig]], *, threads: int | None = None,
              done: Callable[[int, RunResult], None] | None = None) -> list[RunResult]:
    """Play every (motion, config) of ``items``; results in the items' order.

    Args:
        items: The runs.
        threads: Runs at a time (default: every core).
        done: Called as ``done(index, result)`` when a run ends (from a worker thread).

    Raises:
        The first run's error, if a run fails (the others still finish).
    """
    items = list(items)
    for k, (motion, config) in enumerate(items):
        if not isinstance(motion, Motion) or not isinstance(config, RunConfig):
            raise TypeError(f"item {k} must be (sim.motion.Motion, sim.runner.RunConfig), got "
                            f"({type(motion).__name__}, {type(config).__name__})")
    threads = default_threads() if threads is None else int(threads)
    if threads < 1:
        raise ValueError(f"threads must be at least 1, got {threads}")
    shared: dict[tuple[str, float], Robot] = {}  # runs of one robot on one slope share its model
    for motion, config in items:
        if (config.robot_of(motion), config.slope) not in shared:
            shared[config.robot_of(motion), config.slope] = config.world(motion)

    def one(k: int) -> RunResult:
        motion, config = items[k]
        aero = config.wind_mode == "aero" and any(v != 0.0 for v in config.wind)
        robot = config.world(motion) if aero else shared[config.robot_of(motion), config.slope]
        result = run(motion, config, robot=robot)
        if done is not None:
            done(k, result)
        return result

    if threads == 1 or len(items) <= 1:
        return [one(k) for k in range(len(items))]
    with ThreadPoolExecutor(max_workers=threads) as pool:
        futures = [pool.submit(one, k) for k in range(len(items))]
        return [f.result() for f in futures]
