"""The forces a run puts on the robot besides gravity and the ground: a force-mode wind on the
trunk and scheduled pushes, step by step (the "aero" wind is MuJoCo's own fluid model)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from sim.checks import SpecError
from sim.environment import Environment

AIR_DENSITY = 1.204
"""Density of air at 20 degrees C and sea level [kg/m^3] (MuJoCo's ``opt.density`` in "aero")."""


@dataclass(frozen=True)
class PushSteps:
    """A push resolved on a run: the body id, the steps ``first .. stop - 1`` it acts in, its
    world-frame force [N]."""

    body: int
    first: int
    stop: int
    force: np.ndarray


def push_steps(model: mujoco.MjModel, environment: Environment, dt: float) -> list[PushSteps]:
    """The environment's pushes on ``model``'s steps of ``dt`` [s] (step i is at t = i dt); a
    push acts in the steps whose time falls in [start, start + duration).

    Raises:
        SpecError: naming the push whose body the model lacks.
    """
    out = []
    for k, push in enumerate(environment.pushes):
        try:
            body = model.body(push.body).id
        except KeyError:
            names = ", ".join(model.body(b).name for b in range(1, model.nbody))
            raise SpecError(f"pushes[{k}].body: the model has no body {push.body!r}; its bodies are {names}",
                            field="pushes") from None
        first = math.ceil(push.start_s / dt - 1e-9)
        stop = math.ceil((push.start_s + push.duration_s) / dt - 1e-9)
        out.append(PushSteps(body, first, stop, np.asarray(push.force, dtype=float)))
    return out


def external_forces(model: mujoco.MjModel, trunk: int, wind: np.ndarray, pushes: list[PushSteps],
                    start: int, n: int) -> np.ndarray:
    """(n, nbody, 3) the world-frame forces [N] on each body's centre of mass in steps
    ``start .. start + n - 1``: a force-mode wind on the trunk and the pushes acting then."""
    out = np.zeros((n, model.nbody, 3))
    out[:, trunk] += wind
    for p in pushes:
        a, b = max(p.first, start), min(p.stop, start + n)
        if a < b:
            out[a - start:b - start, p.body] += p.force
    return out
