"""Batch runners: many (motion, run settings) at once -> their scores, for the optimiser's
populations.

``LocalRunner`` plays them on this machine's threads (``sim.engine.batch.run_batch``). Another
runner (``app.batch_runners.RayRunner``: Ray tasks through the sweep backends) only has to give
the same scores for the same items: :func:`score_item` is the plain-data function a remote worker
calls, and a run is deterministic, so a score does not depend on where it was computed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from sim.correct.cost import Score, score_of
from sim.engine.batch import run_batch
from sim.motion import Motion
from sim.runner import RunConfig


def _score(result) -> Score:
    """A run's score, with its trace's step [s] (1 ms for a trace of one row)."""
    t = result.trace.t
    return score_of(result, float(t[1] - t[0]) if len(t) > 1 else 0.001)


class BatchRunner(Protocol):
    """Plays a batch of runs and scores them."""

    name: str

    def scores(self, items: Sequence[tuple[Motion, RunConfig]]) -> list[Score]:
        """The :class:`sim.correct.cost.Score` of each (motion, config), in the items' order."""


class LocalRunner:
    """The items on ``threads`` threads of this process (default: every core)."""

    name = "local"

    def __init__(self, threads: int | None = None) -> None:
        self.threads = threads

    def scores(self, items: Sequence[tuple[Motion, RunConfig]]) -> list[Score]:
        out: list[Score | None] = [None] * len(items)

        def done(k, result):  # keep only the score: a trace is ~20 MB
            out[k] = _score(result)
            result.trace = None

        run_batch(items, threads=self.threads, done=done)
        return out  # type: ignore[return-value]


def score_item(motion_xml: str, robot: str, run_config: dict) -> dict:
    """One run from plain data (a remote worker's task): the Figure 4.1 XML, its robot and
    ``RunConfig`` fields (``environment`` as ``Environment.to_dict()``) -> ``Score.to_dict()``."""
    from sim.environment import Environment
    from sim.motion import parse_motion
    from sim.runner import run

    motion = parse_motion(motion_xml, source="<candidate>", robot=robot)
    fields = dict(run_config)
    fields["environment"] = Environment.from_dict(fields.get("environment", {}))
    result = run(motion, RunConfig(**fields))
    return _score(result).to_dict()


def score_run(motion: Motion, config: RunConfig) -> dict:
    """One run from the objects themselves (a local worker process's task: they arrive pickled,
    which costs less than writing and parsing the motion's XML) -> ``Score.to_dict()``."""
    from sim.runner import run

    result = run(motion, config)
    return _score(result).to_dict()


def plain_config(config: RunConfig) -> dict:
    """``config`` as the plain data :func:`score_item` takes (the balance settings are the
    defaults on every worker: RunConfig's own)."""
    return {"environment": config.environment.to_dict(), "interp": config.interp, "settle_s": config.settle_s,
            "tail_s": config.tail_s, "fall_height": config.fall_height, "fall_tilt": config.fall_tilt}
