"""The robustness suite (sim.robustness, sim/suites/robustness.toml, `counterbalance robustness`):
what it holds, how a case's outcome is read, and a fast subset of its cases on the real physics."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sim.checks import SpecError
from sim.robustness import GOOD, load_suite, meets_targets, outcome
from sim.runner import Summary
from sim.sweep import run_cell

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def suite():
    return {c.name: c for c in load_suite()}


def test_the_suite_covers_both_robots_winds_slopes_pushes_and_gaits(suite):
    cases = list(suite.values())
    assert len(cases) >= 40
    for robot in ("qrio", "hoap2"):
        mine = [c for c in cases if c.spec.robot == robot]
        env = [c.spec.environment for c in mine]
        winds = [(e.wind, e.wind_mode) for e in env if any(e.wind)]
        # side, head and tail winds, in both modes, several sizes
        assert any(w[1] < 0 for w, _ in winds) and any(w[1] > 0 for w, _ in winds)
        assert any(w[0] < 0 for w, _ in winds) and any(w[0] > 0 for w, _ in winds)
        assert {m for _, m in winds} == {"force", "aero"}
        assert len({abs(w[0]) + abs(w[1]) for w, _ in winds}) >= 3
        # slopes up and down
        assert any(e.slope > 0 for e in env) and any(e.slope < 0 for e in env)
        # pushes in four directions at three phases of the gait
        pushes = [e.pushes[0] for e in env if e.pushes]
        directions = {(p.force[0] > 0) - (p.force[0] < 0) + 2 * ((p.force[1] > 0) - (p.force[1] < 0)) for p in pushes}
        assert directions == {1, -1, 2, -2}
        for d in directions:
            starts = {p.start_s for p in pushes
                      if (p.force[0] > 0) - (p.force[0] < 0) + 2 * ((p.force[1] > 0) - (p.force[1] < 0)) == d}
            assert len(starts) == 3
        # generated gaits faster and slower than the 1 s step of the shipped walks
        periods = [c.gait["step_period"] for c in mine if c.gait]
        assert min(periods) < 1.0 < max(periods)
    assert len({c.key() for c in cases}) == len(cases)  # no case twice


def test_a_bad_suite_is_refused_with_its_group_and_problem(tmp_path):
    bad = tmp_path / "s.toml"
    bad.write_text('[[group]]\nname = "g"\nrobot = "qrio"\nmotion = "walk.xml"\nwinds = [[0, 1, 0]]\nslopes = [0.1]\n')
    with pytest.raises(SpecError, match="g: a group varies one thing"):
        load_suite(bad)
    bad.write_text('[[group]]\nname = "g"\nmotion = "nope.xml"\nslopes = [0.1]\n')
    with pytest.raises(SpecError, match="g: no motion file motions/nope.xml"):
        load_suite(bad)
    bad.write_text('[[group]]\nname = "g"\nmotion = "walk.xml"\nslopes = [0.1, 0.1]\n')
    with pytest.raises(SpecError, match="two cases are called 'g slope \\+0.1 rad'"):
        load_suite(bad)
    bad.write_text('[[group]]\nname = "g"\nmotion = "walk.xml"\nslope = 0.1\ncolour = 1\n')
    with pytest.raises(SpecError, match="unknown key 'colour'"):
        load_suite(bad)
    bad.write_text('[[group]]\nname = "g"\nmotion = "walk.xml"\nwinds = [[0, 1, 0]]\nwind_mode = "gale"\n')
    with pytest.raises(SpecError, match="wind_mode"):
        load_suite(bad)


def _s(**kw):
    base = dict(fzmp_episodes=20, fzmp_steps=200, fzmp_time_s=0.2, min_margin_m=-0.05, fell=False,
                distance_m=0.5, duration_s=13.5, steps=13500, edge_events=10, edge_time_s=0.5,
                max_sole_tilt_deg=1.4)
    base.update(kw)
    return Summary(**base)


def test_outcomes_read_the_targets_and_the_judge():
    regular = _s()
    assert outcome(regular, _s(fzmp_episodes=2, edge_time_s=0.1, edge_events=1, max_sole_tilt_deg=1.2)) == "met"
    assert not meets_targets(regular, _s(fzmp_episodes=3, edge_time_s=0.1, edge_events=1))  # 85% fewer
    assert not meets_targets(regular, _s(fzmp_episodes=0, edge_time_s=0.0, max_sole_tilt_deg=1.46))  # tilted
    assert outcome(regular, _s(fzmp_episodes=8, edge_events=4, edge_time_s=0.3)) == "improved"
    assert outcome(regular, regular) == "unchanged"
    fell = _s(fell=True, steps=5000, duration_s=5.0, max_sole_tilt_deg=45.0)
    assert outcome(fell, _s(fzmp_episodes=5, max_sole_tilt_deg=3.0)) == "rescued"  # a fall's tilt bounds nothing
    assert outcome(fell, _s(fzmp_episodes=0, edge_time_s=0.0, edge_events=0, max_sole_tilt_deg=3.0)) == "met"
    assert outcome(fell, _s(fell=True, steps=4000, fzmp_episodes=30)) == "fell"
    assert outcome(fell, _s(fell=True, steps=6000, fzmp_episodes=10)) == "fell"  # later, fewer: still a fall
    assert outcome(_s(fzmp_episodes=0, edge_events=0, edge_time_s=0.0), _s(fzmp_episodes=0)) == "clean"


# The fast subset: the two walks issue 25 found the loop no longer rescued, a push and a slope.
SUBSET = ("qrio side -1.2 N", "qrio walk.xml side +0.8 N", "qrio slope -0.05 rad", "hoap2 push backward 14.8 N at 3.2 s")


@pytest.mark.parametrize("name", SUBSET)
def test_the_loop_rescues_the_fast_subset(suite, name):
    case = suite[name]
    result = run_cell(*case.task())
    regular, actual = Summary(**result["regular"]), Summary(**result["actual"])
    assert regular.fell, "a case of the subset is a walk that falls"
    assert not actual.fell
    assert outcome(regular, actual) in GOOD


@pytest.mark.slow
def test_the_command_runs_cases_resumes_and_writes_the_table(tmp_path):
    out, doc = tmp_path / "rob", tmp_path / "robustness.md"
    rec = tmp_path / "now.json"
    cmd = [sys.executable, "-m", "app", "robustness", "--only", "qrio walk.xml side +0.8 N", "--out", str(out),
           "--doc", str(doc), "--record", str(rec), "--json"]
    first = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert first.returncode == 0, first.stderr
    (row,) = json.loads(first.stdout)
    assert row["case"] == "qrio walk.xml side +0.8 N" and row["regular_fell"] and not row["actual_fell"]
    assert row["outcome"] in GOOD
    text = doc.read_text()
    assert "| qrio walk.xml side +0.8 N |" in text and f"**{row['outcome']}**" in text
    assert json.loads(rec.read_text())["cases"]["qrio walk.xml side +0.8 N"]["outcome"] == row["outcome"]
    again = subprocess.run(cmd + ["--against", str(rec)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert again.returncode == 0 and "worse" not in again.stderr
    assert "resuming: 1 of 1 cases already done" in again.stderr
    assert json.loads(again.stdout) == [row]
    bad = subprocess.run([sys.executable, "-m", "app", "robustness", "--only", "no such case", "--out", str(out)],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines()[-1].startswith(
        "counterbalance: error: --only: no case's name contains 'no such case'")


def test_against_names_every_case_whose_outcome_got_worse():
    from app.cli.robustness import regressions

    reg = json.dumps(_s(fell=True, steps=5000).__dict__)
    rows = [{"case": "a", "status": "done", "outcome": "rescued", "regular_summary": reg},
            {"case": "b", "status": "done", "outcome": "fell", "regular_summary": reg},
            {"case": "c", "status": "done", "outcome": "met", "regular_summary": reg}]
    before = {"a": {"outcome": "met"}, "b": {"actual": _s(fzmp_episodes=1).__dict__}, "c": {"outcome": "rescued"}}
    assert regressions(rows, before) == ["a: met -> rescued", "b: rescued -> fell"]
