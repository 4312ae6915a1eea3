"""The job kinds: a typed table ``kind -> function(spec, motion, ctx) -> Outcome``.

Every kind takes the job's run specification (``sim.spec.RunSpec``, exactly as recorded), the
motion it plays (parsed from the job's motion.xml) and a :class:`JobContext` (the job's folder,
progress, cancel and the frame sink), and returns an :class:`Outcome`. The worker
(``app.worker``) calls it; nothing is discovered or dropped on the way.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from sim.motion import Motion
from sim.runner import Monitor, Summary, Trace
from sim.spec import RunSpec


@dataclass(frozen=True)
class JobContext:
    """What a job function may use besides its spec and motion.

    Attributes:
        out_dir: The job's folder (files written here are the job's files).
        progress: ``progress(fraction, iteration=0, fzmp_count=0)``; raises
            ``app.worker.JobCancelled`` once the job is cancelled.
        monitor: Watches every run (the live frames); a ``sim.runner.Monitor``.
        run_progress: A ``sim.runner.Progress`` (``(fraction, episodes)``) that reports the
            progress of a job's single run.
    """

    out_dir: Path
    progress: Callable[..., None]
    monitor: Monitor | None = None
    run_progress: Callable[[float, int], None] | None = None


@dataclass
class Outcome:
    """What a job produced: its summary, the trace of its (last or actual) run, and the
    document saved as result.json (None: none)."""

    summary: Summary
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
    from sim.robot import Robot
    from sim.runner import motion_targets, run

    config = spec.run_config()
    robot = Robot.load(config.slope)
    t, q = motion_targets(motion, config, float(robot.model.opt.timestep))
    result = run(motion, config, robot=robot, targets=(t, q), monitor=ctx.monitor, progress=ctx.run_progress)
    return Outcome(result.summary, result.trace)


def run_learn(spec: RunSpec, motion: Motion, ctx: JobContext) -> Outcome:
    """The learning run: play the motion and fill the (q_a, J) table (section 4.4.1)."""
    from sim.counterbalance import learn

    res = learn(motion, spec.run_config(), spec.settings, progress=ctx.progress, monitor=ctx.monitor)
    return Outcome(res.summary, res.trace, res.to_dict())


def run_counterbalance(spec: RunSpec, motion: Motion, ctx: JobContext) -> Outcome:
    """Figure 4.5: regular, iterations, actual; the result's files into the job's folder."""
    from app.result_files import write_result_files
    from sim.counterbalance import counterbalance

    res = counterbalance(motion, spec.run_config(), spec.settings, progress=ctx.progress, monitor=ctx.monitor)
    write_result_files(res, ctx.out_dir)
    return Outcome(res.actual.summary, res.actual.trace, dict(res.to_dict(), spec=spec.to_dict()))


def run_experiment(spec: RunSpec, motion: Motion, ctx: JobContext) -> Outcome:
    """A chapter 5 preset (already resolved into ``spec``), with its files and figures."""
    from app.experiment_files import run_and_save

    exp = run_and_save(spec, motion, out_dir=ctx.out_dir, progress=ctx.progress, monitor=ctx.monitor)
    return Outcome(exp.summary, exp.trace, dict(exp.to_dict(), corrected_motion="corrected.xml"))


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
)}


def presets() -> tuple[str, ...]:
    """The experiment preset names (``sim.experiments.PRESETS``)."""
    from sim.experiments import PRESETS

    return tuple(PRESETS)
