"""``counterbalance bench --quick`` prints every figure (no timing is asserted: figures vary)."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KEYS = ["mj_step_per_s", "mj_step_bare_per_s", "regular_ratio", "regular_ratio_bare", "learning_ratio",
        "batch_speedup", "batch_steps_per_s", "run_memory_mb", "exp1_wall_s", "all_experiments_wall_s",
        "optimize_runs_per_s", "optimize_wall_s", "optimize_population_speedup", "view_fps", "api_p99_ms",
        "api_load", "api_view_load", "robot"]


def test_bench_quick_prints_every_key_as_json():
    out = subprocess.run([sys.executable, "-m", "app", "bench", "--quick", "--json"], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    figures = json.loads(out.stdout)
    assert list(figures) == KEYS
    assert set(figures["learning_ratio"]) == {"analytic", "rollout"}
    assert figures["robot"] == "qrio"
    flat = [v for k, v in figures.items()
            if k not in ("learning_ratio", "api_load", "api_view_load", "run_memory_mb", "robot")]
    flat += list(figures["learning_ratio"].values()) + list(figures["run_memory_mb"].values())
    assert set(figures["run_memory_mb"]) == {"walk", "long_60s"}
    assert all(isinstance(v, (int, float)) and v > 0 for v in flat)
    load = figures["api_load"]
    assert set(load) == {"p50_ms", "p99_ms", "max_ms", "errors", "frames_per_s", "frames_per_s_job", "p99_ms_5"}
    assert load["errors"] == 0 and 0 < load["p50_ms"] <= load["p99_ms"] <= load["max_ms"]
    mix = figures["api_view_load"]
    assert set(mix) == {"p50_ms", "p99_ms", "max_ms", "errors", "served_share", "p99_ms_by_route", "frames_per_s"}
    assert mix["errors"] == 0 and set(mix["p99_ms_by_route"]) == {"session", "jobs"} and 0 < mix["served_share"] <= 1
