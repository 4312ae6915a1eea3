"""Run an experiment and store what it produced: the files ``counterbalance experiment --out``
and the API's experiment jobs write."""

from __future__ import annotations

import os
from pathlib import Path

from app import extras
from app.jsonsafe import dumps
from app.store.result_files import write_result_files
from sim.experiments import ExperimentResult, run_experiment
from sim.motion import Motion
from sim.spec import RunSpec
from sim.trace_io import atomic_write


def write_outputs(exp: ExperimentResult, out: Path) -> None:
    """corrected.xml (MG'), corrections.csv (the corrections alone), regular.csv and actual.csv
    (per step), adjustments.csv, joints.png, adjustments.png, zmp.png and result.json; for the
    optimiser's result generations.csv, and cost.png and offsets.png for adjustments.png. The
    PNGs need the figures extra (``app.extras``)."""
    out.mkdir(parents=True, exist_ok=True)
    exp.out_dir = out
    write_result_files(exp.result, out)
    if extras.has(extras.FIGURES):  # app.figures imports matplotlib
        from app.figures import save_figures

        save_figures(exp, out)
    atomic_write(out / "result.json", lambda fh: fh.write(dumps(exp.to_dict(), indent=2)))


def run_and_save(spec: RunSpec, motion: Motion, *, out_dir: str | os.PathLike | None = None,
                 progress=None, monitor=None, runs=None, journal=None) -> ExperimentResult:
    """``sim.experiments.run_experiment`` then :func:`write_outputs` when ``out_dir`` is given
    (``runs``, ``journal``: the optimiser's batches and generations, ``sim.correct.correct``)."""
    exp = run_experiment(spec, motion, progress=progress, monitor=monitor, runs=runs, journal=journal)
    if out_dir is not None:
        write_outputs(exp, Path(out_dir))
    return exp
