"""The robots as data (sim.robots): the registry, a motion's robot, and a motion refused by a
robot that lacks its joints, from the file to the command line and the API."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Collection
from pathlib import Path

import numpy as np
import pytest

from sim.checks import SpecError
from sim.errors import MotionError
from sim.experiments import preset, presets
from sim.motion import Motion, Sequence, motion_to_bytes, parse_motion, read_motion
from sim.robots import ROBOT_NAMES, all_joint_names, robot_spec
from sim.spec import RunSpec

ROOT = Path(__file__).resolve().parents[1]


def _hold(robot: str, seconds: float = 1.0) -> Motion:
    spec = robot_spec(robot)
    q0 = spec.pose()
    values = {n: (float(q0[k]), float(q0[k])) for k, n in enumerate(spec.joint_names)}
    return Motion(spec.joint_names, (Sequence.explicit("HOLD", (seconds / 2, seconds), values),), robot=robot)


def test_the_registry_names_both_robots_and_refuses_others():
    assert ROBOT_NAMES == ("qrio", "hoap2")
    assert robot_spec(None) is robot_spec("qrio")
    assert (robot_spec("qrio").n_joints, robot_spec("hoap2").n_joints) == (22, 25)
    with pytest.raises(ValueError, match="unknown robot 'asimo'; robots are qrio, hoap2"):
        robot_spec("asimo")


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_a_description_is_consistent_with_its_model(robot):
    from sim.robot import Robot

    spec = robot_spec(robot)
    loaded = Robot.load(0.0, robot)
    model = loaded.model
    assert [model.actuator(k).name for k in range(model.nu)] == list(spec.joint_names)
    for j in spec.joints:
        assert np.allclose(model.jnt_range[model.joint(j.name).id], (j.lower, j.upper))
    assert model.body(spec.trunk).id == loaded.trunk and model.body(spec.base).id == loaded.base
    assert abs(model.opt.timestep - spec.timestep) < 1e-15
    assert all(lo <= spec.pose()[k] <= hi for k, (lo, hi) in enumerate(zip(spec.lower, spec.upper)))
    for role in ("torso", "torso_pitch", "hip_rolls", "head"):
        assert set(spec.role(role)) <= set(spec.joint_names)
    if spec.presets is not None:  # a robot may have no presets (tests/data/toyrobot)
        assert presets(robot)["exp2"].joints == spec.role("torso_pitch") + spec.role("hip_rolls")


def test_a_motion_names_its_robot_in_global_def_and_qrio_files_stay_plain():
    hoap = _hold("hoap2")
    raw = motion_to_bytes(hoap)
    assert b'<GLOBAL_DEF robot="hoap2">' in raw
    back = parse_motion(raw)
    assert back == hoap and back.robot == "hoap2"
    assert b"robot=" not in motion_to_bytes(_hold("qrio"))
    assert read_motion(ROOT / "motions" / "walk.xml").robot == "qrio"  # absent means QRIO


def test_a_qrio_motion_given_to_hoap2_is_refused_naming_the_joint_and_the_robot():
    with pytest.raises(MotionError, match=r"DEFINE: unknown joint 'back_2' for robot hoap2"):
        read_motion(ROOT / "motions" / "walk.xml", robot="hoap2")
    with pytest.raises(MotionError, match="the motion is for robot hoap2, not qrio"):
        parse_motion(motion_to_bytes(_hold("hoap2")), robot="qrio")
    with pytest.raises(MotionError, match="unknown robot 'asimo'"):
        parse_motion(motion_to_bytes(_hold("qrio")).replace(b"<GLOBAL_DEF>", b'<GLOBAL_DEF robot="asimo">'))


def test_a_value_outside_hoap2s_limits_is_refused_naming_the_joint():
    # 2.5 rad is within QRIO's knee range (-0.2, 2.5) but beyond HOAP-2's (-0.0175, 2.2689)
    motion = _hold("hoap2")
    seq = motion.sequences[0]
    with pytest.raises(MotionError, match=r"JOINT 'left_knee': value 2.5 at via point 1 is outside "
                                          r"the limits \[-0.01745\d*, 2.26893\] rad"):
        motion.with_point(seq.id, "left_knee", 1, value=2.5)


def test_a_run_spec_names_its_robot_and_checks_the_joints_against_it():
    spec = preset("exp1", "hoap2").spec()
    assert (spec.robot, spec.settings.joints) == ("hoap2", ("back_1",))
    assert RunSpec.from_dict(spec.to_dict()) == spec
    assert RunSpec.from_dict({"motion": "walk"}).robot == "qrio"  # records before robots were data
    with pytest.raises(SpecError, match="joints: 'back_2' is not a joint of robot hoap2"):
        RunSpec(motion="walk", robot="hoap2")  # the default joints are QRIO's torso
    with pytest.raises(SpecError, match="robot: unknown robot 'asimo'"):
        RunSpec(motion="walk", robot="asimo")


def test_the_runner_plays_a_motion_on_its_own_robot():
    from sim.robot import Robot
    from sim.runner import run

    result = run(_hold("hoap2", 0.5))
    assert result.trace.q_actual.shape[1] == 25 and result.trace.robot == "hoap2"
    assert not result.summary.fell
    with pytest.raises(ValueError, match="the motion is for robot hoap2, the loaded robot is qrio"):
        run(_hold("hoap2", 0.5), robot=Robot.load())


def test_the_command_line_refuses_a_qrio_motion_for_hoap2_in_one_line():
    out = subprocess.run([sys.executable, "-m", "app", "run", str(ROOT / "motions" / "walk.xml"),
                          "--robot", "hoap2"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown joint 'back_2' for robot hoap2" in lines[0]


def test_a_trace_names_its_robots_joints(tmp_path):
    from sim.runner import run
    from sim.trace_io import write_trace_csv

    write_trace_csv(run(_hold("hoap2", 0.2)).trace, tmp_path / "t.csv")
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    assert "actual_left_hand_1" in header and "actual_back_2" not in header
    assert sum(c.startswith("actual_") for c in header) == 25


# Where a robot's name may still be written outside sim/robots, and why. Anything else takes
# sim.robots.DEFAULT_ROBOT or the name the run specification carries.
NAMED_ROBOTS_ALLOWED = {
    "app/bounds.py": "the API probe switches the session between the two robots",
}

# Where a joint's name may still be written outside sim/robots, and why. Anything else reads the
# joints from the robot's description (its table, its roles).
NAMED_JOINTS_ALLOWED = {
    "app/bounds.py": "the API probe drives the server from outside with QRIO's joint names, as a client would",
    "app/load.py": "the load test's pipeline job corrects QRIO's elbows, which cannot help, so every "
                   "iteration runs",
}


def _names_written(path: Path, names: Collection[str]) -> list[int]:
    """Lines of ``path`` with a string literal that is exactly one of ``names``."""
    import ast
    import io
    import tokenize

    lines = []
    for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
        if tok.type == tokenize.STRING:
            try:
                value = ast.literal_eval(tok.string)
            except (ValueError, SyntaxError):  # an f-string part
                continue
            if value in names:
                lines.append(tok.start[0])
    return lines


def _written_outside_sim_robots(names: Collection[str], allowed: Collection[str]) -> dict[str, list[int]]:
    """File -> lines naming one of ``names``, in sim/, app/ and web/ outside sim/robots and ``allowed``."""
    found = {}
    for package in ("sim", "app", "web"):
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel.startswith("sim/robots/") or rel in allowed:
                continue
            if lines := _names_written(path, names):
                found[rel] = lines
    return found


def test_no_robot_is_named_in_code_outside_sim_robots_but_where_listed():
    found = _written_outside_sim_robots(ROBOT_NAMES, NAMED_ROBOTS_ALLOWED)
    assert not found, f"robot names written outside sim/robots (use sim.robots.DEFAULT_ROBOT or the spec's robot): {found}"
    for rel in NAMED_ROBOTS_ALLOWED:  # the list shrinks as the names go
        assert _names_written(ROOT / rel, ROBOT_NAMES), f"{rel} names no robot any more: take it off the list"


def test_no_joint_of_any_robot_is_named_in_code_outside_sim_robots_but_where_listed():
    joints = all_joint_names()
    found = _written_outside_sim_robots(joints, NAMED_JOINTS_ALLOWED)
    assert not found, f"joint names written outside sim/robots (read the robot's table or roles): {found}"
    for rel in NAMED_JOINTS_ALLOWED:  # the list shrinks as the names go
        assert _names_written(ROOT / rel, joints), f"{rel} names no joint any more: take it off the list"
