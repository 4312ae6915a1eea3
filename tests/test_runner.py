"""Headless runs of the shipped motions on the real model."""

import numpy as np
import pytest

from sim.environment import Environment
from sim.motion import Motion, Sequence, parse_motion, read_motion
from sim.record import COLUMNS, Row
from sim.runner import RunConfig, count_episodes, run
from tests.test_api_support import (
    SUMMARY_KEYS,  # noqa: E402  (one list of the summary keys)
    hold_motion,
)


def test_standing_5_s_no_fall_no_drift_zmp_under_com(motions_dir):
    result = run(read_motion(motions_dir / "stand.xml"))
    s, tr = result.summary, result.trace
    assert not s.fell and s.duration_s >= 5.0
    assert s.fzmp_episodes == 0
    assert np.linalg.norm(tr.trunk[-1] - tr.trunk[0]) < 0.01
    # Standing still, the ZMP is the CoM's ground projection (measured: 0.53 mm at worst).
    assert np.max(np.hypot(*(tr.zmp - tr.com[:, :2]).T)) < 0.002


def test_sway_runs_without_a_fall_and_lifts_each_foot(motions_dir):
    result = run(read_motion(motions_dir / "sway.xml"))
    tr = result.trace
    assert not result.summary.fell
    assert list(result.summary.to_dict()) == SUMMARY_KEYS
    # Each foot is scheduled off the ground once and really carries no load then.
    for foot in (0, 1):
        lifted = ~tr.flat[:, foot]
        assert count_episodes(lifted) == 1
        assert np.median(tr.foot_force[lifted, foot]) < 0.5
        assert np.median(tr.foot_force[lifted, 1 - foot]) > 55.0


def test_two_identical_runs_give_identical_summaries(motions_dir):
    motion = read_motion(motions_dir / "sway.xml")
    config = RunConfig(Environment(wind=(0.3, 0.0, 0.0)))
    a, b = run(motion, config), run(motion, config)
    assert a.summary == b.summary
    assert np.array_equal(a.trace.zmp, b.trace.zmp)


def test_a_motion_that_tips_the_robot_is_flagged_and_the_fall_stops_the_run():
    # Throw the torso forward in 0.15 s and hold: the robot tips over its toes.
    seq = Sequence.explicit("THROW", (0.15, 2.0), {"back_1": (1.2, 1.2), "left_shoulder_1": (3.0, 3.0),
                                                   "right_shoulder_1": (3.0, 3.0)})
    motion = Motion(joints=("back_1", "left_shoulder_1", "right_shoulder_1"), sequences=(seq,))
    result = run(motion)
    s = result.summary
    assert s.fell
    assert s.steps < 2600
    assert s.fzmp_episodes >= 1 and s.min_margin_m < -0.01
    first = int(np.argmax(result.trace.flag))
    assert first < s.steps - 100  # flagged well before the run ends in the fall


def test_wind_and_slope_move_the_zmp(motions_dir):
    stand = read_motion(motions_dir / "stand.xml")
    calm = run(stand).trace
    wind = run(stand, RunConfig(Environment(wind=(-1.0, 0.0, 0.0)))).trace
    slope = run(stand, RunConfig(Environment(slope=0.063))).trace
    x_calm = np.median(calm.zmp[:, 0])
    assert np.median(wind.zmp[:, 0]) < x_calm - 0.003  # head wind pushes the ZMP back
    assert np.median(slope.zmp[:, 0]) > x_calm + 0.003  # downhill leans it forward


@pytest.mark.parametrize("bad", [dict(wind=(1.0, float("nan"), 0.0)), dict(slope=0.5), dict(wind=(1.0, 2.0))])
def test_bad_run_config_is_refused(bad):
    with pytest.raises(ValueError):
        RunConfig(Environment(**bad))


def test_count_episodes():
    assert count_episodes(np.array([0, 1, 1, 0, 1, 0, 0, 1], dtype=bool)) == 3
    assert count_episodes(np.zeros(0, dtype=bool)) == 0


def test_a_monitor_sees_every_step_with_the_controllers_record_and_changes_nothing():
    motion = parse_motion(hold_motion(0.2), source="hold")
    seen, observed = [], []

    class Watch:
        def command(self, step, t, q_target):
            return q_target

        def observe(self, step, t, record, data):
            observed.append(record)

    def monitor(step, t, record, data):
        seen.append((step, t, record, float(data.time)))

    plain = run(motion, engine="step")  # the per-step engine's monitor (test_engine: the rollout's)
    watched = run(motion, controller=Watch(), monitor=monitor)
    alone = run(motion, monitor=lambda *a: None, engine="step")
    n = plain.summary.steps
    assert [s for s, *_ in seen] == list(range(n)) and [t for _, t, *_ in seen] == plain.trace.t.tolist()
    assert all(r is o for (_, _, r, _), o in zip(seen, observed))  # one record a step, shared
    assert all(isinstance(r, Row) for _, _, r, _ in seen)
    assert [r.zmp for _, _, r, _ in seen] == [tuple(z) for z in plain.trace.zmp.tolist()]
    assert [r.flat_polygon for _, _, r, _ in seen] == plain.trace.flat_polygon
    assert np.all(np.diff([d for *_, d in seen]) > 0)  # the live state, after each step
    for other in (watched, alone):
        assert other.summary == plain.summary
        for name in ("q_actual", "zmp", "cop", "fzmp", "flag", "base"):
            a, b = getattr(other.trace, name), getattr(plain.trace, name)
            assert np.array_equal(a, b, equal_nan=a.dtype != bool)
    # each row is its step of the run's record: every column, as plain Python values
    for step in (0, n // 2, n - 1):
        r = seen[step][2]
        assert r.index == step and r == watched.trace.row(step)
        assert set(r.to_dict()) == {c.name for c in COLUMNS}
        assert type(r.zmp) is tuple and type(r.zmp[0]) is float and type(r.flag) is bool
        assert r.flat_polygon == tuple(map(tuple, watched.trace.flat_polygon[step]))


def test_aero_wind_is_mujocos_fluid_model_and_the_zmp_accounts_for_it(motions_dir, robot):
    stand = read_motion(motions_dir / "stand.xml")
    res = {}
    for v in (10.0, 20.0):
        config = RunConfig(Environment(wind=(-v, 0.0, 0.0), wind_mode="aero"), tail_s=0.0, settle_s=0.5)
        res[v] = run(stand, config, robot=robot)
        # the cached model is left as it was (no air for the next run)
        assert robot.model.opt.density == 0.0 and not robot.model.opt.wind.any()
    tr = res[10.0].trace
    # the ZMP with the air's wrench as external terms is the CoP of the contact forces
    gap = np.linalg.norm(tr.zmp - tr.cop, axis=1)
    assert np.median(gap) < 1e-4 and gap.max() < 5e-4
    # pushed back by the head wind: the CoP moves against it (2 cm at 10 m/s, measured 19.5 mm);
    # without the air's wrench the ZMP would sit on the CoM's projection instead
    shift = tr.cop[100:, 0].mean() - tr.com[100:, 0].mean()
    assert -0.03 < shift < -0.01
    assert not res[10.0].summary.fell and res[20.0].summary.fell  # 16.6 N of drag topples it
    with pytest.raises(ValueError, match="wind_mode must be one of"):
        RunConfig(Environment(wind_mode="breeze"))


@pytest.mark.parametrize("engine", ["step", "rollout"])
def test_a_scheduled_push_is_in_the_physics_and_the_zmp_counts_it(motions_dir, robot, engine):
    from sim.environment import Push

    stand = read_motion(motions_dir / "stand.xml")
    push = Push(start_s=1.0, body="body", force=(3.0, 0.0, 0.0), duration_s=1.0)  # 6 N topples it
    res = run(stand, RunConfig(Environment(pushes=(push,)), tail_s=0.0), robot=robot, engine=engine)
    quiet = run(stand, RunConfig(tail_s=0.0), robot=robot, engine=engine)
    tr = res.trace
    # the ZMP with the push as an external force (Eq. 2.14) is the CoP of the contact forces,
    # within the tolerance of the wind's test above
    gap = np.linalg.norm(tr.zmp - tr.cop, axis=1)
    assert np.median(gap) < 1e-4 and gap.max() < 5e-4
    # while it acts the CoP moves with the push: F h / (m g) = 18.5 mm at the trunk's height, and
    # the servos let the robot lean into it (measured 21.4 mm in all, as the 2 N test above finds)
    during = (tr.t > 1.5) & (tr.t < 2.0)
    before = tr.t < 1.0
    shift = tr.cop[during, 0].mean() - quiet.trace.cop[during, 0].mean()
    assert 0.015 < shift < 0.03
    assert np.array_equal(tr.cop[before], quiet.trace.cop[before])  # nothing before it starts
    assert not res.summary.fell


def test_a_margin_with_no_finite_value_is_null_with_its_reason(motions_dir):
    """A step whose flat-sole polygon is empty has margin -inf (no polygon to measure against):
    the summary says null and why, so its JSON is strict."""
    import json

    from sim.robot import Robot
    from sim.runner import summarize

    result = run(read_motion(motions_dir / "stand.xml"))
    trace = result.trace
    trace.fzmp_margin = trace.fzmp_margin.copy()
    trace.fzmp_margin[[10, 20]] = -np.inf
    s = summarize(trace, False, 0.001, Robot.load(0.0))
    assert s.min_margin_m is None and "at 2 of" in s.notes["min_margin_m"]
    json.loads(json.dumps(s.to_dict()), parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
    assert result.summary.min_margin_m > 0 and result.summary.notes == {} and result.summary.outcome == "completed"
