"""The judge of the counterbalance (and of the optimiser's cost, ``sim.correct.cost``): whether
one run is better balanced than another (``better``), on the flag, the edge time and the sole
tilt together."""

from __future__ import annotations

from sim.runner import Summary

TILT_SLACK_DEG = 0.05
"""How much more a loaded sole may tilt than in the regular run before a motion counts as worse
[deg]: a sole's tilt in single support varies by a few hundredths of a degree from run to run."""


def better(a: Summary, b: Summary, *, tilt_limit: float = float("inf")) -> bool:
    """Whether run ``a`` is better balanced than ``b``, judged on the flag, the edge time and the
    sole tilt together:

    1. no fall; of two runs that fall, ``a`` is better only if it falls no earlier and has no
       more imbalance events (FZMP episodes plus edge events), one of the two strictly: a later
       fall with more episodes is not a gain (walk_tuned.xml in a 1.2 N side wind: falls at 10.6
       and 11.6 s with 88 and 96 episodes were kept over the regular run's 6.6 s and 57, and the
       loop ended on the worst of them);
    2. no loaded sole tilted beyond ``tilt_limit`` [deg] (the regular run's largest tilt and a
       slack): a correction that props the robot on a tilted sole is no better;
    3. fewer imbalance events: FZMP episodes plus edge events, so trading a flagged tip for a prop
       on the other foot's edge is not a gain;
    4. less time on an edge, then fewer flagged steps.
    """
    if a.fell != b.fell:
        return not a.fell
    if a.fell:
        ea, eb = _events(a), _events(b)
        return a.steps >= b.steps and ea <= eb and (a.steps > b.steps or ea < eb)
    over_a, over_b = a.max_sole_tilt_deg > tilt_limit, b.max_sole_tilt_deg > tilt_limit
    if over_a != over_b:
        return not over_a
    key = lambda s: (_events(s), s.edge_time_s, s.fzmp_steps)  # noqa: E731
    return key(a) < key(b)


def _events(s: Summary) -> int:
    """Imbalance events of a run: FZMP episodes plus edge events."""
    return s.fzmp_episodes + s.edge_events
