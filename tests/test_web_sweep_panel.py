"""The view's Sweep tab and its Suggest button, bound to a session with a real worker: a sweep
job's map and cell buttons fill in, a click queues that cell's run, the suggestion is ticked."""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

import numpy as np
import pytest

from app.service import Service
from app.session import Session
from app.store.storage import Storage
from sim.spec import RunSpec
from web.view import View

USER = SimpleNamespace(client=object())


@pytest.fixture
def live_view(tmp_path):
    session = Session(Storage(tmp_path / "ws"))
    session.storage.acquire()
    session.jobs.start()
    v = View(Service(session), port=0)
    v.open_tab(v.server.gui, "no browser")  # a tab's controls, without a browser
    yield v
    v.close()
    session.jobs.close()
    session.storage.release()


def _wait(view, kind, timeout=240):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        jobs = [j for j in view.session.jobs.list(limit=20) if j["kind"] == kind]
        if jobs and jobs[0]["state"] in ("done", "failed", "cancelled"):
            time.sleep(2 * 0.25)  # the view's poll sees the end
            return jobs[0]
        time.sleep(0.1)
    raise AssertionError(f"no {kind} job ended in {timeout} s")


@pytest.mark.slow
def test_a_sweep_fills_its_map_and_a_cell_click_queues_that_cells_run(live_view):
    view, panel, tab = live_view, live_view.sweeps, live_view.controls.sweep
    view.session.load_motion("sway")
    tab.axes[0][0].value, tab.axes[0][1].value = "wind_x", "-2,0"
    tab.axes[1][0].value, tab.axes[1][1].value = "slope", "0,0.02"
    tab.g_kind.value = "regular"
    tab._on_start(USER)
    job = _wait(view, "sweep")
    assert job["state"] == "done", job.get("error")
    view._follow_jobs()
    view.show_sweep(job)
    assert panel.g_map.image.shape[0] > 100  # the map, not the blank placeholder
    assert [g.label for g in tab.g_rows] == ["wind_x -2", "wind_x 0"]
    labels = [list(g.options) for g in tab.g_rows]
    rows = json.loads(view.session.storage.job_file(job["id"], "result.json", job["files"]).read_text())["rows"]
    assert {"journal.jsonl", "results.csv", "results.parquet", "map.png", "sweep.json"} <= set(job["files"])
    assert labels == [[f"{j + 1}: {rows[i * 2 + j]['regular_fzmp_episodes']}" for j in range(2)] for i in range(2)]
    # a click on (wind -2, slope 0.02) queues a regular run of that cell's specification
    tab._on_cell(SimpleNamespace(client=object(), target=SimpleNamespace(value=labels[0][1])), 0)
    run = _wait(view, "regular")
    cell = RunSpec.from_dict(json.loads(rows[1]["spec"]))
    assert run["environment"]["wind"] == list(cell.environment.wind) == [-2.0, 0.0, 0.0]
    assert run["environment"]["slope"] == 0.02
    assert run["summary"]["fzmp_episodes"] == rows[1]["regular_fzmp_episodes"]  # the run the sweep made
    assert run["summary"]["steps"] == rows[1]["regular_steps"]


def test_bad_sweep_inputs_are_refused_in_the_tab(live_view):
    panel = live_view.controls.sweep
    panel.axes[1][0].value = panel.axes[0][0].value
    with pytest.raises(ValueError, match="chosen twice"):
        panel.sweep_body()
    panel.axes[0][0].value, panel.axes[1][0].value = "slope", "wind_x"
    panel.axes[1][1].value = "0:1"
    with pytest.raises(ValueError, match="start:stop:count"):
        panel.sweep_body()


def test_suggest_joints_ticks_the_best_set(live_view):
    view = live_view
    view.session.load_motion("walk")
    view.session.set_environment({"slope": 0.063})
    view.session.set_settings({"joints": ["neck"]})
    view.g_suggest_click = view._submit(USER, "suggest")
    job = _wait(view, "suggest")
    assert job["state"] == "done", job.get("error")
    view._follow_jobs()
    deadline = time.monotonic() + 10
    while view.session.settings.joints == ("neck",) and time.monotonic() < deadline:
        time.sleep(0.1)
    result = json.loads(view.session.storage.job_file(job["id"], "result.json", job["files"]).read_text())
    assert tuple(view.session.settings.joints) == tuple(result["ranking"][0]["joints"]) == ("back_1", "back_2")
    view._sync_from_session(force=True)
    boxes = view.controls.g_joints
    assert boxes["back_1"].value and boxes["back_2"].value and not boxes["neck"].value
    assert np.isfinite(result["ranking"][0]["score"])


@pytest.mark.slow
def test_the_results_panel_shows_a_pipelines_numbers_and_its_files_download(live_view):
    from web.results_panel import table

    view = live_view
    view.session.load_motion("walk")
    view.session.set_settings({"iterations": 2})
    view._submit(USER, "pipeline")
    job = _wait(view, "pipeline")
    assert job["state"] == "done", job.get("error")
    view._follow_jobs()
    files = job["files"]
    result = json.loads(view.session.storage.job_file(job["id"], "result.json", files).read_text())
    deadline = time.monotonic() + 10
    downloads = view.controls.downloads
    while (view.results.job is None or view.results.job["id"] != job["id"]
           or tuple(downloads.g_file.options) == ("-",)) and time.monotonic() < deadline:
        time.sleep(0.1)
    text = view.results.g_table.content
    assert text == table(view.results.job, result)
    reg, act = result["regular"], result["actual"]
    assert f"| FZMP episodes | {reg['fzmp_episodes']} | {act['fzmp_episodes']} |" in text
    assert f"| flagged steps | {reg['fzmp_steps']} | {act['fzmp_steps']} |" in text
    assert f"| fell | {'yes' if reg['fell'] else 'no'} | {'yes' if act['fell'] else 'no'} |" in text
    assert "| outcome | completed | completed |" in text  # the walk is within QRIO's motors:
    assert f"| peak commanded speed | {reg['peak_speed_rad_s']:.2f} rad/s, {reg['peak_speed_joint']} at" in text
    assert "over their motors" not in text
    assert "iterations: " in text and "wall time" in text
    # every file is offered; the corrected motion is chosen and downloads as a valid motion
    assert tuple(downloads.g_file.options) == tuple(files) and downloads.g_file.value == "corrected.xml"
    sent = []
    downloads._on_download(SimpleNamespace(client=SimpleNamespace(
        send_file_download=lambda n, d, save_immediately: sent.append((n, d)))))
    from sim.motion import parse_motion

    assert sent and sent[0][0] == "corrected.xml"
    assert parse_motion(sent[0][1], source="corrected.xml").sequences


@pytest.mark.slow
def test_the_ghost_is_the_regular_run_posed_in_step_with_the_replay(live_view):
    from sim.trace_io import cached_arrays as read_arrays
    from web.replay import Replay

    view = live_view
    view.session.load_motion("walk")
    view.session.set_settings({"iterations": 1})
    view._submit(USER, "pipeline")
    job = _wait(view, "pipeline")
    assert job["state"] == "done", job.get("error")
    view.load_replay(job)
    regular = Replay(job, read_arrays(view.session.storage.job_file(job["id"], "regular.csv", job["files"])))
    seen = []
    for t in (1.0, 4.0):
        i = view.replay.index(t)
        view.show_frame(i)
        j = regular.index(view.replay.t[i])
        assert view.scene.h_ghost.visible
        expected = view.scene.ghost_segments(regular.q[j], regular.base[j])
        assert np.allclose(view.scene.h_ghost.points, expected)
        seen.append(np.array(view.scene.h_ghost.points))
    assert np.abs(seen[1] - seen[0]).max() > 0.05  # it walked on between the two frames
    # the waist's segment starts where the regular run's waist was
    assert np.allclose(seen[1][0][0], regular.base[regular.index(4.0), :3], atol=1e-9)
    view.set_replay(ghost_on=False)
    assert not view.scene.h_ghost.visible


def test_a_push_shows_as_an_arrow_on_its_body_while_it_acts(live_view):
    view = live_view
    view.session.load_motion("stand")
    push = {"start_s": 1.0, "body": "body", "force": [2.0, 0.0, 0.0], "duration_s": 0.5}
    view.session.set_environment({"pushes": [push]})
    view._submit(USER, "regular")
    job = _wait(view, "regular")
    assert job["state"] == "done" and job["environment"]["pushes"] == [push]  # the record carries it
    view.load_replay(job)
    for t, acting in ((0.5, False), (1.2, True), (1.6, False)):
        view.show_frame(view.replay.index(t))
        assert view.scene.h_push.visible == acting, t
        if acting:
            tail, tip = np.array(view.scene.h_push.points)[0]
            trunk = view.scene.data.xipos[view.scene.robot.trunk]
            assert np.allclose(tip, trunk) and np.allclose(tip - tail, [0.04, 0.0, 0.0])  # 0.02 m/N


def test_the_results_panel_names_a_held_lean_and_the_limit_that_cut_it():
    from web.results_panel import table

    summary = {"fzmp_episodes": 31, "fzmp_steps": 700, "edge_time_s": 1.2, "edge_events": 12,
               "min_margin_m": -3.6, "fell": True}
    result = {"regular": summary, "actual": dict(summary, fell=False, fzmp_episodes=3), "iterations": [],
              "held_offset_rad": {"back_1": -0.017453},
              "held_clipped": {"back_1": {"requested_rad": -0.575, "held_rad": -0.017453, "limit_rad": -0.017453}}}
    text = table({"id": "j1", "kind": "experiment", "motion": "hoap2_walk"}, result)
    assert "held lean [rad]: back_1 -0.017 (asked -0.575, cut at its limit -0.0175)" in text
    assert "held lean" not in table({"id": "j1", "kind": "experiment", "motion": "walk"},
                                    dict(result, held_offset_rad={"back_1": 0.0}, held_clipped={}))
