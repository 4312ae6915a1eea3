"""The view's method selector and its "Per generation" tab (web.optimize_panel): the live cost
per generation of a running job, read from the journal its worker appends to."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from app.jobs.kinds import GENERATIONS_JOURNAL
from app.jobs.worker import STAGING
from sim.correct.result import Generation
from sim.motion import read_motion
from sim.runner import run
from web.optimize_panel import read_journal

USER = SimpleNamespace(client=object())


@pytest.fixture(scope="module")
def summary(motions_dir):
    return run(read_motion(motions_dir / "stand.xml")).summary


def _generation(k: int, summary, best: float) -> dict:
    return Generation(index=k, runs=10 * k, best_cost=best, median_cost=best * 10, best=summary, sigma=1.0,
                      restart=0, joints=("back_1",), population=10, best_so_far=best, best_tier="kept").to_dict()


def test_the_method_selector_sets_the_sessions_corrector(view):
    c = view.controls
    c.g_method.value, c.g_budget.value = "optimize", 40
    c._on_settings(USER)
    assert view.session.settings.method == "optimize" and view.session.settings.budget == 40
    view.session.set_settings({"method": "thesis", "budget": 90})
    view._sync_from_session()
    assert c.g_method.value == "thesis" and c.g_budget.value == 90


def test_a_running_jobs_generations_fill_the_cost_chart_as_they_come(view, summary):
    job = {"id": 7, "kind": "pipeline", "state": "running"}
    staging = view.session.storage.job_dir(7) / STAGING
    staging.mkdir(parents=True)
    lines = [json.dumps(_generation(1, summary, 12.5)), json.dumps(_generation(2, summary, 3.0e-9))]
    (staging / GENERATIONS_JOURNAL).write_text("\n".join(lines) + '\n{"generation": 3, "ru')  # one being written
    assert len(read_journal((staging / GENERATIONS_JOURNAL).read_text())) == 2
    assert view.optimize.follow(job)
    x, best, median, so_far = view.optimize.g_cost.data
    assert x.tolist() == [1.0, 2.0]
    assert best == pytest.approx(np.log10([12.5, 3.0e-9])) and so_far[-1] == pytest.approx(np.log10(3.0e-9))
    assert "2 generations" in view.optimize.g_info.content
    assert not view.optimize.follow({"id": 8, "kind": "pipeline", "state": "running"})  # no journal: thesis


def test_a_finished_optimisers_result_shows_its_generations_and_a_thesis_result_does_not(view, summary):
    job = {"id": 9, "kind": "experiment", "state": "done", "files": []}
    result = {"method": "optimize", "generations": [_generation(1, summary, 5.0)], "regular_cost": 30.0, "runs": 12,
              "joints": ["back_1", "left_hip_3"], "added_joints": ["left_hip_3"], "stop": "budget", "curve": "phase"}
    assert view.optimize.show(job, result)
    data = view.optimize.g_cost.data
    assert len(data) == 5 and data[-1][0] == pytest.approx(np.log10(30.0))  # the regular run's line
    assert "added left_hip_3" in view.optimize.g_info.content
    assert not view.optimize.show(job, {"iterations": [], "regular": {}, "actual": {}})
