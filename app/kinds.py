"""The job kinds and the simulation function each one calls: the one dispatch table.

A kind is available when its module imports and has its attribute, checked at each request, so
kinds light up by themselves when ``sim.counterbalance`` / ``sim.experiments`` appear. Until then
``POST /api/jobs`` answers 422 "job kind 'pipeline' is not available yet".

Calling convention (``app.worker`` does the calls):

* ``regular``: ``sim.runner.run(motion, RunConfig, controller=..., robot=..., targets=...,
  monitor=...)``.
* ``pipeline`` and ``compensate`` call ``app.result_files`` wrappers of ``sim.counterbalance``
  that also write the result's files into the job's folder.
* the others: ``fn(motion, **kwargs)`` (``experiment``: ``fn(preset, **kwargs)``) where kwargs are
  those of ``config`` (``sim.runner.RunConfig``), ``joints``, ``alpha``, ``zeta``,
  ``iterations``, ``jacobian``, ``preset``, ``motion`` (experiment only), ``out_dir``
  (``pathlib.Path`` of the job's folder), ``progress`` (``progress(fraction, iteration=0,
  fzmp_count=0)``, which raises ``app.worker.JobCancelled`` once the job is cancelled) and
  ``should_stop`` (a no-argument callable, True once cancelled) and ``monitor`` (the worker's
  frame emitter, a ``sim.runner.Monitor`` to pass to every run) that the function's signature
  accepts (all of them if it takes ``**kwargs``). The result gives the job's summary as
  ``result.summary`` or ``result.actual.summary`` (a ``sim.runner.Summary`` or a dict with its
  keys) and optionally a trace the same way (``.trace`` / ``.actual.trace``); ``result.to_dict()``,
  if present, is saved as ``result.json``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class KindSpec:
    """One job kind: the simulation function it calls and what it needs."""

    name: str
    module: str
    attr: str
    description: str
    needs_preset: bool = False


KINDS: dict[str, KindSpec] = {k.name: k for k in (
    KindSpec("regular", "sim.runner", "run", "play the motion in the environment"),
    KindSpec("learn", "sim.counterbalance", "learn",
             "learning run: record (q, J) along the motion (section 4.4.1)"),
    KindSpec("compensate", "app.result_files", "compensate",
             "compensation iterations with Jacobian updates (Figure 4.5)"),
    KindSpec("actual", "sim.counterbalance", "actual", "play the corrected motion MG'"),
    KindSpec("pipeline", "app.result_files", "pipeline",
             "regular, learning, compensation iterations and actual run"),
    KindSpec("experiment", "app.experiment_files", "run_and_save",
             "one of chapter 5's experiment presets", needs_preset=True),
)}


def _import(module: str) -> tuple[Any, str | None]:
    """(module, None) or (None, why it cannot be imported)."""
    try:
        return importlib.import_module(module), None
    except ModuleNotFoundError as exc:
        if exc.name and (module == exc.name or module.startswith(exc.name + ".")):
            return None, f"{module} does not exist"
        return None, f"{module} cannot be imported: {exc}"
    except Exception as exc:  # a module being written may not import yet
        return None, f"{module} cannot be imported: {type(exc).__name__}: {exc}"


def sim_attribute(module: str, attr: str) -> Any:
    """``module.attr`` or None."""
    mod, _ = _import(module)
    return getattr(mod, attr, None) if mod is not None else None


def resolve(kind: str) -> Any:
    """The simulation function of ``kind``. Raises LookupError with the reason if unavailable."""
    spec = KINDS[kind]
    mod, why = _import(spec.module)
    if mod is None:
        raise LookupError(why)
    fn = getattr(mod, spec.attr, None)
    if not callable(fn):
        raise LookupError(f"{spec.module} has no {spec.attr}()")
    return fn


def unavailable_reason(kind: str) -> str | None:
    """None if ``kind`` can run, else why not."""
    try:
        resolve(kind)
    except LookupError as exc:
        return str(exc)
    return None


def availability() -> dict[str, bool]:
    """Kind name -> whether it can run now."""
    return {name: unavailable_reason(name) is None for name in KINDS}


def wind_mode_available(mode: str) -> bool:
    """Whether ``sim.runner.RunConfig`` offers a ``wind_mode`` field that accepts ``mode``."""
    if mode == "force":
        return True
    config = sim_attribute("sim.runner", "RunConfig")
    return config is not None and "wind_mode" in getattr(config, "__dataclass_fields__", {})


def presets() -> tuple[str, ...] | None:
    """Experiment preset names from ``sim.experiments.PRESETS``, or None if not known."""
    found = sim_attribute("sim.experiments", "PRESETS")
    if isinstance(found, dict):
        return tuple(found)
    if isinstance(found, (tuple, list)):
        return tuple(str(p) for p in found)
    return None
