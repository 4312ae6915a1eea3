"""``counterbalance bench``'s figures: assembled from what it timed (``app.cli.bench.figures``).

The timings themselves vary with the machine and are not asserted; ``counterbalance bench`` is
the command that prints them.
"""

import argparse
import json

from app.cli import bench as bench_cmd
from app.cli.bench import Timings, figures

KEYS = ["mj_step_per_s", "mj_step_bare_per_s", "regular_ratio", "regular_ratio_bare", "learning_ratio",
        "batch_speedup", "batch_steps_per_s", "run_memory_mb", "exp1_wall_s", "all_experiments_wall_s",
        "optimize_runs_per_s", "optimize_wall_s", "optimize_population_speedup",
        "optimize_population_speedup_processes", "worker_start_ms", "view_fps", "api_p99_ms",
        "api_load", "api_view_load", "robot"]


def _timings(**changes) -> Timings:
    t = Timings(robot="qrio", steps=15_000, raw_s=1.5, bare_s=1.2, regular_s=2.25,
                learning_s={"analytic": 9.0, "rollout": 30.0}, batch_speedup=1.834, batch_steps_per_s=41234.6,
                memory_mb={"walk": 12.34, "long_60s": 40.06}, exp1_s=20.123, all_experiments_s=61.005,
                optimize={"optimize_runs_per_s": 2.5, "optimize_wall_s": 80.0, "optimize_population_speedup": 1.3,
                          "optimize_population_speedup_processes": 1.7},
                worker_start_ms={"forked": 25.0, "plain": 1400.0}, view_fps=512.34, api_p99_ms=3.456, api_load={"p99_ms": 9.0}, api_view_load={"served_share": 1.0})
    return Timings(**{**t.__dict__, **changes})


def test_every_figure_in_the_docstrings_order_rates_and_ratios_over_the_raw_stepping():
    f = figures(_timings())
    assert list(f) == KEYS
    for key in KEYS:  # each one is documented
        assert f"``{key}``" in bench_cmd.__doc__, key
    assert f["mj_step_per_s"] == 10_000 and f["mj_step_bare_per_s"] == 12_500  # steps / wall
    assert f["regular_ratio"] == 1.5 and f["regular_ratio_bare"] == 1.88  # over raw, over bare
    assert f["learning_ratio"] == {"analytic": 6.0, "rollout": 20.0}
    assert f["batch_speedup"] == 1.83 and f["batch_steps_per_s"] == 41235
    assert f["run_memory_mb"] == {"walk": 12.3, "long_60s": 40.1}
    assert f["exp1_wall_s"] == 20.12 and f["view_fps"] == 512.3 and f["api_p99_ms"] == 3.46
    assert f["robot"] == "qrio" and f["api_view_load"] == {"served_share": 1.0}


def test_a_slower_raw_stepping_lowers_the_step_rate_and_the_ratios():
    fast, slow = figures(_timings()), figures(_timings(raw_s=3.0))
    assert slow["mj_step_per_s"] == fast["mj_step_per_s"] // 2
    assert slow["regular_ratio"] == fast["regular_ratio"] / 2
    assert slow["learning_ratio"]["rollout"] == fast["learning_ratio"]["rollout"] / 2


def test_the_command_prints_the_figures_as_json_or_as_a_table(monkeypatch, capsys):
    monkeypatch.setattr(bench_cmd, "measure", lambda quick, robot_name: _timings(robot=robot_name))
    assert bench_cmd.run(argparse.Namespace(quick=True, robot="hoap2", json=True)) == 0
    printed = json.loads(capsys.readouterr().out)
    assert list(printed) == KEYS and printed["robot"] == "hoap2"
    assert bench_cmd.run(argparse.Namespace(quick=True, robot="qrio", json=False)) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == KEYS
