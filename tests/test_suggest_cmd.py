"""``counterbalance suggest``: its top suggestion verified by running the counterbalance."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_on_exp3_the_top_suggestion_is_within_the_top_three_measured():
    out = subprocess.run([sys.executable, "-m", "app", "suggest", "motions/walk.xml", "--slope", "0.063",
                          "--verify", "3", "--json"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    top = report["ranking"][0]["joints"]
    verified = {tuple(v["joints"]): v for v in report["verified"]}
    assert len(verified) >= 3 and verified[tuple(top)]["predicted_rank"] == 1
    assert verified[tuple(top)]["measured_rank"] <= 3
    assert report["regular"]["fell"] and verified[tuple(top)]["actual_fell"] is False


def test_bad_input_exits_2_with_one_line(capsys, monkeypatch):
    from app.cli import main

    monkeypatch.chdir(ROOT)  # the relative paths, as from the repository
    # in this process (the same main as `counterbalance suggest`; a process costs ~1.5 s of imports)
    for args, why in ((["nope.xml"], "nope.xml"), (["motions/walk.xml", "--candidates", "tail"], "unknown joint"),
                      (["motions/walk.xml", "--max-joints", "0"], "max_joints")):
        assert main(["suggest", *args]) == 2, args
        err = capsys.readouterr().err
        assert why in err and len(err.strip().splitlines()) == 1, (args, err)
