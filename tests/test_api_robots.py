"""The API with two robots: the robot tables, switching the session's robot, a job on HOAP-2,
and a motion uploaded and downloaded in Webots' .motion format."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from tests.test_api_support import wait_job

# A HOAP-2 Webots motion: the waist and both knees, from the crouch; '*': not commanded.
WEBOTS = ("#WEBOTS_MOTION,V1.0,body_joint_1,lleg_joint_4,rleg_joint_4\n"
          "00:00:000,Pose1,0,0.698132,0.698132\n"
          "00:00:400,Pose2,0.1,*,0.75\n"
          "00:00:800,Pose3,0,0.698132,0.698132\n")


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(create_app(tmp_path_factory.mktemp("workspace"), warm=True)) as c:
        yield c


def test_the_robots_and_their_joint_tables(client):
    robots = {r["name"]: r for r in client.get("/api/robots").json()}
    assert set(robots) == {"qrio", "hoap2"}
    hoap = client.get("/api/robots/hoap2").json()
    assert hoap == robots["hoap2"] and len(hoap["joints"]) == 25
    by_name = {j["name"]: j for j in hoap["joints"]}
    assert by_name["left_hip_3"]["webots_motor"] == "lleg_joint_3"
    assert by_name["left_hip_3"]["motion"] == "Left hip pitch"
    assert "exp1" in hoap["presets"]
    r = client.get("/api/robots/asimo")
    assert r.status_code == 404 and "robots are qrio, hoap2" in r.json()["detail"]


def test_switching_the_robot_loads_its_stand_and_fits_the_joints(client):
    assert client.get("/api/session").json()["robot"] == "qrio"
    state = client.put("/api/session", json={"robot": "hoap2"}).json()
    assert (state["robot"], state["motion"]) == ("hoap2", "hoap2_stand")
    assert state["settings"]["joints"] == ["back_1"]  # QRIO's torso had back_2, which HOAP-2 lacks
    r = client.put("/api/settings", json={"joints": ["back_1", "back_2"]})
    assert r.status_code == 422 and "'back_2' is not a joint of robot hoap2" in r.json()["detail"]
    r = client.put("/api/session", json={"motion": "walk", "robot": "hoap2"})
    assert r.status_code == 422 and "motion 'walk' is for robot qrio, not hoap2" in r.json()["detail"]
    assert client.get("/api/session").json()["motion"] == "hoap2_stand"  # nothing changed
    back = client.put("/api/session", json={"robot": "qrio"}).json()
    assert (back["robot"], back["motion"]) == ("qrio", "stand")


def test_a_job_on_hoap2_runs_its_robot_and_records_it(client):
    r = client.post("/api/jobs", json={"kind": "regular", "motion": "hoap2_stand"})
    assert r.status_code == 202, r.text
    job = wait_job(client, r.json()["id"], timeout=120)
    assert job["state"] == "done" and job["robot"] == "hoap2"
    assert job["summary"]["fell"] is False and job["summary"]["fzmp_episodes"] == 0
    header = client.get(f"/api/jobs/{job['id']}/files/trace.csv").text.splitlines()[0].split(",")
    assert sum(c.startswith("actual_") for c in header) == 25 and "actual_left_hand_1" in header


def test_a_webots_motion_uploads_and_downloads(client):
    r = client.put("/api/motions/h2knees/webots", content=WEBOTS)
    assert r.status_code == 201, r.text
    data = r.json()
    assert data["robot"] == "hoap2" and data["joints"] == ["back_1", "left_knee", "right_knee"]
    seq = data["sequences"][0]
    assert seq["times"] == [0.4, 0.8] and data["interp"] == "linear"  # it plays as Webots plays it
    assert seq["values"]["left_knee"] == [None, 0.698132]  # '*' kept: null
    assert data["start_pose"] == {"back_1": 0.0, "left_knee": 0.698132, "right_knee": 0.698132}
    assert data["speed"]["interp"] == "linear" and data["speed"]["over_joints"] == 0
    assert data["speed"]["joint"] == "back_1" and abs(data["speed"]["speed_rad_s"] - 0.25) < 1e-6
    down = client.get("/api/motions/h2knees/webots")
    assert down.status_code == 200 and down.headers["content-disposition"].endswith('"h2knees.motion"')
    lines = down.text.splitlines()
    header = lines[0].split(",")
    assert header[:5] == ["#WEBOTS_MOTION", "V1.0", "body_joint_1", "lleg_joint_4", "rleg_joint_4"]
    assert len(header) == 2 + 25  # every motor of the robot
    assert [ln.split(",")[0] for ln in lines[1:]] == ["00:00:000", "00:00:400", "00:00:800"]
    assert lines[2].split(",")[2:5] == ["0.1", "*", "0.75"]
    # played with another interpolation, the export samples it for Webots' straight lines
    simple = client.get("/api/motions/h2knees/webots?interp=simple").text.splitlines()
    assert len(simple) > len(lines) and "*" not in simple[2]
    r = client.get("/api/motions/h2knees/webots?interp=cubic")
    assert r.status_code == 422 and "unknown interpolation 'cubic'" in r.json()["detail"]


def test_a_via_point_becomes_a_star_and_a_job_plays_the_motion_as_webots_does(client):
    etag = client.get("/api/motions/h2knees").headers["ETag"]
    r = client.patch("/api/motions/h2knees/sequences/WEBOTS/joints/back_1/points/0", json={"uncommanded": True},
                     headers={"If-Match": etag})
    assert r.status_code == 200, r.text
    assert r.json()["sequences"][0]["values"]["back_1"] == [None, 0.0]
    r = client.patch("/api/motions/h2knees/sequences/WEBOTS/joints/back_1/points/0",
                     json={"uncommanded": True, "value": 0.1})
    assert r.status_code == 422 and "not both" in r.json()["detail"]
    r = client.post("/api/jobs", json={"kind": "regular", "motion": "h2knees"})
    assert r.status_code == 202, r.text
    job = wait_job(client, r.json()["id"], timeout=120)
    assert job["state"] == "done" and job["settings"]["interp"] == "linear"
    assert job["summary"]["outcome"] == "completed" and job["summary"]["over_speed_joints"] == 0


def test_a_bad_webots_upload_is_422_naming_the_line_and_writes_nothing(client):
    r = client.put("/api/motions/h2bad/webots", content=WEBOTS.replace("0.75", "9.5"))
    assert r.status_code == 422
    assert "rleg_joint_4" in r.json()["detail"] or "right_knee" in r.json()["detail"]
    assert client.get("/api/motions/h2bad").status_code == 404
    r = client.put("/api/motions/h2bad/webots", content="#WEBOTS_MOTION,V2.0,body_joint_1\n00:00:000,P,0\n")
    assert r.status_code == 422 and "line 1" in r.json()["detail"]
    r = client.put("/api/motions/h2bad/webots?robot=qrio", content=WEBOTS)
    assert r.status_code == 422 and "qrio" in r.json()["detail"]
    assert client.get("/api/motions/h2bad").status_code == 404
