"""A job's values: what it runs (:class:`JobRequest`), its live state in the server
(:class:`Job`) and its snapshot, from memory or from its history row."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from sim.robots import DEFAULT_ROBOT
from sim.spec import RunSpec


@dataclass(frozen=True)
class JobRequest:
    """What a job runs: its kind, its run specification (``sim.spec.RunSpec``, a preset already
    resolved into it) and the motion's XML as it was when submitted."""

    kind: str
    spec: RunSpec
    motion_xml: bytes
    options: dict | None = None  # a kind's own parameters (a sweep's axes), recorded beside the spec


@dataclass
class Job:
    """A job known to this server (its row in the history is the durable copy)."""

    id: int
    kind: str
    motion: str
    preset: str | None
    request: dict[str, Any]
    motion_xml: bytes = field(repr=False)
    state: str = "queued"
    progress: dict[str, Any] = field(default_factory=lambda: {"fraction": 0.0, "iteration": 0,
                                                              "fzmp_count": 0})
    summary: dict[str, Any] | None = None
    error: str | None = None
    files: list[str] = field(default_factory=list)
    created: float = field(default_factory=time.time)
    started: float | None = None
    finished: float | None = None
    cancel_requested: bool = False
    version: int = 0
    started_by_worker: bool = False  # the worker said "started" (a job it never started is retried)
    attempts: int = 0
    frame: dict[str, Any] | None = field(default=None, repr=False)  # the latest frame message

    def snapshot(self) -> dict[str, Any]:
        return {"id": self.id, "kind": self.kind, "motion": self.motion, "preset": self.preset,
                "robot": self.request.get("robot") or DEFAULT_ROBOT, "state": self.state,
                "progress": dict(self.progress), "summary": self.summary,
                "error": self.error, "files": list(self.files),
                "environment": self.request.get("environment"),
                "settings": self.request.get("settings"), "created": self.created,
                "started": self.started, "finished": self.finished,
                "cancel_requested": self.cancel_requested, "version": self.version}


def current(request: dict[str, Any]) -> tuple[Any, Any]:
    """A recorded job's environment and settings with the fields a later version added at their
    defaults (an older server's history lists, as ``RunSpec.from_dict`` reads it to run again);
    a record no longer valid is shown as it was stored."""
    from sim.checks import SpecError
    from sim.counterbalance.config import CorrectionConfig
    from sim.environment import Environment

    env, settings = request.get("environment"), request.get("settings")
    try:
        env = Environment.from_dict(env).to_dict() if env is not None else None
        settings = CorrectionConfig.from_dict(settings).to_dict() if settings is not None else None
    except (SpecError, TypeError, ValueError):
        pass
    return env, settings


def summary_of(stored: dict[str, Any] | None) -> dict[str, Any] | None:
    """A recorded summary with the keys a later version added at their defaults."""
    if stored is None:
        return None
    from dataclasses import MISSING
    from dataclasses import fields as dc_fields

    from sim.runner import Summary

    out = {}
    for f in dc_fields(Summary):
        if f.default is not MISSING:
            out[f.name] = f.default
        elif f.default_factory is not MISSING:
            out[f.name] = f.default_factory()
    out.update(stored)
    return out


def snapshot_of_row(row: dict[str, Any]) -> dict[str, Any]:
    """A job's snapshot from its history row (a job of an earlier server, or one no longer in memory)."""
    request = row.get("request") or {}
    environment, settings = current(request)
    return {"id": row["id"], "kind": row["kind"], "motion": row["motion"], "preset": row["preset"],
            "robot": request.get("robot") or DEFAULT_ROBOT, "state": row["state"],
            "progress": row.get("progress") or {"fraction": 0.0, "iteration": 0, "fzmp_count": 0},
            "summary": summary_of(row.get("summary")), "error": row.get("error"),
            "files": row.get("files") or [], "environment": environment, "settings": settings,
            "created": row["created"], "started": row["started"], "finished": row["finished"],
            "cancel_requested": False, "version": 0}
