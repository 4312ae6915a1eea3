"""The API's bounds, probed against a real ``counterbalance serve --no-view``: each case of the
issue that found them, re-run, with what the server answers and what it costs meanwhile.

    python -m app.bounds [--only NAME,...] [--url URL]

Prints one JSON object, a key per case (``--only`` picks some). Each case's figures: the status
answered and how long it took [ms], and, where the case is about cost, the longest
``GET /api/health`` answer meanwhile (``health_max_ms``, polled every 20 ms from another thread)
and the growth of the server's resident memory (``rss_growth_mb``, its VmHWM: the peak). Without
``--url`` it starts its own server on a free loopback port with a temporary workspace (and can
then also time the server's exit on SIGTERM).

Cases: ``writes`` (a Webots upload, a JSON PUT and an edit whose stored XML is over the limit;
deleting an oversized file), ``sweep_size`` (six axes of ten values), ``sweep_push`` (a 300 N
push: a regular job and each sweep cell), ``sweep_stop`` (a cancel, a killed worker and a SIGTERM
while a sweep's cells run), ``trace`` (the 120 s run's trace, once and twice at once), ``small``
(the smaller items), ``workers`` (how many cells a sweep runs at once for the memory there is).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

from app.latency import _free_port
from app.probe import Health, children, gone, job_end, rss_peak_mb, timed, wait_for

ROOT = Path(__file__).resolve().parents[1]
CASES = ("writes", "sweep_size", "sweep_push", "sweep_stop", "trace", "small", "workers")


# -- the cases' inputs: motions whose stored form is larger than what was sent --------------------

QRIO_JOINTS = ("back_1", "back_2", "left_hip_1", "left_hip_2", "left_hip_3", "left_knee", "left_ankle_1",
               "left_ankle_2", "right_hip_1", "right_hip_2", "right_hip_3", "right_knee", "right_ankle_1",
               "right_ankle_2", "left_shoulder_1", "left_shoulder_2", "left_elbow", "right_shoulder_1",
               "right_shoulder_2", "right_elbow", "neck", "neck_tilt")
"""QRIO's joints, in its table's order (``sim.robots.qrio.table``)."""


def compact_motion_xml(points: int, *, dt: float = 0.0005) -> bytes:
    """Every QRIO joint at 0 at ``points`` via points ``dt`` apart, each value written as "0":
    the reader's own serialization (``repr`` floats, "0.0") is about twice as long. With the
    default sub-millisecond ``dt`` it has no Webots export (times are not whole milliseconds)."""
    zeros = " ".join("0" for _ in range(points))
    joints = "".join(f'<JOINT_DEF number="{k}">{j}</JOINT_DEF>' for k, j in enumerate(QRIO_JOINTS))
    values = "".join(f'<JOINT id="{j}">{zeros}</JOINT>' for j in QRIO_JOINTS)
    times = " ".join(repr(round(dt * (k + 1), 6)) for k in range(points))
    return (f'<GLOBAL_DEF><DEFINE>{joints}</DEFINE><MOTION_DEF><SEQ id="S">{values}'
            f'<TIME_DEF type="explicit">{times}</TIME_DEF></SEQ></MOTION_DEF></GLOBAL_DEF>').encode()


def repeated_motion_xml(points: int = 500, repeat: int = 200) -> bytes:
    """A small file whose Webots export is large: one SEQ of ``points`` via points 1 ms apart on
    back_1, played ``repeat`` times (an export unrolls repeats: one line a via point)."""
    zeros = " ".join("0" for _ in range(points))
    times = " ".join(f"{(k + 1) / 1000:.3f}" for k in range(points))
    return (f'<GLOBAL_DEF><DEFINE><JOINT_DEF number="0">back_1</JOINT_DEF></DEFINE><MOTION_DEF>'
            f'<SEQ id="S"><JOINT id="back_1">{zeros}</JOINT><TIME_DEF type="explicit">{times}</TIME_DEF>'
            f'</SEQ></MOTION_DEF><PLAY><ITEM seq="S" repeat="{repeat}"/></PLAY></GLOBAL_DEF>').encode()


def starred_webots_motion(poses: int = 34_000, value: str = "*") -> bytes:
    """The issue's upload: HOAP-2's Webots header, then ``poses`` poses 3 ms apart that command
    no motor (``*``): 1.97 MB that read as 34,000 via points of 25 joints (11.2 MB of XML while a
    ``*`` was stored as a value; 1.94 MB since it is kept as ``*``, but its export, every pose
    named and timed in full, is 2.37 MB). With ``value`` "0" every motor is commanded: the same
    1.97 MB are 3.6 MB of XML."""
    from sim.motion.webots_format import WEBOTS_HEADER, WEBOTS_VERSION
    from sim.robots import robot_spec

    spec = robot_spec("hoap2")
    motors = [spec.webots_motors.get(j, j) for j in spec.joint_names]
    stars = ",".join(value * len(motors))
    rows = "\n".join(f"{3 * (i + 1)},P,{stars}" for i in range(poses))
    return (",".join([WEBOTS_HEADER, WEBOTS_VERSION, *motors]) + "\n" + rows + "\n").encode()


def hold_motion(seconds: float, seq: str = "HOLD") -> str:
    """A motion that holds the initial pose for ``seconds`` (two via points)."""
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<GLOBAL_DEF><DEFINE>'
            '<JOINT_DEF number="0"> back_1 </JOINT_DEF></DEFINE><MOTION_DEF>'
            f'<SEQ id="{seq}" comment="hold"><JOINT id="back_1"> 0 0 </JOINT>'
            f'<TIME_DEF type="explicit"> {seconds / 2!r} {seconds!r} </TIME_DEF></SEQ>'
            '</MOTION_DEF></GLOBAL_DEF>\n')


def case_writes(http: httpx.Client, ctx: dict) -> dict:
    out = {}
    webots = starred_webots_motion(value="0")
    r, ms = timed(lambda: http.put("/api/motions/p/webots", content=webots))
    out["webots_put"] = {"sent_bytes": len(webots), "status": r.status_code, "ms": ms, "detail": r.json().get("detail")}
    out["webots_put"]["delete_after"] = http.delete("/api/motions/p").status_code
    starred = starred_webots_motion()  # the issue's own file: 1.94 MB of XML, its export 2.37 MB
    r, ms = timed(lambda: http.put("/api/motions/p/webots", content=starred))
    out["webots_put_starred"] = {"sent_bytes": len(starred), "status": r.status_code, "ms": ms,
                                 "read_back": http.get("/api/motions/p").status_code,
                                 "delete_after": http.delete("/api/motions/p").status_code}
    n = 25_000
    body = {"joints": list(QRIO_JOINTS), "sequences": [{"id": "S", "times": [round(0.0005 * (k + 1), 6) for k in range(n)],
                                                        "values": {j: [0] * n for j in QRIO_JOINTS}}]}
    sent = json.dumps(body).encode()
    r, ms = timed(lambda: http.put("/api/motions/stand", content=sent, headers={"Content-Type": "application/json"}))
    out["json_put_stand"] = {"sent_bytes": len(sent), "status": r.status_code, "ms": ms, "detail": r.json().get("detail"),
                             "job_without_motion_after": http.post("/api/jobs", json={"kind": "regular"}).status_code,
                             "robot_back_to_qrio": http.put("/api/session", json={"robot": "qrio"}).status_code}
    up = http.put("/api/motions/compact/xml", content=compact_motion_xml(n))
    r, ms = timed(lambda: http.patch("/api/motions/compact/sequences/S/joints/back_1/points/0", json={"value": 0.1}))
    out["patch_grows"] = {"upload_bytes": len(compact_motion_xml(n)), "upload_status": up.status_code,
                          "status": r.status_code, "ms": ms, "detail": r.json().get("detail"),
                          "etag_unchanged": http.get("/api/motions/compact").headers.get("etag") == up.headers.get("etag")}
    http.delete("/api/motions/compact")
    if ctx.get("workspace"):
        path = Path(ctx["workspace"]) / "motions" / "big.xml"
        path.write_bytes(b"x" * 11_200_000)
        etag = http.get("/api/motions/big").headers.get("etag")
        r, ms = timed(lambda: http.delete("/api/motions/big", headers={"If-Match": etag or "*"}))
        out["delete_oversized"] = {"file_bytes": 11_200_000, "get_status": 422, "etag_given": etag is not None,
                                   "status": r.status_code, "ms": ms, "gone": not path.exists()}
    return out


def case_sweep_size(http: httpx.Client, ctx: dict) -> dict:
    ten = [round(k / 1000, 3) for k in range(10)]
    body = {"kind": "sweep", "sweep": {"slope": ten, "wind_x": ten, "wind_y": ten,
                                       "alpha": [round(0.1 + k / 20, 2) for k in range(10)],
                                       "iterations": list(range(1, 11)), "joints": [["back_1"], ["back_2"]] * 5}}
    raw = json.dumps(body, separators=(",", ":")).encode()
    ctx["health"].reset()
    rss = rss_peak_mb(ctx.get("pid"))
    r, ms = timed(lambda: http.post("/api/jobs", content=raw, headers={"Content-Type": "application/json"}))
    time.sleep(0.1)
    after = rss_peak_mb(ctx.get("pid"))
    return {"body_bytes": len(raw), "cells": 10 ** 6, "status": r.status_code, "ms": ms, "detail": r.json()["detail"],
            "health_max_ms": ctx["health"].worst(),
            "rss_growth_mb": round(after - rss, 1) if rss is not None and after is not None else None}


def _store_hold(http: httpx.Client, name: str, seconds: float) -> None:
    r = http.put(f"/api/motions/{name}/xml", content=hold_motion(seconds))
    if r.status_code not in (200, 201):
        raise SystemExit(f"cannot store {name}: {r.status_code} {r.text[:200]}")


def case_sweep_push(http: httpx.Client, ctx: dict) -> dict:
    _store_hold(http, "hold2", 2.0)
    push = {"start_s": 0.3, "body": "body", "force": [300.0, 0.0, 0.0], "duration_s": 0.2}
    calm = job_end(http, http.post("/api/jobs", json={"kind": "regular", "motion": "hold2"}).json()["id"])
    pushed = job_end(http, http.post("/api/jobs", json={"kind": "regular", "motion": "hold2",
                                                       "environment": {"pushes": [push]}}).json()["id"])
    sweep = job_end(http, http.post("/api/jobs", json={"kind": "sweep", "motion": "hold2", "environment": {"pushes": [push]},
                                                     "sweep": {"slope": [0.0, 0.01]}}).json()["id"])
    rows = http.get(f"/api/jobs/{sweep['id']}/files/result.json").json()["rows"]
    return {"regular_without_push_fell": calm["summary"]["fell"], "regular_with_push_fell": pushed["summary"]["fell"],
            "sweep_record_pushes": sweep["environment"]["pushes"] == [push],
            "cells_spec_pushes": [json.loads(r["spec"])["environment"]["pushes"] == [push] for r in rows],
            "cells_fell": [r["regular_fell"] for r in rows]}


def _sweep_running(http: httpx.Client) -> tuple[int, int, list[int]]:
    job = http.post("/api/jobs", json={"kind": "sweep", "motion": "hold60", "sweep": {"slope": [0.0, 0.01]}}).json()["id"]
    wait_for(lambda: http.get(f"/api/jobs/{job}").json()["state"] == "running", 120)
    worker = http.get("/api/health").json()["worker"]["pid"]
    cells = wait_for(lambda: children(worker), 120)
    time.sleep(1.0)  # the cells are well into their runs
    return job, worker, cells


def case_sweep_stop(http: httpx.Client, ctx: dict) -> dict:
    _store_hold(http, "hold60", 60.0)
    out = {}
    job, worker, cells = _sweep_running(http)
    t0 = time.monotonic()
    http.post(f"/api/jobs/{job}/cancel")
    wait_for(lambda: http.get(f"/api/jobs/{job}").json()["state"] == "cancelled", 60, 0.01)
    cancelled = time.monotonic() - t0
    wait_for(lambda: all(gone(p) for p in cells), 60, 0.01)
    out["cancel"] = {"cancelled_s": round(cancelled, 2), "cells_gone_s": round(time.monotonic() - t0, 2),
                     "worker_kept": http.get("/api/health").json()["worker"]["pid"] == worker}
    job, worker, cells = _sweep_running(http)
    t0 = time.monotonic()
    os.kill(worker, signal.SIGKILL)
    wait_for(lambda: all(gone(p) for p in cells), 60, 0.01)
    out["worker_killed"] = {"cells_gone_s": round(time.monotonic() - t0, 2),
                            "job": job_end(http, job)["state"]}
    proc = ctx.get("proc")
    if proc is not None:
        job, worker, cells = _sweep_running(http)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(60)
        out["server_sigterm"] = {"exit_s": round(time.monotonic() - t0, 2), "exit_code": code,
                                 "cells_gone": all(gone(p) for p in cells) or bool(wait_for(lambda: all(gone(p) for p in cells), 10)),
                                 "worker_gone": gone(worker) or bool(wait_for(lambda: gone(worker), 10))}
        ctx["stopped"] = True
    return out


def case_trace(http: httpx.Client, ctx: dict) -> dict:
    _store_hold(http, "hold119", 119.0)
    job = job_end(http, http.post("/api/jobs", json={"kind": "regular", "motion": "hold119"}).json()["id"])
    out = {"steps": job["summary"]["steps"]}
    for n in (1, 2):
        ctx["health"].reset()
        rss = rss_peak_mb(ctx.get("pid"))
        answers: list = []

        def one(answers: list = answers) -> None:
            with httpx.Client(base_url=ctx["url"], timeout=600) as c:
                answers.append(timed(lambda: c.get(f"/api/jobs/{job['id']}/trace")))

        threads = [threading.Thread(target=one) for _ in range(n)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        after = rss_peak_mb(ctx.get("pid"))
        r, ms = answers[0]
        # only the answer's head is decoded: 18 MB of JSON decoded here would hold this process's
        # interpreter, and with it the health poller's timing, for a fifth of a second
        head = (json.loads(r.content[:r.content.index(b'"columns"')].rstrip(b", ") + b"}")
                if r.status_code == 200 else {})
        out[f"{n}_at_once"] = {"status": r.status_code, "mb": round(len(r.content) / 1e6, 1), "stride": head.get("stride"),
                               "ms": max(a[1] for a in answers), "health_max_ms": ctx["health"].worst(),
                               "rss_growth_mb": round(after - rss, 1) if rss is not None and after is not None else None}
    r, ms = timed(lambda: http.get(f"/api/jobs/{job['id']}/files/trace.csv"))
    out["file"] = {"status": r.status_code, "mb": round(len(r.content) / 1e6, 1), "ms": ms}
    r = http.get(f"/api/jobs/{job['id']}/trace", params={"stride": 1})
    out["stride_1"] = {"status": r.status_code, "detail": r.json().get("detail")}
    return out


def case_small(http: httpx.Client, ctx: dict) -> dict:
    out: dict = {}
    xml = repeated_motion_xml(500, 20)  # 1.1 MB as a .motion (every motor): under the limit
    big = repeated_motion_xml(500, 200)
    r = http.put("/api/motions/exported/xml", content=big)
    out["export_over_limit"] = {"status": r.status_code, "detail": r.json().get("detail")}
    ok = http.put("/api/motions/exported/xml", content=xml)
    down = http.get("/api/motions/exported/webots")
    again = http.put("/api/motions/exported_again/webots", content=down.content)
    out["export_within"] = {"upload": ok.status_code, "export_mb": round(len(down.content) / 1e6, 2),
                            "reupload": again.status_code}
    r = http.put("/api/settings", content=b'{"alpha": "\xff"}', headers={"Content-Type": "application/json"})
    out["non_utf8"] = {"status": r.status_code, "detail": r.json()["detail"]}
    schemas = http.get("/openapi.json").json()["components"]["schemas"]
    out["force_items_type"] = schemas["PushBody"]["properties"]["force"]["items"].get("type")
    r = http.put("/api/settings", json={"lean": None})
    out["lean_null"] = {"status": r.status_code, "detail": r.json().get("detail")}
    _store_hold(http, "short", 0.5)
    r = http.patch("/api/motions/short/sequences/HOLD/joints/back_1/points/9", json={"value": 0.0},
                   headers={"If-Match": '"stale"'})
    out["bad_index_stale_etag"] = r.status_code
    push = {"start_s": 0.2, "body": "body", "force": [1.0, 0.0, 0.0], "duration_s": 0.1}
    raw = json.dumps({"pushes": [push] * 5000}).encode()
    r, ms = timed(lambda: http.put("/api/environment", content=raw, headers={"Content-Type": "application/json"}))
    out["5000_pushes"] = {"status": r.status_code, "ms": ms, "detail": r.json()["detail"]}
    slope = http.put("/api/environment", json={"slope": -0.0}).json()["slope"]
    out["minus_zero_slope"] = repr(slope)
    return out


def case_workers(http: httpx.Client, ctx: dict) -> dict:
    from app.jobs.backends import available_bytes, cell_bytes, memory_workers

    free = available_bytes()
    return {"available_mb": round(free / 1e6) if free else None,
            "walk_experiment_cell_mb": round(cell_bytes("experiment", 13.5) / 1e6),
            "workers_walk_experiment": memory_workers(cell_bytes("experiment", 13.5)),
            "workers_120s_experiment": memory_workers(cell_bytes("experiment", 120.0)),
            "workers_120s_experiment_with_2gb": memory_workers(cell_bytes("experiment", 120.0), available=2_000_000_000)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m app.bounds", description=__doc__.splitlines()[0])
    parser.add_argument("--only", help=f"comma list of {', '.join(CASES)}")
    parser.add_argument("--url", help="an already running server (loopback only; no SIGTERM case then)")
    args = parser.parse_args(argv)
    wanted = [c.strip() for c in (args.only or ",".join(CASES)).split(",") if c.strip()]
    if any(c not in CASES for c in wanted):
        parser.error(f"--only: a comma list of {', '.join(CASES)}")
    ctx: dict = {}
    workspace = None
    if args.url:
        url = args.url
    else:
        workspace = tempfile.TemporaryDirectory()
        port = _free_port()
        proc = subprocess.Popen([sys.executable, "-m", "app", "serve", "--no-view", "--api-port", str(port),
                                 "--workspace", workspace.name], cwd=ROOT, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True)
        url = f"http://127.0.0.1:{port}"
        ctx.update(proc=proc, pid=proc.pid, workspace=workspace.name, case="start", log=[])

        def read_log() -> None:  # each line of the server's log, with the case it came during
            assert proc.stderr is not None  # a pipe (Popen above)
            for line in proc.stderr:
                if line.strip():
                    ctx["log"].append(f"[{ctx['case']}] {line.rstrip()}")

        reader = threading.Thread(target=read_log, daemon=True)
        reader.start()
        wait_for(lambda: _alive(url), 120, 0.2)
    ctx["url"] = url
    ctx["health"] = Health(url)
    results: dict = {}
    try:
        with httpx.Client(base_url=url, timeout=600) as http:
            for name in [c for c in CASES if c in wanted and c != "sweep_stop"] + (
                    ["sweep_stop"] if "sweep_stop" in wanted else []):  # the one that may stop the server last
                ctx["case"] = name
                results[name] = globals()[f"case_{name}"](http, ctx)
    finally:
        ctx["health"].close()
        server = ctx.get("proc")  # the Popen above, if it started one
        if server is not None:
            if server.poll() is None:
                server.send_signal(signal.SIGTERM)
                server.wait(60)
            reader.join(10)
            lines = ctx["log"]
            results["server_log"] = {"lines": len(lines), "tracebacks": sum("Traceback" in x for x in lines),
                                     "first_lines": lines[:8]}
            server.stderr.close()
        if workspace is not None:
            workspace.cleanup()
    print(json.dumps(results, indent=1))
    return 0


def _alive(url: str) -> bool:
    try:
        return httpx.get(url + "/api/health", timeout=1).json()["worker"]["alive"]
    except (httpx.HTTPError, KeyError, ValueError):
        return False


if __name__ == "__main__":
    sys.exit(main())
