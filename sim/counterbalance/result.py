"""What the loop of Figure 4.5 (``sim.counterbalance.loop``) produces: each ``Iteration``, the
``Candidate`` motions it keeps, the ``CounterbalanceResult`` and a learning run's
``LearnResult``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.counterbalance.config import CorrectionConfig
from sim.counterbalance.jacobian_table import JacobianTable
from sim.counterbalance.observer import Corrections, Observer
from sim.interpolate import Trajectory
from sim.motion import Motion
from sim.runner import RunResult, Summary


@dataclass
class Iteration:
    """One compensation + Jacobian update iteration."""

    index: int
    alpha: float
    corrections: Corrections
    compensation: Summary
    summary: Summary  # the update run of the adjusted motion MG'
    accepted: bool
    traj_targets: np.ndarray | None = None  # (steps, 22) MG' sampled at every step [rad]
    lean: np.ndarray | None = None  # (k,) the lean its motion holds at t = 0, limits applied [rad]
    requested: np.ndarray | None = None  # (k,) the lean asked for before the joint limits [rad]
    tried: tuple[tuple[float, Summary], ...] = ()  # (lean size [rad], run) of each lean played


@dataclass(frozen=True)
class Candidate:
    """A motion of the loop with its run: the last one that did not fall, or the best so far."""

    trajectory: Trajectory
    motion: Motion
    run: RunResult
    observer: Observer
    corrections: Corrections  # every accepted correction that made it, in the order applied
    held: np.ndarray  # (k,) the summed lean it holds at t = 0, joint limits applied [rad]
    requested: np.ndarray  # (k,) the summed lean asked for [rad]

    @property
    def summary(self) -> Summary:
        return self.run.summary


@dataclass
class CounterbalanceResult:
    """Everything the loop produced; ``actual`` is the run of ``corrected``."""

    joints: tuple[str, ...]
    regular: RunResult
    iterations: list[Iteration]
    actual: RunResult
    trajectory: Trajectory
    corrected: Motion
    corrections: Corrections  # all accepted corrections, in time order
    settings: CorrectionConfig = field(repr=False)
    held: np.ndarray | None = None
    """(k,) constant posture offset [rad] of each corrected joint that ``lean`` added from t = 0,
    as ``corrected`` holds it (its START_POSE less the motion's own t = 0 pose): the joint limits
    applied; None = zeros."""
    held_requested: np.ndarray | None = None
    """(k,) the lean the iterations asked for [rad], before the joint limits."""
    limits: tuple[tuple[float, float], ...] = ()
    """(lower, upper) range [rad] of each corrected joint."""

    @property
    def summary(self) -> Summary:
        return self.actual.summary

    @property
    def trace(self):
        return self.actual.trace

    def clipped(self) -> dict[str, dict[str, float]]:
        """The corrected joints whose lean the joint limits cut: joint -> the lean asked for,
        the lean held and the limit that cut it [rad]."""
        k = len(self.joints)
        held = self.held if self.held is not None else np.zeros(k)
        asked = self.held_requested if self.held_requested is not None else held
        out = {}
        for j, name in enumerate(self.joints):
            if abs(asked[j] - held[j]) > 1e-9 and self.limits:
                lo, hi = self.limits[j]
                out[name] = {"requested_rad": float(asked[j]), "held_rad": float(held[j]),
                             "limit_rad": float(hi if asked[j] > held[j] else lo)}
        return out

    def to_dict(self) -> dict:
        held = self.held if self.held is not None else np.zeros(len(self.joints))

        def lean_of(v):
            return None if v is None else {name: float(x) for name, x in zip(self.joints, v)}

        return {
            "joints": list(self.joints),
            "regular": self.regular.summary.to_dict(),
            "iterations": [dict(it.summary.to_dict(), iteration=it.index, alpha=it.alpha,
                                accepted=it.accepted, corrections=int(len(it.corrections.times)),
                                compensation=it.compensation.to_dict(), lean_rad=lean_of(it.lean),
                                lean_requested_rad=lean_of(it.requested),
                                leans_tried=[{"lean_rad": size, "fell": r.fell, "duration_s": r.duration_s,
                                              "fzmp_episodes": r.fzmp_episodes, "edge_events": r.edge_events}
                                             for size, r in it.tried])
                           for it in self.iterations],
            "actual": self.actual.summary.to_dict(),
            "held_offset_rad": {name: float(v) for name, v in zip(self.joints, held)},
            "held_clipped": self.clipped(),
        }


@dataclass
class LearnResult:
    """A learning run: the regular run of the motion and the (q_a, J) table it filled."""

    run: RunResult
    table: JacobianTable

    @property
    def summary(self) -> Summary:
        return self.run.summary

    @property
    def trace(self):
        return self.run.trace

    def to_dict(self) -> dict:
        return {"summary": self.summary.to_dict(), "table_entries": int(len(self.table.keys))}
