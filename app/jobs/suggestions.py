"""Suggested joint sets, ranked and verified: ``sim.suggest`` ranks the sets by their score, and
the best few (with the thesis' torso joints) are run as whole experiments, a small sweep on
this machine's cores, so the predicted rank can be set beside the measured one.

A use case of its own (``counterbalance suggest``; a suggest job ranks without verifying).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

JointSet = tuple[str, ...]


@dataclass(frozen=True)
class Suggestion:
    """A motion's ranked joint sets and the verification of the best.

    Attributes:
        need: ``sim.suggest.demand``'s answer (the regular run, the flagged steps' ``dp``).
        ranked: ``sim.suggest.rank``'s sets, best first.
        verified: The sets run as experiments, in the order they were chosen.
        measured: Joint set -> its experiment's sweep row (``sim.sweep.row``).
    """

    need: Any
    ranked: tuple[Any, ...]
    verified: tuple[JointSet, ...]
    measured: dict[JointSet, dict]

    def measured_order(self) -> list[JointSet]:
        """The verified sets that ran, better first: did not fall, fewer FZMP episodes, fewer
        flagged steps."""
        ok = [s for s in self.verified if self.measured.get(s, {}).get("status") == "done"]
        return sorted(ok, key=lambda s: _measured_key(self.measured[s]))


def _measured_key(row: dict) -> tuple:
    """Better first: did not fall, fewer FZMP episodes, fewer flagged steps."""
    return (bool(row["actual_fell"]), row["actual_fzmp_episodes"], row["actual_fzmp_steps"])


def rank(motion: Any, environment: Any, settings: Any, sets: Any) -> tuple[Any, tuple[Any, ...]]:
    """``motion``'s regular run in ``environment`` and the flagged steps' corrections
    (``sim.suggest.demand``), and ``sets`` ranked for them, best first (none if no step is
    flagged)."""
    from sim import suggest as sg
    from sim.runner import RunConfig

    need = sg.demand(motion, RunConfig(environment=environment), settings)
    return need, tuple(sg.rank(need, sets, settings.max_step, settings.legs))


def verify_best(need: Any, ranked: tuple[Any, ...], motion: Any, motion_xml: str, name: str, environment: Any,
                settings: Any, *, verify: int, workers: int | None = None,
                on_verified: Callable[[int, int], None] | None = None) -> Suggestion:
    """Run the best ``verify`` of ``ranked``, and the robot's torso joints, as experiments on
    ``workers`` local processes (``on_verified(done, total)`` after each); ``name``: the motion's
    name in their specifications."""
    from sim.robots import robot_spec

    chosen = [r.joints for r in ranked[:verify]]
    thesis = robot_spec(motion.robot).role("torso")  # the thesis' choice: the torso's joints
    if verify and thesis not in chosen:
        chosen.append(thesis)
    measured = _verify(motion, motion_xml, name, environment, settings.with_changes({"joints": thesis}),
                       chosen, workers, on_verified) if chosen else {}
    return Suggestion(need, ranked, tuple(chosen), measured)


def _verify(motion: Any, xml: str, name: str, environment: Any, settings: Any, chosen: list[JointSet],
            workers: int | None, on_verified: Callable[[int, int], None] | None) -> dict[JointSet, dict]:
    """Each joint set of ``chosen`` run as an experiment: joint set -> its sweep row."""
    from app.jobs.backends import LocalBackend
    from sim import sweep as sw
    from sim.spec import RunSpec

    base = RunSpec(motion=name, environment=environment, robot=motion.robot, settings=settings)
    sweep = sw.Sweep("experiment", base, (sw.Axis("joints", tuple(chosen)),), motion_xml=xml)
    cells = sweep.cells()
    by_key = {c.key("experiment", xml): c for c in cells}
    tasks = [(k, ("experiment", c.spec.to_dict(), None, xml)) for k, c in by_key.items()]
    measured: dict[JointSet, dict] = {}

    def done(key, result, error):
        cell = by_key[key]
        measured[cell.values["joints"]] = sw.row(cell, "experiment", result, error)
        if on_verified is not None:
            on_verified(len(measured), len(cells))

    LocalBackend(workers).map(tasks, done)
    return measured


def report(suggestion: Suggestion, verify: int) -> dict[str, Any]:
    """The ranking (at least the best 10) and the verification as plain data, scores rounded to
    4 places."""
    order = suggestion.measured_order()
    predicted = {r.joints: k + 1 for k, r in enumerate(suggestion.ranked)}
    scores = {r.joints: r for r in suggestion.ranked}
    measured = suggestion.measured
    return {
        "flagged_steps": len(suggestion.need.dp),
        "regular": suggestion.need.run.summary.to_dict(),
        "ranking": [{"joints": list(r.joints), "score": round(r.score, 4), "residual": round(r.residual, 4),
                     "conditioning": round(r.conditioning, 4), "headroom": round(r.headroom, 4)}
                    for r in suggestion.ranked[:max(10, verify)]],
        # the torso's joints may be no ranked set (more joints than max_joints): no rank, no score
        "verified": [{"joints": list(s), "predicted_rank": predicted.get(s),
                      "score": round(scores[s].score, 4) if s in scores else None,
                      "measured_rank": order.index(s) + 1 if s in order else None,
                      "actual_fzmp_episodes": measured[s].get("actual_fzmp_episodes"),
                      "actual_fell": measured[s].get("actual_fell"), "error": measured[s].get("error") or None}
                     for s in suggestion.verified if s in measured],
    }


def progress_line(done: int, total: int) -> None:
    """The command line's verification progress, on stderr."""
    print(f"\rverified {done}/{total}", end="", file=sys.stderr, flush=True)
