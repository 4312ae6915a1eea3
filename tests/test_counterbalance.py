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
from sim.motion import PlayItem, motion_to_bytes, parse_motion, read_motion, write_motion
from sim.robots.qrio.table import JOINT_INDEX, JOINT_NAMES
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


@pytest.mark.slow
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


@pytest.mark.slow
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


def test_experiment_command_refuses_bad_input(capsys, monkeypatch):
    from app.cli import main

    monkeypatch.chdir(ROOT)  # the relative paths, as from the repository
    # the installed entry once, as a process: its status and its one line on stderr
    proc = subprocess.run([sys.executable, "-m", "app", "experiment", "exp9"], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 2 and "unknown experiment" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    # the rest in this process (the same main; a process costs ~1.5 s of imports)
    for args, word in ((["experiment", "--motion", "motions/walk.xml"], "--joints"),
                       (["experiment", "exp1", "--jacobian", "x"], "Jacobian mode"),
                       (["experiment", "exp1", "--method", "guess"], "method: unknown value 'guess'"),
                       (["experiment", "exp1", "--method", "optimize", "--set", "curve=spiral"], "curve"),
                       (["experiment", "exp1", "--set", "knots"], "FIELD=VALUE"),
                       (["experiment", "exp1", "--set", 'joints=["back_2"]'], "a preset corrects its own joints"),
                       (["experiment", "exp1", "--joints", "back_2"], "a preset corrects its own joints")):
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert word in err and len(err.strip().splitlines()) == 1, (args, err)


def test_experiment_command_plays_an_explicit_interpolation_over_the_one_the_motion_records():
    from app.cli import build_parser
    from app.cli.experiment import _runs, _settings

    def specs(*argv):
        args = build_parser().parse_args(["experiment", *argv])
        base = CorrectionConfig().with_changes(_settings(args))
        return [spec for spec, _ in _runs(args, base, _settings(args))]

    # HOAP-2's walks record linear (Webots' playback): that is the default, a user's choice wins
    assert [s.settings.interp for s in specs("exp1", "--robot", "hoap2")] == ["linear"]
    assert [s.settings.interp for s in specs("exp1", "--robot", "hoap2", "--set", "interp=simple")] == ["simple"]
    assert {s.settings.interp for s in specs("all", "--robot", "hoap2", "--set", "interp=akima")} == {"akima"}
    walk = ROOT / "motions" / "hoap2" / "walk.xml"
    assert specs("--motion", str(walk), "--joints", "back_1")[0].settings.interp == "linear"
    assert specs("--motion", str(walk), "--joints", "back_1", "--set", "interp=simple")[0].settings.interp == "simple"
    # a motion that records none plays the settings' (QRIO's walk: the default, simple)
    assert specs("exp1")[0].settings.interp == "simple"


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
    from sim.counterbalance.jacobian_table import JacobianTable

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


def _summary(**kw):
    from sim.runner import Summary

    base = dict(fzmp_episodes=10, fzmp_steps=100, fzmp_time_s=0.1, min_margin_m=-0.01, fell=False,
                distance_m=0.5, duration_s=13.5, steps=13500, edge_events=5, edge_time_s=0.2,
                max_sole_tilt_deg=1.0)
    base.update(kw)
    return Summary(**base)


def test_a_later_fall_with_more_episodes_is_not_better():
    from sim.counterbalance import better

    regular = _summary(fell=True, steps=6634, fzmp_episodes=57, edge_events=21)
    later_more = _summary(fell=True, steps=10606, fzmp_episodes=88, edge_events=30)
    earlier_fewer = _summary(fell=True, steps=2519, fzmp_episodes=24, edge_events=5)
    later_fewer = _summary(fell=True, steps=9000, fzmp_episodes=40, edge_events=10)
    assert not better(later_more, regular) and not better(regular, later_more)
    assert not better(earlier_fewer, regular) and not better(regular, earlier_fewer)
    assert better(later_fewer, regular) and not better(regular, later_fewer)
    assert better(_summary(fzmp_episodes=90), later_fewer)  # standing beats falling, whatever the count
    # the same fall time with fewer events, or fewer events with the same fall time
    assert better(_summary(fell=True, steps=6634, fzmp_episodes=50, edge_events=21), regular)


@pytest.fixture(scope="module")
def side_wind():
    """walk_tuned.xml in a 1.2 N side wind falls at 6.6 s (issue 25's first command)."""
    from sim.environment import Environment

    motion = read_motion(ROOT / "motions" / "walk_tuned.xml")
    return motion, RunConfig(environment=Environment(wind=(0.0, -1.2, 0.0)))


def test_a_falling_walk_is_rescued_by_the_lean_that_works_not_the_largest(side_wind):
    """The whole mean correction as a lean (0.69 rad of back_2, cut to its 0.5 rad limit) throws
    the robot over; the loop plays smaller leans beside it and keeps the one that walks."""
    motion, config = side_wind
    res = counterbalance(motion, config, CorrectionConfig(joints=("back_1", "back_2")))
    regular, actual = res.regular.summary, res.actual.summary
    assert regular.fell and not actual.fell
    assert actual.fzmp_episodes <= 0.1 * regular.fzmp_episodes
    assert actual.edge_time_s <= 0.2 * regular.edge_time_s
    assert actual.distance_m > 0.45  # the whole walk
    first = res.iterations[0]
    assert len(first.tried) == 3 and first.accepted
    sizes = [size for size, _ in first.tried]
    assert sizes[0] == pytest.approx(2 * sizes[1]) == pytest.approx(4 * sizes[2])
    assert first.tried[0][1].fell  # the whole mean falls ...
    assert not first.summary.fell and first.lean is not None
    held = dict(zip(res.joints, res.held))
    assert 0.05 < abs(held["back_2"]) < 0.4  # ... the lean kept is a fraction of it
    start = res.corrected.start_pose
    assert start["back_2"] == pytest.approx(held["back_2"], abs=1e-12)  # what the file holds


def test_a_lean_cut_by_a_joint_limit_is_reported_as_cut(side_wind):
    """One lean tried, the whole mean: back_2 is asked for about -0.69 rad and held at its -0.5 rad
    limit; the iteration says both, and the retry after its fall tries a smaller lean."""
    motion, config = side_wind
    res = counterbalance(motion, config, CorrectionConfig(joints=("back_1", "back_2"), lean_tries=1,
                                                          iterations=2))
    first, second = res.iterations[:2]
    k = res.joints.index("back_2")
    assert first.requested[k] < -0.6 and first.lean[k] == pytest.approx(-0.5)
    assert not first.accepted  # it falls later, with more episodes: not better
    d = res.to_dict()["iterations"][0]
    assert d["lean_requested_rad"]["back_2"] < -0.6 and d["lean_rad"]["back_2"] == pytest.approx(-0.5)
    # the retry differs: half the alpha, half the lean
    assert second.alpha == first.alpha / 2
    assert second.requested[k] == pytest.approx(first.requested[k] / 2, rel=1e-9)


def test_the_result_names_the_limit_that_cut_a_held_lean():
    from sim.counterbalance.result import CounterbalanceResult

    res = CounterbalanceResult(joints=("back_1",), regular=None, iterations=[], actual=None, trajectory=None,
                               corrected=None, corrections=None, settings=CorrectionConfig(),
                               held=np.array([-0.017453]), held_requested=np.array([-0.575]),
                               limits=((-0.017453, 1.5708),))
    assert res.clipped() == {"back_1": {"requested_rad": -0.575, "held_rad": -0.017453, "limit_rad": -0.017453}}


def test_an_iteration_never_replays_a_motion_already_played():
    """HOAP-2's waist leans back 1 degree at most: every lean the downhill walk asks for is cut to
    it, so every size tried is the same motion. The loop plays it once and stops."""
    from sim.experiments import preset

    p = preset("exp3", "hoap2")
    res = counterbalance(read_motion(p.motion_path), p.spec().run_config(), p.spec().settings)
    assert res.regular.summary.fell
    assert len(res.iterations) == 1 and res.iterations[0].tried == ()
    assert res.iterations[0].lean[0] == pytest.approx(-0.017453, abs=1e-6)


def test_the_experiment_line_names_the_held_lean_and_a_limit_that_cut_it():
    from app.cli.experiment import _line

    run = {"fzmp_episodes": 31, "fzmp_steps": 700, "fell": True, "edge_time_s": 1.2, "max_sole_tilt_deg": 45.8}
    d = {"name": "exp3", "robot": "hoap2", "regular": run, "actual": run, "iterations": [{}], "wall_time_s": 1.0,
         "held_offset_rad": {"back_1": -0.017453},
         "held_clipped": {"back_1": {"requested_rad": -0.575, "held_rad": -0.017453, "limit_rad": -0.017453}}}
    line = _line(d)
    assert line.startswith("exp3 (hoap2): 31 -> 31 FZMP episodes")
    assert "held lean back_1 -0.017 rad" in line
    assert "back_1's lean cut at its limit -0.0175 rad (asked -0.575)" in line


def test_an_iteration_that_commands_a_joint_faster_than_its_motor_is_not_kept(motions_dir):
    """Figure B.3 exactly (width 0, no pooling) puts a lone correction via point a millisecond
    from the walk's own: back_2 is commanded at 50 rad/s, beyond QRIO's 10 rad/s motors. Such an
    iteration is undone and retried with half the alpha, as a falling one is."""
    motion = read_motion(motions_dir / "walk.xml")
    settings = CorrectionConfig(joints=("back_1", "back_2"), iterations=2, width=0.0, spacing=0.0)
    result = counterbalance(motion, RunConfig(), settings)
    assert result.regular.summary.over_speed_joints == 0
    first, second = result.iterations
    assert first.summary.over_speed_joints >= 1 and first.summary.peak_speed_rad_s > 10.0
    assert not first.accepted and second.alpha == first.alpha / 2 and not first.summary.fell
    assert result.actual.summary.over_speed_joints == 0


def test_a_motion_with_stars_keeps_them_through_a_correction():
    """A .motion's '*' (not commanded) survives Figure B.3's merge and the corrected file: the
    joints the motion leaves alone stay uncommanded; a corrected joint's via points command."""
    from sim.counterbalance import to_motion
    from sim.motion.webots import parse_webots_motion

    motion = parse_webots_motion("#WEBOTS_MOTION,V1.0,back_1,neck\n00:00:000,a,0,*\n00:00:500,b,0.1,*\n"
                                 "00:01:000,c,0,0.3\n")
    traj, spans = motion_trajectory(motion, "linear")
    corr = Corrections(("back_1",), np.array([0.25]), np.array([[0.02]]))
    new = merge(traj, corr, width=0.0, robot=motion.robot)
    out = to_motion(new, spans, motion)
    assert out.interp == "linear" and out.start_pose["neck"] is None
    (seq,) = out.sequences
    assert seq.values["neck"][:2] == (None, None) and seq.values["neck"][-1] == 0.3
    assert seq.values["back_1"][0] == pytest.approx(0.07)  # 0.05 on the line at 0.25 s, + 0.02


@pytest.mark.slow
def test_runs_in_the_air_are_played_one_at_a_time_and_each_as_it_plays_alone(monkeypatch, motions_dir):
    """A run in the "aero" wind mode writes the model's opt.wind and opt.density while it plays
    and restores them after; played side by side (the lean search), one run's restore switched the
    air off under the other. play_all plays such runs one at a time."""
    import threading

    from sim.counterbalance import player as playing
    from sim.environment import Environment

    motion = read_motion(motions_dir / "sway.xml")
    config = RunConfig(environment=Environment(wind=(0.0, -6.0, 0.0), wind_mode="aero"))
    player = playing.Player(config, CorrectionConfig(joints=("back_1", "back_2")), None, motion.robot)
    trajectory, _ = motion_trajectory(motion)
    leant = lean(trajectory, ("back_1", "back_2"), np.array([0.05, 0.0]))
    alone = [player.play(t, learn=False)[0].summary for t in (trajectory, leant)]

    lock, active, peak = threading.Lock(), [0], [0]
    real = playing.run

    def counted(*args, **kwargs):
        with lock:
            active[0] += 1
            peak[0] = max(peak[0], active[0])
        try:
            return real(*args, **kwargs)
        finally:
            with lock:
                active[0] -= 1

    monkeypatch.setattr(playing, "run", counted)
    monkeypatch.setattr(playing, "default_threads", lambda: 2)
    played = player.play_all([trajectory, leant], learn=False)
    assert peak[0] == 1
    assert [r.summary for r, _ in played] == alone
    assert np.all(player.robot.model.opt.wind == 0.0)  # the air restored after the runs
