"""The counterbalance's settings: one frozen value, the correction part of a run specification.

Each option says what it does and its unit; the measurements behind the defaults are in
docs/results.md ("Why the loop departs from the thesis").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from sim.checks import SpecError, choice, flag, integer, non_negative, number, with_changes
from sim.interpolate import METHODS
from sim.robots import DEFAULT_ROBOT, all_joint_names, robot_spec

JACOBIAN_MODES = ("table-analytic", "table-rollout", "online-analytic", "online-rollout",
                  "regression-analytic", "regression-rollout")
INVERSES = ("pinv", "dls")
LEGS = ("both", "swing", "stance")
LEG_DOUBLE = ("drop", "keep")
LEANS = ("off", "add", "only", "split", "auto")
MAX_ITERATIONS = 50
MAX_LEAN_TRIES = 8
CORRECTORS = ("thesis", "optimize")
"""The correctors (``sim.correct``): the thesis' Figure 4.5 loop, or a search over the whole motion."""
CURVES = ("auto", "phase", "time", "via")
"""How the optimiser's offsets vary (``sim.correct.curves``): over the gait cycle, over time,
whichever fits the run (the cycle for a periodic walk, time around a push), or at single via
points of the gait cycle (those just before the regular run's episodes and edge stands)."""
RANKS = ("judge", "targets")
"""How the optimiser ranks candidates (``sim.correct.cost``): as the judge ``better`` does (imbalance
events, FZMP episodes plus edge events, first), or by the issue's targets (FZMP episodes first,
then the time on an edge)."""
SEARCHES = ("cma", "pattern")
"""The optimiser's search (``sim.correct``): CMA-ES, or a compass (pattern) search."""
MAX_BUDGET = 5000


def _opt(default: Any, doc: str, **schema: Any) -> Any:
    """A field with its one-line meaning and its constraints as JSON Schema keywords (the API's
    document states what ``__post_init__`` enforces)."""
    return field(default=default, metadata={"doc": doc, "schema": schema})


def _upto(hi: float) -> dict[str, float]:
    """A non-negative setting with an upper bound: a limit no sensible run reaches, which keeps
    step counts derived from it finite (a 1e308 s horizon overflowed an int)."""
    return {"minimum": 0, "maximum": hi}


@dataclass(frozen=True)
class CorrectionConfig:
    """Settings of the ZMP Jacobian Counterbalance (thesis section 4.4) and of the motion's
    interpolation. ``describe()`` gives each field's one-line meaning (the API's schema)."""

    joints: tuple[str, ...] = _opt(robot_spec(DEFAULT_ROBOT).role("torso"), "joints used for correction "
                                   "(names of the robot's joint table; QRIO's are Table 3.3's); the "
                                   "default robot's torso, as in the thesis' exp1",
                                   minItems=1, uniqueItems=True, items={"enum": sorted(all_joint_names())})
    alpha: float = _opt(0.5, "fraction of each correction taken, in (0, 1] (section 4.4.2)",
                        exclusiveMinimum=0, maximum=1)
    zeta: float = _opt(0.002, "below this |dp| [m] the full correction is taken", **_upto(1.0))
    iterations: int = _opt(5, f"most compensation + update iterations, 1..{MAX_ITERATIONS}",
                          minimum=1, maximum=MAX_ITERATIONS)
    jacobian: str = _opt("table-analytic", "Jacobian mode: table- or online-, then analytic or rollout",
                         enum=list(JACOBIAN_MODES))
    interp: str = _opt("simple", "interpolation of the via points (sim.interpolate.METHODS)", enum=list(METHODS))
    inverse: str = _opt("pinv", "pinv (Appendix C's pseudo-inverse) or dls (damped least squares)",
                        enum=list(INVERSES))
    damping: float = _opt(0.01, "damped-least-squares damping [m/rad]", **_upto(10.0))
    sample_dt: float = _opt(0.02, "spacing of the learning table's entries [s]", **_upto(10.0))
    spacing: float = _opt(0.02, "correction points of one episode are pooled over this window [s] (0: none)",
                          **_upto(10.0))
    lead: float = _opt(0.1, "correction via points go this long before the step that needed them [s]",
                       **_upto(10.0))
    width: float = _opt(0.1, "each correction is spread over the motion's via points within this "
                             "time by a raised cosine [s] (0: Figure B.3 exactly)", **_upto(10.0))
    rollout_horizon: float = _opt(0.06, "horizon of the rollout Jacobian [s]", **_upto(1.0))
    rollout_delta: float = _opt(0.02, "target change of the rollout Jacobian's finite difference [rad]",
                                 exclusiveMinimum=0, maximum=1.0)
    max_step: float = _opt(0.05, "largest correction of one joint at one step [rad]", **_upto(3.2))
    max_dp: float = _opt(0.03, "longest ZMP correction used; longer ones are shortened to it [m]", **_upto(1.0))
    max_total: float = _opt(0.05, "largest summed offset of one joint where spread corrections "
                                  "overlap [rad] (> 0; inf, or null in JSON: no bound)", exclusiveMinimum=0)
    legs: str = _opt("swing", "which leg's selected joints a flagged step corrects: both, swing "
                              "(the less loaded foot's leg) or stance", enum=list(LEGS))
    leg_double: str = _opt("keep", "drop or keep the leg joints' part of corrections in scheduled "
                                   "double support", enum=list(LEG_DOUBLE))
    lean: str = _opt("auto", "what an iteration does with the mean correction: off; add (a posture "
                             "offset held from t = 0, besides via points); only (just the offset); "
                             "split (offset plus what each correction has beyond it); auto (only "
                             "while the corrected motion falls, else off)", enum=list(LEANS))
    lean_alpha: float = _opt(1.0, "fraction of the mean correction the largest lean an iteration tries "
                                  "holds (each lean tried is scaled by alpha / the settings' alpha, so a "
                                  "retry after a fall tries smaller ones)", exclusiveMinimum=0, maximum=1)
    lean_tries: int = _opt(3, f"leans an iteration that holds one plays side by side: lean_alpha of "
                              f"the mean correction, then half of that, ...; the best run is kept, "
                              f"1..{MAX_LEAN_TRIES}", minimum=1, maximum=MAX_LEAN_TRIES)
    live: bool = _opt(False, "command each correction during the compensation run, as the thesis did")

    # -- the corrector, and the settings of the second one (method "optimize", sim.correct) --
    method: str = _opt("thesis", "the corrector: thesis (Figure 4.5's loop, the fields above) or "
                                 "optimize (CMA-ES over offset curves of the whole motion, the fields "
                                 "below)", enum=list(CORRECTORS))
    budget: int = _opt(300, f"optimize: most runs of the search, probe and warm start included, "
                            f"10..{MAX_BUDGET}", minimum=10, maximum=MAX_BUDGET)
    population: int = _opt(0, "optimize: candidates per generation, one batch (0: CMA-ES's default, "
                              "4 + 3 ln(parameters))", minimum=0, maximum=256)
    curve: str = _opt("auto", "optimize: offsets periodic over the gait cycle (phase), over time "
                              "(time), auto (phase for a periodic walk, time around a push), or at "
                              "single via points of the cycle, each just before an episode or edge "
                              "stand of the regular run (via)",
                      enum=list(CURVES))
    knots: int = _opt(8, "optimize: cubic-spline knots of each joint's offset curve (plus a constant "
                         "lean), 2..32; for curve via the most via points", minimum=2, maximum=32)
    step: float = _opt(0.0, "optimize: initial step of the search [rad] (0: each joint's from a "
                            "sensitivity probe)", **_upto(0.5))
    seed: int = _opt(0, "optimize: seed of the search's random numbers", minimum=0, maximum=2**31 - 1)
    warm_start: bool = _opt(True, "optimize: run the thesis loop first; its correction, if better and "
                                  "standing, is what the offsets are added to (and, if clean, the "
                                  "result); if better but falling, the candidate to beat")
    add_joints: int = _opt(2, "optimize: joints of sim.suggest's ranking (with their left/right twins) "
                              "the search may add when the given joints cannot do it (on curve via: "
                              "chosen by the probe at once) (0: never), 0..6",
                           minimum=0, maximum=6)
    patience: int = _opt(4, "optimize: stop (or restart) after this many generations in which only the "
                            "offset-size term improved, 1..50", minimum=1, maximum=50)
    perturb: int = _opt(0, "optimize: also score every candidate under this many perturbed "
                           "environments (head and side wind, slope), the worst counting, 0..4",
                        minimum=0, maximum=4)
    rank: str = _opt("judge", "optimize: rank candidates as the judge does (fewer imbalance events, "
                              "FZMP episodes plus edge events, first) or by the targets (fewer FZMP "
                              "episodes, then less time on an edge: many short edge touches instead "
                              "of a few long stands count as a gain)", enum=list(RANKS))
    search: str = _opt("cma", "optimize: CMA-ES, or a compass search (each generation every "
                              "parameter moved alone by +-its step; the best kept, else the steps "
                              "halved) that suits via points and a ranking in tiers", enum=list(SEARCHES))

    def __post_init__(self) -> None:
        joints = self.joints
        if isinstance(joints, (str, bytes, Mapping)) or not hasattr(joints, "__iter__"):
            raise SpecError(f"joints: must be a list of joint names, got {joints!r}", field="joints")
        joints = tuple(joints)
        if not joints:
            raise SpecError("joints: choose at least one joint for correction", field="joints")
        known = all_joint_names()
        for name in joints:
            if not isinstance(name, str) or name not in known:
                names = robot_spec().joint_names
                raise SpecError(f"joints: unknown joint {name!r} (valid names are those of the robots' "
                                f"joint tables: {', '.join(names[:4])}, ...)", field="joints")
        if len(set(joints)) != len(joints):
            raise SpecError("joints: a joint is listed twice", field="joints")
        object.__setattr__(self, "joints", joints)
        for name in ("alpha", "lean_alpha"):
            value = number(getattr(self, name), name)
            if not 0.0 < value <= 1.0:
                raise SpecError(f"{name}: must be in (0, 1], got {value!r}", field=name)
            object.__setattr__(self, name, value)
        integer(self.iterations, "iterations", 1, MAX_ITERATIONS)
        integer(self.lean_tries, "lean_tries", 1, MAX_LEAN_TRIES)
        choice(self.jacobian, JACOBIAN_MODES, "jacobian")
        choice(self.interp, METHODS, "interp")
        choice(self.inverse, INVERSES, "inverse")
        choice(self.legs, LEGS, "legs")
        choice(self.leg_double, LEG_DOUBLE, "leg_double")
        choice(self.lean, LEANS, "lean")
        flag(self.live, "live")
        choice(self.method, CORRECTORS, "method")
        choice(self.curve, CURVES, "curve")
        choice(self.rank, RANKS, "rank")
        choice(self.search, SEARCHES, "search")
        flag(self.warm_start, "warm_start")
        limits = CorrectionConfig.constraints()
        for name in ("budget", "population", "knots", "seed", "add_joints", "patience", "perturb"):
            integer(getattr(self, name), name, limits[name]["minimum"], limits[name]["maximum"])
        for name in ("zeta", "damping", "sample_dt", "spacing", "lead", "width", "rollout_horizon",
                     "rollout_delta", "max_step", "max_dp", "step"):
            value, hi = non_negative(getattr(self, name), name), limits[name]["maximum"]
            open_low = "exclusiveMinimum" in limits[name]  # e.g. a finite difference's step
            if value > hi or (open_low and value == 0.0):
                raise SpecError(f"{name}: must be in {'(' if open_low else '['}0, {hi:g}], got {value!r}",
                                field=name)
            object.__setattr__(self, name, value)
        total = self.max_total
        if isinstance(total, bool) or not isinstance(total, (int, float)) or math.isnan(total) or total <= 0:
            raise SpecError(f"max_total: must be > 0 [rad] (inf: no bound), got {total!r}",
                            field="max_total")
        object.__setattr__(self, "max_total", float(total))

    @property
    def table(self) -> bool:
        """Whether J comes from the learning table (else it is computed online): by its nearest
        entry ("table-") or by a regression over its entries ("regression-", thesis 7.2)."""
        return self.jacobian.startswith(("table", "regression"))

    @property
    def regression(self) -> bool:
        """Whether the table is read by locally weighted regression (``JacobianTable.regress``)."""
        return self.jacobian.startswith("regression")

    @property
    def source(self) -> str:
        """"analytic" or "rollout"."""
        return self.jacobian.split("-", 1)[1]

    def with_changes(self, changes: Mapping[str, Any]) -> CorrectionConfig:
        """A new config with some fields changed (validated; SpecError names the field)."""
        return with_changes(self, changes)

    def to_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["joints"] = list(self.joints)
        if math.isinf(self.max_total):
            out["max_total"] = None  # JSON has no inf
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CorrectionConfig:
        data = dict(data)
        if "max_total" in data and data["max_total"] is None:
            data["max_total"] = math.inf
        return cls().with_changes(data)

    @staticmethod
    def describe() -> dict[str, str]:
        """Field name -> its one-line meaning with its unit."""
        return {f.name: f.metadata["doc"] for f in fields(CorrectionConfig)}

    @staticmethod
    def constraints() -> dict[str, dict[str, Any]]:
        """Field name -> its constraints as JSON Schema keywords."""
        return {f.name: dict(f.metadata["schema"]) for f in fields(CorrectionConfig)}
