"""The second corrector (sim.correct, method "optimize") on a short real walk: it beats its
regular run as the judge counts, its saved file replays its actual run exactly, and it runs
wherever the thesis loop does (experiments, files, sweep cells)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from sim.correct import LocalRunner, correct, method_of
from sim.correct.probe import VIA_LEANS, candidate_groups, probe_groups, twin
from sim.counterbalance import CorrectionConfig, better
from sim.motion import PlayItem, motion_to_bytes, read_motion
from sim.runner import run
from sim.spec import RunSpec

SETTINGS = CorrectionConfig(joints=("back_1", "back_2"), method="optimize", budget=45, knots=3, iterations=1,
                            patience=2, add_joints=0)


@pytest.fixture(scope="module")
def short_walk(motions_dir):
    """walk.xml's first step, one left step and its last step: 5.5 s, 8 FZMP episodes."""
    walk = read_motion(motions_dir / "walk.xml")
    return replace(walk, play=(PlayItem("FIRST_STEP"), PlayItem("WALK_LEFT"), PlayItem("LAST_STEP")))


@pytest.fixture(scope="module")
def optimized(short_walk):
    spec = RunSpec(motion="short", settings=SETTINGS)
    journal = []
    progress = []
    res = correct(spec, short_walk, journal=journal.append, progress=lambda f, **k: progress.append((f, k)))
    return spec, res, journal, progress


@pytest.mark.slow
def test_the_search_beats_the_regular_run_as_the_judge_counts(optimized):
    spec, res, journal, progress = optimized
    assert method_of(res) == "optimize" and res.regular.summary.fzmp_episodes >= 5
    limit = res.regular.summary.max_sole_tilt_deg + 0.05
    assert better(res.actual.summary, res.regular.summary, tilt_limit=limit)
    assert res.cost < res.regular_cost
    assert res.runs <= SETTINGS.budget + 1  # the budget, and the actual run
    assert res.generations and [g["generation"] for g in journal] == [g.index for g in res.generations]
    best = [g.best_cost for g in res.generations]
    assert all(g.best_cost <= g.median_cost for g in res.generations)
    assert res.cost <= min(best) and res.generations[-1].best_so_far == pytest.approx(res.cost)
    assert progress[0][0] == 0.0 and progress[-1][0] == 1.0
    assert all(a[0] <= b[0] for a, b in zip(progress, progress[1:]))


def test_the_saved_corrected_motion_replays_the_actual_run_exactly(optimized, short_walk, tmp_path):
    from app.store.result_files import write_result_files
    from sim.counterbalance.shaping import motion_trajectory
    from sim.robots import robot_spec

    spec, res, _, _ = optimized
    files = write_result_files(res, tmp_path)
    assert "generations.csv" in files and (tmp_path / "generations.csv").read_text().count("\n") == len(res.generations) + 1
    again = run(read_motion(tmp_path / "corrected.xml"), spec.run_config())
    assert again.summary == res.actual.summary
    assert np.array_equal(again.trace.q_target, res.actual.trace.q_target)
    assert np.array_equal(again.trace.q_actual, res.actual.trace.q_actual)
    # the corrections are what corrected.xml adds to the motion at its via points
    original, _ = motion_trajectory(short_walk)
    index = robot_spec().index
    cols = [index["back_1"], index["back_2"]]
    assert np.array_equal(res.corrections.times, original.times)
    assert np.allclose(res.corrections.offsets, res.trajectory.sample(original.times)[:, cols] - original.values[:, cols])


def test_the_result_document_has_the_loops_keys_and_the_searchs(optimized):
    _, res, _, _ = optimized
    d = res.to_dict()
    for key in ("joints", "regular", "iterations", "actual", "held_offset_rad"):
        assert key in d
    assert d["method"] == "optimize" and d["iterations"] == [] and d["added_joints"] == []
    g = d["generations"][0]
    for key in ("generation", "runs", "best_cost", "median_cost", "fzmp_episodes", "edge_time_s", "fell"):
        assert key in g
    assert d["curve"].startswith("time")  # FIRST_STEP, WALK_LEFT, LAST_STEP: no cycle repeats
    assert set(d["initial_steps_rad"]) == {"back_1", "back_2"} and d["initial_via_steps_rad"] == {}
    json.dumps(d, allow_nan=False)  # strict JSON: every number finite


@pytest.mark.slow
def test_an_experiment_job_and_a_sweep_cell_run_the_optimiser(short_walk, tmp_path):
    from app.experiment_files import run_and_save
    from sim.sweep import run_cell

    spec = RunSpec(motion="short", settings=SETTINGS.with_changes({"budget": 20, "warm_start": False, "step": 0.01}))
    exp = run_and_save(spec, short_walk, out_dir=tmp_path)
    d = json.loads((tmp_path / "result.json").read_text())
    assert d["method"] == "optimize" and d["runs"] == exp.result.runs and "generations" in d
    for name in ("corrected.xml", "generations.csv", "cost.png", "offsets.png", "joints.png", "zmp.png"):
        assert (tmp_path / name).stat().st_size > 0
    row = run_cell("experiment", spec.to_dict(), None, motion_to_bytes(short_walk).decode())
    assert row["actual"] == exp.summary.to_dict() and row["iterations"] == len(d["generations"])
    # without the warm start only the corrected joints' targets move
    from sim.robots import robot_spec

    index = robot_spec().index
    moved = np.abs(exp.result.actual.trace.q_target - exp.result.regular.trace.q_target).max(axis=0)
    assert set(np.flatnonzero(moved > 0)) == {index["back_1"], index["back_2"]}


def test_a_clean_regular_run_needs_no_search(motions_dir):
    stand = read_motion(motions_dir / "stand.xml")
    res = correct(RunSpec(motion="stand", settings=SETTINGS), stand)
    assert res.runs == 2 and not res.generations and res.actual.summary == res.regular.summary
    assert res.stop.startswith("the regular run is clean")


def test_the_local_runner_and_the_plain_task_give_the_same_scores(short_walk):
    from app.jobs.backends import LocalBackend
    from app.jobs.batch_runners import BackendRunner
    from sim.runner import RunConfig

    items = [(short_walk, RunConfig()), (short_walk, RunConfig(environment=RunSpec("w").environment.with_changes(
        {"wind": (-0.5, 0.0, 0.0)})))]
    local = LocalRunner(threads=2).scores(items)
    remote = BackendRunner(LocalBackend(workers=2, target="sim.correct.runners:score_item")).scores(items)
    assert local == remote and local[0].summary != local[1].summary


def test_kept_worker_processes_give_the_local_scores(short_walk):
    from app.jobs.batch_runners import ProcessRunner
    from sim.runner import RunConfig

    items = [(short_walk, RunConfig()), (short_walk, RunConfig(environment=RunSpec("w").environment.with_changes(
        {"wind": (-0.5, 0.0, 0.0)})))]
    local = LocalRunner(threads=1).scores(items)
    with ProcessRunner(2) as runner:
        assert runner.scores(items) == local and runner.scores(items[::-1]) == local[::-1]
        procs = [w.proc for w in runner.backend._pool]
        assert len(procs) == 2
    assert all(p.poll() is not None for p in procs)  # ended with the block
    assert local[0].summary != local[1].summary


@pytest.mark.slow
def test_the_command_line_searches_the_same_on_worker_processes(optimized, short_walk, tmp_path):
    """`experiment --method optimize --backend processes`: the populations on kept worker
    processes; the search, its runs and its result are the threads' (the fixture's) exactly."""
    import subprocess
    import sys
    from pathlib import Path

    spec, res, _, _ = optimized
    path = tmp_path / "short.xml"
    path.write_bytes(motion_to_bytes(short_walk))
    sets = [x for f in ("budget", "knots", "iterations", "patience", "add_joints")
            for x in ("--set", f"{f}={getattr(SETTINGS, f)}")]
    out = subprocess.run([sys.executable, "-m", "app", "experiment", "--motion", str(path), "--joints", "back_1,back_2",
                          "--method", "optimize", "--backend", "processes", *sets, "--json"],
                         cwd=Path(__file__).resolve().parents[1], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["runs"] == res.runs and d["actual"] == res.actual.summary.to_dict()


def test_joints_to_add_come_in_left_right_pairs():
    assert twin("left_hip_3", "hoap2") == "right_hip_3" and twin("back_1", "hoap2") is None
    ranked = ("right_ankle_1", "right_knee", "left_ankle_1", "back_1", "right_hip_3")
    assert candidate_groups(ranked, "hoap2", ("back_1",), 3) == [
        ("right_ankle_1", "left_ankle_1"), ("right_knee", "left_knee"), ("right_hip_3", "left_hip_3")]
    groups = probe_groups(("back_1", "left_hip_3", "right_hip_3"), "qrio")
    assert groups == [(("back_1",), ((1.0,),)), (("left_hip_3", "right_hip_3"), ((1.0, 1.0), (1.0, -1.0)))]


def test_the_perturbed_environments_add_to_the_runs_own():
    from sim.correct.search import perturbed
    from sim.environment import Environment
    from sim.runner import RunConfig

    base = RunConfig(environment=Environment(wind=(-1.0, 0.0, 0.0), slope=0.01), interp="akima")
    configs = perturbed(base, 3)
    assert configs[0] is base and len(configs) == 4
    assert [c.environment.wind for c in configs[1:]] == [(-1.3, 0.0, 0.0), (-1.0, 0.3, 0.0), (-1.0, 0.0, 0.0)]
    assert [c.environment.slope for c in configs[1:]] == [0.01, 0.01, 0.015]
    assert all(c.interp == "akima" for c in configs)


@pytest.mark.slow
def test_the_via_form_searches_single_via_points_before_the_regular_runs_events(short_walk, motions_dir):
    settings = replace(SETTINGS, curve="via", knots=2, budget=30, warm_start=False)
    stand = correct(RunSpec(motion="stand", settings=settings), read_motion(motions_dir / "stand.xml"))
    assert "nothing to correct" in stand.stop  # no event to place a via point by, and no error
    with pytest.raises(ValueError, match="no repeating pattern"):  # one left step: no gait cycle
        correct(RunSpec(motion="short", settings=settings), short_walk)
    walk = replace(short_walk, play=(PlayItem("FIRST_STEP"),) + (PlayItem("WALK_LEFT"), PlayItem("WALK_RIGHT")) * 2
                   + (PlayItem("LAST_STEP"),))
    res = correct(RunSpec(motion="two-cycles", settings=settings), walk)
    assert res.form.startswith("via: 2 via points of the 2 s cycle WALK_LEFT+WALK_RIGHT"), res.form
    assert res.cost < res.regular_cost and res.runs <= settings.budget + 1
    # the probe moved single via points: each joint's step is half the largest offset that kept
    # the regular run's tier, or an eighth of the smallest
    possible = {v / 2 for v in VIA_LEANS} | {VIA_LEANS[0] / 8}
    assert set(res.steps.values()) <= possible, res.steps
    # ... and each via point its own: none larger than what all of them together allow
    assert set(res.point_steps) == set(res.joints) and all(len(v) == 2 for v in res.point_steps.values())
    assert all(set(v) <= possible and min(v) >= 0 and res.steps[n] <= max(v) for n, v in res.point_steps.items())
    # the corrected motion differs from the walk only at via points of those two phases
    from sim.counterbalance.shaping import motion_trajectory

    before, _ = motion_trajectory(walk, settings.interp)
    after, _ = motion_trajectory(res.corrected, settings.interp)
    changed = np.flatnonzero(np.any(np.abs(after.values - before.values) > 1e-9, axis=1))
    phases = {round(float(p), 6) for p in res.form.split("phases ")[1].rstrip(" s)").split(", ")}
    assert changed.size >= 4  # both via points, in both cycles at least
    assert {round(float((t - 2.0) % 2.0), 6) for t in before.times[changed]} <= phases


@pytest.mark.slow
def test_the_pattern_search_moves_one_via_point_at_a_time_and_halves_its_steps(short_walk):
    walk = replace(short_walk, play=(PlayItem("FIRST_STEP"),) + (PlayItem("WALK_LEFT"), PlayItem("WALK_RIGHT")) * 2
                   + (PlayItem("LAST_STEP"),))
    settings = replace(SETTINGS, curve="via", knots=2, budget=40, warm_start=False, search="pattern",
                       rank="targets", step=0.2, patience=4)
    journal: list = []
    res = correct(RunSpec(motion="two-cycles", settings=settings), walk, journal=journal.append)
    assert res.form.startswith("via: 2 via points") and res.runs <= settings.budget + 1
    assert res.cost <= res.regular_cost and res.generations and len(journal) == len(res.generations)
    # every generation: each of the 2 joints' 2 via points moved alone, up and down (no lean)
    assert all(g.population == 2 * 2 * 2 for g in res.generations)
    scales = [g.sigma for g in res.generations]  # 0.2 rad moves make things worse at first: halved
    assert scales[0] == 1.0 and min(scales) < 1.0 and all(b in (a, a / 2) for a, b in zip(scales, scales[1:]))
    # the parameters found are sums of single moves: multiples of the smallest step taken
    blocks = np.asarray(res.params).reshape(2, 3)
    assert np.all(blocks[:, 2] == 0.0)  # the leans never moved
    unit = 0.2 * min(scales)
    assert np.allclose(blocks[:, :2] / unit, np.round(blocks[:, :2] / unit), atol=1e-9)
    assert res.cost == pytest.approx(min(g.best_so_far for g in res.generations)) and res.cost < res.regular_cost


def test_the_via_forms_probe_moves_one_via_point_of_one_joint_at_a_time(motions_dir):
    from sim.correct.curves import CurveForm, OffsetCurves, gait_cycle
    from sim.correct.probe import _via_points, probe_leans, probe_runs
    from sim.counterbalance.shaping import motion_trajectory

    walk = read_motion(motions_dir / "walk.xml")
    traj, spans = motion_trajectory(walk)
    form = CurveForm("via", cycle=gait_cycle(spans), points=(0.1, 0.5, 1.2))
    cv = OffsetCurves(traj, ("back_1", "left_hip_1", "right_hip_1"), form, 3, walk.robot)
    groups = probe_groups(cv.joints, walk.robot)  # back_1 alone, the hip yaws a pair
    leans = probe_leans("via")
    xs, index = _via_points(cv, groups, leans)
    assert len(xs) == probe_runs(cv, groups, leans) == 3 * 3 * len(leans) * 2
    moved = {(int(np.flatnonzero(x)[0]), float(x[np.flatnonzero(x)[0]])) for x in xs}
    assert all(np.count_nonzero(x) == 1 for x in xs) and len(moved) == len(xs)  # each a different one
    leans_col = {j * (cv.knots + 1) + cv.knots for j in range(3)}
    assert not {i for i, _ in moved} & leans_col  # the via form has no lean to move
    assert {abs(v) for _, v in moved} == set(leans) and [g for g, _, _ in index].count(("back_1",)) == 3 * len(leans) * 2
    # each run is labelled with the joint and via point it moves
    for x, (_, s, (name, k)) in zip(xs, index):
        assert np.flatnonzero(x)[0] == cv.joints.index(name) * (cv.knots + 1) + k and abs(x).max() == s
    assert probe_leans("via", candidate=True) != leans and probe_leans("phase") != leans
