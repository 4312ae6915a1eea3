"""Correctors: one protocol, two methods (``CorrectionConfig.method``).

    correct(spec, motion, *, runs, progress, monitor, journal) -> result

- ``thesis``: the Figure 4.5 loop (``sim.counterbalance.counterbalance``), the default;
- ``optimize``: a search over the whole motion (``sim.correct.optimize``): offset curves on
  chosen joints, populations played as batches (``runs``: a ``sim.correct.runners.BatchRunner``),
  ranked by a cost that orders runs as the judge ``better`` does.

Both results have the same shape: ``regular`` and ``actual`` runs, the ``corrected`` Motion (its
file replays the actual run exactly), ``trajectory``, ``corrections``, ``joints`` (those used),
``held``, ``settings`` and ``to_dict()``; the loop has ``iterations``, the search
``generations`` (each with its best and median cost and its best run's summary).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeAlias

from sim.correct.optimize import optimize
from sim.correct.result import Generation, OptimizeResult
from sim.correct.runners import BatchRunner, LocalRunner
from sim.counterbalance import CounterbalanceResult, counterbalance
from sim.counterbalance.config import CORRECTORS
from sim.motion import Motion
from sim.spec import RunSpec

CorrectionResult: TypeAlias = CounterbalanceResult | OptimizeResult

__all__ = ["CORRECTORS", "BatchRunner", "CorrectionResult", "Generation", "LocalRunner", "OptimizeResult",
           "correct", "method_of"]


def method_of(result: CorrectionResult) -> str:
    """"thesis" or "optimize": which corrector made ``result``."""
    return getattr(result, "method", "thesis")


def correct(spec: RunSpec, motion: Motion, *, runs: BatchRunner | None = None, progress: Callable | None = None,
            monitor=None, journal: Callable[[dict], None] | None = None) -> CorrectionResult:
    """Correct ``motion`` as ``spec.settings.method`` says, in ``spec``'s environment.

    ``runs`` (the optimiser's batches; local threads if None) and ``journal`` (called with each
    generation as it ends) concern only the optimiser; ``progress`` and ``monitor`` as the loop's."""
    if motion.robot != spec.robot:
        raise ValueError(f"the motion is for robot {motion.robot}, the spec for {spec.robot}")
    method = spec.settings.method
    if method == "thesis":
        return counterbalance(motion, spec.run_config(), spec.settings, progress=progress, monitor=monitor)
    if method == "optimize":
        return optimize(motion, spec.run_config(), spec.settings, runs=runs, progress=progress, monitor=monitor,
                        journal=journal)
    raise ValueError(f"unknown method {method!r}; methods are {', '.join(CORRECTORS)}")
