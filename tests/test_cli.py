"""The command line, as a user runs it: a real process, real files."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
from tests.test_api_support import SUMMARY_KEYS as KEYS  # noqa: E402  (one list of the summary keys)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "app", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)


def test_run_sway_prints_the_summary_as_json(tmp_path):
    trace = tmp_path / "sway.csv"
    out = _cli("run", "motions/sway.xml", "--json", "--trace", str(trace))
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert list(summary) == KEYS
    assert summary["fell"] is False and summary["steps"] == len(trace.read_text().splitlines()) - 1


@pytest.mark.parametrize("args, words", [
    (("run", "motions/nope.xml"), "nope.xml"),
    (("run", "motions/stand.xml", "--wind", "1", "x", "0"), "not a number"),
    (("run", "motions/stand.xml", "--slope", "inf"), "finite"),
    (("run", "motions/stand.xml", "--slope", "0.9"), "slope"),
    (("run", "motions/stand.xml", "--interp", "spline"), "unknown interpolation"),
    (("walk",), "invalid choice"),
])
def test_bad_input_exits_2_with_one_line(args, words):
    out = _cli(*args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], out.stderr
    assert out.stdout == ""


def test_an_invalid_motion_file_is_named_with_its_problem(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text('<GLOBAL_DEF><DEFINE><JOINT_DEF number="0">back_1</JOINT_DEF></DEFINE><MOTION_DEF>'
                   '<SEQ id="S"><JOINT id="back_1"> 2.5 </JOINT><TIME_DEF type="explicit"> 1 </TIME_DEF>'
                   '</SEQ></MOTION_DEF></GLOBAL_DEF>')
    out = _cli("run", str(bad))
    assert out.returncode == 2
    line = out.stderr.strip()
    assert "bad.xml" in line and "SEQ 'S'" in line and "back_1" in line and "limits" in line


def _strict(text: str):
    """``json.loads`` that refuses NaN and Infinity (which Python's reader would accept)."""
    def refuse(name):
        raise AssertionError(f"not strict JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def test_run_takes_a_webots_motion_and_plays_it_as_webots_does(tmp_path):
    motion = tmp_path / "wave.motion"
    motion.write_text("#WEBOTS_MOTION,V1.0,larm_joint_1,larm_joint_4,head_joint_1\n"
                      "00:00:000,Pose1,1.5708,-0.4363,*\n00:00:500,Pose2,0.9,-1.2,0.3\n"
                      "00:01:000,Pose3,1.5708,-0.4363,*\n")
    out = _cli("run", str(motion), "--json")
    assert out.returncode == 0, out.stderr
    summary = _strict(out.stdout)
    assert list(summary) == KEYS and summary["outcome"] == "completed" and summary["fell"] is False
    # linear: 0.67 rad in 0.5 s on the shoulder, 1.53 rad/s (the simple cubic would peak at 2.3)
    assert summary["peak_speed_joint"] == "left_elbow" and abs(summary["peak_speed_rad_s"] - 1.5274) < 1e-3
    assert summary["over_speed_joints"] == 0 and out.stderr == ""


def test_a_fall_during_the_settle_is_its_own_outcome():
    out = _cli("run", "tests/data/motion/hoap2_fall_in_settle.xml", "--json")
    assert out.returncode == 0, out.stderr
    summary = _strict(out.stdout)
    assert summary["outcome"] == "fell_in_settle" and summary["fell"] is True and summary["steps"] == 1
    assert "never started" in summary["notes"]["outcome"]
    assert "never started" in out.stderr


def test_a_motion_faster_than_the_motors_is_reported_by_run(tmp_path):
    fast = tmp_path / "fast.motion"
    fast.write_text("#WEBOTS_MOTION,V1.0,larm_joint_4\n00:00:000,a,-0.4363\n00:00:100,b,-1.4363\n"
                    "00:00:500,c,-0.4363\n")
    out = _cli("run", str(fast))
    assert out.returncode == 0, out.stderr
    assert "over_speed_joints" in out.stdout
    note = out.stderr.strip().splitlines()
    assert len(note) == 1 and "1 joint(s) faster" in note[0], out.stderr
    assert "left_elbow at 0.0" in note[0] and "at 10.00 rad/s" in note[0], out.stderr  # 1 rad in 0.1 s


@pytest.mark.slow
def test_json_outputs_are_strict(tmp_path):
    """Every --json and JSON file: no NaN or Infinity; a value that has none is null."""
    out = _cli("experiment", "--motion", "motions/hoap2/stand.xml", "--joints", "back_1", "--iterations", "1",
               "--json", "--out", str(tmp_path / "exp"))
    assert out.returncode == 0, out.stderr
    result = _strict(out.stdout)
    assert result["regular"]["outcome"] == "completed" and result["regular"]["notes"] == {}
    saved = (tmp_path / "exp" / "result.json").read_text()
    assert _strict(saved)["actual"] == result["actual"]


def test_the_command_line_loads_no_physics_for_its_help():
    """`counterbalance --help` and every `SUB --help` import what the parser needs only: no
    MuJoCo, scipy, numba or the engines (those load when a subcommand runs). The time it takes is
    a benchmark figure (docs/performance.md), not a test."""
    code = ("import sys, app.cli; app.cli.build_parser(); "
            "print(sorted(m for m in ('mujoco', 'scipy', 'numba', 'sim.runner', 'sim.counterbalance.loop', "
            "'fastapi', 'viser', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_experiment_takes_a_webots_motion(tmp_path):
    motion = tmp_path / "hold.motion"
    motion.write_text("#WEBOTS_MOTION,V1.0,body_joint_1\n00:00:000,a,0\n00:01:000,b,0.05\n")
    out = _cli("experiment", "--motion", str(motion), "--joints", "back_1", "--iterations", "1", "--json")
    assert out.returncode == 0, out.stderr
    result = _strict(out.stdout)
    assert result["robot"] == "hoap2" and result["spec"]["settings"]["interp"] == "linear"
    assert result["regular"]["outcome"] == "completed"
