"""The ZMP Jacobian Counterbalance (thesis chapter 4, Figure 4.5).

``config`` (its settings, one frozen value), ``observer`` (what a run records: the learning
table and the flagged steps), ``shaping`` (from corrections to a new motion), ``loop`` (the
iterations). Every departure from the thesis is an option of :class:`CorrectionConfig`; the
measurements behind them are in docs/results.md.
"""

from sim.counterbalance.config import (INVERSES, JACOBIAN_MODES, LEANS, LEGS, MAX_ITERATIONS,
                                       CorrectionConfig)
from sim.counterbalance.loop import (Candidate, CounterbalanceResult, Iteration, LearnResult, better,
                                     counterbalance, learn, sample_targets)
from sim.counterbalance.observer import Corrections, JacobianSource, JacobianTable, Observer
from sim.counterbalance.shaping import as_played, lean, merge, motion_trajectory, to_motion

__all__ = [
    "INVERSES", "JACOBIAN_MODES", "LEANS", "LEGS", "MAX_ITERATIONS", "Candidate", "CorrectionConfig",
    "Corrections", "CounterbalanceResult", "Iteration", "JacobianSource", "JacobianTable", "LearnResult",
    "Observer", "as_played", "better", "counterbalance", "lean", "learn", "merge", "motion_trajectory",
    "sample_targets", "to_motion",
]
