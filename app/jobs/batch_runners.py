"""Batch runners beyond this process's threads for the optimiser's populations
(``sim.correct.runners.BatchRunner``): the sweep backends (``app.jobs.backends``) running
``sim.correct.runners.score_item`` on plain data, so a population can spread over a Ray cluster
(or local worker processes) as a sweep's cells do. A run is deterministic: the scores equal
``LocalRunner``'s.

``ProcessRunner`` keeps local worker processes for a whole optimisation: the runs' Python parts
(the stance schedule, the gait figures, the tipping foot's held-flat point) hold the GIL for about
a third of a run (profiled: QRIO exp2's candidates), so two threads play a population 1.6-1.7x
faster than one, where two processes play it 1.8-2.0x faster.
"""

from __future__ import annotations

from collections.abc import Sequence

from sim.correct.cost import Score
from sim.correct.runners import plain_config
from sim.motion import Motion, motion_to_bytes
from sim.runner import RunConfig

TARGET = "sim.correct.runners:score_item"
LOCAL_TARGET = "sim.correct.runners:score_run"


class BackendRunner:
    """Each run one task of a sweep backend (``app.jobs.backends.backend``)."""

    def __init__(self, backend) -> None:
        self.backend = backend
        self.name = backend.name

    def scores(self, items: Sequence[tuple[Motion, RunConfig]]) -> list[Score]:
        xml: dict[int, str] = {}
        tasks = []
        for k, (motion, config) in enumerate(items):
            key = id(motion)
            if key not in xml:  # one XML per motion, however many environments play it
                xml[key] = motion_to_bytes(motion).decode("utf-8")
            tasks.append((str(k), (xml[key], motion.robot, plain_config(config))))
        return _collect(self.backend, tasks, len(items))


def _collect(backend, tasks, n: int) -> list[Score]:
    out: list[Score | None] = [None] * n
    errors: list[str] = []

    def on_result(key, result, error) -> None:
        if error is not None:
            errors.append(f"run {key}: {error}")
        else:
            out[int(key)] = Score.from_dict(result)

    backend.map(tasks, on_result)
    if errors:
        raise RuntimeError(f"{len(errors)} of {n} runs failed; {errors[0]}")
    return out  # type: ignore[return-value]


class ProcessRunner:
    """Each run one task of ``workers`` worker processes on this machine (default: every core),
    kept from one population to the next; ``close()`` (or the end of a ``with`` block) ends
    them. The motions and settings travel pickled (``sim.correct.runners.score_run``)."""

    name = "processes"

    def __init__(self, workers: int | None = None) -> None:
        from app.jobs.backends import LocalBackend

        self.backend = LocalBackend(workers, target=LOCAL_TARGET, keep=True)

    def scores(self, items: Sequence[tuple[Motion, RunConfig]]) -> list[Score]:
        return _collect(self.backend, [(str(k), (m, c)) for k, (m, c) in enumerate(items)], len(items))

    def close(self) -> None:
        self.backend.close()

    def __enter__(self) -> ProcessRunner:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class RayRunner(BackendRunner):
    """Ray tasks (``address``: "auto" joins or starts a Ray here, or a cluster's address).

    Raises:
        RuntimeError: naming the missing package if Ray is not installed.
    """

    def __init__(self, address: str = "auto") -> None:
        from app.jobs.backends import RayBackend

        super().__init__(RayBackend(address, target=TARGET))
