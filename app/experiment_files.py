"""Run an experiment and store what it produced: the files ``counterbalance experiment --out``
and the API's experiment jobs write."""

from __future__ import annotations

import csv
import json
import os
import tempfile
from pathlib import Path

from app.figures import save_figures
from sim.experiments import ExperimentResult, run_experiment
from sim.motion import write_motion
from sim.trace_io import write_trace_csv


def _atomic_text(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it 0600
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_outputs(exp: ExperimentResult, out: Path) -> None:
    """corrected.xml (MG'), corrections.csv (the corrections alone), regular.csv and actual.csv
    (per step), joints.png, adjustments.png, zmp.png and result.json."""
    out.mkdir(parents=True, exist_ok=True)
    exp.out_dir = out
    res = exp.result
    write_motion(res.corrected, out / "corrected.xml")
    rows = [["t"] + list(res.joints)]
    rows += [[f"{t:.6f}"] + [f"{v:.6g}" for v in row] for t, row in zip(res.corrections.times, res.corrections.offsets)]
    import io
    buf = io.StringIO()
    csv.writer(buf).writerows(rows)
    _atomic_text(out / "corrections.csv", buf.getvalue())
    write_trace_csv(res.regular.trace, out / "regular.csv")
    write_trace_csv(res.actual.trace, out / "actual.csv")
    save_figures(exp, out)
    _atomic_text(out / "result.json", json.dumps(exp.to_dict(), indent=2))


def run_and_save(preset, *, out_dir: str | os.PathLike | None = None, **kwargs) -> ExperimentResult:
    """``sim.experiments.run_experiment`` then :func:`write_outputs` when ``out_dir`` is given."""
    exp = run_experiment(preset, **kwargs)
    if out_dir is not None:
        write_outputs(exp, Path(out_dir))
    return exp
