"""The optimiser's second search (``CorrectionConfig.search`` "pattern"): a compass search.

Each generation moves every parameter alone by + and - its step, all of them one batch; the
best of them is kept if it costs less than the best so far, else every step is halved. Where
the cost comes in tiers (events counted), most random moves of many parameters at once land in
a worse tier and CMA-ES learns little from its ranks; moves of one via point at a time find the
few that help (HOAP-2 exp3, ``docs/results.md``). Parameters that move nothing (a via form's
lean, a step of 0) are not polled.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sim.correct.search import SearchState, Stall

SHRINK_STOP = 1.0 / 8.0
"""The search ends when the steps have been halved to this share of their start (three halvings)."""


def pattern_search(st: SearchState, steps: np.ndarray, bound: float,
                   journal: Callable[[dict], None] | None, *, restart: int = 0) -> str | None:
    """Compass search from the best point seen, on ``st.curves``; why it stopped, or None (the
    budget).

    Args:
        st: The search state (its evaluator holds the best point).
        steps: (size,) each parameter's initial step [rad].
        bound: Every parameter stays within +-bound [rad].
        journal: Called with each generation's ``Generation.to_dict()``.
        restart: The pass's number, recorded in its generations.
    """
    search, curves = st.evaluator, st.curves
    best = search.best
    assert best is not None  # the regular run's at least
    x = st.best_point(bound)
    column = np.tile(np.arange(curves.knots + 1), len(curves.joints))  # each parameter's basis column
    moving = np.flatnonzero((np.asarray(steps) > 0) & np.any(curves.basis != 0.0, axis=0)[column])
    if not moving.size:
        return "no parameter moves the motion"
    scale, stall = 1.0, Stall(st)
    while (st.budget - search.used) // len(search.configs) >= 2 * moving.size:
        xs = []
        for i in moving:
            for sign in (1.0, -1.0):
                y = x.copy()
                y[i] = np.clip(y[i] + sign * scale * steps[i], -bound, bound)
                xs.append(y)
        before = best.cost
        st.record(search.evaluate(curves, xs), sigma=scale, restart=restart, journal=journal)
        best = search.best
        assert best is not None  # kept by the evaluator
        if best.cost < before:
            x = best.x.copy()
        else:
            scale /= 2.0
            if scale < SHRINK_STOP:
                return f"the steps shrank to {SHRINK_STOP:g} of their start with no better point"
        if stall.stalled(st):
            return f"only the offset size improved for {st.settings.patience} generations"
    return None
