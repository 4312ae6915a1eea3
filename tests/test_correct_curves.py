"""The optimiser's offset curves (sim.correct.curves) on the shipped walk."""

from __future__ import annotations

import numpy as np
import pytest

from sim.correct.curves import (
    RAMP_S,
    CurveForm,
    OffsetCurves,
    basis,
    choose_form,
    gait_cycle,
    limit_speed,
    ramp,
    stands,
    via_form,
)
from sim.counterbalance.shaping import as_played, motion_trajectory, played_seq
from sim.environment import Push
from sim.motion import read_motion
from sim.robots import robot_spec


@pytest.fixture(scope="module")
def walk(motions_dir):
    motion = read_motion(motions_dir / "walk.xml")
    traj, spans = motion_trajectory(motion)
    return motion, traj, spans


def test_the_walks_gait_cycle_is_its_left_and_right_steps(walk, motions_dir):
    _, _, spans = walk
    cycle = gait_cycle(spans)
    assert cycle.seqs == ("WALK_LEFT", "WALK_RIGHT")
    assert cycle.start == pytest.approx(2.0) and cycle.period == pytest.approx(2.0) and cycle.count == 4
    hoap2 = read_motion(motions_dir / "hoap2" / "walk_tuned.xml")
    assert gait_cycle(motion_trajectory(hoap2)[1]).seqs == ("WALK_LEFT", "WALK_RIGHT")
    assert gait_cycle(spans[:2]) is None  # FIRST_STEP, WALK_LEFT: nothing repeats


def test_a_corrected_walk_has_the_gait_cycle_of_the_walk_it_corrects(walk):
    """A corrected motion writes each played step apart (WALK_LEFT, WALK_LEFT_2, ...): its cycle
    is still the walk's, so the optimiser can work on its own result again."""
    motion, traj, spans = walk
    corrected, played = as_played(traj, spans, motion)
    ids = [item.seq for item in corrected.play_order()]
    assert ids[:5] == ["FIRST_STEP", "WALK_LEFT", "WALK_RIGHT", "WALK_LEFT_2", "WALK_RIGHT_2"]
    again = gait_cycle(motion_trajectory(corrected)[1])
    assert again == gait_cycle(spans)
    # only a later play of an id that is played itself counts as it; other numbered ids are their own
    assert played_seq(["A", "A_2", "B_2", "A_1", "A_x"]) == ["A", "A", "B_2", "A_1", "A_x"]


def test_auto_picks_the_cycle_for_a_walk_and_a_window_around_a_push(walk):
    _, traj, spans = walk
    end = float(traj.times[-1])
    assert choose_form("auto", spans, end).kind == "phase"
    push = Push(start_s=3.3, body="body", force=(5.0, 0.0, 0.0), duration_s=0.2)
    form = choose_form("auto", spans, end, (push,))
    assert form.kind == "time" and form.local and form.window == pytest.approx((3.0, 5.0))
    assert choose_form("time", spans, end).window == (0.0, end)
    with pytest.raises(ValueError, match="no repeating pattern"):
        choose_form("phase", spans[:2], 4.0)


def test_the_basis_is_periodic_ramped_in_and_local_where_asked(walk):
    _, traj, spans = walk
    t = np.linspace(0.0, 13.0, 1301)
    phase = basis(t, choose_form("phase", spans, 13.0), 8)
    i, j = 400, 600  # 4 s and 6 s: one cycle apart
    assert np.allclose(phase[i], phase[j], atol=1e-12)
    assert np.all(phase[0] == 0.0) and np.allclose(phase[t >= RAMP_S][:, -1], 1.0)  # the lean column
    assert ramp(np.array([0.0, RAMP_S / 2, RAMP_S, 2.0])) == pytest.approx([0.0, 0.5, 1.0, 1.0])
    local = basis(t, CurveForm("time", window=(3.0, 5.0), local=True), 6)
    outside = (t < 3.0) | (t > 5.0)
    assert np.all(local[outside, :-1] == 0.0) and np.abs(local[~outside, :-1]).max() > 0.5
    # knot k of a time curve is 1 at its knot, 0 at the others
    free = basis(t, CurveForm("time", window=(0.0, 13.0)), 5)
    knots = np.searchsorted(t, np.linspace(0.0, 13.0, 5)[1:])
    assert np.allclose(free[knots][:, 1:-1], np.eye(5)[1:, 1:], atol=1e-9)


def test_offsets_are_added_at_the_via_points_within_the_joints_ranges(walk):
    motion, traj, spans = walk
    joints = ("back_1", "left_hip_3")
    curves = OffsetCurves(traj, joints, choose_form("phase", spans, 13.0), 4, motion.robot)
    x = np.zeros(curves.size)
    x[4] = 0.1  # back_1's lean
    new = curves.trajectory(x)
    col = robot_spec().index["back_1"]
    after = traj.times >= RAMP_S
    assert np.allclose(new.values[after, col] - traj.values[after, col], 0.1)
    untouched = [k for k in range(traj.values.shape[1]) if k not in curves.columns]
    assert np.array_equal(new.values[:, untouched], traj.values[:, untouched])
    x[9] = 5.0  # left_hip_3's lean far beyond its range: clipped to the limit
    values = curves.values(x)
    assert values[:, 1].max() == robot_spec().by_name["left_hip_3"].upper
    assert np.all(curves.requested(x)[:, 1] - curves.applied(x)[:, 1] >= 0.0)


def test_the_speed_limit_holds_every_interval_to_the_motor_or_the_motions_own_speed():
    times = np.arange(6) * 0.04
    base = np.zeros((6, 1))
    base[3, 0] = 0.4  # the motion itself moves 10 rad/s here
    values = base + np.array([[0.0], [0.3], [0.0], [0.0], [0.0], [0.0]])  # an offset jumping 7.5 rad/s
    out = limit_speed(times, base, values, np.array([5.0]))
    speed = np.abs(np.diff(out[:, 0])) / 0.04
    assert np.all(speed <= np.maximum(5.0, np.abs(np.diff(base[:, 0])) / 0.04) + 1e-9)
    assert speed[2] == pytest.approx(10.0)  # the motion's own 10 rad/s is kept


def test_parameters_carry_to_more_joints_and_not_to_fewer(walk):
    motion, traj, spans = walk
    form = choose_form("phase", spans, 13.0)
    small = OffsetCurves(traj, ("back_1",), form, 3, motion.robot)
    wide, x = small.extend(np.array([0.1, 0.2, 0.3, 0.4]), ("back_1", "back_2"))
    assert wide.joints == ("back_1", "back_2") and x.tolist() == [0.1, 0.2, 0.3, 0.4, 0, 0, 0, 0]
    assert wide.carry(x, small).tolist() == [0.1, 0.2, 0.3, 0.4]
    assert wide.carry(np.r_[x[:4], 0, 0, 0, 0.01], small) is None


def test_stands_are_the_runs_of_a_mask_with_their_durations():
    t = np.arange(10) * 0.001
    on, long = stands(t, np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1], dtype=bool))
    assert on == pytest.approx([0.001, 0.005, 0.007]) and long == pytest.approx([0.002, 0.001, 0.003])
    assert stands(t, np.zeros(10, dtype=bool))[0].size == 0


def test_the_via_form_takes_the_via_points_just_before_the_heaviest_events(walk):
    _, traj, spans = walk  # cycle 2 s from 2.0 s, via points every 0.1 s or so
    cycle = gait_cycle(spans)
    phases = np.round(np.mod(traj.times[(traj.times >= 2.0) & (traj.times < 10.0)] - 2.0, 2.0), 9)
    # events in every cycle just after two phases, a heavier one and a lighter one, and one
    # before the cycles start (ignored)
    heavy, light = float(phases[3]), float(phases[7])
    events = [2.0 + c * 2.0 + p + 0.001 for c in range(4) for p in (heavy, light)] + [0.5]
    weights = [0.010, 0.002] * 4 + [1.0]
    form = via_form(spans, traj.times, np.array(events), np.array(weights), 1)
    assert form.kind == "via" and form.cycle == cycle and form.points == (heavy,)
    two = via_form(spans, traj.times, np.array(events), np.array(weights), 2)
    assert two.points == (heavy, light) and "2 via points of the 2 s cycle" in two.describe()
    # four asked, two phases with events: the other two are the heavier one's neighbours
    four = via_form(spans, traj.times, np.array(events), np.array(weights), 4)
    assert four.points == (float(phases[2]), heavy, float(phases[4]), light), four.points
    assert "4 via points of the 2 s cycle" in four.describe()
    with pytest.raises(ValueError, match="no episode or edge stand"):
        via_form(spans, traj.times, np.array([0.5]), np.array([1.0]), 4)
    with pytest.raises(ValueError, match="no repeating pattern"):
        via_form(spans[:2], traj.times, np.array(events), np.array(weights), 4)


def test_a_via_parameter_moves_its_via_point_of_every_cycle_and_nothing_else(walk):
    motion, traj, spans = walk
    cycle = gait_cycle(spans)
    point = float(np.round(np.mod(traj.times[traj.times >= 2.0][3] - 2.0, 2.0), 9))
    form = CurveForm("via", cycle=cycle, points=(point,))
    curves = OffsetCurves(traj, ("back_1",), form, 1, motion.robot)
    moved = curves.applied(np.array([0.01, 0.5]))[:, 0]  # the lean (0.5) does nothing in this form
    at = np.isclose(np.mod(traj.times - 2.0, 2.0), point, atol=1e-6)
    assert at.sum() >= 4  # the via point of each of the 4 cycles (and any of the same phase outside)
    assert moved[at] == pytest.approx(0.01 * ramp(traj.times[at]))
    assert np.all(moved[~at] == 0.0)
