"""The worker's job execution in-process (real physics), and the kind dispatch contract."""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass

import pytest

import sim.runner
from sim.runner import Diverged, Summary

from app import kinds
from app.worker import JobCancelled, ProgressAdapter, Reporter, execute
from tests.test_api_support import SHORT, SUMMARY_KEYS


def _task(tmp_path, kind="regular", **extra):
    return {"job_id": 7, "kind": kind, "motion": "short", "motion_xml": SHORT.encode(),
            "preset": None, "environment": {"wind": [0.0, 0.0, 0.0], "mode": "force", "slope": 0.0},
            "settings": {"joints": ["back_1"], "alpha": 0.5, "zeta": 0.005, "iterations": 2,
                         "interp": "simple", "jacobian": "table-analytic"},
            "out_dir": str(tmp_path / "out"), **extra}


def test_a_regular_job_reports_progress_and_writes_its_files(tmp_path):
    messages = []
    final = execute(_task(tmp_path), messages.append, lambda: False, min_interval_s=0.0)
    assert final["type"] == "done" and final["job"] == 7, final
    assert list(final["summary"]) == SUMMARY_KEYS and final["summary"]["steps"] == 1001
    assert final["files"] == ["trace.csv", "summary.json"]
    assert json.loads((tmp_path / "out" / "summary.json").read_text()) == final["summary"]
    fractions = [m["fraction"] for m in messages]
    assert len(messages) == 1001 // 50 and fractions == sorted(fractions)
    assert all(m["type"] == "progress" and m["job"] == 7 and m["fzmp_count"] == 0 for m in messages)


def test_a_cancel_request_stops_the_run(tmp_path):
    stop = threading.Event()
    messages = []

    def emit(msg):
        messages.append(msg)
        stop.set()  # cancel once the first progress is out
    final = execute(_task(tmp_path), emit, stop.is_set, min_interval_s=0.0)
    assert final == {"type": "cancelled", "job": 7} and len(messages) == 1


def test_a_divergence_fails_the_job_with_the_reason(tmp_path, monkeypatch):
    def diverging(*args, **kwargs):
        raise Diverged("simulation diverged at t = 0.123 s (non-finite acceleration)")
    monkeypatch.setattr(sim.runner, "run", diverging)
    final = execute(_task(tmp_path), [].append, lambda: False)
    assert final["type"] == "failed"
    assert final["error"] == "diverged: simulation diverged at t = 0.123 s (non-finite acceleration)"


def test_an_unexpected_error_fails_the_job_and_names_it(tmp_path, monkeypatch):
    monkeypatch.setattr(sim.runner, "run", lambda *a, **k: 1 / 0)
    final = execute(_task(tmp_path), [].append, lambda: False)
    assert final["type"] == "failed" and final["error"].startswith("ZeroDivisionError at test_jobs.py")


def test_an_invalid_environment_fails_cleanly(tmp_path):
    task = _task(tmp_path)
    task["environment"]["slope"] = 0.9  # past RunConfig's limit
    final = execute(task, [].append, lambda: False)
    assert final["type"] == "failed" and "slope" in final["error"]


def test_the_adapter_passes_targets_through_and_counts_episodes():
    messages = []
    adapter = ProgressAdapter(Reporter(messages.append, lambda: False, 1, min_interval_s=0.0),
                              total_steps=8, every=2)

    @dataclass
    class Rec:
        flag: bool
    target = object()
    for step, flag in enumerate([False, True, True, False, True, False, False, True]):
        assert adapter.command(step, step * 0.001, target) is target
        adapter.observe(step, step * 0.001, Rec(flag), None)
    assert adapter.episodes == 3
    assert [(m["fraction"], m["fzmp_count"]) for m in messages] == [(0.25, 1), (0.5, 1), (0.75, 2), (1.0, 3)]


def test_the_reporter_throttles_by_wall_time_but_not_a_new_count():
    messages = []
    report = Reporter(messages.append, lambda: False, 1, min_interval_s=60.0)
    for i in range(10):
        report(i / 10, fzmp_count=0 if i < 5 else 1)
    assert [(m["fraction"], m["fzmp_count"]) for m in messages] == [(0.0, 0), (0.5, 1)]


def test_the_reporter_raises_once_cancelled():
    report = Reporter([].append, lambda: True, 1)
    assert report.should_stop()
    with pytest.raises(JobCancelled):
        report(0.5)


# A stand-in for a sim.counterbalance function: the calling convention of app.kinds.
@dataclass
class _Result:
    summary: Summary
    trace: object = None

    def to_dict(self):
        return {"iterations": 1, "summary": self.summary.to_dict()}


def fake_pipeline(motion, *, config, joints, alpha, iterations, progress, out_dir):
    assert config.interp == "simple" and joints == ("back_1",) and alpha == 0.5
    for i in range(iterations):
        progress((i + 1) / iterations, iteration=i + 1, fzmp_count=3 - i)
    (out_dir / "corrected.xml").write_bytes(b"<GLOBAL_DEF/>")
    return _Result(Summary(1, 2, 0.002, -0.01, False, 0.0, 1.0, 1000))


def test_other_kinds_follow_the_dispatch_table(tmp_path, monkeypatch):
    assert kinds.unavailable_reason("regular") is None
    monkeypatch.setitem(kinds.KINDS, "pipeline",
                        kinds.KindSpec("pipeline", "tests.test_jobs", "fake_pipeline", "test"))
    assert kinds.availability()["pipeline"] is True
    messages = []
    final = execute(_task(tmp_path, "pipeline"), messages.append, lambda: False)
    assert final["type"] == "done", final
    assert final["summary"]["fzmp_episodes"] == 1
    assert final["files"] == ["result.json", "summary.json", "corrected.xml"]
    assert [(m["iteration"], m["fzmp_count"]) for m in messages] == [(1, 3), (2, 2)]


def test_a_missing_module_or_function_is_unavailable(monkeypatch):
    monkeypatch.setitem(kinds.KINDS, "learn", kinds.KindSpec("learn", "sim.nope_nope", "learn", "t"))
    assert kinds.unavailable_reason("learn") == "sim.nope_nope does not exist"
    monkeypatch.setitem(kinds.KINDS, "learn", kinds.KindSpec("learn", "sim.runner", "learn", "t"))
    assert kinds.unavailable_reason("learn") == "sim.runner has no learn()"
