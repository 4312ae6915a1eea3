"""The optimiser's result (``sim.correct.optimize``): each ``Generation`` and the ``OptimizeResult``,
in the thesis loop's shape (``CounterbalanceResult``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.counterbalance.config import CorrectionConfig
from sim.counterbalance.observer import Corrections
from sim.interpolate import Trajectory
from sim.motion import Motion
from sim.runner import RunResult, Summary


@dataclass
class Generation:
    """One population: its best and median cost, its best run's summary, and where the search was."""

    index: int
    runs: int  # runs made so far, everything included
    best_cost: float
    median_cost: float
    best: Summary
    sigma: float  # CMA-ES's overall step (the per-parameter steps are multiples of it)
    restart: int
    joints: tuple[str, ...]
    population: int
    best_so_far: float
    best_tier: str  # "kept", "over tilt" or "fell" (sim.correct.cost)

    def to_dict(self) -> dict:
        return dict(self.best.to_dict(), generation=self.index, runs=self.runs, best_cost=self.best_cost,
                    median_cost=self.median_cost, best_tier=self.best_tier, sigma=self.sigma,
                    restart=self.restart, joints=list(self.joints), population=self.population,
                    best_so_far=self.best_so_far)


@dataclass
class OptimizeResult:
    """What the search produced, in the thesis loop's shape (``CounterbalanceResult``):
    ``actual`` is the run of ``corrected``; ``generations`` stand where the loop's iterations do.

    Attributes:
        joints: The joints corrected (the settings' and any added).
        added: The joints the search added (``add_joints``), in the order added.
        offsets: (m, k) the offsets corrected.xml holds at ``trajectory.times`` [rad].
        params: The best curves' parameters (per joint: knots, then the lean) [rad].
        cost: The best cost (``sim.correct.cost``).
        runs: Runs made, everything included.
        stop: Why the search ended.
        form: The curves' form (``CurveForm.describe``).
        steps: Joint -> its initial step [rad].
        point_steps: On the via form, joint -> its initial step at each via point [rad].
        warm: The thesis loop's warm start: its actual summary, iterations, cost and whether the
            offsets were added to its motion, or None.
        probe: Joint -> whether a probe lean changed what the judge counts.
    """

    joints: tuple[str, ...]
    regular: RunResult
    actual: RunResult
    trajectory: Trajectory
    corrected: Motion
    corrections: Corrections
    settings: CorrectionConfig = field(repr=False)
    generations: list[Generation] = field(default_factory=list)
    added: tuple[str, ...] = ()
    offsets: np.ndarray | None = None
    params: np.ndarray | None = None
    cost: float = math.nan
    regular_cost: float = math.nan
    runs: int = 0
    stop: str = ""
    form: str = ""
    steps: dict = field(default_factory=dict)
    point_steps: dict = field(default_factory=dict)
    warm: dict | None = None
    probe: dict = field(default_factory=dict)
    wall_s: float = 0.0
    method = "optimize"

    @property
    def iterations(self) -> list:
        """No compensation iterations (the thesis loop's): the generations are this method's."""
        return []

    @property
    def held(self) -> np.ndarray:
        """(k,) the mean offset corrected.xml holds on each joint [rad]."""
        return self.offsets.mean(axis=0) if self.offsets is not None and len(self.offsets) else np.zeros(len(self.joints))

    @property
    def summary(self) -> Summary:
        return self.actual.summary

    @property
    def trace(self):
        return self.actual.trace

    def to_dict(self) -> dict:
        off = self.offsets if self.offsets is not None else np.zeros((0, len(self.joints)))
        k = self.params.reshape(len(self.joints), -1) if self.params is not None else np.zeros((len(self.joints), 1))
        return {
            "method": "optimize",
            "joints": list(self.joints),
            "added_joints": list(self.added),
            "regular": self.regular.summary.to_dict(),
            "iterations": [],
            "generations": [g.to_dict() for g in self.generations],
            "actual": self.actual.summary.to_dict(),
            "held_offset_rad": {n: float(v) for n, v in zip(self.joints, self.held)},
            "lean_rad": {n: float(v) for n, v in zip(self.joints, k[:, -1])},
            "offset_range_rad": {n: [float(off[:, i].min()), float(off[:, i].max())] if len(off) else [0.0, 0.0]
                                 for i, n in enumerate(self.joints)},
            "cost": self.cost,
            "regular_cost": self.regular_cost,
            "runs": self.runs,
            "stop": self.stop,
            "curve": self.form,
            "initial_steps_rad": dict(self.steps),
            "initial_via_steps_rad": {n: list(v) for n, v in self.point_steps.items()},
            "probe_effective": dict(self.probe),
            "warm_start": self.warm,
            "search_wall_s": round(self.wall_s, 3),
        }
