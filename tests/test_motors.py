"""sim.motors: the motors as Webots drives them, on the real models."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from sim.motion import Motion, Sequence
from sim.motors import Motor, Servo, ideal_response, speed_peak
from sim.robot import Robot
from sim.robots import robot_spec
from sim.runner import run

HOAP2 = robot_spec("hoap2")


def _hanging(robot: str = "hoap2") -> mujoco.MjModel:
    """The robot's real model with its base fixed 0.6 m up (the legs swing free)."""
    spec = mujoco.MjSpec.from_file(str(robot_spec(robot).model_path))
    spec.delete(spec.joint("root"))
    spec.body("waist").pos = [0, 0, 0.6]
    return spec.compile()


def _step_response(model: mujoco.MjModel, joint: str, step: float, seconds: float = 0.6):
    """A step of ``step`` [rad] on ``joint`` from the initial pose (held 1 s first): the joint's
    position after each 1 ms step, and Webots' rule from where it started."""
    rs = HOAP2
    d = mujoco.MjData(model)
    q0 = rs.pose()
    adr = np.array([model.jnt_qposadr[model.joint(n).id] for n in rs.joint_names])
    d.qpos[adr] = q0
    d.ctrl[:] = q0
    mujoco.mj_forward(model, d)
    for _ in range(1000):
        mujoco.mj_step(model, d)
    k = rs.index[joint]
    start = float(d.qpos[adr[k]])
    n = int(round(seconds / model.opt.timestep))
    target = np.tile(q0, (n, 1))
    target[:, k] += step
    ctrl = Servo(rs.motor_array("p"), rs.motor_array("max_velocity"), q0, model.opt.timestep).references(target)
    q = np.empty(n)
    for i in range(n):
        d.ctrl[:] = ctrl[i]
        mujoco.mj_step(model, d)
        q[i] = d.qpos[adr[k]]
    motor = rs.motors[joint]
    return q, ideal_response(target[:, k], motor.p, motor.max_velocity, start, model.opt.timestep)


@pytest.mark.parametrize("joint, step", [("left_knee", 0.8), ("left_knee", 0.1), ("left_elbow", 0.3),
                                         ("left_shoulder_1", -1.0)])
def test_hoap2_step_response_follows_webots_rule_within_5_percent(joint, step):
    """Webots: speed = 10 x error, capped at 5 rad/s. The 0.8 rad knee step runs at the cap for
    60 ms, then closes the last 0.5 rad exponentially (0.1 s); the others are smaller or slower.
    Measured: 1.4 %, 0.5 %, 0.5 %, 1.4 % of the step at worst."""
    q, rule = _step_response(_hanging(), joint, step)
    error = np.max(np.abs(q - rule)) / abs(step)
    assert error < 0.05, f"{joint}: {100 * error:.1f} % of the step"
    # it did move as the rule says: the cap, then the lag
    speed = np.abs(np.diff(q)) / 0.001
    assert speed.max() < HOAP2.motors[joint].max_velocity * 1.08
    assert abs(q[99] - rule[99]) < 0.05 * abs(step)


def test_servo_reference_is_the_target_itself_within_the_band():
    """|target - r| <= maxVelocity / P: the control is the target, bit for bit (QRIO's targets
    under 10 rad/s are commanded exactly as before the motors)."""
    rng = np.random.default_rng(3)
    targets = np.cumsum(rng.normal(0.0, 0.002, size=(2000, 4)), axis=0)  # ~2 rad/s steps
    servo = Servo(np.full(4, 100.0), np.full(4, 10.0), targets[0], 0.001)
    assert np.array_equal(servo.references(targets), targets)
    # beyond the band: r +- band, and r moves at the cap
    jump = np.zeros((50, 1))
    jump[1:] = 1.0
    servo = Servo(np.array([10.0]), np.array([5.0]), jump[0], 0.001)
    ref = servo.references(jump)
    assert ref[1, 0] == pytest.approx(0.5) and ref[11, 0] == pytest.approx(0.05 + 0.5)
    assert servo.r[0] == pytest.approx(50 * 0.005 - 0.005)


def test_step_by_step_and_whole_sequence_give_the_same_controls():
    rng = np.random.default_rng(5)
    targets = np.cumsum(rng.normal(0.0, 0.02, size=(500, 25)), axis=0)
    whole = Servo(HOAP2.motor_array("p"), HOAP2.motor_array("max_velocity"), targets[0], 0.001).references(targets)
    one = Servo(HOAP2.motor_array("p"), HOAP2.motor_array("max_velocity"), targets[0], 0.001)
    assert np.array_equal(whole, np.array([one.step(x) for x in targets]))


def test_models_carry_the_motors():
    for name in ("hoap2", "qrio"):
        spec = robot_spec(name)
        model = Robot.load(0.0, name).model
        for k, joint in enumerate(spec.joints):
            m = spec.motors[joint.name]
            assert model.actuator_gainprm[k, 0] == pytest.approx(m.p * m.kv)
            assert model.actuator_biasprm[k, 2] == pytest.approx(-m.kv)
            assert model.actuator_forcerange[k].tolist() == pytest.approx([-m.max_torque, m.max_torque])
            lo, hi = model.actuator_ctrlrange[k]
            assert lo == pytest.approx(joint.lower - m.band, abs=1e-5)
            assert hi == pytest.approx(joint.upper + m.band, abs=1e-5)
    assert HOAP2.motors["left_knee"] == Motor(p=10.0, max_velocity=5.0, max_torque=9.0, kv=30.0)
    assert robot_spec("qrio").motors["left_knee"] == Motor(p=100.0, max_velocity=10.0, max_torque=8.0, kv=3.0)
    with pytest.raises(ValueError, match="max_velocity must be a finite number > 0"):
        Motor(p=10.0, max_velocity=0.0, max_torque=9.0, kv=30.0)


def _fast_motion() -> Motion:
    """HOAP-2's left elbow commanded 0.6 rad in 40 ms (15 rad/s) and back."""
    e0 = float(HOAP2.pose()[HOAP2.index["left_elbow"]])
    seq = Sequence.explicit("FAST", (0.5, 0.54, 0.58, 1.5), {"left_elbow": (e0, e0 - 0.6, e0, e0)})
    return Motion(("left_elbow",), (seq,), robot="hoap2", interp="linear")


def test_a_joint_commanded_faster_than_its_motor_is_reported_and_follows_no_faster():
    motion = _fast_motion()
    rollout = run(motion, engine="rollout")
    step = run(motion, engine="step")
    s = rollout.summary
    assert s.peak_speed_joint == "left_elbow" and s.over_speed_joints == 1
    assert s.peak_speed_rad_s == pytest.approx(15.0, rel=1e-6) and 0.5 <= s.peak_speed_t_s < 0.58
    # the motor lags: never over 5 rad/s (a few percent for the servo's own dynamics)
    k = HOAP2.index["left_elbow"]
    actual = np.abs(np.diff(rollout.trace.q_actual[:, k])) / 0.001
    assert actual.max() < 5.0 * 1.08 and actual.max() > 4.5
    assert np.abs(rollout.trace.q_actual[:, k] - rollout.trace.q_target[:, k]).max() > 0.3
    # both engines step the same controls: bit for bit
    assert np.array_equal(rollout.trace.q_actual, step.trace.q_actual)
    assert rollout.summary == step.summary


def test_speed_peak_names_joint_time_and_speed():
    t = np.arange(5) * 0.01
    q = np.zeros((5, 2))
    q[3, 1] = 0.2  # 20 rad/s into step 3, back out after it
    peak = speed_peak(t, q, ("a", "b"), np.array([5.0, 10.0]))
    assert (peak.joint, peak.t_s, peak.speed_rad_s, peak.over_joints, peak.over_steps) == ("b", 0.02, 20.0, 1, 2)
    assert "over its limit 10 rad/s" in peak.line()
    assert not speed_peak(t, q * 0.1, ("a", "b"), np.array([5.0, 10.0])).over


MOTIONS = Path(__file__).resolve().parents[1] / "motions"


@pytest.mark.parametrize("name", sorted(str(p.relative_to(MOTIONS)) for p in MOTIONS.rglob("*.xml")))
def test_no_shipped_motion_commands_a_joint_beyond_its_motor(name):
    """Played as it records (HOAP-2's walks: linear; the others: simple), every shipped motion
    of both robots stays within its robot's maxVelocity (QRIO 10, HOAP-2 5 rad/s)."""
    from sim.motion import read_motion
    from sim.runner import RunConfig, motion_targets

    motion = read_motion(MOTIONS / name)
    spec = robot_spec(motion.robot)
    t, q = motion_targets(motion, RunConfig(interp=motion.interp or "simple"), 0.001)
    peak = speed_peak(t, q, spec.joint_names, spec.motor_array("max_velocity"))
    assert not peak.over, peak.line()
