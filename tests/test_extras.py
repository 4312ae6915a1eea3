"""The app without its extras (``app.extras``): ``pip install -e .`` brings neither matplotlib nor
pyarrow; what needs them is skipped with one line that says how to get it, the rest is written."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from app import extras
from tests.test_api_support import ROOT, hold_motion

# hides packages from the import system (find_spec answers None for a None in sys.modules)
_WITHOUT = ("import sys; sys.modules['matplotlib'] = None; sys.modules['pyarrow'] = None; "
            "from app.cli import main; sys.exit(main({argv!r}))")


def _without_extras(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _WITHOUT.format(argv=list(argv))], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)


def test_has_sees_an_installed_module_and_not_a_hidden_one(monkeypatch):
    assert extras.has(extras.FIGURES) and extras.has(extras.PARQUET)  # the test extra brings both
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    assert not extras.has(extras.FIGURES)
    assert extras.skipped(extras.FIGURES, "map.png") == (
        "counterbalance: map.png skipped: matplotlib is not installed (pip install -e '.[figures]')")


@pytest.mark.slow
def test_an_experiment_and_a_sweep_run_without_matplotlib_and_pyarrow(tmp_path):
    motion = tmp_path / "hold.xml"
    motion.write_text(hold_motion(0.5))
    out = _without_extras("experiment", "--motion", str(motion), "--joints", "back_1", "--iterations", "1",
                          "--out", str(tmp_path / "exp"), "--json")
    assert out.returncode == 0, out.stderr
    assert "the figures (PNG) skipped: matplotlib is not installed (pip install -e '.[figures]')" in out.stderr
    written = {p.name for p in (tmp_path / "exp").iterdir()}
    assert {"result.json", "corrected.xml", "regular.csv"} <= written and not any(n.endswith(".png") for n in written)
    assert json.loads(out.stdout)["regular"]["steps"] > 0
    out = _without_extras("sweep", "--motion", str(motion), "--slope", "0,0.01", "--out", str(tmp_path / "sw"))
    assert out.returncode == 0, out.stderr
    assert "map.png skipped: matplotlib is not installed" in out.stderr
    assert "results.parquet skipped: pyarrow is not installed (pip install -e '.[parquet]')" in out.stderr
    written = {p.name for p in (tmp_path / "sw").iterdir()}
    assert "results.csv" in written and "map.png" not in written and "results.parquet" not in written
