"""The optimiser's probe (``sim.correct.optimize``'s docstring, 3.) and its added joints: constant
leans of each joint (a left/right pair together) set each joint's initial step and say whether it
is of use; joints ranked by ``sim.suggest`` are probed as candidates to add. On the ``via`` form,
which has no lean, the probe moves one via point of one joint at a time instead."""

from __future__ import annotations

import math

import numpy as np

from sim.correct.curves import OffsetCurves
from sim.correct.search import Best, SearchState, least_progress
from sim.counterbalance.config import CorrectionConfig
from sim.motion import Motion
from sim.robots import robot_spec
from sim.runner import RunConfig

PROBE_LEANS = (0.005, 0.02, 0.08, 0.25)
"""The probe's constant leans [rad], each tried + and -."""
CANDIDATE_LEANS = (0.02, 0.08, 0.25)
"""The leans tried on joints the search may add [rad] (a joint worth adding moves the robot)."""
CANDIDATE_GROUPS = 5
"""How many of ``sim.suggest``'s best-ranked joints (each with its twin) are probed as candidates
(fewer, but at least one, if the budget has no room for them)."""
VIA_LEANS = (0.01, 0.03)
"""The ``via`` form's probe offsets [rad], each tried + and - at one via point of one joint (the
hand probe of HOAP-2's walk that the form came from moved single via points by 0.03 rad)."""
VIA_CANDIDATE_LEANS = (0.03,)
"""... and on the joints the search may add (one offset: a pair's probe is already 4 runs per via
point)."""
DEFAULT_STEP = 0.01
"""[rad] the initial step of a joint the budget left no room to probe."""


def probe_leans(kind: str, candidate: bool = False) -> tuple[float, ...]:
    """The probe's offsets [rad] on a curve form of ``kind``, for the given joints or for
    ``candidate`` joints the search may add."""
    if kind == "via":
        return VIA_CANDIDATE_LEANS if candidate else VIA_LEANS
    return CANDIDATE_LEANS if candidate else PROBE_LEANS


def probe(st: SearchState, cv: OffsetCurves, names, candidate: bool = False) -> dict[tuple[str, ...], float]:
    """Each of ``names``' initial step and usefulness from constant leans (docstring, 3.; on the
    via form, single via points), into ``st.steps`` and ``st.probe``; a joint and its twin leant
    together, both the same way and opposite ways. Returns each group's best cost (all inf when
    the settings give the step or the budget has no room: no probe)."""
    search, settings, motion = st.evaluator, st.settings, st.motion
    groups = probe_groups(names, motion.robot)
    leans = probe_leans(cv.form.kind, candidate)
    runs_needed = probe_runs(cv, groups, leans) * len(search.configs)
    if settings.step > 0 or runs_needed > st.budget - search.used:  # asked for, or no room: no probe
        st.steps.update({n: settings.step or DEFAULT_STEP for n in names})
        return {g: math.inf for g, _ in groups}
    xs, index = _via_points(cv, groups, leans) if cv.form.kind == "via" else _leans(cv, groups, leans)
    evaluated = search.evaluate(cv, xs)
    best = {}
    for group, _ in groups:
        mine = [(s, c, summary) for (g, s, _), (c, summary) in zip(index, evaluated) if g == group]
        best[group] = min(c for _, c, _ in mine)
        useful, step = _judge(st, mine, leans)
        for name in group:
            st.probe[name], st.steps[name] = bool(useful), step
            if cv.form.kind == "via":  # each via point its own step: one may take what tips another
                st.point_steps[name] = tuple(
                    _judge(st, [(s, c, summary) for (_, s, at), (c, summary) in zip(index, evaluated)
                                if at == (name, k)], leans)[1] for k in range(cv.knots))
    st.tell()
    return best


def probe_runs(cv: OffsetCurves, groups, leans) -> int:
    """How many runs the probe of ``groups`` (:func:`probe_groups`) takes on ``cv``'s form, one
    environment: a run per pattern (or, on the via form, per joint and via point), lean and sign."""
    if cv.form.kind == "via":
        return sum(len(g) for g, _ in groups) * cv.knots * len(leans) * 2
    return sum(len(p) for _, p in groups) * len(leans) * 2


Index = list[tuple[tuple[str, ...], float, tuple[str, int] | None]]


def _via_points(cv: OffsetCurves, groups, leans) -> tuple[list[np.ndarray], Index]:
    """The via form's probe: one via point of one joint moved, + and -, each (a joint and its twin
    apart: at a via point one of them is the stance leg's); and each one's (group, offset [rad],
    (joint, via point's index))."""
    xs: list[np.ndarray] = []
    index: Index = []
    for group, _ in groups:
        for name in group:
            base = cv.joints.index(name) * (cv.knots + 1)
            for k in range(cv.knots):
                for s in leans:
                    for sign in (1.0, -1.0):
                        x = np.zeros(cv.size)
                        x[base + k] = sign * s
                        xs.append(x)
                        index.append((group, s, (name, k)))
    return xs, index


def _leans(cv: OffsetCurves, groups, leans) -> tuple[list[np.ndarray], Index]:
    """The probe's parameter vectors, each a constant lean of one group's pattern, + and -; and
    each one's (group, lean [rad], None)."""
    xs: list[np.ndarray] = []
    index: Index = []
    for group, patterns in groups:
        cols = [cv.joints.index(n) * (cv.knots + 1) + cv.knots for n in group]
        for pattern in patterns:
            for s in leans:
                for sign in (1.0, -1.0):
                    x = np.zeros(cv.size)
                    x[cols] = sign * s * np.asarray(pattern)
                    xs.append(x)
                    index.append((group, s, None))
    return xs, index


def _judge(st: SearchState, mine, leans) -> tuple[bool, float]:
    """One group's probe runs ``mine`` ((lean, cost, summary) each): whether a lean changed what
    the judge counts, and the initial step [rad]: half the largest lean that keeps the regular
    run's tier (if everything falls, half the lean that did best)."""
    cost = st.cost
    order = {"kept": 0, "over tilt": 1, "fell": 2}
    reg_counts, reg_tier = cost.counts(st.regular.summary), cost.tier(st.regular_cost)
    useful = any(order[cost.tier(c)] < order[reg_tier] or cost.counts(summary) < reg_counts - least_progress(cost, reg_counts)
                 for _, c, summary in mine)
    if reg_tier == "fell":  # everything falls: the lean that did best sets the scale
        step = 0.5 * min(mine, key=lambda m: m[1])[0]
    else:
        keep = [s for s in leans if all(order[cost.tier(c)] <= order[reg_tier] for t, c, _ in mine if t == s)]
        step = 0.5 * (max(keep) if keep else leans[0] / 4)
    return useful, step


def add_joints(st: SearchState, cv: OffsetCurves) -> OffsetCurves | None:
    """``cv`` with up to ``add_joints`` joints added: of sim.suggest's best-ranked joints (with
    their twins), the groups whose leans did best in a probe; None if none is left to add."""
    search, settings, motion = st.evaluator, st.settings, st.motion
    ranked = ranked_joints(motion, st.config, settings, cv.joints)
    search.used += 1  # sim.suggest plays the regular run
    pair = [(("left", "right"), ((1.0, 1.0), (1.0, -1.0)))]  # a left/right pair, for its probe's size
    per_group = probe_runs(cv, pair, probe_leans(cv.form.kind, candidate=True)) * len(search.configs)
    room = (st.budget - search.used) // per_group if settings.step == 0 else CANDIDATE_GROUPS
    groups = candidate_groups(ranked, motion.robot, cv.joints, min(CANDIDATE_GROUPS, max(1, room)))
    if not groups:
        return None
    trial, _ = cv.extend(np.zeros(cv.size), cv.joints + tuple(n for g in groups for n in g))
    before = search.best
    new = _taken(probe(st, trial, [n for g in groups for n in g], candidate=True), settings.add_joints)
    for name in trial.joints:  # the probed joints not taken are not in the result
        if name not in new and name not in cv.joints:
            st.probe.pop(name, None)
            st.steps.pop(name, None)
            st.point_steps.pop(name, None)
    st.added = tuple(st.added) + tuple(new)
    wider, _ = cv.extend(np.zeros(cv.size), cv.joints + tuple(new))
    assert search.best is not None  # the regular run's at least
    if search.best.curves is trial:  # a probe is the best: on the joints kept, if it can be
        x = trial.carry(search.best.x, wider)
        search.best = before if x is None else Best(search.best.cost, x, wider, search.best.motion,
                                                    search.best.summary)
    return wider


def _taken(best: dict[tuple[str, ...], float], most: int) -> list[str]:
    """The joints to add: the probed groups in order of their best cost, up to ``most`` joints
    (the first group in any case, cut to ``most``)."""
    new: list[str] = []
    for group in sorted(best, key=best.__getitem__):
        if len(new) + len(group) <= most or not new:
            new.extend(group[:most - len(new)] if len(group) > most else group)
        if len(new) >= most:
            break
    return new


def twin(name: str, robot: str) -> str | None:
    """The other side's joint of a left/right joint (None for a joint of the body's middle)."""
    for a, b in (("left_", "right_"), ("right_", "left_")):
        if name.startswith(a) and b + name[len(a):] in robot_spec(robot).index:
            return b + name[len(a):]
    return None


def ranked_joints(motion: Motion, config: RunConfig, settings: CorrectionConfig, have) -> tuple[str, ...]:
    """Every joint not in ``have``, best first, by ``sim.suggest``'s score of it alone on the
    regular run (its flagged steps' ZMP corrections; none if the run has no flagged step)."""
    from sim import suggest as sg

    need = sg.demand(motion, config, settings)
    ranked = sg.rank(need, sg.candidate_sets(sg.default_candidates(motion.robot), 1, motion.robot),
                     settings.max_step, "both")
    return tuple(r.joints[0] for r in ranked if r.joints[0] not in have)


def candidate_groups(ranked, robot: str, have, count: int) -> list[tuple[str, ...]]:
    """The first ``count`` groups of ``ranked`` joints: each with its twin (unless it has one
    in ``have``), in rank order, none twice."""
    out: list[tuple[str, ...]] = []
    seen = set(have)
    for name in ranked:
        if name in seen:
            continue
        other = twin(name, robot)
        group: tuple[str, ...] = (name, other) if other and other not in seen else (name,)
        out.append(group)
        seen.update(group)
        if len(out) >= count:
            break
    return out


def probe_groups(names, robot: str) -> list[tuple[tuple[str, ...], tuple[tuple[float, ...], ...]]]:
    """The probe's groups of ``names``: a joint alone (lean it + and -), or a joint with its twin
    (lean both the same way, and opposite ways)."""
    out: list[tuple[tuple[str, ...], tuple[tuple[float, ...], ...]]] = []
    seen: set[str] = set()
    for name in names:
        if name in seen:
            continue
        other = twin(name, robot)
        if other is not None and other in names and other not in seen:
            out.append(((name, other), ((1.0, 1.0), (1.0, -1.0))))
            seen.update((name, other))
        else:
            out.append(((name,), ((1.0,),)))
            seen.add(name)
    return out
