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
