"""A run's recording: its Trace allocated and prefilled before the first step, finished from the
engine's state log after the last, and what an engine hands back to ``sim.runner.run``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.record import Trace
from sim.robot import Robot


@dataclass
class Played:
    """A run as an engine played it (``sim.runner.run`` summarizes it).

    Attributes:
        trace: Its recorded steps.
        fell: Whether a fall ended it.
        settle_fell: Whether the robot fell in the settle, before the motion.
        end_qpos: (nq,) the state after the last recorded step.
        foot_load_n: A foot carrying more is loaded [N] (``sim.balance.BalanceConfig.foot_load``).
        engine: The engine that stepped it (``sim.runner.ENGINES``).
        feet: (n, 2, 3) the sole sites' positions at each step (None: the summary computes them).
        states: Step -> (``sim.engine.rollout.STATE`` (nstate,), warm start (nv,)) after it.
    """

    trace: Trace
    fell: bool
    settle_fell: bool
    end_qpos: np.ndarray
    foot_load_n: float
    engine: str
    feet: np.ndarray | None = None
    states: dict = field(default_factory=dict)


def start_trace(robot: Robot, t: np.ndarray, q_t: np.ndarray, flat: np.ndarray) -> Trace:
    """The trace of a run of ``len(t)`` steps, with what is known before it starts: the times
    (steps,) [s], the targets (steps, n) [rad] (a controller changes them as it commands) and
    which soles should be flat (steps, 2) (``sim.stance``)."""
    trace = Trace.allocate(len(t), q_t.shape[1], robot.name)
    trace.t[:] = t
    trace.q_target[:] = q_t
    trace.flat[:] = flat
    return trace


def finish(trace: Trace, n: int, qpos: np.ndarray, qpos_index: np.ndarray) -> Trace:
    """The first ``n`` steps of ``trace`` with the waist's pose and the joint angles from the
    engine's state log ``qpos`` (steps, nq) at each step's start."""
    trace.base[:n] = qpos[:n, :7]
    trace.q_actual[:n] = qpos[:n, qpos_index]
    return trace.truncate(n)
