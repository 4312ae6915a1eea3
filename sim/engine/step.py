"""The per-step engine: a Python loop over ``mj_step`` with the balance measures after every step.

It plays what the rollout engine cannot: closed loops (a controller changes the commanded pose
from each step's measures: the counterbalance) and MuJoCo's "aero" wind (its forces on the links
are not recorded by the rollout). It is the reference the rollout engine is tested against.
"""

from __future__ import annotations

import contextlib
import gc
from typing import Any

import mujoco
import numpy as np

from sim.balance import BalanceMeter
from sim.engine.fall import FallCheck, settle
from sim.engine.forces import AIR_DENSITY, PushSteps, push_steps
from sim.engine.recording import Played, finish, start_trace
from sim.engine.rollout import CHUNK_STEPS
from sim.errors import Diverged
from sim.record import Row, Trace
from sim.robot import Robot
from sim.sensors import rne_in_step
from sim.summary import count_episodes


def play(config, robot: Robot, controller, monitor, progress, t: np.ndarray, q_t: np.ndarray, controls,
         flat: np.ndarray, data: mujoco.MjData, wind: np.ndarray, aero: bool) -> Played:
    """``sim.runner.run`` on the per-step engine: the settle and the recorded steps.

    ``controls`` is the servo references of the targets ``q_t`` (steps, n), or with a controller
    the ``sim.motors.Servo`` that turns each commanded pose into its reference; ``flat`` (steps,
    2) which soles should be flat; ``wind`` (3,) [N] or, with ``aero``, the air's velocity [m/s].
    """
    model = robot.model
    settle_fell = settle(config, robot, data)
    if aero:  # from here on, as the force mode's wind: the settle is windless in both modes
        model.opt.wind[:] = wind
        model.opt.density = AIR_DENSITY
    else:
        data.xfrc_applied[robot.trunk, :3] = wind
    trace = start_trace(robot, t, q_t, flat)
    qpos_log = np.empty((len(t), model.nq))
    meter = BalanceMeter(model, robot.frame, config.balance)
    loop = _Loop(config, robot, data, wind, aero, trace, meter)
    n, fell = loop.run(controller, monitor, progress, q_t, controls, qpos_log, settle_fell)
    return Played(trace=finish(trace, n, qpos_log, robot.qpos_index), fell=fell, settle_fell=settle_fell,
                  end_qpos=data.qpos.copy(), foot_load_n=meter.foot_load_n, engine="step")


class _Loop:
    """The recorded steps of one run: the external forces of each step and the hot loop."""

    def __init__(self, config, robot: Robot, data: mujoco.MjData, wind: np.ndarray, aero: bool,
                 trace: Trace, meter: BalanceMeter) -> None:
        model = robot.model
        self.config, self.robot, self.data, self.trace, self.meter = config, robot, data, trace, meter
        self.wind, self.aero = wind, aero
        self.pushes = push_steps(model, config.environment, float(model.opt.timestep))
        self.changes = {i for p in self.pushes for i in (p.first, p.stop)}  # steps where the pushes change
        self.active: list[PushSteps] = []
        rot = robot.frame.rotation
        self.rot, self.level = rot, bool(np.array_equal(rot, np.eye(3)))
        self.wind_g = tuple((wind @ rot).tolist())
        self.has_wind = bool(np.any(wind != 0.0)) and not aero
        self.fluid = data.qfrc_fluid[:6]
        self.root_pos, self.root_mat = data.xpos[1], data.xmat[1].reshape(3, 3)

    def push(self, i: int) -> None:
        """Step ``i`` starts or ends a push: apply the pushes acting from it on."""
        self.active = [p for p in self.pushes if p.first <= i < p.stop]
        xfrc = self.data.xfrc_applied
        xfrc[:, :3] = 0.0
        if not self.aero:
            xfrc[self.robot.trunk, :3] = self.wind
        for p in self.active:
            xfrc[p.body, :3] += p.force

    def external(self, trunk: list[float]) -> tuple:
        """The step's external wrenches on the robot, ground frame, for the ZMP's external terms
        (``sim.balance.BalanceMeter.measure``): the force-mode wind at the trunk's centre of mass,
        the air's wrench, each push at its body's centre of mass (as xfrc_applied acts)."""
        rot = self.rot
        if self.has_wind:
            out: tuple[tuple[Any, ...], ...] = ((trunk, self.wind_g),)
        elif self.aero:
            out = _fluid_wrench(self.fluid, self.root_pos, self.root_mat, rot)
        else:
            out = ()
        if self.active:
            out = out + tuple(((self.data.xipos[p.body] @ rot).tolist(), (p.force @ rot).tolist())
                              for p in self.active)
        return out

    def run(self, controller, monitor, progress, q_t, controls, qpos_log, settle_fell) -> tuple[int, bool]:
        """Step until the last target or a fall: (recorded steps, fell).

        HOT LOOP (one pass per 1 ms step). MjData views are fetched once (each fetch costs
        ~0.2-0.6 us a step); the measures go into the trace's row (``BalanceMeter.measure_into``);
        a controller or monitor gets a Row of it."""
        model, data, trace, meter = self.robot.model, self.data, self.trace, self.meter
        steps = len(trace)
        ctrl, qpos, qacc = data.ctrl, data.qpos, data.qacc
        trunk_pos, trunk_col, flag = data.xipos[self.robot.trunk], trace.trunk, trace.flag
        q_target, times = trace.q_target, trace.t.tolist()  # float(t[i]) is ~0.15 us a step
        bad_qacc = data.warning[mujoco.mjtWarning.mjWARN_BADQACC]  # a live view of the counter
        rne_after = not rne_in_step(model)  # a model without the balance sensors (sim.sensors)
        zero_v = np.zeros(model.nv)
        level, rot, changes, external = self.level, self.rot, self.changes, self.external
        fallen = FallCheck(data, self.robot, self.config)
        hooked = controller is not None or monitor is not None
        row, n, fell = None, 0, False
        with _no_cyclic_gc():
            for i in range(steps):
                if controller is None:
                    ctrl[:] = controls[i]
                else:
                    q_cmd = q_target[i] = controller.command(i, times[i], q_t[i])
                    ctrl[:] = controls.step(q_cmd)
                if changes and i in changes:  # rare: a push starts or ends at this step
                    self.push(i)
                qpos_log[i] = qpos
                mujoco.mj_step(model, data)
                if rne_after:
                    mujoco.mj_rnePostConstraint(model, data)
                # qacc . 0 is nan exactly when some entry is nan or inf (0.3 us; isfinite().all() ~0.9 us).
                if bad_qacc.number > 0 or not qacc.dot(zero_v) == 0.0:
                    raise Diverged(f"simulation diverged at t = {times[i]:.3f} s (non-finite acceleration)")
                trunk_col[i] = trunk = trunk_pos.tolist() if level else (trunk_pos @ rot).tolist()
                meter.measure_into(trace, i, data, external(trunk))
                if hooked:
                    row = Row(trace, i)
                    if controller is not None:
                        controller.observe(i, times[i], row, data)
                    if monitor is not None:
                        monitor(i, times[i], row, data)
                n = i + 1
                if progress is not None and n % CHUNK_STEPS == 0:
                    progress(n / steps, count_episodes(flag[:n]))
                if fallen() or settle_fell:
                    fell = True
                    break
        end = getattr(monitor, "end", None)
        if end is not None and n:  # the run's last state, whatever the monitor's throttle skipped
            end(n - 1, times[n - 1], row, data)
        return n, fell


def _fluid_wrench(fluid: np.ndarray, root_pos: np.ndarray, root_mat: np.ndarray,
                  rot: np.ndarray) -> tuple[tuple[list, list, list], ...]:
    """The air's total wrench on the robot as one external (point, force, torque) in the ground
    frame, for the ZMP's external terms (Eqs. 2.14-2.15).

    MuJoCo applies the fluid forces of every link as the passive force ``qfrc_fluid``; its free
    joint's rows are their sum: the force (world axes) and the torque about the waist's origin
    (waist axes)."""
    tau = root_mat @ fluid[3:6]
    return (((root_pos @ rot).tolist(), (fluid[:3] @ rot).tolist(), (tau @ rot).tolist()),)


@contextlib.contextmanager
def _no_cyclic_gc():
    """Pause Python's cyclic garbage collector (reference counting still frees everything).

    The loop allocates dozens of small lists and tuples a step, so the collector would run
    every ~50 steps and rescan what the run keeps: measured 3-4 us a step (~230 collections in
    a sway run). Nothing the loop makes is cyclic; the collector resumes, if it was on, when the
    loop ends.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
