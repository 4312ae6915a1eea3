"""Running one job in the worker: its kind's function on the recorded specification, its files
written into the staging folder, and the final message (done, failed or cancelled)."""

from __future__ import annotations

import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from app.jobs.reporting import PROGRESS_MIN_INTERVAL_S, JobCancelled, Reporter, frame_emitter


def _check_finite_trace(trace: Any) -> None:
    """A trace whose joint angles are not finite is a divergence the runner did not catch."""
    import numpy as np

    from sim.runner import Diverged

    q = getattr(trace, "q_actual", None)
    if q is not None and len(q) and not np.isfinite(q).all():
        raise Diverged("simulation diverged (non-finite joint angles in the trace)")


def execute(task: dict, emit: Callable[[dict], None], cancelled: Callable[[], bool], *,
            min_interval_s: float = PROGRESS_MIN_INTERVAL_S) -> dict:
    """Run one job and return its final message (done, failed or cancelled). Never raises.

    Args:
        task: ``job_id``, ``kind``, ``spec`` (``sim.spec.RunSpec.to_dict()``, as recorded),
            ``motion_xml`` (bytes), ``out_dir``.
        emit: Sends a progress message.
        cancelled: Returns True once the job is to stop.
        min_interval_s: Least wall time between progress messages (``Reporter``).
    """
    job_id = task["job_id"]
    try:
        from app.jobs.kinds import KINDS, JobContext
        from sim.errors import SimError
        from sim.motion import parse_motion
        from sim.runner import Diverged
        from sim.spec import RunSpec
    except Exception as exc:  # pragma: no cover - a broken install
        return _failed(job_id, f"the simulation cannot be imported: {type(exc).__name__}: {exc}")
    try:
        kind = KINDS.get(task["kind"])
        if kind is None:
            return _failed(job_id, f"unknown job kind {task['kind']!r}")
        report = Reporter(emit, cancelled, job_id, min_interval_s=min_interval_s)
        out = Path(task["out_dir"])
        out.mkdir(parents=True, exist_ok=True)
        record = dict(task["spec"])
        options = record.pop("options", None)
        spec = RunSpec.from_dict(record)
        motion = parse_motion(task["motion_xml"], source=spec.motion, robot=spec.robot)
        ctx = JobContext(out_dir=out, progress=report, monitor=frame_emitter(spec, report),
                         run_progress=lambda fraction, episodes: report(fraction, 0, episodes),
                         options=options or {}, should_stop=report.should_stop)
        outcome = kind.run(spec, motion, ctx)
        summary = outcome.summary.to_dict() if outcome.summary is not None else None
        files = _write_outcome(outcome, summary, out)
        return {"type": "done", "job": job_id, "summary": summary, "files": files,
                "progress": {"fraction": 1.0, "iteration": report.iteration,
                             "fzmp_count": int((summary or {}).get("fzmp_episodes", 0))}}
    except JobCancelled:
        return {"type": "cancelled", "job": job_id}
    except Diverged as exc:
        return _failed(job_id, f"diverged: {exc}")
    except (SimError, ValueError, LookupError) as exc:
        if str(exc):
            return _failed(job_id, str(exc).splitlines()[0])
        return _failed(job_id, _where(exc))
    except Exception as exc:  # every failure ends the job with its reason; the worker goes on
        return _failed(job_id, _where(exc))


def _write_outcome(outcome: Any, summary: dict | None, out: Path) -> list[str]:
    """Write a job's trace, result and summary into ``out``; the names of every file it holds
    (what the kind wrote too; motion.xml is the server's, written when the job was queued)."""
    from sim.trace_io import write_trace_csv

    files: list[str] = []
    if outcome.trace is not None:
        _check_finite_trace(outcome.trace)
        write_trace_csv(outcome.trace, out / "trace.csv")
        files.append("trace.csv")
    if outcome.result is not None:
        _write_json(out / "result.json", outcome.result)
        files.append("result.json")
    if summary is not None:
        _write_json(out / "summary.json", summary)
        files.append("summary.json")
    files += sorted(p.name for p in out.iterdir()
                    if p.is_file() and not p.name.startswith(".")
                    and p.name not in files and p.name != "motion.xml")
    return files


def _where(exc: BaseException) -> str:
    last = traceback.extract_tb(exc.__traceback__)[-1:]
    where = f" at {Path(last[0].filename).name}:{last[0].lineno}" if last else ""
    return f"{type(exc).__name__}{where}: {str(exc).splitlines()[0] if str(exc) else ''}"


def _failed(job_id: int, error: str) -> dict:
    return {"type": "failed", "job": job_id, "error": error}


def _write_json(path: Path, obj: Any) -> None:
    from app.store.names import atomic_write_json

    atomic_write_json(path, obj)
