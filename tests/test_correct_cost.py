"""The optimiser's cost (sim.correct.cost): it orders runs as the judge ``better`` does."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.correct.cost import CostModel, Score, clean
from sim.counterbalance import better
from sim.runner import Summary

STEPS = 13501
DT = 0.001
MODEL = CostModel(steps=STEPS, dt=DT, tilt_limit=1.4, distance=0.5)


def _summary(episodes=0, edge_steps=0, edge_events=0, flagged=0, fell=False, steps=STEPS, tilt=1.0, distance=0.5):
    return Summary(fzmp_episodes=episodes, fzmp_steps=flagged, fzmp_time_s=round(flagged * DT, 6), min_margin_m=0.0,
                   fell=fell, distance_m=distance, duration_s=round(steps * DT, 6), steps=steps,
                   edge_time_s=round(edge_steps * DT, 6), edge_events=edge_events, max_sole_tilt_deg=tilt)


@st.composite
def runs(draw):
    fell = draw(st.booleans())
    steps = draw(st.integers(1, STEPS)) if fell else STEPS
    flagged = draw(st.integers(0, min(steps, 3000)))
    episodes = draw(st.integers(0, min(flagged, 300)))
    edge_steps = draw(st.integers(0, min(steps, 3000)))
    edge_events = draw(st.integers(0, edge_steps // 5))
    tilt = draw(st.floats(0.0, 60.0))
    distance = draw(st.floats(-0.5, 1.5))
    summary = _summary(episodes, edge_steps, edge_events, flagged, fell, steps, tilt, distance)
    excursion = draw(st.floats(0.0, 1.0))
    applied, clipped = draw(st.floats(0.0, 0.5)), draw(st.floats(0.0, 0.5))
    return Score(summary, excursion), applied, clipped


def _later_fall_always_wins() -> bool:
    """Whether ``better`` still ranks any later fall above an earlier one (the rule before
    issue 25), or asks a later fall for no more events (the Pareto rule the cost follows)."""
    later_more = _summary(episodes=90, fell=True, steps=9000)
    earlier_fewer = _summary(episodes=10, fell=True, steps=3000)
    return better(later_more, earlier_fewer)


@pytest.mark.slow
@settings(max_examples=3000, deadline=None)
@given(runs(), runs(), st.sampled_from((1.4, math.inf)))
def test_whenever_the_judge_prefers_a_run_it_costs_less(a, b, limit):
    model = CostModel(steps=STEPS, dt=DT, tilt_limit=limit, distance=0.5)
    sa, sb = a[0].summary, b[0].summary
    if sa.fell and sb.fell and _later_fall_always_wins():
        # the old rule ranks two falls by their steps alone, then as runs that stand (the tilt
        # before the events); the cost follows the Pareto rule (no earlier, no more events)
        pareto = sa.steps >= sb.steps and sa.fzmp_episodes + sa.edge_events <= sb.fzmp_episodes + sb.edge_events
        if not pareto:
            return
    if better(sa, sb, tilt_limit=limit):
        assert model(*a) < model(*b), (sa, sb)


def test_the_tiers_and_the_counts_inside_them():
    kept, over, fell = _summary(episodes=5), _summary(episodes=0, tilt=3.0), _summary(fell=True, steps=100)
    assert MODEL.tier(MODEL(Score(kept, 0.0))) == "kept" and MODEL.tier(MODEL(Score(over, 0.0))) == "over tilt"
    assert MODEL.tier(MODEL(Score(fell, 0.0))) == "fell"
    assert MODEL(Score(kept, 0.0)) < MODEL.over <= MODEL(Score(over, 0.0)) < MODEL.fall <= MODEL(Score(fell, 0.0))
    # one event more outweighs any edge time; one edge step more outweighs any flagged steps
    assert MODEL(Score(_summary(episodes=1), 0.0)) > MODEL(Score(_summary(edge_steps=3000, flagged=3000), 1.0), 0.5, 0.5)
    assert MODEL(Score(_summary(edge_steps=2), 0.0)) > MODEL(Score(_summary(edge_steps=1, flagged=3000), 1.0), 0.5, 0.5)
    # a fall 1 ms later, or one event fewer, is better, whatever the tie terms
    assert MODEL(Score(_summary(fell=True, steps=101), 1.0), 0.5, 0.5) < MODEL(Score(_summary(fell=True, steps=100), 0.0))
    assert (MODEL(Score(_summary(fell=True, steps=100, episodes=3), 1.0), 0.5, 0.5)
            < MODEL(Score(_summary(fell=True, steps=100, episodes=4), 0.0)))


def test_among_clean_runs_the_smaller_correction_and_the_kept_distance_win():
    a, b = _summary(), _summary(distance=0.4)
    assert clean(a) and clean(b) and not clean(_summary(edge_steps=5, edge_events=1))
    assert MODEL(Score(a, 0.0), 0.001) < MODEL(Score(a, 0.0), 0.01) < MODEL(Score(a, 0.0), 0.01, 0.01)
    assert MODEL(Score(a, 0.0)) < MODEL(Score(b, 0.0))
    assert 0.0 <= MODEL.tie(Score(a, 1e9), 1e9, 1e9) < 1.0
    assert MODEL(Score(a, 0.0)) == pytest.approx(0.0, abs=1e-12)


def test_ranked_by_the_targets_less_edge_time_wins_over_fewer_edge_events():
    """HOAP-2 exp3's case: 18 short edge touches (0.177 s) against 7 long stands (0.546 s)."""
    touches = Score(_summary(edge_steps=177, edge_events=18), 0.0)
    stands = Score(_summary(edge_steps=546, edge_events=7), 0.0)
    tip = Score(_summary(episodes=1, flagged=3, edge_steps=10, edge_events=1), 0.0)
    targets = CostModel(steps=STEPS, dt=DT, tilt_limit=1.4, distance=0.5, rank="targets")
    assert better(stands.summary, touches.summary) and MODEL(stands) < MODEL(touches)  # the judge's order
    assert targets(touches) < targets(stands)  # the targets': the edge time decides
    assert targets(stands) < targets(tip) and targets.tier(targets(tip)) == "kept"  # an episode first
    fell = Score(_summary(fell=True, steps=9000, edge_events=3), 0.0)
    assert targets(fell) > targets(tip) and targets.tier(targets(fell)) == "fell"
