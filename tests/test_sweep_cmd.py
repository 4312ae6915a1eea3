"""``counterbalance sweep`` end to end: real runs in real worker processes, stopped and resumed,
a failing cell, the Ray backend's rows equal to the local ones."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.conftest import one_ray
from tests.test_api_support import hold_motion

ROOT = Path(__file__).resolve().parents[1]


def _sweep(*args, **kw):
    return subprocess.run([sys.executable, "-m", "app", "sweep", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=600, **kw)


def _journal(folder: Path) -> list[dict]:
    path = folder / "journal.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


@pytest.mark.slow
def test_a_sweep_stopped_halfway_resumes_without_running_its_done_cells_again(tmp_path):
    motion = tmp_path / "hold.xml"
    motion.write_text(hold_motion(6.0))
    out = tmp_path / "sweep"
    args = ["--motion", str(motion), "--kind", "regular", "--wind=-3:0:6", "--workers", "1", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "app", "sweep", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while len(_journal(out)) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    # SIGTERM, handled as Ctrl-C is (a shell that runs a job in the background ignores SIGINT
    # for it, and so does the Python it starts)
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "the same command goes on where it stopped" in err
    assert "Traceback" not in err  # an orderly stop: the running cell is ended, not left to crash
    first = _journal(out)
    assert 2 <= len(first) < 6 and all(e["row"]["status"] == "done" for e in first)
    with open(out / "results.csv") as fh:
        assert len(list(csv.DictReader(fh))) == len(first)
    again = _sweep(*args)
    assert again.returncode == 0, again.stderr
    assert f"resuming: {len(first)} of 6 cells already done" in again.stderr
    journal = _journal(out)
    assert journal[:len(first)] == first and len(journal) == 6  # each cell ran once
    assert len({e["key"] for e in journal}) == 6
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["wind_x"]) for r in rows] == [-3.0, -2.4, -1.8, -1.2, -0.6, 0.0]
    table = pq.read_table(out / "results.parquet")
    assert table.num_rows == 6 and table.column("regular_steps").to_pylist() == [int(r["regular_steps"]) for r in rows]
    assert (out / "map.png").stat().st_size > 10_000
    # another sweep in the same folder is refused, naming it
    other = _sweep("--motion", str(motion), "--kind", "regular", "--slope", "0,0.01", "--out", str(out))
    assert other.returncode == 2 and "holds another sweep" in other.stderr


@pytest.mark.slow
def test_a_failing_cell_is_reported_and_the_sweep_finishes(tmp_path):
    out = tmp_path / "sweep"
    res = _sweep("--gait", "steps=4", "--step-length", "0.04,0.5", "--kind", "regular", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "cell 1 {'step_length': 0.5} failed: ValueError: gait parameter step_length = 0.5 is out of range" in res.stderr
    rows = [e["row"] for e in _journal(out)]
    by_cell = {r["cell"]: r for r in rows}
    assert by_cell[0]["status"] == "done" and by_cell[0]["regular_steps"] > 1000 and not by_cell[0]["regular_fell"]
    assert by_cell[1]["status"] == "failed" and "out of range" in by_cell[1]["error"]
    assert "2 of 2 cells" in res.stdout and "(1 failed)" in res.stdout


def test_bad_flags_exit_2_with_one_line():
    for args, why in ((["--slope", "0:1"], "slope: '0:1': a range is start:stop:count"),
                      (["--joints", "back_1;nose"], "nose"),
                      (["--motion", "nope.xml"], "nope.xml"),
                      (["--gait", "legs=3"], "gait: unknown parameter 'legs'"),
                      (["--method", "thesis,guess"], "method: unknown value 'guess'")):
        res = _sweep(*args)
        assert res.returncode == 2 and why in res.stderr and len(res.stderr.strip().splitlines()) == 1, (args, res.stderr)


@pytest.mark.slow
def test_the_ray_backend_gives_the_local_rows(tmp_path, tmp_path_factory):
    motion = tmp_path / "hold.xml"
    motion.write_text(hold_motion(1.0))
    rows = {}
    for name in ("local", "ray"):
        with one_ray(tmp_path_factory):
            res = _sweep("--motion", str(motion), "--kind", "regular", "--wind=-2,0", "--slope", "0,0.02",
                         "--backend", name, "--out", str(tmp_path / name), "--json")
        assert res.returncode == 0, res.stderr
        rows[name] = [{k: v for k, v in r.items() if k != "wall_s"} for r in json.loads(res.stdout)]
    assert len(rows["local"]) == 4 and rows["local"] == rows["ray"]


def test_a_toml_file_gives_the_sweep_and_flags_override_it(tmp_path):
    motion = tmp_path / "hold.xml"
    motion.write_text(hold_motion(0.5))
    conf = tmp_path / "sweep.toml"
    conf.write_text(f'kind = "regular"\nmotion = "{motion}"\n[axes]\nslope = "0:0.02:3"\nwind_x = [-1.0, 0.0]\n')
    res = _sweep("--config", str(conf), "--wind=-2", "--out", str(tmp_path / "out"), "--json")
    assert res.returncode == 0, res.stderr
    rows = json.loads(res.stdout)
    assert [(r["slope"], r["wind_x"]) for r in rows] == [(0.0, -2.0), (0.01, -2.0), (0.02, -2.0)]
    assert all(r["kind"] == "regular" and r["status"] == "done" for r in rows)
    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "regular"\nspeed = 3\n')
    res = _sweep("--config", str(bad))
    assert res.returncode == 2 and "unknown key 'speed'" in res.stderr
