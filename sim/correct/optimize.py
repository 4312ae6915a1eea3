"""The second corrector: a search over the whole motion (``CorrectionConfig.method`` "optimize").

The correction is one offset curve per chosen joint (``sim.correct.curves``: cubic-spline knots
and a constant lean, over the gait cycle or over time), added at the motion's via points and
clipped to the joints' ranges. CMA-ES (pycma), or a compass search (``sim.correct.pattern``),
searches the curves' parameters; each generation is one batch of runs (``sim.correct.runners``:
local threads, or Ray), ranked by a cost that orders runs as the judge ``better`` does, or by
the targets (``rank``; ``sim.correct.cost``).

1. regular run (the run the correction must beat; it streams to the monitor: the live ghost);
   a clean regular run (no fall, no episode, nothing on an edge) needs nothing.
2. warm start (``warm_start``): the thesis loop on the same settings; if its actual run costs less
   than the regular one and does not fall, the offsets are added to its corrected motion from
   then on (its actual run is that motion's run), and if that run is clean it is the result; if
   it costs less but falls, it is only the candidate to beat;
3. probe: per joint a constant lean of +-0.005, 0.02 and 0.08 rad, one batch: each joint's
   initial step is the largest lean that keeps the regular run's tier (no new fall, no new tilt
   over the limit), half of it; a joint that changes nothing the judge counts is of no use;
4. search: CMA-ES from the best point seen (zero, the warm start or a probe), per-parameter
   steps from the probe (or ``step``). After ``patience`` generations in which only the tie
   terms (the offsets' size) improved, or when CMA-ES itself stops (a collapsed search): stop if
   the best run is clean; else restart from the best point, first with joints added from
   ``sim.suggest``'s ranking (their left/right twins too) when ``add_joints`` allows, then with a
   doubled population. Or (``search`` "pattern") the compass search of ``sim.correct.pattern``
   from the best point, on the same steps; on the via form, a pass that ends better but not
   clean is followed by another from its best motion, with the via points placed anew by that
   motion's events. The budget (runs, everything included) ends it in any case;
5. actual run: the best candidate's motion, written as a Figure 4.1 file and read back, played
   once more (with the monitor): it equals the candidate's run, and corrected.xml replays it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from sim.correct.cost import CostModel, clean, score_of
from sim.correct.curves import OffsetCurves, choose_form, stands, via_form
from sim.correct.pattern import pattern_search
from sim.correct.probe import add_joints, probe
from sim.correct.result import OptimizeResult
from sim.correct.runners import BatchRunner, LocalRunner
from sim.correct.search import Best, Evaluator, ProgressFn, SearchState, Stall
from sim.counterbalance.config import CorrectionConfig
from sim.counterbalance.judge import TILT_SLACK_DEG
from sim.counterbalance.observer import Corrections
from sim.counterbalance.shaping import as_played, motion_trajectory
from sim.motion import Motion
from sim.runner import RunConfig, run
from sim.summary import EDGE_EVENT_S

BOUND = 0.6
"""Every curve parameter stays within +-BOUND [rad] (the joints' ranges clip the sum anyway)."""
MAX_POPULATION = 256


def optimize(motion: Motion, config: RunConfig | None = None, settings: CorrectionConfig | None = None, *,
             runs: BatchRunner | None = None, progress: ProgressFn | None = None, monitor=None,
             journal: Callable[[dict], None] | None = None) -> OptimizeResult:
    """Correct ``motion`` by the search of the module docstring.

    Args:
        motion: The motion (MG).
        config: Its environment and run settings.
        settings: The correction settings (``method`` is not looked at: this is "optimize").
        runs: Where the populations run (default: this machine's threads).
        progress: ``progress(fraction, iteration=generation, fzmp_count=best episodes)`` after
            every batch; fraction = runs made / budget.
        monitor: Watches the regular and the actual run (``sim.runner.Monitor``).
        journal: Called with each generation's ``Generation.to_dict()`` as it ends.
    """
    settings = settings or CorrectionConfig()
    config = config or RunConfig(interp=settings.interp)
    if config.interp != settings.interp:
        raise ValueError(f"the run's interpolation {config.interp!r} is not the settings' {settings.interp!r}")
    st = _regular(motion, config, settings, runs or LocalRunner(), progress or (lambda *a, **k: None), monitor)
    if clean(st.regular.summary):
        return _finish(st, "the regular run is clean: nothing to correct")
    if settings.warm_start and _warm_start(st):
        return _finish(st, "clean: the thesis loop's correction (the warm start)")
    probe(st, st.curves, st.curves.joints)
    # the given joints cannot do it: none of their leans improved what the judge counts (or, if
    # the regular run falls, kept it from falling); on the via form the probe chooses which
    # joints' via points to move, so the candidates are probed at once
    if settings.add_joints and st.probe and (st.form.kind == "via" or not any(st.probe.values())):
        st.curves = add_joints(st, st.curves) or st.curves
    return _finish(st, _search(st, journal))


def _regular(motion: Motion, config: RunConfig, settings: CorrectionConfig, runs: BatchRunner,
             progress: ProgressFn, monitor) -> SearchState:
    """1.: the regular run, and the search state it sets: the cost model (the run's length, the
    regular run's tilt and distance), the curves' form, and the regular run as the best."""
    started = time.perf_counter()
    robot = config.world(motion)
    dt = float(robot.model.opt.timestep)
    search = Evaluator(motion, config, settings, runs)
    progress(0.0, iteration=0, fzmp_count=0)
    regular = run(motion, config, robot=robot, monitor=monitor)
    search.used += 1
    reg = regular.summary
    tilt_limit = math.inf if reg.fell else reg.max_sole_tilt_deg + TILT_SLACK_DEG
    full_steps = int(round((search.traj.times[-1] + config.tail_s) / dt)) + 1
    search.cost = cost = CostModel(steps=full_steps, dt=dt, tilt_limit=tilt_limit, distance=reg.distance_m,
                                   rank=settings.rank)
    regular_cost = cost(score_of(regular, dt))
    if settings.curve == "via" and not clean(reg):  # a clean run has no event to place them by
        form = _via_of(search, regular, settings.knots)
    else:
        form = choose_form("auto" if settings.curve == "via" else settings.curve, search.spans,
                           float(search.traj.times[-1]), config.environment.pushes)
    knots = len(form.points) if form.kind == "via" else settings.knots
    curves = OffsetCurves(search.traj, tuple(settings.joints), form, knots, motion.robot)
    search.best = Best(regular_cost, np.zeros(curves.size), curves, motion, reg)
    return SearchState(motion=motion, config=config, settings=settings, evaluator=search, robot=robot, dt=dt,
                       regular=regular, regular_cost=regular_cost, cost=cost, form=form, curves=curves,
                       progress=progress, monitor=monitor, started=started)


def _via_of(search: Evaluator, result, knots: int):
    """The via form of the motion searched (``search``'s base) placed by ``result``'s events: its
    episodes, and the edge stands the summary counts (EDGE_EVENT_S and longer)."""
    tr = result.trace
    (a, wa), (b, wb) = stands(tr.t, tr.flag), stands(tr.t, tr.edge, EDGE_EVENT_S)
    return via_form(search.spans, search.traj.times, np.concatenate((a, b)), np.concatenate((wa, wb)), knots)


def _warm_start(st: SearchState) -> bool:
    """2.: the thesis loop's corrected motion. If it is better and does not fall, the offsets are
    added to it (its actual run is that motion's run); if it is better but falls, it is only a
    candidate to beat (a falling correction is no base: HOAP-2 exp3's held lean left the search
    9 episodes, where the motion itself gave 0). True if it is the result: used, and clean (only
    the offsets' size could improve)."""
    from sim.counterbalance import counterbalance

    search = st.evaluator
    thesis = counterbalance(st.motion, st.config, st.settings)
    search.used += 1 + len(thesis.iterations)
    thesis_cost = st.cost(score_of(thesis.actual, st.dt))
    used = thesis_cost < st.regular_cost and not thesis.actual.summary.fell
    st.warm = {"actual": thesis.actual.summary.to_dict(), "iterations": len(thesis.iterations),
               "cost": thesis_cost, "used": used}
    if used:
        search.rebase(thesis.corrected)
        st.curves = OffsetCurves(search.traj, st.curves.joints, st.form, st.curves.knots, st.motion.robot)
    if thesis_cost < st.regular_cost:  # x = 0 of these curves: the search starts from their base
        search.best = Best(thesis_cost, np.zeros(st.curves.size), st.curves, thesis.corrected,
                           thesis.actual.summary)
    st.tell()
    return used and clean(thesis.actual.summary)


def _search(st: SearchState, journal: Callable[[dict], None] | None) -> str:
    """4.: CMA-ES from the best point seen, restarted until the stop rule or the budget ends it;
    why it stopped. A restart that is not clean adds joints first (once, when ``add_joints``
    allows and finds any), else doubles the population."""
    if st.settings.search == "pattern":
        return _patterns(st, journal)
    restart, popsize = 0, st.settings.population
    while True:
        es, lam = _strategy(st, restart, popsize)
        why = _generations(st, es, lam, restart, journal)
        best = st.evaluator.best
        assert best is not None  # the regular run's at least
        if why is None:
            return "budget"
        if clean(best.summary) and st.cost.tier(best.cost) == "kept":
            return f"clean; {why}"
        restart += 1  # not clean: restart from the best, with more joints first if there are any
        if st.settings.add_joints and not st.added:
            wider = add_joints(st, st.curves)
            if wider is not None:
                st.curves = wider
                continue
        popsize = 2 * lam


def _patterns(st: SearchState, journal: Callable[[dict], None] | None) -> str:
    """4. with ``search`` "pattern": compass searches (``sim.correct.pattern``); why they stopped.
    A pass that ends better but not clean on the via form is followed by another from its best
    motion, on via points placed anew by that motion's run (a stand fixed moves the next one to
    other via points), until a pass finds nothing better or the budget ends."""
    search, restart = st.evaluator, 0
    while True:
        start = search.best
        why = pattern_search(st, _steps(st), BOUND, journal, restart=restart)
        best = search.best
        assert best is not None and start is not None  # the regular run's at least
        if why is None:
            return "budget"
        if clean(best.summary):
            return f"clean; {why}"
        if st.form.kind != "via" or best is start or (st.budget - search.used) < 2:
            return why
        # the best motion as the new base (its offsets kept in the result: against the original)
        search.rebase(best.motion)
        again = run(best.motion, st.config, robot=st.robot)
        search.used += 1
        st.form = _via_of(search, again, st.settings.knots)
        st.curves = OffsetCurves(search.traj, st.curves.joints, st.form, len(st.form.points), st.motion.robot)
        st.point_steps = {}  # the probe's were for the old via points: each joint's own step now
        search.best = Best(st.cost(score_of(again, st.dt)), np.zeros(st.curves.size), st.curves, best.motion,
                           again.summary)
        restart += 1


def _strategy(st: SearchState, restart: int, popsize: int):
    """A CMA-ES (pycma) from the best point, carried onto the curves searched, with per-parameter
    steps from the probe; its population ``popsize`` (0: pycma's default for the size), at most
    MAX_POPULATION. Returns (the strategy, its population)."""
    import cma

    lam = min(MAX_POPULATION, popsize or int(4 + 3 * math.log(st.curves.size)))
    es = cma.CMAEvolutionStrategy(st.best_point(BOUND), 1.0, {
        "seed": st.settings.seed * 1000 + restart + 1, "popsize": lam, "CMA_stds": _steps(st), "bounds": [-BOUND, BOUND],
        "verbose": -9, "tolfun": 0, "tolfunhist": 0, "tolflatfitness": 10 ** 9, "tolstagnation": 10 ** 9,
        "tolx": 1e-6, "maxiter": 10 ** 9})
    return es, lam


def _steps(st: SearchState) -> np.ndarray:
    """(size,) each parameter's initial step [rad]: the probe's per via point, else its joint's
    (the lean's is the joint's)."""
    curves = st.curves
    return np.concatenate([np.append(st.point_steps.get(n, [st.steps[n]] * curves.knots), st.steps[n])
                           for n in curves.joints])


def _generations(st: SearchState, es, lam: int, restart: int,
                 journal: Callable[[dict], None] | None) -> str | None:
    """The generations of one strategy while the budget has room for a population: why the stop
    rule ended them (only the tie terms improved for ``patience`` generations, or CMA-ES itself
    stopped), or None (the budget)."""
    search, stall = st.evaluator, Stall(st)
    while (st.budget - search.used) // len(search.configs) >= lam:
        xs = es.ask()  # one generation: asked of CMA-ES, played as one batch, told back
        evaluated = search.evaluate(st.curves, xs)
        es.tell(xs, [c for c, _ in evaluated])
        st.record(evaluated, sigma=float(es.sigma), restart=restart, journal=journal)
        if stall.stalled(st):
            return f"only the offset size improved for {st.settings.patience} generations"
        if es.stop():
            return "the search collapsed (" + ", ".join(sorted(es.stop())) + ")"
    return None


def _finish(st: SearchState, stop: str) -> OptimizeResult:
    """5.: the actual run of the best candidate's motion (the motion as its file plays if
    nothing beat the regular run), and the result."""
    search, motion, settings = st.evaluator, st.motion, st.settings
    best = search.best
    assert best is not None  # the regular run's at least
    x, cv, m = best.x, best.curves, best.motion
    if m is motion:  # nothing beat the regular run: no correction (the motion as its file plays)
        x = np.zeros(cv.size)
        m, _ = as_played(OffsetCurves(search.original, cv.joints, cv.form, cv.knots, motion.robot).trajectory(x),
                         motion_trajectory(motion, settings.interp)[1], motion)
    played, _ = motion_trajectory(m, settings.interp)
    actual = run(m, st.config, robot=st.robot, monitor=st.monitor)
    search.used += 1
    original = search.original  # the offsets against the motion given (a warm start's included)
    offsets = played.sample(original.times)[:, cv.columns] - original.values[:, cv.columns]
    st.progress(1.0, iteration=len(st.generations), fzmp_count=actual.summary.fzmp_episodes)
    return OptimizeResult(
        joints=cv.joints, regular=st.regular, actual=actual, trajectory=played, corrected=m,
        corrections=Corrections(cv.joints, original.times.copy(), offsets), settings=settings,
        generations=st.generations, added=st.added, offsets=offsets, params=x, cost=float(best.cost),
        regular_cost=st.regular_cost, runs=search.used, stop=stop, form=cv.form.describe(),
        steps=st.steps, point_steps=st.point_steps, warm=st.warm, probe=st.probe, wall_s=time.perf_counter() - st.started)
