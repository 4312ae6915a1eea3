"""Cost of the per-step hot path: raw MuJoCo stepping against the balance measures and whole runs.

    python -m sim.bench [SECONDS]

prints, as JSON, microseconds per control step on ``motions/sway.xml``:

- ``mj_step_us``: raw stepping of the run's targets (set ``ctrl``, ``mj_step``), nothing else;
- ``measure_us``: ``BalanceMeter.measure`` (one state into a one-step record of its own) on a
  settled state, and ``measure_fields_us`` the runner's path, ``BalanceMeter.measure_into`` a row
  of a run's record (both without ``mj_rnePostConstraint``, ~1 us);
- ``run_step_us``: a whole ``sim.runner.run`` (settling and schedule included) over its recorded
  steps, on the engine it picks for an open-loop run (the rollout, ``sim.engine``);
  ``step_run_step_us`` the same forced onto the per-step loop; ``controller_run_step_us`` the
  per-step loop with a pass-through controller (a closed loop: it gets a ``sim.record.Row`` every
  step); ``monitor_run_step_us`` the plain run with a monitor that only checks the wall clock (as
  ``app.worker.FrameEmitter`` does when it sends no frame: the rollout engine calls it once a chunk);
- ``regular_ratio`` = ``run_step_us / mj_step_us``; ``step_ratio``, ``controller_ratio`` and
  ``monitor_ratio`` likewise.

Raw stepping and the runs alternate in one process, timed in process CPU time
(``time.process_time``), and each figure is the fastest of its repeats, so that other processes
on the machine inflate the figures as little as possible.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import mujoco

from sim.balance import BalanceMeter
from sim.motion import read_motion
from sim.record import Trace
from sim.robot import Robot
from sim.runner import RunConfig, motion_targets, run

SWAY = Path(__file__).resolve().parents[1] / "motions" / "sway.xml"


class _ClockGate:
    """A monitor that only checks the wall clock (60 Hz gate), like the app's frame emitter."""

    def __init__(self) -> None:
        self._next = 0.0
        self._clock = time.monotonic
        self.due = 0

    def __call__(self, step, t, record, data) -> None:
        now = self._clock()
        if step and now < self._next:
            return
        self._next = now + 1 / 60
        self.due += 1


class _PassThrough:
    """A controller that changes nothing (like the app's progress adapter)."""

    def __init__(self) -> None:
        self.flags = 0

    def command(self, step, t, q_target):
        return q_target

    def observe(self, step, t, record, data) -> None:
        self.flags += bool(record.flag)


def _raw_step_us(robot: Robot, q) -> float:
    model = robot.model
    data = mujoco.MjData(model)
    robot.place(data, q[0])
    ctrl = data.ctrl
    t0 = time.process_time()
    for row in q:
        ctrl[:] = row
        mujoco.mj_step(model, data)
    return (time.process_time() - t0) / len(q) * 1e6


def _run_step_us(motion, robot: Robot, targets, controller=None, monitor=None, engine="auto") -> float:
    t0 = time.process_time()
    result = run(motion, RunConfig(), robot=robot, targets=targets, controller=controller,
                 monitor=monitor, engine=engine)
    return (time.process_time() - t0) / result.summary.steps * 1e6


def _measure_us(robot: Robot, q, calls: int) -> tuple[float, float]:
    model = robot.model
    data = mujoco.MjData(model)
    robot.place(data, q[0])
    for _ in range(500):
        mujoco.mj_step(model, data)
    mujoco.mj_rnePostConstraint(model, data)
    meter = BalanceMeter(model, robot.frame)
    trace = Trace.allocate(calls, len(robot.qpos_index), robot.name)
    trace.flat[:] = True
    out = []
    for fn in (lambda i: meter.measure(data, (True, True)), lambda i: meter.measure_into(trace, i, data)):
        fn(0)
        t0 = time.process_time()
        for i in range(calls):
            fn(i)
        out.append((time.process_time() - t0) / calls * 1e6)
    return out[0], out[1]


def measure_costs(seconds: float = 2.0) -> dict:
    """Per-step costs [us] on motions/sway.xml, using about ``seconds`` of wall time.

    With the default budget the whole motion (11001 steps) is played; a smaller budget plays a
    prefix of its targets (at least 50 steps), which is enough to check the plumbing but makes
    the fixed costs of a run (settling, the support schedule) weigh more per step.
    """
    start = time.process_time()
    motion = read_motion(SWAY)
    robot = Robot.load()
    t, q = motion_targets(motion, RunConfig(), float(robot.model.opt.timestep))
    # ~150 us a step for raw + plain run + controller run together, on this machine (kept
    # when the monitor and per-step runs came: the same steps as before, so the figures stay
    # comparable).
    steps = max(50, min(len(t), int(seconds / 3.0 / 150e-6)))
    targets = (t[:steps], q[:steps])
    best = {"mj_step_us": float("inf"), "run_step_us": float("inf"), "step_run_step_us": float("inf"),
            "controller_run_step_us": float("inf"), "monitor_run_step_us": float("inf")}
    while True:
        best["mj_step_us"] = min(best["mj_step_us"], _raw_step_us(robot, q[:steps]))
        best["run_step_us"] = min(best["run_step_us"], _run_step_us(motion, robot, targets))
        best["step_run_step_us"] = min(best["step_run_step_us"],
                                       _run_step_us(motion, robot, targets, engine="step"))
        best["controller_run_step_us"] = min(best["controller_run_step_us"],
                                             _run_step_us(motion, robot, targets, _PassThrough()))
        best["monitor_run_step_us"] = min(best["monitor_run_step_us"],
                                          _run_step_us(motion, robot, targets, monitor=_ClockGate()))
        elapsed = time.process_time() - start
        if elapsed > 0.6 * seconds:
            break
    measure, fields = _measure_us(robot, q, max(20, int(seconds * 1000)))
    return {
        "mj_step_us": best["mj_step_us"],
        "measure_us": measure,
        "measure_fields_us": fields,
        "run_step_us": best["run_step_us"],
        "step_run_step_us": best["step_run_step_us"],
        "controller_run_step_us": best["controller_run_step_us"],
        "monitor_run_step_us": best["monitor_run_step_us"],
        "regular_ratio": best["run_step_us"] / best["mj_step_us"],
        "step_ratio": best["step_run_step_us"] / best["mj_step_us"],
        "controller_ratio": best["controller_run_step_us"] / best["mj_step_us"],
        "monitor_ratio": best["monitor_run_step_us"] / best["mj_step_us"],
        "steps": steps,
    }


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    seconds = float(argv[0]) if argv else 2.0
    costs = measure_costs(seconds)
    print(json.dumps({k: round(v, 2) if isinstance(v, float) else v for k, v in costs.items()}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
