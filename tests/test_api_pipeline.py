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


def test_a_pipeline_job_on_a_short_walk_reduces_its_fzmp_count(client):
    walk = read_motion(TEMPLATES / "walk.xml")
    # The first step of walk.xml, one steady step and the closing step: 5.5 s, 4 episodes.
    short = replace(walk, play=(PlayItem("FIRST_STEP"), PlayItem("WALK_LEFT"), PlayItem("LAST_STEP")))
    assert client.put("/api/motions/short_walk/xml", content=motion_to_bytes(short)).status_code == 201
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
    # app.result_files: MG', the corrections, both runs and the adjustments are job files
    for name in ("corrected.xml", "corrections.csv", "held_offsets.csv", "regular.csv", "actual.csv",
                 "adjustments.csv"):
        assert name in job["files"], job["files"]
    adjust = client.get(f"/api/jobs/{job['id']}/files/adjustments.csv").text.splitlines()
    header = adjust[0].split(",")
    assert header[0] == "t" and "it1_back_1" in header and "it1_back_2" in header
    column = header.index("it1_back_1")
    values = [abs(float(v)) for v in (row.split(",")[column] for row in adjust[1:]) if v]
    assert 0 < max(values) <= 0.5  # iteration 1 moved back_1, within its limits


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
