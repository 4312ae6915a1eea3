"""The ZMP Jacobian Counterbalance (thesis chapter 4, Figure 4.5).

``config`` (its settings, one frozen value), ``observer`` (what a run records: the learning
table, ``jacobian_table``, of J from ``jacobian_source``, and the flagged steps), ``shaping``
(from corrections to a new motion), ``player`` (the runs), ``loop`` (the iterations), ``result``
(what they produce), ``judge`` (``better``: which of two runs is better balanced). Every
departure from the thesis is an option of :class:`CorrectionConfig`; the measurements behind
them are in docs/results.md.
"""

import importlib

from sim.counterbalance.config import INVERSES, JACOBIAN_MODES, LEANS, LEGS, MAX_ITERATIONS, CorrectionConfig

# The loop, observer and shaping (MuJoCo, the engines) load on first use: the settings alone are
# what the command line's help and a run specification need.
_LAZY = {
    "loop": ("counterbalance", "learn", "sample_targets"),
    "result": ("Candidate", "CounterbalanceResult", "Iteration", "LearnResult"),
    "judge": ("better",),
    "observer": ("Corrections", "Observer"),
    "jacobian_source": ("JacobianSource",),
    "jacobian_table": ("JacobianTable",),
    "shaping": ("as_played", "lean", "merge", "motion_trajectory", "to_motion"),
}
_WHERE = {name: module for module, names in _LAZY.items() for name in names}


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(f"sim.counterbalance.{_WHERE[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sim.counterbalance' has no attribute {name!r}")

__all__ = [
    "INVERSES", "JACOBIAN_MODES", "LEANS", "LEGS", "MAX_ITERATIONS", "Candidate", "CorrectionConfig",
    "Corrections", "CounterbalanceResult", "Iteration", "JacobianSource", "JacobianTable", "LearnResult",
    "Observer", "as_played", "better", "counterbalance", "lean", "learn", "merge", "motion_trajectory",
    "sample_targets", "to_motion",
]
