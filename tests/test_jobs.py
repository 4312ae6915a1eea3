"""The worker's job execution in-process (real physics), and the kind dispatch contract."""

from __future__ import annotations

import json
import math
import threading
from dataclasses import dataclass

import pytest

import sim.runner
from app.jobs import kinds
from app.jobs.execution import execute
from app.jobs.reporting import FRAME_HZ, FrameEmitter, JobCancelled, Reporter
from sim.engine.rollout import CHUNK_STEPS
from sim.runner import Diverged, Summary
from tests.test_api_support import SHORT, SUMMARY_KEYS


def _task(tmp_path, kind="regular", **extra):
    environment = extra.pop("environment", {"wind": [0.0, 0.0, 0.0], "wind_mode": "force", "slope": 0.0})
    spec = {"motion": "short", "preset": None, "environment": environment,
            "settings": {"joints": ["back_1"], "alpha": 0.5, "zeta": 0.005, "iterations": 2,
                         "interp": "simple", "jacobian": "table-analytic"}}
    return {"job_id": 7, "kind": kind, "motion_xml": SHORT.encode(), "spec": spec,
            "out_dir": str(tmp_path / "out"), **extra}


def test_a_regular_job_reports_progress_and_writes_its_files(tmp_path):
    messages = []
    final = execute(_task(tmp_path), messages.append, lambda: False, min_interval_s=0.0)
    assert final["type"] == "done" and final["job"] == 7, final
    assert list(final["summary"]) == SUMMARY_KEYS and final["summary"]["steps"] == 1001
    assert final["files"] == ["trace.csv", "summary.json"]
    assert json.loads((tmp_path / "out" / "summary.json").read_text()) == final["summary"]
    progress = [m for m in messages if m["type"] == "progress"]
    fractions = [m["fraction"] for m in progress]
    # one check after each chunk of the run (sim.engine.rollout.CHUNK_STEPS steps)
    assert len(progress) == math.ceil(1001 / CHUNK_STEPS) and fractions == sorted(fractions)
    assert fractions[-1] == 1.0
    assert all(m["job"] == 7 and m["fzmp_count"] == 0 for m in progress)
    assert {m["type"] for m in messages} == {"progress", "frame"}


def test_a_cancel_request_stops_the_run(tmp_path):
    stop = threading.Event()
    messages = []

    def emit(msg):
        messages.append(msg)
        stop.set()  # cancel once the first message (the run's first frame) is out
    final = execute(_task(tmp_path), emit, stop.is_set, min_interval_s=0.0)
    assert final == {"type": "cancelled", "job": 7} and len(messages) == 1
    assert messages[0]["type"] == "frame" and messages[0]["step"] == 0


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
    task["spec"]["environment"]["slope"] = 0.9  # past the Environment's limit
    final = execute(task, [].append, lambda: False)
    assert final["type"] == "failed" and "slope" in final["error"]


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


# A stand-in job function: the calling convention of app.jobs.kinds' typed table.
def fake_pipeline(spec, motion, ctx):
    assert spec.settings.interp == "simple" and spec.settings.joints == ("back_1",)
    assert spec.settings.alpha == 0.5 and motion.joints
    for i in range(spec.settings.iterations):
        ctx.progress((i + 1) / spec.settings.iterations, iteration=i + 1, fzmp_count=3 - i)
    (ctx.out_dir / "corrected.xml").write_bytes(b"<GLOBAL_DEF/>")
    return kinds.Outcome(Summary(1, 2, 0.002, -0.01, False, 0.0, 1.0, 1000),
                         result={"iterations": 1})


def test_other_kinds_follow_the_dispatch_table(tmp_path, monkeypatch):
    monkeypatch.setitem(kinds.KINDS, "pipeline", kinds.Kind("pipeline", fake_pipeline, "test"))
    messages = []
    final = execute(_task(tmp_path, "pipeline"), messages.append, lambda: False)
    assert final["type"] == "done", final
    assert final["summary"]["fzmp_episodes"] == 1
    assert final["files"] == ["result.json", "summary.json", "corrected.xml"]
    assert [(m["iteration"], m["fzmp_count"]) for m in messages] == [(1, 3), (2, 2)]


def test_a_task_whose_spec_is_invalid_fails_naming_the_field(tmp_path):
    task = _task(tmp_path, environment={"wind": [0.0, 0.0, 0.0], "wind_mode": "breeze", "slope": 0.0})
    final = execute(task, [].append, lambda: False)
    assert final["type"] == "failed" and final["error"].startswith("wind_mode: unknown value 'breeze'")


# -- live frames -------------------------------------------------------------------------------

FRAME_KEYS = ["type", "job", "seq", "run", "iteration", "step", "t", "q", "base", "zmp", "com", "cop",
              "zmp_simple", "fzmp", "flag", "edge", "sole_tilt", "polygon", "flat_polygon", "wind", "slope"]


def test_a_regular_job_sends_frames_of_the_live_state(tmp_path):
    task = _task(tmp_path, environment={"wind": [0.5, 0.0, 0.0], "wind_mode": "force", "slope": 0.0})
    messages = []
    final = execute(task, messages.append, lambda: False)
    assert final["type"] == "done", final
    frames = [m for m in messages if m["type"] == "frame"]
    assert frames and all(list(f) == FRAME_KEYS for f in frames)
    assert [f["seq"] for f in frames] == list(range(len(frames)))
    assert frames[0]["step"] == 0 and frames[0]["t"] == 0.0 and {f["run"] for f in frames} == {0}
    assert all(b["t"] > a["t"] and b["step"] > a["step"] for a, b in zip(frames, frames[1:]))
    for f in frames:
        assert f["job"] == 7 and f["iteration"] == 0 and f["wind"] == [0.5, 0.0, 0.0] and f["slope"] == 0.0
        assert len(f["q"]) == 22 and all(math.isfinite(v) for v in f["q"])
        assert len(f["base"]) == 7 and math.isclose(math.hypot(*f["base"][3:]), 1.0, abs_tol=1e-9)
        assert len(f["com"]) == 3 and len(f["zmp"]) == len(f["cop"]) == len(f["fzmp"]) == 2
        assert len(f["polygon"]) >= 3 and all(len(p) == 2 for p in f["polygon"] + f["flat_polygon"])
        assert f["flag"] is False
        json.dumps(f, allow_nan=False)  # plain JSON types, all finite
    # the same run made directly: a frame of step s holds the state after the step (the trace's
    # row s + 1, which it logs before stepping) and the balance measures of row s
    import numpy as np

    from sim.environment import Environment
    from sim.motion import parse_motion
    from sim.runner import RunConfig, run
    trace = run(parse_motion(SHORT), RunConfig(Environment(wind=(0.5, 0.0, 0.0)))).trace
    for f in frames[:-1]:
        s = f["step"]
        assert f["t"] == trace.t[s]
        assert np.array_equal(f["q"], trace.q_actual[s + 1]) and np.array_equal(f["base"], trace.base[s + 1])
        assert np.array_equal(f["zmp"], trace.zmp[s]) and np.array_equal(f["com"], trace.com[s])
        assert f["flat_polygon"] == [list(p) for p in trace.flat_polygon[s]]


@dataclass
class _Rec:
    zmp: tuple = (0.0, 0.0)
    com: tuple = (0.0, 0.0, 0.3)
    cop: tuple = (float("nan"), float("nan"))  # no contact
    zmp_simple: tuple = (0.0, 0.0)
    fzmp: tuple = (0.0, 0.0)
    flag: bool = False
    polygon: tuple = ()
    flat_polygon: tuple = ((0.0, 0.0), (0.1, 0.0), (0.0, 0.1))
    edge: bool = False
    sole_tilt: tuple = (0.0, 0.0)


class _Data:
    def __init__(self) -> None:
        import numpy as np
        self.qpos = np.arange(29, dtype=float)
        self.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)


def test_the_frame_emitter_throttles_by_its_clock_and_always_sends_a_runs_first_step():
    now = [100.0]
    sent = []
    reporter = Reporter([].append, lambda: False, 3, min_interval_s=0.0)
    emit = FrameEmitter(sent.append, 3, range(7, 29), wind=(1.0, 0.0, 0.0), slope=0.05,
                        reporter=reporter, clock=lambda: now[0])
    rec, data = _Rec(), _Data()
    period = 1.0 / FRAME_HZ
    for step in range(10):  # the clock stands still: only the first step goes out
        emit(step, step * 0.001, rec, data)
    assert [(f["seq"], f["run"], f["step"]) for f in sent] == [(0, 0, 0)]
    now[0] += period * 0.99
    emit(10, 0.01, rec, data)
    assert len(sent) == 1
    now[0] += period * 0.02
    emit(11, 0.011, rec, data)
    reporter(0.5, iteration=2)
    now[0] += period
    emit(12, 0.012, rec, data)
    emit(0, 0.0, rec, data)  # a new run: sent at once, whatever the clock says
    emit(1, 0.001, rec, data)
    assert [(f["seq"], f["run"], f["step"], f["iteration"]) for f in sent] == [
        (0, 0, 0, 0), (1, 0, 11, 0), (2, 0, 12, 2), (3, 1, 0, 2)]
    f = sent[-1]
    assert f["q"] == [float(k) for k in range(7, 29)] and f["base"] == [0.0, 1.0, 2.0, 1.0, 0.0, 0.0, 0.0]
    assert f["cop"] == [None, None] and f["polygon"] == [] and f["flat_polygon"][1] == [0.1, 0.0]
    assert f["wind"] == [1.0, 0.0, 0.0] and f["slope"] == 0.05 and f["job"] == 3
    # 1000 steps over 1 s of clock: at most FRAME_HZ frames (plus the run's first one)
    sent.clear()
    for step in range(1000):
        now[0] += 0.001
        emit(step + 1, step * 0.001, rec, data)
    assert FRAME_HZ - 2 <= len(sent) <= FRAME_HZ


def test_the_frame_emitter_stops_a_cancelled_job_only_when_a_frame_is_due():
    now, stop = [0.0], [False]
    sent = []
    reporter = Reporter([].append, lambda: stop[0], 1)
    emit = FrameEmitter(sent.append, 1, range(7, 29), reporter=reporter, clock=lambda: now[0])
    emit(0, 0.0, _Rec(), _Data())
    stop[0] = True
    emit(1, 0.001, _Rec(), _Data())  # not due: no check, no frame
    now[0] += 1.0
    with pytest.raises(JobCancelled):
        emit(2, 0.002, _Rec(), _Data())
    assert len(sent) == 1


def test_a_counterbalance_job_stops_at_its_next_frame_once_cancelled(tmp_path):
    # the loop reports progress only between runs; the frames carry the cancel check into a run
    stop = threading.Event()
    messages = []

    def emit(msg):
        messages.append(msg)
        if msg["type"] == "frame":
            stop.set()
    final = execute(_task(tmp_path, "learn"), emit, stop.is_set)
    assert final == {"type": "cancelled", "job": 7}
    assert [m["type"] for m in messages] == ["frame"] and messages[0]["step"] == 0


def test_the_last_step_of_a_run_always_gets_a_frame(tmp_path):
    clock = iter(range(10**9))  # a frame is due only every 10**6 clock reads: the throttle drops all but the first
    sent: list[dict] = []
    report = Reporter(sent.append, lambda: False, 7)
    from sim.environment import Environment
    from sim.motion import parse_motion
    from sim.runner import RunConfig, run

    emitter = FrameEmitter(sent.append, 7, list(range(7, 29)), reporter=report, hz=1e-6,
                           clock=lambda: float(next(clock)))
    result = run(parse_motion(SHORT), RunConfig(Environment()), monitor=emitter)
    steps = [m["step"] for m in sent if m["type"] == "frame"]
    assert steps == [0, result.summary.steps - 1]


def test_the_job_worker_says_it_is_ready_and_a_spent_handle_reaps_it_and_closes_its_pipes():
    from app.jobs.worker import WorkerHandle

    handle = WorkerHandle()
    msg = None
    while msg is None:  # the worker's imports take a second or two
        msg = handle.poll(1.0)
        assert msg is not None or handle.alive()
    assert msg == {"type": "ready", "pid": handle.pid}
    handle.kill()
    assert not handle.alive() and handle.exitcode is not None
    assert handle._worker.proc.stdout.closed and handle._worker.proc.stdin.closed
    assert handle.poll(0.0) is None


@pytest.mark.slow
def test_a_suggest_job_verifies_the_best_sets_by_running_them(tmp_path):
    # the walk's first seconds flag steps, so the ranking has sets; the best one and the torso
    # joints run as experiments on the pool's workers, as `counterbalance suggest --verify 1` does
    from pathlib import Path

    from sim.robots import robot_spec

    task = _task(tmp_path, "suggest")
    task["motion_xml"] = Path("motions/walk.xml").read_bytes()
    task["spec"] = dict(task["spec"], motion="walk")
    task["spec"]["options"] = {"max_joints": 1, "verify": 1}
    messages = []
    final = execute(task, messages.append, lambda: False)
    assert final["type"] == "done", final
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    best = result["ranking"][0]["joints"]
    torso = list(robot_spec("qrio").role("torso"))
    assert [v["joints"] for v in result["verified"]] == [best, torso]
    assert all(v["error"] is None and isinstance(v["actual_fzmp_episodes"], int) for v in result["verified"])
    assert sorted(v["measured_rank"] for v in result["verified"]) == [1, 2]
