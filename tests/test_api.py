"""The API through the real HTTP stack (TestClient, one app per module) and the real physics."""

from __future__ import annotations

import hashlib
import os
import signal
import warnings

import pytest

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from app.main import create_app
from app.probe import children
from app.store.history import History
from sim.motion import MAX_FILE_BYTES, parse_motion
from tests.test_api_support import (
    LONG,
    QRIO_JOINTS,
    SHORT,
    SUMMARY_KEYS,
    TEMPLATES,
    compact_motion_xml,
    hold_motion,
    read_events,
    repeated_motion_xml,
    starred_webots_motion,
    wait_for,
    wait_job,
    wait_running,
)


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def templates_before():
    return {p.name: _digest(p) for p in TEMPLATES.glob("*.xml")}


@pytest.fixture(scope="module")
def client(tmp_path_factory, templates_before):
    workspace = tmp_path_factory.mktemp("workspace")
    with TestClient(create_app(workspace, warm=True)) as c:
        c.workspace = workspace
        assert c.put("/api/motions/short/xml", content=SHORT).status_code == 201
        assert c.put("/api/motions/long/xml", content=LONG).status_code == 201
        yield c
    # the shipped templates are byte-identical after every edit of the module
    assert {p.name: _digest(p) for p in TEMPLATES.glob("*.xml")} == templates_before


def _run(client, body=None, timeout=60.0) -> dict:
    r = client.post("/api/jobs", json={"kind": "regular", "motion": "short", **(body or {})})
    assert r.status_code == 202, r.text
    return wait_job(client, r.json()["id"], timeout=timeout)


# -- health, motions -----------------------------------------------------------------------------


def test_health_reports_queue_worker_and_kinds(client):
    body = client.get("/api/health").json()
    assert body["status"] == "ok" and body["limit"] == 8 and "regular" in body["kinds"]
    assert set(body["kinds"]) == {"regular", "learn", "compensate", "actual", "pipeline", "experiment",
                                  "sweep", "suggest"}
    assert wait_for(lambda: client.get("/api/health").json()["worker"]["alive"])


def test_list_motions_names_templates_and_edits(client):
    items = {m["name"]: m for m in client.get("/api/motions").json()}
    assert items["stand"]["template"] is True
    assert items["short"] == {"name": "short", "origin": "workspace", "template": False, "edited": True}


def test_get_motion_as_json_with_etag(client):
    r = client.get("/api/motions/sway")
    assert r.status_code == 200
    body = r.json()
    assert r.headers["etag"] == body["etag"] and body["origin"] in ("template", "workspace")
    assert body["joints"][0] == "left_hip_3"
    seq = body["sequences"][1]
    assert seq["id"] == "LIFT_RIGHT" and seq["time_type"] == "interval"
    assert seq["times"] == pytest.approx([0.6, 1.0, 2.0]) and seq["values"]["right_knee"] == [0.8, 0.8, 0.5]
    assert [p["seq"] for p in body["play_order"]][:2] == ["SHIFT_LEFT", "LIFT_RIGHT"]
    assert body["duration_s"] > 0


def test_xml_download_is_the_template_file(client):
    r = client.get("/api/motions/stand/xml")
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/xml")
    assert r.content == (TEMPLATES / "stand.xml").read_bytes()
    assert r.headers["etag"] == client.get("/api/motions/stand").headers["etag"]


def test_patch_a_template_writes_the_workspace_and_not_the_template(client):
    before = (TEMPLATES / "sway.xml").read_bytes()
    etag = client.get("/api/motions/sway").headers["etag"]
    r = client.patch("/api/motions/sway/sequences/LIFT_RIGHT/joints/right_knee/points/1",
                     json={"value": 0.7, "time": 1.1}, headers={"If-Match": etag})
    assert r.status_code == 200, r.text
    seq = r.json()["sequences"][1]
    assert seq["values"]["right_knee"][1] == 0.7 and seq["times"][1] == 1.1
    assert seq["time_type"] == "explicit" and r.json()["origin"] == "workspace"
    assert r.headers["etag"] != etag
    assert (TEMPLATES / "sway.xml").read_bytes() == before
    assert (client.workspace / "motions" / "sway.xml").is_file()
    listed = {m["name"]: m for m in client.get("/api/motions").json()}["sway"]
    assert listed["template"] and listed["edited"]


def test_a_stale_patch_gets_412_and_loses_nothing(client):
    old = client.get("/api/motions/sway").headers["etag"]
    ok = client.patch("/api/motions/sway/sequences/CENTER/joints/left_hip_3/points/0",
                      json={"value": 0.01}, headers={"If-Match": old})
    assert ok.status_code == 200
    stale = client.patch("/api/motions/sway/sequences/CENTER/joints/left_hip_3/points/0",
                         json={"value": 0.02}, headers={"If-Match": old})
    assert stale.status_code == 412 and "has changed" in stale.json()["detail"]
    now = client.get("/api/motions/sway").json()
    assert now["sequences"][-1]["values"]["left_hip_3"] == [0.01]
    assert now["etag"] == ok.headers["etag"]


@pytest.mark.parametrize("path, body, words", [
    ("SHIFT_LEFT/joints/left_hip_3/points/0", {"value": 1.5}, ["SEQ 'SHIFT_LEFT'", "JOINT 'left_hip_3'", "limits"]),
    ("SHIFT_LEFT/joints/left_hip_3/points/1", {"time": 1.0}, ["SEQ 'SHIFT_LEFT'", "strictly increasing"]),
    ("SHIFT_LEFT/joints/left_hip_3/points/5", {"value": 0.0}, ["via point 5 does not exist"]),
    ("SHIFT_LEFT/joints/left_hip_3/points/-1", {"value": 0.0}, ["via point -1 does not exist"]),
    ("SHIFT_LEFT/joints/left_knee/points/0", {"value": 0.0}, ["JOINT 'left_knee'", "not named in this SEQ"]),
    ("SHIFT_LEFT/joints/left_kne/points/0", {"value": 0.0}, ["unknown joint", "did you mean"]),
    ("NOPE/joints/left_hip_3/points/0", {"value": 0.0}, ["SEQ 'NOPE'", "no such SEQ"]),
    ("SHIFT_LEFT/joints/left_hip_3/points/0", {}, ["needs a value or a time"]),
    ("SHIFT_LEFT/joints/left_hip_3/points/0", {"value": "x"}, ["body.value"]),
    ("SHIFT_LEFT/joints/left_hip_3/points/0", {"speed": 1}, ["body.speed"]),
    ("SHIFT_LEFT/joints/left_hip_3/points/zero", {"value": 0.0}, ["path.index"]),
])
def test_bad_edits_answer_422_naming_the_field(client, path, body, words):
    before = client.get("/api/motions/sway").json()
    r = client.patch(f"/api/motions/sway/sequences/{path}", json=body)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    for word in words:
        assert word in detail
    assert client.get("/api/motions/sway").json() == before


def test_add_and_remove_a_via_point(client):
    before = client.get("/api/motions/sway").json()
    seq = next(s for s in before["sequences"] if s["id"] == "SHIFT_LEFT")
    r = client.post("/api/motions/sway/sequences/SHIFT_LEFT/points", json={"time": 1.75})
    assert r.status_code == 200, r.text
    added = next(s for s in r.json()["sequences"] if s["id"] == "SHIFT_LEFT")
    assert added["times"] == [seq["times"][0], 1.75, seq["times"][1]]
    assert added["values"]["left_hip_3"][1] == pytest.approx(-0.24)
    stale = client.delete("/api/motions/sway/sequences/SHIFT_LEFT/points/1",
                          headers={"If-Match": before["etag"]})
    assert stale.status_code == 412
    r = client.delete("/api/motions/sway/sequences/SHIFT_LEFT/points/1",
                      headers={"If-Match": r.headers["etag"]})
    assert r.status_code == 200, r.text
    back = next(s for s in r.json()["sequences"] if s["id"] == "SHIFT_LEFT")
    assert back["times"] == seq["times"] and back["values"] == seq["values"]
    for bad, word in ((client.post("/api/motions/sway/sequences/SHIFT_LEFT/points",
                                   json={"time": 2.0}), "exists already"),
                      (client.post("/api/motions/sway/sequences/SHIFT_LEFT/points",
                                   json={"time": -1}), "finite time > 0"),
                      (client.delete("/api/motions/sway/sequences/SHIFT_LEFT/points/9"),
                       "via point 9 does not exist")):
        assert bad.status_code == 422 and word in bad.json()["detail"], bad.text


def test_non_finite_values_are_refused(client):
    r = client.patch("/api/motions/sway/sequences/CENTER/joints/left_hip_3/points/0",
                     content='{"value": NaN}', headers={"Content-Type": "application/json"})
    assert r.status_code == 422 and "non-finite value" in r.json()["detail"]


def test_put_a_whole_motion_create_update_and_stale(client):
    body = client.get("/api/motions/stand").json()
    body["sequences"][0]["values"]["back_1"] = [0.1]
    created = client.put("/api/motions/stand_lean", json=body)
    assert created.status_code == 201 and created.headers["location"] == "/api/motions/stand_lean"
    etag = created.headers["etag"]
    body["sequences"][0]["values"]["back_1"] = [0.2]
    ok = client.put("/api/motions/stand_lean", json=body, headers={"If-Match": etag})
    assert ok.status_code == 200 and ok.json()["sequences"][0]["values"]["back_1"] == [0.2]
    body["sequences"][0]["values"]["back_1"] = [0.3]
    stale = client.put("/api/motions/stand_lean", json=body, headers={"If-Match": etag})
    assert stale.status_code == 412 and "If-Match" in stale.json()["detail"]
    assert client.get("/api/motions/stand_lean").json()["sequences"][0]["values"]["back_1"] == [0.2]
    again = client.put("/api/motions/stand_lean", json=body, headers={"If-None-Match": "*"})
    assert again.status_code == 412 and "already exists" in again.json()["detail"]
    missing = client.put("/api/motions/nothing_here", json=body, headers={"If-Match": etag})
    assert missing.status_code == 412 and "does not exist" in missing.json()["detail"]


@pytest.mark.parametrize("change, words", [
    (lambda b: b["sequences"][0].update(times=[0.0]), ["stand_bad", "SEQ 'HOLD'", "first time must be > 0"]),
    (lambda b: b["sequences"][0]["values"].update(back_1=[0.1, 0.2]), ["JOINT 'back_1'", "2 values"]),
    (lambda b: b.update(joints=["back_9"]), ["DEFINE", "unknown joint"]),
    (lambda b: b.update(play=[{"seq": "GONE", "repeat": 1}]), ["PLAY", "unknown SEQ"]),
    (lambda b: b["sequences"][0].update(time_type="interval", intervals=None), ["intervals"]),
    (lambda b: b.pop("sequences"), ["body.sequences"]),
])
def test_put_an_invalid_motion_is_422_with_the_reader_message(client, change, words):
    body = client.get("/api/motions/stand").json()
    change(body)
    r = client.put("/api/motions/stand_bad", json=body)
    assert r.status_code == 422, r.text
    for word in words:
        assert word in r.json()["detail"]
    assert client.get("/api/motions/stand_bad").status_code == 404


def test_copy_delete_and_names(client):
    r = client.post("/api/motions/stand/copy", json={"to": "stand_copy"})
    assert r.status_code == 201 and r.json()["name"] == "stand_copy" and r.json()["origin"] == "workspace"
    assert client.get("/api/motions/stand_copy/xml").content == (TEMPLATES / "stand.xml").read_bytes()
    clash = client.post("/api/motions/stand/copy", json={"to": "sway"})
    assert clash.status_code == 409 and "already exists" in clash.json()["detail"]
    bad = client.post("/api/motions/stand/copy", json={"to": "../evil"})
    assert bad.status_code == 422 and bad.json()["detail"].startswith("to: motion name")
    assert client.delete("/api/motions/stand_copy").json()["template"] is False
    assert client.get("/api/motions/stand_copy").status_code == 404
    gone = client.delete("/api/motions/stand")
    assert gone.status_code == 404 and "templates are never deleted" in gone.json()["detail"]


@pytest.mark.parametrize("url, status, words", [
    ("/api/motions/walk_nowhere", 404, "motion 'walk_nowhere' not found"),
    ("/api/motions/bad.name", 422, "motion name 'bad.name' is not allowed"),
    ("/api/motions/" + "a" * 65, 422, "is not allowed"),
    ("/api/motions/..%2F..%2Fpyproject", 404, "Not Found"),
    ("/api/motions/%2e%2e", 422, "not allowed"),
    ("/api/jobs/999999", 404, "job 999999 not found"),
    ("/api/jobs/abc", 422, "path.job_id"),
    ("/api/jobs/0", 422, "path.job_id"),
    ("/api/jobs/999999/trace", 404, "job 999999 not found"),
    ("/api/jobs/999999/events", 404, "job 999999 not found"),
    ("/api/jobs/999999/files/trace.csv", 404, "job 999999 not found"),
])
def test_bad_and_unknown_names_and_ids(client, url, status, words):
    r = client.get(url)
    assert r.status_code == status, r.text
    assert words in r.json()["detail"]


def test_xml_upload_validates_like_the_reader(client):
    dtd = '<?xml version="1.0"?><!DOCTYPE x [<!ENTITY e "x">]><GLOBAL_DEF/>'
    r = client.put("/api/motions/evil/xml", content=dtd)
    assert r.status_code == 422 and "DTDs and entities are not allowed" in r.json()["detail"]
    over = hold_motion(1.0).replace("2.0", "0.2")
    r = client.put("/api/motions/evil/xml", content=SHORT.replace("back_1\"> 0 0", "back_1\"> 0 9"))
    assert r.status_code == 422 and "evil: SEQ 'HOLD': JOINT 'back_1'" in r.json()["detail"]
    assert client.get("/api/motions/evil").status_code == 404
    ok = client.put("/api/motions/evil/xml", content=over)
    assert ok.status_code == 201 and parse_motion(client.get("/api/motions/evil/xml").content)


def test_bodies_over_the_limit_are_413(client):
    big = b"x" * (MAX_FILE_BYTES + 1)
    r = client.put("/api/motions/huge/xml", content=big)
    assert r.status_code == 413 and "over the 2000000-byte limit" in r.json()["detail"]

    def chunks():  # no Content-Length: the size is counted as the body streams
        for _ in range(3):
            yield b"y" * 1_000_000
    r = client.put("/api/motions/huge/xml", content=chunks())
    assert r.status_code == 413 and "over the 2000000-byte limit" in r.json()["detail"]
    r = client.put("/api/settings", content=b'{"alpha": 0.5' + b" " * MAX_FILE_BYTES + b"}",
                   headers={"Content-Type": "application/json"})
    assert r.status_code == 413
    assert client.get("/api/motions/huge").status_code == 404


# -- what is stored can be read back: every write checks the bytes it will store --------------------


def _unchanged(client, name: str, etag: str | None) -> None:
    """``name`` is as it was: its ETag ``etag``, or still absent (None)."""
    r = client.get(f"/api/motions/{name}")
    assert (r.status_code == 404) if etag is None else (r.headers["etag"] == etag), r.status_code


def test_a_json_put_whose_xml_is_over_the_limit_is_413_and_stores_nothing(client):
    body = {"joints": list(QRIO_JOINTS), "sequences": [{
        "id": "S", "times": [round(0.0005 * (k + 1), 6) for k in range(25_000)],
        "values": {j: [0] * 25_000 for j in QRIO_JOINTS}}]}
    sent = len(__import__("json").dumps(body))
    assert sent < MAX_FILE_BYTES  # the request fits; the file it would make does not
    stand = client.get("/api/motions/stand").headers["etag"]
    r = client.put("/api/motions/stand", json=body)
    assert r.status_code == 413, r.text
    assert "would be stored as 2368" in r.json()["detail"] and "nothing was written" in r.json()["detail"]
    _unchanged(client, "stand", stand)
    assert client.post("/api/jobs", json={"kind": "regular", "motion": "stand"}).status_code == 202


def test_an_xml_put_whose_webots_export_is_over_the_limit_is_413(client):
    raw = repeated_motion_xml()  # 4 kB, 100,000 lines of every motor as a .motion
    r = client.put("/api/motions/repeated/xml", content=raw)
    assert r.status_code == 413, r.text
    assert "Webots export would be 11189177 bytes" in r.json()["detail"]
    _unchanged(client, "repeated", None)
    fewer = raw.replace(b'repeat="200"', b'repeat="20"')
    assert client.put("/api/motions/repeated/xml", content=fewer).status_code == 201
    down = client.get("/api/motions/repeated/webots")
    assert down.status_code == 200 and len(down.content) < MAX_FILE_BYTES
    assert client.put("/api/motions/repeated_again/webots", content=down.content).status_code == 201
    assert client.delete("/api/motions/repeated").status_code == 200
    assert client.delete("/api/motions/repeated_again").status_code == 200


def test_a_webots_put_whose_xml_is_over_the_limit_is_413(client):
    raw = starred_webots_motion(value="0")  # 1.97 MB, every motor commanded: 3.6 MB as XML
    assert len(raw) < MAX_FILE_BYTES
    r = client.put("/api/motions/p/webots", content=raw)
    assert r.status_code == 413, r.text
    assert "would be stored as 3635348 bytes of XML" in r.json()["detail"]
    _unchanged(client, "p", None)
    assert client.delete("/api/motions/p").status_code == 404
    # the issue's own upload: its '*' are kept as '*' (1.94 MB of XML), but its export, every pose
    # named and timed in full, would be over the upload limit: refused too, nothing stored
    r = client.put("/api/motions/p/webots", content=starred_webots_motion())
    assert r.status_code == 413 and "its Webots export would be 2369239 bytes" in r.json()["detail"], r.text
    _unchanged(client, "p", None)


@pytest.mark.slow
def test_an_edit_that_grows_a_motion_over_the_limit_is_413_and_changes_nothing(client):
    up = client.put("/api/motions/compact/xml", content=compact_motion_xml(25_000))  # 1.27 MB as sent
    assert up.status_code == 201, up.text
    etag = up.headers["etag"]
    patch = client.patch("/api/motions/compact/sequences/S/joints/back_1/points/0", json={"value": 0.1},
                         headers={"If-Match": etag})
    assert patch.status_code == 413 and "would be stored as 2368" in patch.json()["detail"], patch.text
    _unchanged(client, "compact", etag)
    point = client.post("/api/motions/compact/sequences/S/points", json={"time": 0.00025})
    assert point.status_code == 413 and "would be stored as" in point.json()["detail"], point.text
    _unchanged(client, "compact", etag)
    removed = client.delete("/api/motions/compact/sequences/S/points/0")
    assert removed.status_code == 413, removed.text
    _unchanged(client, "compact", etag)
    assert client.delete("/api/motions/compact", headers={"If-Match": etag}).status_code == 200


def test_a_copy_is_checked_like_any_write(client):
    # a file put there by hand (or by an older server): readable, but its export too large
    (client.workspace / "motions" / "by_hand.xml").write_bytes(repeated_motion_xml())
    r = client.post("/api/motions/by_hand/copy", json={"to": "by_hand_copy"})
    assert r.status_code == 413 and "Webots export" in r.json()["detail"], r.text
    _unchanged(client, "by_hand_copy", None)
    assert client.delete("/api/motions/by_hand").status_code == 200


def test_a_stored_file_no_read_accepts_is_still_deleted_and_overwritten_by_its_etag(client):
    path = client.workspace / "motions" / "stand.xml"
    path.write_bytes(compact_motion_xml(25_000).replace(b"> 0", b">  0") * 2)  # 2.5 MB, not XML either
    for url in ("/api/motions/stand", "/api/motions/stand/xml"):
        r = client.get(url)
        assert r.status_code == 422 and "over the 2000000-byte limit" in r.json()["detail"]
    etag = client.get("/api/motions/stand").headers["etag"]
    assert etag == '"' + hashlib.sha256(path.read_bytes()).hexdigest()[:32] + '"'
    stale = client.delete("/api/motions/stand", headers={"If-Match": '"0"'})
    assert stale.status_code == 412 and path.exists()
    body = client.get("/api/motions/sway").json()
    put = client.put("/api/motions/stand", json=body, headers={"If-Match": etag})
    assert put.status_code == 200 and put.json()["sequences"] == body["sequences"], put.text
    path.write_bytes(b"x" * (3 * MAX_FILE_BYTES))
    gone = client.delete("/api/motions/stand", headers={"If-Match": client.get("/api/motions/stand").headers["etag"]})
    assert gone.status_code == 200 and gone.json() == {"name": "stand", "deleted": True, "template": True}
    assert client.get("/api/motions/stand").json()["origin"] == "template"


# -- settings, environment, session --------------------------------------------------------------


def test_settings_get_put_and_refusals(client):
    assert client.get("/api/settings").json()["interp"] == "simple"
    r = client.put("/api/settings", json={"joints": ["back_1", "left_hip_3"], "alpha": 0.3,
                                          "iterations": 4, "jacobian": "online-analytic"})
    assert r.status_code == 200 and r.json()["alpha"] == 0.3 and r.json()["zeta"] == 0.002
    assert client.get("/api/settings").json()["joints"] == ["back_1", "left_hip_3"]
    for body, words in [({"alpha": 0}, "settings.alpha: must be in (0, 1]"),
                        ({"alpha": 1.5}, "settings.alpha"), ({"zeta": -1}, "settings.zeta"),
                        ({"iterations": 51}, "settings.iterations: must be an integer 1..50"),
                        ({"joints": ["back_3"]}, "settings.joints: unknown joint 'back_3'"),
                        ({"joints": []}, "settings.joints"),
                        ({"interp": "spline"}, "settings.interp: unknown value 'spline'"),
                        ({"jacobian": "magic"}, "settings.jacobian"),
                        ({"method": "guess"}, "settings.method: unknown value 'guess'"),
                        ({"budget": 5}, "settings.budget: must be an integer 10..5000"),
                        ({"curve": "spiral"}, "settings.curve"), ({"step": -0.1}, "settings.step"),
                        ({"gain": 1}, "body.gain")]:
        r = client.put("/api/settings", json=body)
        assert r.status_code == 422 and words in r.json()["detail"], (body, r.text)
    assert client.get("/api/settings").json()["alpha"] == 0.3
    r = client.put("/api/settings", json={"method": "optimize", "budget": 120, "curve": "time", "knots": 6})
    assert r.status_code == 200 and (r.json()["method"], r.json()["budget"], r.json()["curve"]) == ("optimize", 120, "time")
    assert client.put("/api/settings", json={"method": "thesis"}).json()["budget"] == 120


def test_environment_get_put_and_refusals(client):
    r = client.put("/api/environment", json={"wind": [-0.2, 0, 0], "slope": 0.05})
    assert r.status_code == 200 and r.json() == {"wind": [-0.2, 0.0, 0.0], "wind_mode": "force", "slope": 0.05,
                                                  "pushes": []}
    assert client.get("/api/environment").json()["slope"] == 0.05
    for body, words in [({"slope": 0.5}, "environment.slope"), ({"wind": [1, 2]}, "environment.wind"),
                        ({"wind": [1e9, 0, 0]}, "environment.wind[0]"),
                        ({"wind_mode": "storm"}, "environment.wind_mode: unknown value 'storm'")]:
        r = client.put("/api/environment", json=body)
        assert r.status_code == 422 and words in r.json()["detail"], (body, r.text)
    assert client.put("/api/environment", json={"wind": [0, 0, 0], "slope": 0}).status_code == 200


def test_session_loads_a_motion(client):
    assert client.put("/api/session", json={"motion": "short"}).json()["motion"] == "short"
    assert client.get("/api/session").json()["motion"] == "short"
    assert client.put("/api/session", json={"motion": "nope"}).status_code == 404
    assert client.put("/api/session", json={"motion": "no/pe"}).status_code == 422


# -- jobs ----------------------------------------------------------------------------------------


def test_an_aero_wind_job_blows_the_zmp_back(client):
    calm = _run(client)
    r = client.post("/api/jobs", json={"kind": "regular", "motion": "short",
                                       "environment": {"wind": [-10.0, 0.0, 0.0], "wind_mode": "aero"}})
    assert r.status_code == 202, r.text
    windy = wait_job(client, r.json()["id"], timeout=60)
    assert windy["state"] == "done" and windy["environment"]["wind_mode"] == "aero", windy
    cols = "t,zmp_x,cop_x,com_x"
    a = client.get(f"/api/jobs/{calm['id']}/trace", params={"columns": cols}).json()["columns"]
    b = client.get(f"/api/jobs/{windy['id']}/trace", params={"columns": cols}).json()["columns"]
    # 10 m/s of air on every link (MuJoCo's fluid model) moves the CoP back by about 2 cm
    # relative to the CoM; the ZMP, with the air's wrench counted, follows it
    shift = (b["cop_x"][-1] - b["com_x"][-1]) - (a["cop_x"][-1] - a["com_x"][-1])
    assert -0.03 < shift < -0.01
    assert abs(b["zmp_x"][-1] - b["cop_x"][-1]) < 5e-4


def test_a_regular_job_gives_the_run_summary_trace_and_files(client):
    job = _run(client)
    assert job["state"] == "done" and job["error"] is None, job
    summary = job["summary"]
    assert list(summary) == SUMMARY_KEYS
    assert summary["fzmp_episodes"] == 0 and summary["fell"] is False
    assert summary["steps"] == 1001 and summary["duration_s"] == pytest.approx(1.001)
    assert abs(summary["distance_m"]) < 0.01 and summary["min_margin_m"] > 0
    assert job["progress"]["fraction"] == 1.0
    assert job["files"] == ["motion.xml", "trace.csv", "summary.json"]

    trace = client.get(f"/api/jobs/{job['id']}/trace", params={"stride": 10}).json()
    assert trace["steps"] == 1001 and trace["stride"] == 10
    cols = trace["columns"]
    assert len(cols["t"]) == 101 and cols["t"][1] == pytest.approx(0.01) and "fzmp_margin" in cols
    assert len(cols) == 82 and {"edge", "tilt_left", "tilt_right"} <= set(cols)
    few = client.get(f"/api/jobs/{job['id']}/trace", params={"columns": "t,flag"}).json()
    assert set(few["columns"]) == {"t", "flag"} and set(few["columns"]["flag"]) == {0}
    r = client.get(f"/api/jobs/{job['id']}/trace", params={"columns": "t,nope"})
    assert r.status_code == 422 and "unknown column 'nope'" in r.json()["detail"]

    csv = client.get(f"/api/jobs/{job['id']}/files/trace.csv")
    assert csv.status_code == 200 and csv.text.startswith("t,zmp_x") and len(csv.text.splitlines()) == 1002
    saved = client.get(f"/api/jobs/{job['id']}/files/summary.json").json()
    assert saved == summary
    assert client.get(f"/api/jobs/{job['id']}/files/motion.xml").text == SHORT
    for name, status in (("%2e%2e", 422), (".hidden", 422), ("other.csv", 404), ("a%2Fb", 404)):
        assert client.get(f"/api/jobs/{job['id']}/files/{name}").status_code == status
    assert any(j["id"] == job["id"] for j in client.get("/api/jobs").json())


def test_a_long_trace_comes_stride_bounded_and_whole_as_its_file(client):
    job = _run(client)
    path = client.workspace / "jobs" / str(job["id"]) / "trace.csv"
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines + lines[1:] * 29) + "\n")  # 30,030 rows of 82 columns: 2.46M values
    whole = client.get(f"/api/jobs/{job['id']}/files/trace.csv")
    assert whole.status_code == 200 and len(whole.content.splitlines()) == 30_031
    r = client.get(f"/api/jobs/{job['id']}/trace")
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    body = r.json()
    assert body["steps"] == 30_030 and body["stride"] == 2 and len(body["columns"]) == len(lines[0].split(","))
    t = [float(row.split(",")[0]) for row in (lines[1:] * 30)[::2]]
    assert body["columns"]["t"] == t and body["columns"]["flag"][:3] == [int(v) for v in body["columns"]["flag"][:3]]
    refused = client.get(f"/api/jobs/{job['id']}/trace", params={"stride": 1})
    assert refused.status_code == 422, refused.text
    assert refused.json()["detail"] == (f"stride: 30030 rows x 82 columns is over the 2000000 values one request "
                                        f"answers; give stride >= 2 or fewer columns, or download the whole trace: "
                                        f"/api/jobs/{job['id']}/files/trace.csv")
    few = client.get(f"/api/jobs/{job['id']}/trace", params={"stride": 1, "columns": "t,zmp_x"}).json()
    assert few["stride"] == 1 and few["columns"]["t"] == [float(row.split(",")[0]) for row in lines[1:] * 30]


def test_the_jobs_list_answers_each_job_as_its_own_route_does_and_follows_a_running_one(client):
    _run(client)
    running = client.post("/api/jobs", json={"kind": "regular", "motion": "long"}).json()["id"]
    first = wait_running(client, running)
    listed = client.get("/api/jobs", params={"limit": 5}).json()
    assert listed[0]["id"] == running and [j["id"] for j in listed] == sorted((j["id"] for j in listed), reverse=True)
    for job in listed[1:]:
        assert job == client.get(f"/api/jobs/{job['id']}").json()
    # the running job's element follows its progress, and the next page starts where this one ends
    wait_for(lambda: client.get("/api/jobs", params={"limit": 5}).json()[0]["progress"]["fraction"]
             > first["progress"]["fraction"])
    assert client.get("/api/jobs", params={"limit": 2, "offset": 3}).json() == listed[3:5]
    assert client.post(f"/api/jobs/{running}/cancel").status_code == 202
    ended = wait_job(client, running)
    assert client.get("/api/jobs", params={"limit": 5}).json()[0] == ended
    # a motion loaded shows in the session's answer at once
    before = client.get("/api/session").json()
    assert client.put("/api/session", json={"motion": "sway"}).status_code == 200
    assert client.get("/api/session").json() == dict(before, motion="sway")
    client.put("/api/session", json={"motion": before["motion"]})


def test_a_job_plays_the_environment_overrides(client):
    job = _run(client, {"environment": {"wind": [3.0, 0, 0]}, "settings": {"interp": "akima"}})
    assert job["state"] == "done" and job["environment"]["wind"] == [3.0, 0.0, 0.0]
    assert job["settings"]["interp"] == "akima"
    assert job["summary"]["distance_m"] > 0.0005  # pushed forward
    assert client.get("/api/environment").json()["wind"] == [0.0, 0.0, 0.0]  # session unchanged


def test_events_stream_progress_until_the_end(client):
    # a 20 s hold: its run lasts several of the stream's 0.1 s polls on any machine (a 0.5 s one
    # could end between two polls on a busy machine: only 0 and the end were seen)
    assert client.put("/api/motions/hold20/xml", content=hold_motion(20.0)).status_code in (200, 201)
    r = client.post("/api/jobs", json={"kind": "regular", "motion": "hold20"})
    job_id = r.json()["id"]
    events = read_events(client, f"/api/jobs/{job_id}/events")
    assert events[-1][0] == "end" and events[-1][1]["state"] == "done"
    fractions = [e["progress"]["fraction"] for _, e in events]
    assert fractions == sorted(fractions) and len(events) >= 3
    assert all(set(e["progress"]) == {"fraction", "iteration", "fzmp_count"} for _, e in events)
    with client.stream("GET", f"/api/jobs/{job_id}/events") as stream:  # an ended job: one event
        lines = [line for line in stream.iter_lines() if line]
    assert lines[0] == "event: end" and len(lines) == 2


def test_job_refusals(client):
    for body, status, words in [
        ({"kind": "dance", "motion": "short"}, 422, "kind: unknown job kind 'dance'"),
        ({"kind": "regular", "motion": "missing"}, 404, "motion 'missing' not found"),
        ({"kind": "regular", "motion": "a/b"}, 422, "motion: motion name"),
        ({"kind": "regular", "motion": "short", "preset": "exp1"}, 422, "only experiment jobs take a preset"),
        ({"kind": "regular", "motion": "short", "settings": {"alpha": 2}}, 422, "settings.alpha"),
        ({"kind": "regular", "motion": "short", "environment": {"slope": 1}}, 422, "environment.slope"),
        ({"motion": "short"}, 422, "body.kind"),
        ({"kind": "regular", "motion": "short", "environment": {"wind_mode": "gust"}}, 422,
         "environment.wind_mode: unknown value 'gust'"),
        ({"kind": "experiment", "preset": "exp9"}, 422, "preset: unknown preset 'exp9'"),
        ({"kind": "experiment", "preset": "exp1", "motion": "short"}, 422,
         "motion: an experiment job plays its preset's motion"),
        ({"kind": "experiment"}, 422, "preset: experiment jobs need a preset"),
    ]:
        r = client.post("/api/jobs", json=body)
        assert r.status_code == status and words in r.json()["detail"], (body, r.text)


def test_cancel_a_running_job_then_the_worker_runs_the_next(client):
    job_id = client.post("/api/jobs", json={"kind": "regular", "motion": "long"}).json()["id"]
    wait_running(client, job_id)
    pid = client.get("/api/health").json()["worker"]["pid"]
    r = client.post(f"/api/jobs/{job_id}/cancel")
    assert r.status_code == 202 and r.json()["cancel_requested"] is True
    job = wait_job(client, job_id, timeout=10)
    assert job["state"] == "cancelled" and job["summary"] is None
    again = client.post(f"/api/jobs/{job_id}/cancel")
    assert again.status_code == 409 and "already ended" in again.json()["detail"]
    assert client.post("/api/jobs/999999/cancel").status_code == 404
    assert _run(client)["state"] == "done"
    assert client.get("/api/health").json()["worker"]["pid"] == pid  # stopped by the Event


def test_a_full_queue_answers_429(client):
    running = client.post("/api/jobs", json={"kind": "regular", "motion": "long"}).json()["id"]
    wait_running(client, running)
    queued = [client.post("/api/jobs", json={"kind": "regular", "motion": "short"}) for _ in range(8)]
    assert all(r.status_code == 202 and r.json()["state"] == "queued" for r in queued)
    full = client.post("/api/jobs", json={"kind": "regular", "motion": "short"})
    assert full.status_code == 429 and "job queue is full (8 waiting jobs)" in full.json()["detail"]
    assert full.headers["retry-after"]
    assert client.get("/api/health").json()["waiting"] == 8
    for r in queued:
        assert client.post(f"/api/jobs/{r.json()['id']}/cancel").json()["state"] == "cancelled"
    client.post(f"/api/jobs/{running}/cancel")
    assert wait_job(client, running, timeout=10)["state"] == "cancelled"


def test_a_worker_that_dies_fails_its_job_and_the_server_goes_on(client):
    job_id = client.post("/api/jobs", json={"kind": "regular", "motion": "long"}).json()["id"]
    wait_running(client, job_id)
    health = client.get("/api/health").json()
    os.kill(health["worker"]["pid"], signal.SIGKILL)
    job = wait_job(client, job_id, timeout=10)
    assert job["state"] == "failed" and "worker process was killed by SIGKILL" in job["error"]
    assert _run(client)["state"] == "done"
    assert client.get("/api/health").json()["worker"]["restarts"] >= health["worker"]["restarts"] + 1


def test_an_edit_and_a_job_survive_a_restart(tmp_path):
    with TestClient(create_app(tmp_path)) as first:
        assert first.put("/api/motions/short/xml", content=SHORT).status_code == 201
        r = first.patch("/api/motions/short/sequences/HOLD/joints/back_1/points/1", json={"value": 0.05})
        assert r.status_code == 200
        job = _run(first)
        assert first.put("/api/settings", json={"alpha": 0.25}).status_code == 200
    # a job a crashed server left running
    History(tmp_path / "history.sqlite3").insert(kind="regular", motion="short", preset=None, request={})
    with TestClient(create_app(tmp_path)) as second:
        assert second.get("/api/motions/short").json()["sequences"][0]["values"]["back_1"] == [0.0, 0.05]
        again = second.get(f"/api/jobs/{job['id']}").json()
        assert again["state"] == "done" and again["summary"] == job["summary"]
        assert second.get(f"/api/jobs/{job['id']}/trace").json()["steps"] == job["summary"]["steps"]
        assert second.get(f"/api/jobs/{job['id']}/files/trace.csv").status_code == 200
        left = second.get("/api/jobs").json()[0]
        assert left["state"] == "failed" and left["error"].startswith("interrupted")
        assert second.get("/api/settings").json()["alpha"] == 0.25
        assert second.post(f"/api/jobs/{job['id']}/cancel").status_code == 409


def test_openapi_and_docs(client):
    spec = client.get("/openapi.json").json()
    for path in ("/api/health", "/api/motions", "/api/motions/{name}", "/api/motions/{name}/xml",
                 "/api/motions/{name}/copy",
                 "/api/motions/{name}/sequences/{seq}/joints/{joint}/points/{index}",
                 "/api/settings", "/api/environment", "/api/jobs", "/api/jobs/{job_id}",
                 "/api/jobs/{job_id}/events", "/api/jobs/{job_id}/cancel",
                 "/api/jobs/{job_id}/trace", "/api/jobs/{job_id}/files/{name}"):
        assert path in spec["paths"], path
    assert client.get("/docs").status_code == 200


# -- the defects an adversarial probe found (issue: the API keeps its contract) -------------------


def test_a_motion_longer_than_the_bound_is_refused_at_the_door(client):
    seq = {"id": "S", "times": [1e7], "values": {"back_1": [0.0]}}
    r = client.put("/api/motions/forever", json={"joints": ["back_1"], "sequences": [seq]})
    assert r.status_code == 422 and "over the 120 s a motion may last (MAX_DURATION_S)" in r.json()["detail"]
    xml = hold_motion(121.0).encode()
    r = client.put("/api/motions/forever/xml", content=xml)
    assert r.status_code == 422 and "MAX_DURATION_S" in r.json()["detail"]
    assert client.get("/api/motions/forever").status_code == 404  # nothing was stored
    seq["times"] = [119.0]
    assert client.put("/api/motions/forever", json={"joints": ["back_1"], "sequences": [seq]}).status_code == 201


def test_an_empty_motion_is_refused_when_it_is_saved(client):
    r = client.put("/api/motions/empty", json={"joints": [], "sequences": []})
    assert r.status_code == 422 and "plays no via point" in r.json()["detail"]
    assert client.get("/api/motions/empty").status_code == 404


@pytest.mark.parametrize("path, method, body", [
    ("/api/motions/strict", "put", {"joints": ["back_1"], "sequences": [
        {"id": "S", "times": [True], "values": {"back_1": [False]}}]}),
    ("/api/motions/strict", "put", {"joints": ["back_1"], "sequences": [
        {"id": "S", "times": [1.0], "values": {"back_1": [0.0]}}], "play": [{"seq": "S", "repeat": True}]}),
    ("/api/motions/short/sequences/HOLD/joints/back_1/points/0", "patch", {"time": False}),
    ("/api/motions/short/sequences/HOLD/points", "post", {"time": True}),
    ("/api/settings", "put", {"alpha": True}),
    ("/api/settings", "put", {"iterations": True}),
    ("/api/environment", "put", {"slope": False}),
    ("/api/environment", "put", {"wind": [True, 0, 0]}),
])
def test_booleans_are_not_numbers(client, path, method, body):
    r = getattr(client, method)(path, json=body)
    assert r.status_code == 422, r.text
    assert "valid number" in r.json()["detail"] or "valid integer" in r.json()["detail"], r.text
    assert client.get("/api/motions/strict").status_code == 404


def test_options_lists_every_method_of_a_path(client):
    r = client.options("/api/environment")
    assert r.status_code == 204 and r.headers["allow"] == "GET, OPTIONS, PUT"
    r = client.options("/api/motions/short")
    assert r.status_code == 204 and r.headers["allow"] == "DELETE, GET, OPTIONS, PUT"
    assert client.options("/api/nothing-here").status_code == 404


def test_the_openapi_document_describes_the_answers(client):
    doc = client.get("/openapi.json").json()
    assert doc["components"]["schemas"]["HTTPValidationError"]["properties"]["detail"]["type"] == "string"
    r = client.put("/api/settings", json={"alpha": 2})
    assert r.status_code == 422 and isinstance(r.json()["detail"], str)
    ops = {(m, p): op for p, item in doc["paths"].items() for m, op in item.items()}
    assert len(ops) == 30  # 26, then /api/robots, /api/robots/{name}, and a motion's Webots file (GET, PUT)
    for (method, path), op in ops.items():
        ok = [c for c in op["responses"] if c.startswith("2")]
        assert ok and all(op["responses"][c].get("content") for c in ok), (method, path)
        if "{" in path:
            assert "422" in op["responses"], (method, path)
            # every route that reads what it names can answer 404 (a PUT creates what it names)
            assert ("404" in op["responses"]) == (method != "put"), (method, path)
    assert "412" in ops[("put", "/api/motions/{name}")]["responses"]
    assert "409" in ops[("post", "/api/jobs/{job_id}/cancel")]["responses"]
    assert "429" in ops[("post", "/api/jobs")]["responses"]
    name = next(p for p in ops[("get", "/api/motions/{name}")]["parameters"] if p["name"] == "name")
    assert name["schema"]["pattern"] == "^[A-Za-z0-9_-]{1,64}$"
    assert client.get("/api/motions/%C2%A5").status_code == 422  # outside the documented pattern
    job_body = doc["components"]["schemas"]["JobBody"]["properties"]
    assert job_body["kind"]["enum"] == ["regular", "learn", "compensate", "actual", "pipeline", "experiment",
                                        "sweep", "suggest"]
    assert job_body["preset"]["enum"] == ["exp1", "exp2", "exp3", "exp4", "exp4-strong", "push-recovery"]


@pytest.mark.slow
def test_a_sweep_job_runs_its_grid_and_keeps_the_sweeps_files(client):
    before = client.get("/api/session").json()["motion"]
    client.put("/api/session", json={"motion": "sway"})
    r = client.post("/api/jobs", json={"kind": "sweep", "sweep": {"wind_x": [-1.0, 0.0], "slope": [0.0, 0.01]}})
    assert r.status_code == 202, r.text
    job = wait_job(client, r.json()["id"], timeout=240)
    assert job["state"] == "done", job.get("error")
    assert job["summary"] is None and {"journal.jsonl", "results.csv", "results.parquet", "map.png",
                                       "sweep.json", "result.json"} <= set(job["files"])
    result = client.get(f"/api/jobs/{job['id']}/files/result.json").json()
    assert result["shape"] == [2, 2] and [r["status"] for r in result["rows"]] == ["done"] * 4
    # each cell is the regular run of its specification
    cell = result["rows"][1]
    again = wait_job(client, client.post("/api/jobs", json={
        "kind": "regular", "environment": {"wind": [cell["wind_x"], 0.0, 0.0], "slope": cell["slope"]}}).json()["id"])
    assert again["summary"]["steps"] == cell["regular_steps"]
    assert again["summary"]["fzmp_steps"] == cell["regular_fzmp_steps"]
    client.put("/api/session", json={"motion": before})


def test_sweep_and_suggest_bodies_are_checked(client):
    for body, why in (({"kind": "sweep"}, "a sweep job needs its grid"),
                      ({"kind": "regular", "sweep": {"slope": [0.0]}}, "only sweep jobs take a sweep"),
                      ({"kind": "sweep", "sweep": {"slope": [0.9]}}, "slope"),
                      ({"kind": "sweep", "sweep": {"joints": [["tail"]]}}, "tail"),
                      ({"kind": "sweep", "sweep": {"slope": [0.0] * 10, "wind_x": [0.0] * 10, "alpha": [0.5, 0.6]}},
                       "at most 100"),
                      ({"kind": "pipeline", "suggest": {"max_joints": 2}}, "only suggest jobs")):
        r = client.post("/api/jobs", json=body)
        assert r.status_code == 422 and why in r.json()["detail"], (body, r.text)
    r = client.post("/api/jobs", json={"kind": "suggest", "suggest": {"max_joints": 4}})
    assert r.status_code == 422
    r = client.post("/api/jobs", json={"kind": "suggest", "suggest": {"verify": 11}})
    assert r.status_code == 422 and "verify" in r.text


def test_a_sweep_of_a_million_cells_is_refused_by_its_size_alone(client):
    ten = [round(k / 1000, 3) for k in range(10)]
    body = {"kind": "sweep", "sweep": {"slope": ten, "wind_x": ten, "wind_y": ten,
                                       "alpha": [round(0.1 + k / 20, 2) for k in range(10)],
                                       "iterations": list(range(1, 11)),
                                       "joints": [["back_1"], ["back_2"]] * 5}}
    r = client.post("/api/jobs", json=body)
    assert r.status_code == 422, r.text
    assert "10 x 10 x 10 x 10 x 10 x 10 = 1000000 cells; a job sweeps at most 100" in r.json()["detail"]


def test_a_cancel_reaches_a_running_sweep_cell_and_ends_its_processes(client):
    # each cell plays the 60 s hold: the job can only end this soon if the cancel stops a cell
    r = client.post("/api/jobs", json={"kind": "sweep", "motion": "long",
                                       "sweep": {"wind_x": [-1.0, 0.0], "slope": [0.0, 0.01]}})
    job_id = r.json()["id"]
    wait_running(client, job_id)
    health = client.get("/api/health").json()["worker"]
    cells = wait_for(lambda: children(health["pid"]))  # the sweep's cell processes
    assert client.post(f"/api/jobs/{job_id}/cancel").status_code == 202
    job = wait_job(client, job_id, timeout=30)
    assert job["state"] == "cancelled" and job["error"] is None
    # the job's worker stopped it itself (it was not killed), and no cell process is left
    assert client.get("/api/health").json()["worker"] == health
    wait_for(lambda: not any(os.path.exists(f"/proc/{pid}") and pid in children(health["pid"])
                             for pid in cells), timeout=10)


def test_every_cell_of_a_sweep_job_plays_the_jobs_push(client):
    push = {"start_s": 0.1, "body": "body", "force": [300.0, 0.0, 0.0], "duration_s": 0.2}
    calm = _run(client)
    assert calm["summary"]["fell"] is False
    r = client.post("/api/jobs", json={"kind": "sweep", "motion": "short", "environment": {"pushes": [push]},
                                       "sweep": {"slope": [0.0, 0.01]}})
    assert r.status_code == 202, r.text
    job = wait_job(client, r.json()["id"], timeout=240)
    assert job["state"] == "done" and job["environment"]["pushes"] == [push]
    rows = client.get(f"/api/jobs/{job['id']}/files/result.json").json()["rows"]
    assert [__import__("json").loads(row["spec"])["environment"]["pushes"] for row in rows] == [[push]] * 2
    assert [row["regular_fell"] for row in rows] == [True, True]


def test_scheduled_pushes_travel_in_the_environment_into_a_jobs_record(client):
    push = {"start_s": 0.2, "body": "body", "force": [-3.0, 0.0, 0.0], "duration_s": 0.1}
    r = client.put("/api/environment", json={"pushes": [push]})
    assert r.status_code == 200 and r.json()["pushes"] == [push]
    bad = client.put("/api/environment", json={"pushes": [dict(push, body="nose")]})
    assert bad.status_code == 422 and "pushes[0].body: no body 'nose'" in bad.json()["detail"]
    bad = client.put("/api/environment", json={"pushes": [dict(push, duration_s=0.0)]})
    assert bad.status_code == 422
    job = wait_job(client, client.post("/api/jobs", json={"kind": "regular"}).json()["id"], timeout=120)
    assert job["state"] == "done" and job["environment"]["pushes"] == [push]
    assert client.put("/api/environment", json={"pushes": []}).json()["pushes"] == []


# -- the smaller bounds (issue: the API's bounds, item 7) -------------------------------------------

import math  # noqa: E402

JSON_OPERATIONS = [("put", "/api/motions/utf"), ("patch", "/api/motions/short/sequences/HOLD/joints/back_1/points/0"),
                   ("post", "/api/motions/short/sequences/HOLD/points"), ("post", "/api/motions/short/copy"),
                   ("put", "/api/settings"), ("put", "/api/environment"), ("put", "/api/session"),
                   ("post", "/api/jobs")]


@pytest.mark.parametrize("method, path", JSON_OPERATIONS)
def test_a_json_body_that_is_not_utf8_is_a_422_naming_the_byte(client, method, path):
    r = client.request(method.upper(), path, content=b'{"alpha": "\xff"}', headers={"Content-Type": "application/json"})
    assert r.status_code == 422, r.text
    assert r.json()["detail"] == "body: not UTF-8 at byte 11: a JSON body is UTF-8 text"
    doc = client.get("/openapi.json").json()["paths"]
    templated = path.replace("/short/", "/{name}/").replace("/utf", "/{name}").replace("HOLD", "{seq}") \
        .replace("back_1", "{joint}").replace("points/0", "points/{index}")
    assert "422" in doc[templated][method]["responses"]


def test_numbers_are_typed_in_the_schema_and_null_is_refused_where_the_schema_has_none(client):
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    assert schemas["PushBody"]["properties"]["force"]["items"]["type"] == "number"
    wind = schemas["EnvironmentBody"]["properties"]["wind"]
    assert wind["type"] == "array" and wind["items"]["type"] == "number" and "anyOf" not in wind
    assert "anyOf" not in schemas["SettingsBody"]["properties"]["lean"]
    assert {"type": "null"} in schemas["SettingsBody"]["properties"]["max_total"]["anyOf"]
    before = client.get("/api/settings").json()
    for path, body, field in (("/api/settings", {"lean": None}, "body.lean"),
                              ("/api/environment", {"slope": None}, "body.slope"),
                              ("/api/motions/short/sequences/HOLD/joints/back_1/points/0", {"value": None}, "body.value"),
                              ("/api/jobs", {"kind": "regular", "preset": None}, "body.preset")):
        r = client.request("PATCH" if "points" in path else ("POST" if path == "/api/jobs" else "PUT"), path, json=body)
        assert r.status_code == 422 and r.json()["detail"].startswith(field), r.text
    assert client.get("/api/settings").json() == before
    # max_total's null is its documented "no bound"
    assert client.put("/api/settings", json={"max_total": None}).json()["max_total"] is None
    assert client.put("/api/settings", json={"max_total": before["max_total"]}).json() == before


def test_a_bad_via_point_is_422_even_with_a_stale_if_match(client):
    etag = client.get("/api/motions/short").headers["etag"]
    r = client.patch("/api/motions/short/sequences/HOLD/joints/back_1/points/9", json={"value": 0.0},
                     headers={"If-Match": '"stale"'})
    assert r.status_code == 422 and "via point 9 does not exist" in r.json()["detail"], r.text
    r = client.patch("/api/motions/short/sequences/HOLD/joints/back_1/points/0", json={"value": 0.0},
                     headers={"If-Match": '"stale"'})
    assert r.status_code == 412  # a good edit on a stale version
    assert client.get("/api/motions/short").headers["etag"] == etag


def test_too_many_pushes_are_counted_before_they_are_read(client):
    push = {"start_s": 0.2, "body": "body", "force": [1.0, 0.0, 0.0], "duration_s": 0.1}
    r = client.put("/api/environment", json={"pushes": [push] * 5000})
    assert r.status_code == 422 and r.json()["detail"] == "body.pushes: Value error, 5000 pushes; at most 20"
    assert client.get("/api/environment").json()["pushes"] == []


def test_minus_zero_is_stored_as_zero(client):
    env = client.put("/api/environment", json={"slope": -0.0, "wind": [-0.0, 0.0, -0.0]}).json()
    assert math.copysign(1.0, env["slope"]) == 1.0 and all(math.copysign(1.0, w) == 1.0 for w in env["wind"])
    assert '"slope": 0.0' in (client.workspace / "session.json").read_text()
    body = client.get("/api/motions/stand").json()
    body["sequences"][0]["values"]["back_1"] = [-0.0]
    body["start_pose"] = {"back_1": -0.0}
    assert client.put("/api/motions/minus_zero", json=body).status_code == 201
    xml = client.get("/api/motions/minus_zero/xml").text
    assert "-0.0" not in xml and "> 0.0 <" in xml
    r = client.patch("/api/motions/minus_zero/sequences/HOLD/joints/back_1/points/0", json={"value": -0.0})
    assert r.status_code == 200 and math.copysign(1.0, r.json()["sequences"][0]["values"]["back_1"][0]) == 1.0
    assert client.delete("/api/motions/minus_zero").status_code == 200


def test_a_history_from_an_older_server_lists(tmp_path):
    """Jobs recorded before the summary and the settings gained fields (outcome, peak speed,
    lean_tries, ...) list and read with those fields at their defaults, not as a server error."""
    import time as _time

    from app.store.history import History
    from sim.spec import RunSpec

    request = RunSpec(motion="walk").to_dict()
    for name in ("lean_tries",):  # what a server of 2026-12-15 recorded
        del request["settings"][name]
    old = {"fzmp_episodes": 3, "fzmp_steps": 10, "fzmp_time_s": 0.01, "min_margin_m": 0.01, "fell": False,
           "distance_m": 0.5, "duration_s": 13.5, "steps": 13501}
    history = History(tmp_path / "history.sqlite3")
    job = history.insert(kind="regular", motion="walk", preset=None, request=request)
    now = _time.time()
    history.update(job, state="done", summary=old, files=["motion.xml"], started=now, finished=now,
                   progress={"fraction": 1.0, "iteration": 0, "fzmp_count": 3})
    history.close()
    with TestClient(create_app(tmp_path)) as c:
        listed = c.get("/api/jobs")
        assert listed.status_code == 200, listed.text
        (row,) = listed.json()
        assert row["summary"]["fzmp_episodes"] == 3 and row["summary"]["outcome"] == "completed"
        assert row["settings"]["lean_tries"] == 3
        assert c.get(f"/api/jobs/{job}").json()["summary"] == row["summary"]
