"""A bounded property-based fuzz of the API (hypothesis): no request gets a 5xx.

Requests are built from every route with path parameters, query strings, headers and bodies
drawn from both plausible values (real motion names, a real motion's JSON with one part replaced)
and junk (any text, any JSON, NaN and infinities). 60 examples of up to 4 requests each.
"""

from __future__ import annotations

import copy
import json
import urllib.parse
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from app.main import create_app
from tests.test_api_support import SHORT, TEMPLATES, hold_motion


@pytest.fixture(scope="module")
def fuzz_client(tmp_path_factory):
    templates = {p.name: p.read_bytes() for p in TEMPLATES.glob("*.xml")}
    with TestClient(create_app(tmp_path_factory.mktemp("fuzz"), max_queue=3, cancel_grace_s=0.5),
                    raise_server_exceptions=False) as client:
        assert client.put("/api/motions/short/xml", content=SHORT).status_code == 201
        job = client.post("/api/jobs", json={"kind": "regular", "motion": "short"}).json()
        client.motion = client.get("/api/motions/sway").json()
        client.job = job["id"]
        yield client
        for j in client.get("/api/jobs").json():  # leave no job running behind
            if j["state"] in ("queued", "running"):
                client.post(f"/api/jobs/{j['id']}/cancel")
    assert {p.name: p.read_bytes() for p in TEMPLATES.glob("*.xml")} == templates


scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=20))
json_values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=10), inner, max_size=4)),
    max_leaves=12)
names = st.one_of(st.sampled_from(["stand", "sway", "short", "fz_1", "..", "a.b", "a" * 65]),
                  st.text(max_size=70))
segments = st.one_of(names, st.integers(-3, 10**6).map(str), st.text(max_size=12))
job_ids = st.one_of(st.integers(-5, 20), st.just(2**70), st.text(max_size=8))


def _q(part: object) -> str:
    return urllib.parse.quote(str(part), safe="") or "%20"


@st.composite
def motion_bodies(draw, base):
    body = copy.deepcopy(base)
    choice = draw(st.integers(0, 5))
    if choice == 0:
        body = draw(json_values)
    elif choice == 1:
        body[draw(st.sampled_from(["joints", "sequences", "play", "name"]))] = draw(json_values)
    elif choice == 2:
        seq = body["sequences"][draw(st.integers(0, len(body["sequences"]) - 1))]
        seq[draw(st.sampled_from(["id", "comment", "time_type", "times", "intervals", "values"]))] = \
            draw(json_values)
    elif choice == 3:
        seq = body["sequences"][0]
        joint = draw(st.sampled_from(list(seq["values"])))
        seq["values"][joint] = draw(st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4))
    elif choice == 4:
        body["play"] = draw(st.lists(st.fixed_dictionaries(
            {"seq": st.sampled_from(["SHIFT_LEFT", "X"]), "repeat": st.integers(-2, 10**9)}), max_size=3))
    return body


@st.composite
def requests(draw, motion):
    kind = draw(st.integers(0, 17))
    name, seg, job = _q(draw(names)), draw(segments), _q(draw(job_ids))
    headers = draw(st.one_of(st.just({}), st.fixed_dictionaries(
        {"If-Match": st.sampled_from(['"x"', "*", 'W/"x"', motion["etag"], ""])})))
    if kind == 0:
        return "GET", draw(st.sampled_from(["/api/health", "/api/motions", "/api/settings",
                                            "/api/environment", "/api/session", "/api/jobs",
                                            "/openapi.json"])), None, None, {}
    if kind == 1:
        return "GET", f"/api/motions/{name}" + draw(st.sampled_from(["", "/xml"])), None, None, {}
    if kind == 2:
        return "PUT", f"/api/motions/{name}", draw(motion_bodies(motion)), None, headers
    if kind == 3:
        path = (f"/api/motions/{name}/sequences/{_q(draw(st.sampled_from(['SHIFT_LEFT', 'CENTER', seg])))}"
                f"/joints/{_q(draw(st.sampled_from(['left_hip_3', 'back_1', seg])))}/points/{_q(seg)}")
        body = draw(st.one_of(json_values, st.fixed_dictionaries(
            {}, optional={"value": scalars, "time": scalars})))
        return "PATCH", path, body, None, headers
    if kind == 4:
        return "POST", f"/api/motions/{name}/copy", draw(st.one_of(
            json_values, st.fixed_dictionaries({"to": names}))), None, {}
    if kind == 5:
        return "DELETE", f"/api/motions/{name}", None, None, headers
    if kind == 6:
        raw = draw(st.one_of(st.text(max_size=200), st.just(hold_motion(0.3)),
                             st.just(SHORT.replace("0.25", draw(st.sampled_from(["-1", "nan", "x", "0.5"]))))))
        return "PUT", f"/api/motions/{name}/xml", None, raw.encode("utf-8", "surrogatepass"), headers
    if kind in (7, 8):
        fields = {"joints": st.one_of(json_values, st.lists(st.sampled_from(["back_1", "neck", "x"]))),
                  "alpha": scalars, "zeta": scalars, "iterations": scalars,
                  "interp": st.sampled_from(["simple", "akima", "x"]), "jacobian": scalars}
        body = draw(st.one_of(json_values, st.fixed_dictionaries({}, optional=fields)))
        return "PUT", "/api/settings", body, None, {}
    if kind == 9:
        body = draw(st.one_of(json_values, st.fixed_dictionaries({}, optional={
            "wind": st.one_of(json_values, st.lists(st.floats(allow_nan=True), max_size=4)),
            "wind_mode": st.sampled_from(["force", "aero", "x"]), "slope": scalars})))
        return "PUT", "/api/environment", body, None, {}
    if kind == 10:
        return "PUT", "/api/session", draw(st.one_of(json_values, st.fixed_dictionaries({"motion": names}))), None, {}
    if kind in (11, 12):
        body = draw(st.one_of(json_values, st.fixed_dictionaries(
            {"kind": st.sampled_from(["regular", "pipeline", "experiment", "x"])},
            optional={"motion": st.one_of(st.just("short"), names), "preset": scalars,
                      "environment": json_values, "settings": json_values})))
        return "POST", "/api/jobs", body, None, {}
    if kind == 13:
        return "POST", f"/api/jobs/{job}/cancel", None, None, {}
    if kind == 14:
        return "GET", f"/api/jobs/{job}", None, None, {}
    if kind == 15:
        query = draw(st.dictionaries(st.sampled_from(["stride", "columns", "x"]), segments, max_size=2))
        return "GET", f"/api/jobs/{job}/trace?{urllib.parse.urlencode(query)}", None, None, {}
    if kind == 16:
        return "GET", f"/api/jobs/{job}/files/{_q(seg)}", None, None, {}
    return "GET", f"/api/jobs/{_q(draw(st.integers(10**5, 10**6)))}/events", None, None, {}


@settings(max_examples=int(__import__("os").environ.get("FUZZ_N", 60)), deadline=None, derandomize=not __import__("os").environ.get("FUZZ_N"),
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                 HealthCheck.data_too_large])
@given(data=st.data())
def test_no_request_gets_a_server_error(fuzz_client, data):
    for _ in range(data.draw(st.integers(1, 4))):
        method, path, body, raw, headers = data.draw(requests(fuzz_client.motion))
        kwargs = {"headers": dict(headers)}
        if body is not None:
            kwargs["content"] = json.dumps(body)  # NaN and Infinity go out as JSON5-ish tokens
            kwargs["headers"]["Content-Type"] = "application/json"
        elif raw is not None:
            kwargs["content"] = raw
        r = fuzz_client.request(method, path, **kwargs)
        assert r.status_code < 500, (method, path, body, r.status_code, r.text[:300])
        if r.status_code >= 400 and r.headers.get("content-type", "").startswith("application/json"):
            assert isinstance(r.json()["detail"], str)
