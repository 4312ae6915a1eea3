"""A pipeline job through the API (real worker process, real physics) reduces the FZMP count."""

from dataclasses import replace

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from sim.motion import PlayItem, motion_to_bytes, read_motion
from tests.test_api_support import SUMMARY_KEYS, TEMPLATES, wait_job


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    workspace = tmp_path_factory.mktemp("workspace")
    with TestClient(create_app(workspace, warm=True)) as c:
        yield c


@pytest.fixture(scope="module")
def short_walk(client) -> str:
    """The first step of walk.xml, one steady step and the closing step (5.5 s, 4 episodes),
    stored as ``short_walk`` (a fixture: pytest-xdist may run this module's tests on two workers)."""
    walk = read_motion(TEMPLATES / "walk.xml")
    short = replace(walk, play=(PlayItem("FIRST_STEP"), PlayItem("WALK_LEFT"), PlayItem("LAST_STEP")))
    assert client.put("/api/motions/short_walk/xml", content=motion_to_bytes(short)).status_code == 201
    return "short_walk"


def test_a_pipeline_job_on_a_short_walk_reduces_its_fzmp_count(client, short_walk):
    r = client.put("/api/settings", json={"joints": ["back_1", "back_2"], "iterations": 3, "alpha": 0.5})
    assert r.status_code == 200, r.text
    r = client.post("/api/jobs", json={"kind": "pipeline", "motion": "short_walk"})
    assert r.status_code == 202, r.text
    job = wait_job(client, r.json()["id"], timeout=400)
    assert job["state"] == "done", job
    assert list(job["summary"]) == SUMMARY_KEYS
    result = client.get(f"/api/jobs/{job['id']}/files/result.json").json()
    regular, actual = result["regular"], result["actual"]
    assert regular["fzmp_episodes"] >= 3
    assert actual["fzmp_episodes"] < regular["fzmp_episodes"] and actual["fell"] is False
    assert job["summary"]["fzmp_episodes"] == actual["fzmp_episodes"]
    assert 1 <= len(result["iterations"]) <= 3
    # app.store.result_files: MG', the corrections, both runs and the adjustments are job files
    for name in ("corrected.xml", "corrections.csv", "regular.csv", "actual.csv", "adjustments.csv"):
        assert name in job["files"], job["files"]
    adjust = client.get(f"/api/jobs/{job['id']}/files/adjustments.csv").text.splitlines()
    header = adjust[0].split(",")
    assert header[0] == "t" and "it1_back_1" in header and "it1_back_2" in header
    column = header.index("it1_back_1")
    values = [abs(float(v)) for v in (row.split(",")[column] for row in adjust[1:]) if v]
    assert 0 < max(values) <= 0.5  # iteration 1 moved back_1, within its limits


@pytest.mark.slow
def test_a_pipeline_job_with_method_optimize_runs_the_search_and_journals_its_generations(client, short_walk):
    # the search's settings as this job's overrides
    overrides = {"method": "optimize", "budget": 30, "knots": 3, "step": 0.01, "warm_start": False,
                 "add_joints": 0, "joints": ["back_1", "back_2"]}
    r = client.post("/api/jobs", json={"kind": "pipeline", "motion": "short_walk", "settings": overrides})
    assert r.status_code == 202, r.text
    assert r.json()["settings"]["method"] == "optimize" and r.json()["settings"]["budget"] == 30
    assert client.get("/api/settings").json()["method"] == "thesis"  # the session's is unchanged
    job = wait_job(client, r.json()["id"], timeout=400)
    assert job["state"] == "done", job
    result = client.get(f"/api/jobs/{job['id']}/files/result.json").json()
    assert result["method"] == "optimize" and result["iterations"] == [] and result["runs"] <= 31
    assert result["actual"]["fzmp_episodes"] < result["regular"]["fzmp_episodes"]
    for name in ("corrected.xml", "generations.csv", "generations.jsonl", "adjustments.csv"):
        assert name in job["files"], job["files"]
    journal = client.get(f"/api/jobs/{job['id']}/files/generations.jsonl").text.splitlines()
    assert len(journal) == len(result["generations"]) >= 1
    header = client.get(f"/api/jobs/{job['id']}/files/adjustments.csv").text.splitlines()[0].split(",")
    assert header == ["t", "best_back_1", "best_back_2"]


@pytest.mark.slow
def test_an_experiment_job_runs_its_preset_and_keeps_its_files(client):
    r = client.post("/api/jobs", json={"kind": "experiment", "preset": "exp4"})
    assert r.status_code == 202, r.text
    job = wait_job(client, r.json()["id"], timeout=300)
    assert job["state"] == "done", job
    result = client.get(f"/api/jobs/{job['id']}/files/result.json").json()
    assert result["name"] == "exp4" and result["wind"] == [-0.2, 0.0, 0.0]
    assert list(job["summary"]) == SUMMARY_KEYS
    assert client.get(f"/api/jobs/{job['id']}/files/zmp.png").status_code == 200


@pytest.mark.parametrize("kind", ["learn", "compensate", "actual"])
def test_the_other_counterbalance_kinds_run_through_the_api(client, kind):
    # stand.xml: a few seconds, nothing to correct, so each kind ends quickly and cleanly.
    r = client.post("/api/jobs", json={"kind": kind, "motion": "stand"})
    assert r.status_code == 202, r.text
    job = wait_job(client, r.json()["id"], timeout=300)
    assert job["state"] == "done", job
    assert list(job["summary"]) == SUMMARY_KEYS and job["summary"]["fell"] is False


@pytest.mark.slow
def test_an_exp3_job_records_replays_and_reports_what_ran(client):
    # the session's own environment and joints are not what exp3 plays: the preset's are
    assert client.put("/api/environment", json={"slope": 0.0, "wind": [0.0, 0.0, 0.0]}).status_code == 200
    assert client.put("/api/settings", json={"joints": ["left_elbow"], "zeta": 0.004,
                                             "iterations": 4}).status_code == 200
    r = client.post("/api/jobs", json={"kind": "experiment", "preset": "exp3"})
    assert r.status_code == 202, r.text
    queued = r.json()
    assert queued["environment"]["slope"] == 0.063 and queued["settings"]["joints"] == ["back_1", "back_2"]
    job = wait_job(client, queued["id"], timeout=300)
    assert job["state"] == "done", job
    # the record: the preset's environment and joints, the session's other settings
    assert job["preset"] == "exp3" and job["motion"] == "walk"
    assert job["environment"] == {"wind": [0.0, 0.0, 0.0], "wind_mode": "force", "slope": 0.063, "pushes": []}
    assert job["settings"]["joints"] == ["back_1", "back_2"]
    assert job["settings"]["zeta"] == 0.004 and job["settings"]["iterations"] == 4
    # result.json says the same
    result = client.get(f"/api/jobs/{job['id']}/files/result.json").json()
    assert result["slope"] == 0.063 and result["joints"] == ["back_1", "back_2"]
    assert result["spec"]["environment"] == job["environment"] and result["spec"]["settings"] == job["settings"]
    assert len(result["iterations"]) <= 4
    # and so does the replay the view draws (tilted ground, from the job's record)
    from sim.trace_io import read_trace
    from web.replay import Replay

    path = client.app.state.session.storage.job_dir(job["id"]) / "trace.csv"
    replay = Replay(job, read_trace(path))
    assert replay.slope == 0.063 and replay.wind == (0.0, 0.0, 0.0)


def test_a_job_on_the_session_settings_records_exactly_those_settings(client):
    settings = {"joints": ["back_1"], "alpha": 0.3, "zeta": 0.001, "iterations": 2, "interp": "akima",
                "jacobian": "online-analytic", "lead": 0.05, "legs": "both", "live": False}
    assert client.put("/api/settings", json=settings).status_code == 200
    assert client.put("/api/environment", json={"wind": [-0.5, 0.0, 0.0], "slope": 0.01}).status_code == 200
    session = client.get("/api/session").json()
    r = client.post("/api/jobs", json={"kind": "learn", "motion": "stand"})
    assert r.status_code == 202, r.text
    job = wait_job(client, r.json()["id"], timeout=300)
    assert job["state"] == "done", job
    assert job["settings"] == session["settings"] and job["environment"] == session["environment"]
    assert job["settings"]["lead"] == 0.05 and job["settings"]["interp"] == "akima"
    history = client.app.state.session.storage.history.get(job["id"])
    assert history["request"]["settings"] == session["settings"]
    assert client.put("/api/environment", json={"wind": [0.0, 0.0, 0.0], "slope": 0.0}).status_code == 200
