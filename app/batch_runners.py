"""Batch runners beyond this process's threads for the optimiser's populations
(``sim.correct.runners.BatchRunner``): the sweep backends (``app.sweep_backends``) running
``sim.correct.runners.score_item`` on plain data, so a population can spread over a Ray cluster
(or local worker processes) as a sweep's cells do. A run is deterministic: the scores equal
``LocalRunner``'s.
"""

from __future__ import annotations

from collections.abc import Sequence

from sim.correct.cost import Score
from sim.correct.runners import plain_config
from sim.motion import Motion, motion_to_bytes
from sim.runner import RunConfig

TARGET = "sim.correct.runners:score_item"


class BackendRunner:
    """Each run one task of a sweep backend (``app.sweep_backends.backend``)."""

    def __init__(self, backend) -> None:
        self.backend = backend
        self.name = backend.name

    def scores(self, items: Sequence[tuple[Motion, RunConfig]]) -> list[Score]:
        out: list[Score | None] = [None] * len(items)
        errors: list[str] = []
        xml = {}
        tasks = []
        for k, (motion, config) in enumerate(items):
            key = id(motion)
            if key not in xml:  # one XML per motion, however many environments play it
                xml[key] = motion_to_bytes(motion).decode("utf-8")
            tasks.append((str(k), (xml[key], motion.robot, plain_config(config))))

        def on_result(key, result, error) -> None:
            if error is not None:
                errors.append(f"run {key}: {error}")
            else:
                out[int(key)] = Score.from_dict(result)

        self.backend.map(tasks, on_result)
        if errors:
            raise RuntimeError(f"{len(errors)} of {len(items)} runs failed; {errors[0]}")
        return out  # type: ignore[return-value]


class RayRunner(BackendRunner):
    """Ray tasks (``address``: "auto" joins or starts a Ray here, or a cluster's address).

    Raises:
        RuntimeError: naming the missing package if Ray is not installed.
    """

    def __init__(self, address: str = "auto") -> None:
        from app.sweep_backends import RayBackend

        super().__init__(RayBackend(address, target=TARGET))
