"""The open-loop engine (sim.engine) against the per-step reference, on the real robot and physics."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from sim.engine import geometry
from sim.engine.batch import run_batch
from sim.engine.rollout import CHUNK_STEPS, chunks
from sim.environment import Environment, Push
from sim.errors import Diverged
from sim.motion import parse_motion, read_motion
from sim.runner import RunConfig, run
from tests import support_reference as support
from tests.test_api_support import hold_motion

CASES = {
    "walk": ("walk.xml", Environment()),
    "sway": ("sway.xml", Environment()),
    "wind": ("walk.xml", Environment(wind=(-1.5, 0.5, 0.0))),
    "fall": ("walk.xml", Environment(wind=(-6.0, 0.0, 0.0))),
    "slope": ("walk.xml", Environment(slope=0.063)),
    "push": ("walk.xml", Environment(wind=(-0.5, 0.0, 0.0), pushes=(Push(2.0, "body", (-8.0, 3.0, 0.0), 0.3),
                                                                   Push(5.0, "left_shank", (0.0, 5.0, 0.0), 0.1)))),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_rollout_engine_gives_the_per_step_engines_run(case, motions_dir):
    name, env = CASES[case]
    motion = read_motion(motions_dir / name)
    config = RunConfig(environment=env)
    ref = run(motion, config, engine="step")
    fast = run(motion, config)  # auto: the rollout for an open-loop run
    assert (ref.engine, fast.engine) == ("step", "rollout")
    a, b = ref.trace, fast.trace
    # the physics is the same, bit for bit; the flags at every step
    for name_ in ("t", "q_target", "q_actual", "base", "flat", "flag", "edge", "foot_force"):
        assert np.array_equal(getattr(a, name_), getattr(b, name_)), name_
    assert np.array_equal(ref.end_qpos, fast.end_qpos)
    assert np.allclose(a.cop, b.cop, atol=1e-9, rtol=0, equal_nan=True)
    # the rest sums the same terms in another order: equal to rounding
    for name_ in ("zmp", "zmp_simple", "com", "margin", "fzmp", "fzmp_margin", "correction", "trunk"):
        assert np.allclose(getattr(a, name_), getattr(b, name_), atol=1e-12, rtol=0, equal_nan=True), name_
    assert np.allclose(a.sole_tilt, b.sole_tilt, atol=1e-9, rtol=0)
    for pa, pb in ((a.polygon, b.polygon), (a.flat_polygon, b.flat_polygon)):
        assert np.array_equal(pa.count, pb.count)  # as many steps, each with as many vertices
        inside = np.arange(pa.coords.shape[1]) < pa.count[:, None]
        assert np.allclose(pa.coords[inside], pb.coords[inside], atol=1e-12, rtol=0)
    assert ref.summary == fast.summary
    if case in ("fall", "slope", "push"):  # the walk falls on the 0.063 rad slope (exp3's regular run)
        assert fast.summary.fell and fast.summary.steps < len(motion_steps(motion))
    else:
        assert not fast.summary.fell


def motion_steps(motion):
    from sim.runner import motion_targets

    return motion_targets(motion, RunConfig(), 0.001)[0]


def test_the_runner_chooses_the_per_step_engine_for_closed_loops_and_the_air():
    motion = parse_motion(hold_motion(0.3), source="hold")

    class Pass:
        def command(self, step, t, q_target):
            return q_target

        def observe(self, step, t, record, data):
            pass

    assert run(motion, controller=Pass()).engine == "step"
    aero = RunConfig(environment=Environment(wind=(-5.0, 0.0, 0.0), wind_mode="aero"))
    assert run(motion, aero).engine == "step"
    with pytest.raises(ValueError, match="open-loop runs only"):
        run(motion, controller=Pass(), engine="rollout")
    with pytest.raises(ValueError, match="engine"):
        run(motion, engine="fast")


def test_the_rollout_monitor_sees_the_first_step_and_every_chunks_last():
    motion = parse_motion(hold_motion(0.6), source="hold")
    seen = []

    class Watch:
        def __call__(self, step, t, record, data):
            seen.append((step, t, record, data.qpos.copy()))

        def end(self, step, t, record, data):
            seen.append(("end", step))

    res = run(motion, monitor=Watch())
    n = res.summary.steps
    steps = [s for s, *_ in seen[:-1]]
    assert steps == [0] + list(range(CHUNK_STEPS - 1, n - 1, CHUNK_STEPS)) + [n - 1]
    assert seen[-1] == ("end", n - 1)
    tr = res.trace
    for step, t, record, qpos in seen[:-1]:
        assert t == tr.t[step] and record.zmp == tuple(tr.zmp[step]) and record.flag == tr.flag[step]
        assert record.polygon == tr.polygon[step]
        after = res.end_qpos if step == n - 1 else np.concatenate((tr.base[step + 1], tr.q_actual[step + 1]))
        assert np.array_equal(qpos[:7], after[:7])  # the state after the step, as the stepper shows it


def test_rollout_reports_a_divergence_with_its_time():
    # a hinge driven by a position servo far too stiff for its step: MuJoCo warns and gives up
    model = mujoco.MjModel.from_xml_string("""
    <mujoco><option timestep="0.01"/>
      <worldbody><body><joint name="j" type="hinge" damping="0"/><geom size="0.01" mass="1e-9"/></body></worldbody>
      <actuator><position joint="j" kp="1e30"/></actuator></mujoco>""")
    data = mujoco.MjData(model)
    ctrl = np.ones((500, 1))
    with pytest.raises(Diverged, match=r"diverged at t = \d+\.\d{3} s"):
        for _ in chunks(model, data, ctrl, chunk=100):
            pass


def test_the_compiled_geometry_is_sim_supports_own():
    rng = np.random.default_rng(7)
    for trial in range(400):
        k = int(rng.integers(0, 9))
        pts = rng.normal(scale=0.05, size=(k, 2))
        if trial % 4 == 0 and k >= 3:  # collinear and repeated points, as a sole on its edge gives
            pts[:, 1] = 0.3 * pts[:, 0]
            pts[-1] = pts[0]
        px, py = pts[:, 0].copy(), pts[:, 1].copy()
        hx, hy = np.zeros(8), np.zeros(8)
        m = geometry.hull(px, py, k, hx, hy)
        ref = support.convex_hull_of([tuple(p) for p in pts.tolist()])
        assert tuple(zip(hx[:m].tolist(), hy[:m].tolist())) == ref
        assert geometry.spans_area(px, py, k) == support.spans_area([tuple(p) for p in pts.tolist()])
        q = rng.normal(scale=0.08, size=2)
        d, qx, qy, found = geometry.margin(q[0], q[1], hx, hy, m)
        ref_d, ref_q = support.margin((float(q[0]), float(q[1])), ref)
        if m == 1:  # C's hypot and CPython's may differ in the last digit
            assert math.isclose(d, ref_d, rel_tol=1e-15)
        else:
            assert d == ref_d or (math.isinf(d) and math.isinf(ref_d))
        assert (ref_q is None and not found) or (qx, qy) == ref_q


def test_a_batch_gives_each_runs_own_result_whatever_the_threads(motions_dir):
    motion = parse_motion(hold_motion(0.4), source="hold")
    items = [(motion, RunConfig(environment=Environment(wind=(-w, 0.0, 0.0)))) for w in (0.0, 2.0, 4.0)]
    items.append((motion, RunConfig(environment=Environment(slope=0.03))))
    one = run_batch(items, threads=1)
    two = run_batch(items, threads=2)
    for a, b, (m, c) in zip(one, two, items):
        alone = run(m, c)
        assert a.summary == b.summary == alone.summary
        assert np.array_equal(a.trace.q_actual, b.trace.q_actual) and np.array_equal(a.trace.q_actual, alone.trace.q_actual)
    # the winds differ, so do the runs
    assert not np.array_equal(one[0].trace.zmp, one[2].trace.zmp)
    with pytest.raises(TypeError, match="item 0"):
        run_batch([("walk.xml", RunConfig())])
    with pytest.raises(ValueError, match="threads"):
        run_batch(items, threads=0)


def test_a_push_moves_the_flying_robots_centre_of_mass_by_its_impulse(robot):
    """Free flight (the robot 1 m above the floor): only the push changes the horizontal momentum."""
    from sim.engine.forces import external_forces, push_steps
    from sim.sensors import SensorLayout

    model = robot.model
    data = mujoco.MjData(model)
    robot.place(data, np.array(robot_initial()))
    data.qpos[2] += 1.0
    mujoco.mj_forward(model, data)
    env = Environment(pushes=(Push(0.05, "body", (12.0, -6.0, 0.0), 0.04),))
    pushes = push_steps(model, env, 0.001)
    assert (pushes[0].first, pushes[0].stop) == (50, 90)  # 40 steps of 1 ms

    def xfrc(start, stop):
        rows = np.zeros((stop - start, model.nbody, 6))
        rows[..., :3] = external_forces(model, robot.trunk, np.zeros(3), pushes, start, stop - start)
        return rows

    ctrl = np.repeat(data.ctrl[None].copy(), 150, axis=0)
    com = np.concatenate([SensorLayout.of(model).get(c.sensordata, "com") for c in chunks(model, data, ctrl, xfrc=xfrc)])
    vel = np.diff(com, axis=0) / 0.001  # the CoM's velocity between step starts
    mass = float(model.body_mass[1:].sum())
    dv = vel[120] - vel[20]  # well after against well before the push
    expected = np.array((12.0, -6.0)) * 0.04 / mass
    assert np.allclose(dv[:2], expected, rtol=0.02, atol=0)


def robot_initial():
    from sim.robot import initial_pose

    return initial_pose()


def test_the_compiled_line_test_is_sim_supports_own():
    """Both engines call bearing contacts within ``line_tol`` of one line an edge, alike."""
    rng = np.random.default_rng(11)
    for trial in range(400):
        k = int(rng.integers(1, 9))
        pts = rng.normal(scale=0.04, size=(k, 2))
        if trial % 2 == 0:  # nearly on a line: a heel line, up to ~1.5 mm off it
            pts[:, 1] = 0.2 * pts[:, 0] + rng.uniform(-1.5e-3, 1.5e-3, size=k)
        px, py = pts[:, 0].copy(), pts[:, 1].copy()
        ref = [tuple(p) for p in pts.tolist()]
        hx, hy = np.zeros(8), np.zeros(8)
        m = geometry.hull(px, py, k, hx, hy)
        # C's hypot and CPython's may differ in the last digit
        assert math.isclose(geometry.width(hx, hy, m), support.width(support.convex_hull_of(ref)), rel_tol=1e-14)
        for tol in (0.0, 0.0005, 0.001):
            assert geometry.on_line(px, py, k, tol) == support.on_line(ref, tol)
