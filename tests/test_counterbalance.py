"""The counterbalance loop on the real model: a shortened experiment cuts the FZMP episodes."""

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sim.counterbalance import CorrectionConfig, Corrections, counterbalance, lean, merge, motion_trajectory
from sim.experiments import run_experiment
from sim.interpolate import Trajectory
from sim.joints import JOINT_INDEX, JOINT_NAMES
from sim.motion import PlayItem, motion_to_bytes, parse_motion, read_motion, write_motion
from sim.runner import RunConfig

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def exp1_short(motions_dir):
    motion = read_motion(motions_dir / "walk.xml")
    # One iteration: Figure B.3 keeps the other joints exactly on their curve for one merge; a
    # second merge samples the first one's re-fitted curve (with the yardstick of issue 13, exp1
    # takes two: the other joints then drift by up to 1.1 mrad at the second's correction times).
    return motion, counterbalance(motion, RunConfig(), CorrectionConfig(joints=("back_1", "back_2"), iterations=1))


def test_a_shortened_exp1_cuts_the_episodes_of_its_regular_run(exp1_short):
    _, res = exp1_short
    regular, actual = res.regular.summary, res.actual.summary
    assert regular.fzmp_episodes >= 5
    assert actual.fzmp_episodes < regular.fzmp_episodes
    assert not actual.fell
    assert 1 <= len(res.iterations) <= 3


def test_only_the_selected_joints_are_corrected(exp1_short, motions_dir):
    motion, res = exp1_short
    original, _ = motion_trajectory(motion)
    # Figure B.3 merges whole-body via points: every joint keeps its value at the original via
    # times, and only the selected joints are offset at the correction times.
    at_via = res.trajectory.sample(original.times) - original.values
    others = [k for name, k in JOINT_INDEX.items() if name not in ("back_1", "back_2")]
    assert np.abs(at_via[:, others]).max() < 1e-12
    at_corr = res.trajectory.sample(res.corrections.times) - original.sample(res.corrections.times)
    assert np.abs(at_corr[:, others]).max() < 1e-12
    assert set(res.corrections.joints) == {"back_1", "back_2"} and len(res.corrections.times) > 0


def test_the_corrected_motion_is_a_valid_motion_file_that_replays_the_actual_run(exp1_short):
    _, res = exp1_short
    again = parse_motion(motion_to_bytes(res.corrected), source="corrected.xml")
    traj, _ = motion_trajectory(again)
    t = res.actual.trace.t
    assert np.allclose(traj.sample(t), res.trajectory.sample(t), atol=1e-9)


def test_merge_adds_correction_via_points_as_figure_b3(motions_dir):
    traj, _ = motion_trajectory(read_motion(motions_dir / "walk.xml"))
    corr = Corrections(("back_1",), np.array([2.0101, 5.0]), np.array([[0.1], [-0.05]]))
    new = merge(traj, corr)
    k = JOINT_INDEX["back_1"]
    assert new(2.0101)[k] == pytest.approx(traj(2.0101)[k] + 0.1)
    assert new(5.0)[k] == pytest.approx(traj(5.0)[k] - 0.05)
    assert len(new.times) == len(traj.times) + 2 - int(np.isclose(traj.times, 5.0).any())
    assert np.allclose(new.sample(traj.times[:10]), traj.values[:10])


def test_bad_settings_are_refused():
    for bad in (dict(alpha=0.0), dict(joints=("back_9",)), dict(jacobian="lookup"), dict(iterations=0),
                dict(lean="sometimes"), dict(legs="left"), dict(leg_double="maybe"), dict(max_total=0.0)):
        with pytest.raises(ValueError):
            CorrectionConfig(**bad)


def test_experiment_command_writes_its_files_and_json(tmp_path):
    out = tmp_path / "exp"
    proc = subprocess.run([sys.executable, "-m", "app", "experiment", "exp1", "--iterations", "1", "--json",
                           "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert {"name", "joints", "regular", "iterations", "actual", "corrected_motion", "wall_time_s"} <= set(d)
    assert d["joints"] == ["back_1", "back_2"] and len(d["iterations"]) == 1
    for name in ("corrected.xml", "corrections.csv", "regular.csv", "actual.csv",
                 "adjustments.csv", "joints.png", "adjustments.png", "zmp.png"):
        assert (out / name).stat().st_size > 30, name
    assert not (out / "held_offsets.csv").exists()  # a held lean is in corrected.xml's START_POSE
    assert list(d["held_offset_rad"]) == ["back_1", "back_2"]
    read_motion(out / "corrected.xml")


def test_experiment_command_runs_the_optimiser(tmp_path):
    walk = read_motion(ROOT / "motions" / "walk.xml")
    short = tmp_path / "short.xml"
    write_motion(replace(walk, play=(PlayItem("FIRST_STEP"), PlayItem("WALK_LEFT"), PlayItem("LAST_STEP"))), short)
    out = tmp_path / "opt"
    proc = subprocess.run([sys.executable, "-m", "app", "experiment", "--motion", str(short), "--joints", "back_1,back_2",
                           "--method", "optimize", "--budget", "20", "--set", "step=0.01", "--set", "warm_start=false",
                           "--set", "knots=3", "--json", "--out", str(out)], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert d["method"] == "optimize" and d["spec"]["settings"]["knots"] == 3 and d["runs"] <= 21
    assert d["actual"]["fzmp_episodes"] <= d["regular"]["fzmp_episodes"]
    for name in ("corrected.xml", "generations.csv", "cost.png", "offsets.png", "result.json"):
        assert (out / name).stat().st_size > 30, name


def test_experiment_command_refuses_bad_input():
    for args, word in ((["experiment", "exp9"], "unknown experiment"),
                       (["experiment", "--motion", "motions/walk.xml"], "--joints"),
                       (["experiment", "exp1", "--jacobian", "x"], "Jacobian mode"),
                       (["experiment", "exp1", "--method", "guess"], "method: unknown value 'guess'"),
                       (["experiment", "exp1", "--method", "optimize", "--set", "curve=spiral"], "curve"),
                       (["experiment", "exp1", "--set", "knots"], "FIELD=VALUE")):
        proc = subprocess.run([sys.executable, "-m", "app", *args], cwd=ROOT, capture_output=True, text=True)
        assert proc.returncode == 2 and word in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_lean_offsets_every_via_point_within_limits():
    traj = Trajectory(np.array([0.0, 1.0]), np.zeros((2, 22)))
    out = lean(traj, ("back_1", "back_2"), np.array([-0.3, 0.9]))
    k1, k2 = JOINT_NAMES.index("back_1"), JOINT_NAMES.index("back_2")
    assert np.allclose(out.values[:, k1], -0.3)
    assert np.allclose(out.values[:, k2], 0.5)  # back_2's upper limit
    assert np.allclose(np.delete(out.values, [k1, k2], axis=1), 0.0)


def test_exp3_downhill_walk_is_saved_by_a_held_torso_lean():
    exp = run_experiment("exp3")
    res = exp.result
    assert res.regular.summary.fell  # the uncorrected walk falls on the 4 degree slope
    assert not res.actual.summary.fell and len(res.iterations) <= 5
    assert res.actual.summary.fzmp_episodes <= 0.1 * res.regular.summary.fzmp_episodes
    held = dict(zip(res.joints, res.held))
    assert held["back_1"] < -0.3  # leaning back, against the slope
    k = JOINT_NAMES.index("back_1")
    n = min(len(res.actual.trace.t), len(res.regular.trace.t))  # the regular run stops at its fall
    lean_seen = res.actual.trace.q_target[:n, k] - res.regular.trace.q_target[:n, k]
    assert np.median(lean_seen) == pytest.approx(held["back_1"], abs=0.02)  # held all along


def test_exp2_hip_rolls_remove_the_episodes_but_the_tilted_sole_is_not_kept():
    """The unloaded leg's hip rolls remove exp2's episodes and its edge time, but they prop the
    robot on a sole tilted past the regular run's largest tilt: judged on the flag, the edge
    time and the sole tilt together, that motion is not better, and the actual run stays the
    regular one (docs/results.md: exp2 misses)."""
    res = run_experiment("exp2").result
    regular = res.regular.summary
    assert regular.fzmp_episodes >= 10 and regular.edge_events >= 10
    first = res.iterations[0].summary
    assert first.fzmp_episodes <= 0.1 * regular.fzmp_episodes and first.edge_time_s == 0.0
    assert not first.fell and first.max_sole_tilt_deg > regular.max_sole_tilt_deg + 1.0
    assert res.actual.summary == regular
    moved = np.abs(res.iterations[0].traj_targets - res.regular.trace.q_target).max(axis=0)
    assert moved[JOINT_NAMES.index("left_hip_3")] > 1e-3 or moved[JOINT_NAMES.index("right_hip_3")] > 1e-3


def test_one_iteration_plays_two_runs_each_labelled_with_its_iteration(motions_dir):
    """The regular run (iteration 0) and the update run of iteration 1: the progress calls that
    come before a run carry the iteration whose run it is, so its live frames are labelled so."""
    motion = read_motion(motions_dir / "walk.xml")
    labels: list[int] = []
    current = {"iteration": -1}

    def progress(fraction, iteration=0, fzmp_count=0):
        current["iteration"] = iteration

    def monitor(step, t, record, data):
        if step == 0:
            labels.append(current["iteration"])

    res = counterbalance(motion, RunConfig(), CorrectionConfig(iterations=1), progress=progress,
                         monitor=monitor)
    assert res.regular.summary.fzmp_episodes > 0 and len(res.iterations) == 1
    assert labels == [0, 1]


def test_the_regression_table_recovers_a_jacobian_that_varies_with_the_pose_where_nearest_steps():
    from sim.counterbalance.observer import JacobianTable

    rng = np.random.default_rng(3)
    # a walk-like table: the poses vary along 2 directions, J linearly with them
    dirs = rng.normal(size=(2, 22))
    s = rng.uniform(-0.2, 0.2, size=(300, 2))
    keys = s @ dirs
    slope = rng.normal(scale=0.05, size=(2, 2, 3))  # dJ / ds
    jac = 0.1 + np.einsum("ns,abs->nab", s, slope.transpose(1, 2, 0))
    table = JacobianTable(keys=keys, jacobians=jac)
    fit = JacobianTable(keys=keys, jacobians=jac, regression=True)
    q_s = np.array([0.013, -0.071])
    truth = 0.1 + np.einsum("s,abs->ab", q_s, slope.transpose(1, 2, 0))
    q = q_s @ dirs
    assert np.abs(fit.lookup(q) - truth).max() < 1e-9  # a linear J is fitted exactly
    assert np.abs(table.lookup(q) - truth).max() > 1e-4  # the nearest entry is a step away
    assert CorrectionConfig(jacobian="regression-analytic").table and CorrectionConfig(jacobian="regression-analytic").regression
    with pytest.raises(ValueError, match="empty"):
        JacobianTable(keys=np.zeros((0, 22)), jacobians=np.zeros((0, 2, 3)), regression=True).lookup(q)
