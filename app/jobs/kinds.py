"""The job kinds: a typed table ``kind -> function(spec, motion, ctx) -> Outcome``.

Every kind takes the job's run specification (``sim.spec.RunSpec``, exactly as recorded), the
motion it plays (parsed from the job's motion.xml) and a :class:`JobContext` (the job's folder,
progress, cancel and the frame sink), and returns an :class:`Outcome`. The worker
(``app.jobs.worker``) calls it; nothing is discovered or dropped on the way.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sim.motion import Motion
from sim.spec import RunSpec

if TYPE_CHECKING:  # annotations only: the API's process imports this module and needs no engine (numba)
    from sim.runner import Monitor, Summary, Trace


@dataclass(frozen=True)
class JobContext:
    """What a job function may use besides its spec and motion.

    Attributes:
        out_dir: The job's folder (files written here are the job's files).
        progress: ``progress(fraction, iteration=0, fzmp_count=0)``; raises
            ``app.jobs.reporting.JobCancelled`` once the job is cancelled.
        monitor: Watches every run (the live frames); a ``sim.runner.Monitor``.
        run_progress: A ``sim.runner.Progress`` (``(fraction, episodes)``) that reports the
            progress of a job's single run.
        options: The kind's own parameters from the job's record (a sweep's axes).
        should_stop: True once the job is to stop (cancelled, or the server stopping), for work
            that waits rather than reports (a sweep waiting on its cells' processes).
    """

    out_dir: Path
    progress: Callable[..., None]
    monitor: Monitor | None = None
    run_progress: Callable[[float, int], None] | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    should_stop: Callable[[], bool] = field(default=lambda: False)


@dataclass
class Outcome:
    """What a job produced: its summary, the trace of its (last or actual) run, and the
    document saved as result.json (None: none)."""

    summary: Summary | None  # None: the job has no one run (a sweep)
    trace: Trace | None = None
    result: dict | None = field(default=None, repr=False)


JobFunction = Callable[[RunSpec, Motion, JobContext], Outcome]


@dataclass(frozen=True)
class Kind:
    """One job kind."""

    name: str
    run: JobFunction
    description: str
    needs_preset: bool = False
    corrects: bool = False  # whether it writes a corrected motion (corrected.xml)


def run_regular(spec: RunSpec, motion: Motion, ctx: JobContext) -> Outcome:
    """Play the motion in the spec's environment."""
    from sim.runner import motion_targets, run

    config = spec.run_config()
    robot = config.world(motion)
    t, q = motion_targets(motion, config, float(robot.model.opt.timestep))
    result = run(motion, config, robot=robot, targets=(t, q), monitor=ctx.monitor, progress=ctx.run_progress)
    return Outcome(result.summary, result.trace)


def run_learn(spec: RunSpec, motion: Motion, ctx: JobContext) -> Outcome:
    """The learning run: play the motion and fill the (q_a, J) table (section 4.4.1)."""
    from sim.counterbalance import learn

    res = learn(motion, spec.run_config(), spec.settings, progress=ctx.progress, monitor=ctx.monitor)
    return Outcome(res.summary, res.trace, res.to_dict())


GENERATIONS_JOURNAL = "generations.jsonl"
"""A job's optimiser writes one line per generation here as it ends (the view's live chart)."""


def journal_to(out_dir: Path):
    """A ``journal`` for ``sim.correct.correct`` that appends each generation to the job's
    :data:`GENERATIONS_JOURNAL` (one JSON line each, flushed: a reader sees whole lines)."""
    import json

    from app.jsonsafe import finite

    def write(generation: dict) -> None:
        with open(out_dir / GENERATIONS_JOURNAL, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(finite(generation)) + "\n")

    return write


def run_counterbalance(spec: RunSpec, motion: Motion, ctx: JobContext) -> Outcome:
    """The spec's corrector (``settings.method``: Figure 4.5's loop, or the optimiser): regular,
    iterations or generations, actual; the result's files into the job's folder."""
    from app.store.result_files import write_result_files
    from sim.correct import correct

    res = correct(spec, motion, progress=ctx.progress, monitor=ctx.monitor, journal=journal_to(ctx.out_dir))
    write_result_files(res, ctx.out_dir)
    return Outcome(res.actual.summary, res.actual.trace, dict(res.to_dict(), spec=spec.to_dict()))


def run_experiment(spec: RunSpec, motion: Motion, ctx: JobContext) -> Outcome:
    """A chapter 5 preset (already resolved into ``spec``), with its files and figures."""
    from app.experiment_files import run_and_save

    exp = run_and_save(spec, motion, out_dir=ctx.out_dir, progress=ctx.progress, monitor=ctx.monitor,
                       journal=journal_to(ctx.out_dir))
    return Outcome(exp.summary, exp.trace, dict(exp.to_dict(), corrected_motion="corrected.xml"))


def sweep_of(spec: RunSpec, motion_xml: str, options: Mapping[str, Any]):
    """The ``sim.sweep.Sweep`` of a sweep job: the spec as its base, ``options`` {"kind",
    "axes": {name: [values]}}. Raises SpecError naming the field."""
    from sim import sweep as sw
    from sim.checks import SpecError

    axes = options.get("axes") or {}
    if not isinstance(axes, Mapping) or not axes:
        raise SpecError("sweep.axes: give at least one field and its values", field="sweep.axes")
    out = []
    for name, values in axes.items():
        if not isinstance(values, (list, tuple)) or not values:
            raise SpecError(f"sweep.axes.{name}: a list of values", field=f"sweep.axes.{name}")
        if name == "joints":
            values = tuple(tuple(v) if isinstance(v, (list, tuple)) else tuple(str(v).split(",")) for v in values)
        out.append(sw.Axis(name, tuple(values)))
    sweep = sw.Sweep(kind=options.get("kind", "regular"), base=spec, axes=tuple(out), motion_xml=motion_xml)
    # the size is the product of the axes' lengths, known before a cell is built (building and
    # checking 10^6 cells to count them cost minutes of the server's CPU)
    if sweep.size > MAX_SWEEP_CELLS:
        shape = " x ".join(str(n) for n in sweep.shape)
        raise SpecError(f"sweep.axes: {shape} = {sweep.size} cells; a job sweeps at most {MAX_SWEEP_CELLS}",
                        field="sweep.axes")
    sweep.cells()  # every cell's spec is checked (SpecError naming the field), at most 100 of them
    return sweep


MAX_SWEEP_CELLS = 100


def sweep_workers(sweep) -> int:
    """The cell processes a sweep job runs at once: one per core, fewer if the memory available
    would not hold that many of its cells (``app.jobs.backends.memory_workers``)."""
    from app.jobs.backends import cell_bytes, memory_workers

    return memory_workers(cell_bytes(sweep.kind, sweep.longest_s()))


def run_sweep(spec: RunSpec, motion: Motion, ctx: JobContext) -> Outcome:
    """A grid of runs or experiments around the spec (``options``: the sweep's kind and axes),
    on this machine's cores; the journal and results.csv grow as each cell ends (the view draws
    its map from them), the robustness map (map.png) at the end, the rows in result.json."""
    from app.jobs.backends import LocalBackend
    from app.jobs.sweep_run import execute
    from sim.motion import motion_to_bytes

    xml = motion_to_bytes(motion).decode("utf-8")
    sweep = sweep_of(spec, xml, ctx.options)
    cells = sweep.cells()

    def tick(rows):
        done = sum(r["status"] == "done" for r in rows)
        ctx.progress(len(rows) / len(cells), iteration=len(rows), fzmp_count=len(rows) - done)

    # the sweep's folder is the job's: sweep.json, journal.jsonl, results.csv and .parquet; a
    # cancel ends the running cells at once (the job's worker goes on to the next job)
    backend = LocalBackend(sweep_workers(sweep))
    rows, complete = execute(sweep, cells, ctx.out_dir, backend, log=_Quiet(), on_row=tick,
                             should_stop=ctx.should_stop)
    if not complete:
        ctx.progress(len(rows) / len(cells))  # raises JobCancelled: the job was stopped
    if len([a for a in sweep.axes if len(a.values) > 1]) in (1, 2) and rows:
        from app.sweep_figures import robustness_map

        robustness_map(sweep, rows, ctx.out_dir / "map.png")
    return Outcome(None, None, {"spec": spec.to_dict(), "sweep": dict(ctx.options), "shape": list(sweep.shape),
                                "rows": rows})


class _Quiet:
    """A log that drops what it is given (a job reports through its progress)."""

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass


def run_suggest(spec: RunSpec, motion: Motion, ctx: JobContext) -> Outcome:
    """Rank joint sets for correction on the spec's motion and environment (``sim.suggest``),
    and with the option ``verify`` N run the best N and the robot's torso joints as experiments
    (``app.jobs.suggestions.verify_best``, as ``counterbalance suggest`` does); the ranking and
    the verification in result.json, the regular run as the job's run."""
    from app.jobs import suggestions
    from sim import suggest as sg
    from sim.motion import motion_to_bytes

    max_joints = int(ctx.options.get("max_joints", 2))
    verify = int(ctx.options.get("verify", 0))
    need = sg.demand(motion, spec.run_config(), spec.settings)
    ranked = tuple(sg.rank(need, sg.candidate_sets(sg.default_candidates(motion.robot), max_joints, motion.robot),
                           spec.settings.max_step, spec.settings.legs))
    episodes = need.run.summary.fzmp_episodes
    xml = motion_to_bytes(motion).decode("utf-8") if verify else ""  # the experiments' motion, if any run
    found = suggestions.verify_best(need, ranked, motion, xml, spec.motion, spec.environment, spec.settings,
                                    verify=verify, on_verified=lambda done, total: ctx.progress(done / total, 0, episodes))
    ranking = [{"joints": list(r.joints), "score": r.score, "residual": r.residual,
                "conditioning": r.conditioning, "headroom": r.headroom} for r in ranked[:max(10, verify)]]
    return Outcome(need.run.summary, need.run.trace, {"spec": spec.to_dict(), "ranking": ranking,
                                                      "flagged_steps": int(len(need.dp)),
                                                      "verified": suggestions.report(found, verify)["verified"]})


KINDS: dict[str, Kind] = {k.name: k for k in (
    Kind("regular", run_regular, "play the motion in the environment"),
    Kind("learn", run_learn, "learning run: record (q, J) along the motion (section 4.4.1)"),
    Kind("compensate", run_counterbalance,
         "compensation iterations with Jacobian updates (Figure 4.5); the same loop as pipeline",
         corrects=True),
    Kind("actual", run_regular, "play the corrected motion MG' (the motion given: a saved corrected.xml)"),
    Kind("pipeline", run_counterbalance, "regular, learning, compensation iterations and actual run",
         corrects=True),
    Kind("experiment", run_experiment, "one of chapter 5's experiment presets", needs_preset=True,
         corrects=True),
    Kind("sweep", run_sweep, "a grid of runs or experiments around the spec (the body's sweep: kind, axes)"),
    Kind("suggest", run_suggest, "rank joint sets for correction on the motion (sim.suggest)"),
)}


def presets() -> tuple[str, ...]:
    """The experiment preset names (``sim.experiments.PRESETS``)."""
    from sim.experiments import PRESETS

    return tuple(PRESETS)
