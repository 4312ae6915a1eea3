"""Webots .motion import/export (sim.motion.webots) and ``counterbalance convert``: real files."""

from __future__ import annotations

import argparse
import bisect
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.errors import MotionError
from sim.motion import Motion, PlayItem, Sequence, read_motion, write_motion
from sim.motion.safe_input import MAX_FILE_BYTES
from sim.motion.webots import WEBOTS_SEQ_ID, parse_webots_motion, read_webots_motion
from sim.motion.webots_export import EXPORT_TOLERANCE, webots_motion_bytes, write_webots_motion
from sim.motion.webots_format import MAX_LINE_BYTES
from sim.robots import robot_spec

ROOT = Path(__file__).resolve().parents[1]
MOTIONS = ROOT / "motions"

QRIO = robot_spec("qrio")
Q0 = QRIO.pose()

HAND_WRITTEN = """\
#WEBOTS_MOTION,V1.0,left_knee,right_knee,neck
00:00:000,Crouch,0.7,*,0.2
00:00:040,Pose2,0.9,0.8,*
00:01:040,Look,*,*,-0.3
"""


def _write(tmp_path: Path, text: str | bytes, name: str = "in.motion") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def _keyframes(motion: Motion):
    return motion.keyframes(robot_spec(motion.robot).pose())


# --------------------------------------------------------------------------------------------
# Webots' own rules, written here from motion.c (motion_check_file / motion_load /
# motion_compute_joint_pos / motion_play_step), independent of sim.motion.webots: what Webots
# would command at every 1 ms step of a file.


def _str_to_time(token: str) -> int:
    parts = [int(p) for p in token.split(":")]
    parts = [0] * (3 - len(parts)) + parts
    return parts[0] * 60000 + parts[1] * 1000 + parts[2]


def _webots_load(text: str) -> tuple[list[str], list[int], list[list[float | None]]]:
    lines = text.split("\n")
    header = [f for f in re.split("[,\r]", lines[0]) if f]
    assert header[:2] == ["#WEBOTS_MOTION", "V1.0"]
    times, pos = [], []
    for line in lines[1:]:
        fields = [f for f in re.split("[,\r]", line) if f]
        if not fields:
            break
        times.append(_str_to_time(fields[0]))
        pos.append([None if f == "*" else float(f) for f in fields[2:]])
    return header[2:], times, pos


def _webots_play(text: str, initial: dict[str, float], steps: int) -> dict[str, np.ndarray]:
    """Motor -> (steps,) the target Webots holds in each 1 ms step of playing ``text`` from
    elapsed 0 (``initial``: the targets before the motion, the world's motor positions)."""
    names, times, pos = _webots_load(text)
    last = len(times) - 1

    def compute(elapsed: int, j: int) -> float | None:
        if elapsed <= times[0]:
            return pos[0][j]
        if elapsed >= times[last]:
            return pos[last][j]
        # motion.c scans for the first (a, b) with times[a] <= elapsed <= times[b]: b is the
        # first time >= elapsed
        b = bisect.bisect_left(times, elapsed)
        a = b - 1
        if pos[a][j] is None or pos[b][j] is None:
            return None
        return pos[a][j] + (elapsed - times[a]) * (pos[b][j] - pos[a][j]) / (times[b] - times[a])

    targets = dict(initial)
    out = {m: np.empty(steps) for m in targets}
    elapsed, playing = 0, True
    for step in range(steps):
        if playing:  # motion_play_step: actuate at the elapsed time, then advance it
            for j, name in enumerate(names):
                p = compute(elapsed, j)
                if p is not None:
                    targets[name] = p
            if elapsed >= times[last]:
                playing = False
            else:
                elapsed += 1
        for m in out:
            out[m][step] = targets[m]
    return out


def _ours(motion: Motion, interp: str) -> tuple[np.ndarray, np.ndarray]:
    from sim.runner import RunConfig, motion_targets

    return motion_targets(motion, RunConfig(interp=interp), 0.001)


def _played_alike(motion: Motion, data: bytes, interp: str) -> float:
    """Largest difference [rad] between what Webots commands playing ``data`` and what we
    command playing ``motion`` with ``interp``, every motor and step (the world starts the robot
    in our initial pose)."""
    spec = robot_spec(motion.robot)
    t, q_t = _ours(motion, interp)
    q0 = spec.pose()
    initial = {spec.webots_motors[j]: float(q0[k]) for k, j in enumerate(spec.joint_names)}
    webots = _webots_play(data.decode(), initial, len(t))
    assert set(webots) == {spec.webots_motors[j] for j in spec.joint_names}
    return max(float(np.max(np.abs(webots[spec.webots_motors[j]] - q_t[:, k])))
               for k, j in enumerate(spec.joint_names))


# --------------------------------------------------------------------------------------------
# Import: the poses as Webots plays them (linear, '*' not commanded)


def test_hand_written_file_gives_start_pose_via_points_and_keeps_stars(tmp_path):
    path = _write(tmp_path, HAND_WRITTEN)
    m = read_webots_motion(path)
    assert m.robot == "qrio"  # detected: the header's motors are QRIO's (identity map)
    assert m.interp == "linear"  # it plays as Webots plays it
    assert m.joints == ("left_knee", "right_knee", "neck")
    # pose at 00:00:000 -> START_POSE of every header joint, '*' kept (None)
    assert dict(m.start_pose) == {"left_knee": 0.7, "right_knee": None, "neck": 0.2}
    (seq,) = m.sequences
    assert seq.id == WEBOTS_SEQ_ID and seq.time_type == "explicit"
    assert seq.times == (0.04, 1.04)
    assert "in.motion" in seq.comment and "Webots" in seq.comment
    assert dict(seq.values) == {"left_knee": (0.9, None), "right_knee": (0.8, None), "neck": (None, -0.3)}
    kf = _keyframes(m)
    assert kf.times.tolist() == [0.0, 0.04, 1.04]
    rk, nk, lk = (QRIO.index[j] for j in ("right_knee", "neck", "left_knee"))
    # a '*' holds the value before it (the initial pose at t = 0) and is marked not commanded
    assert kf.q[:, rk].tolist() == [float(Q0[rk]), 0.8, 0.8]
    assert kf.commanded[:, rk].tolist() == [False, True, False]
    assert kf.commanded[:, nk].tolist() == [True, False, True]
    # joints the header does not name are not in the motion; they keep the initial pose
    assert "left_hip_2" not in m.joints
    assert np.all(kf.q[:, QRIO.index["left_hip_2"]] == Q0[QRIO.index["left_hip_2"]])
    # played linear with Webots' rule: the right knee is commanded only 0.04 s..? never between
    # two poses both numeric... (0 -> 40 ms: '*' at 0, not commanded: the initial pose held)
    t, q_t = _ours(m, "linear")
    at = {ms: q_t[ms] for ms in (0, 20, 40, 540, 1040, 1500)}
    assert at[20][rk] == Q0[rk] and at[40][rk] == Q0[rk]  # segment 0-40 ms has a '*' end
    assert at[540][rk] == Q0[rk]  # 40-1040 ms has a '*' end: still not commanded
    assert at[1500][rk] == Q0[rk]  # after the last pose, a '*' there commands nothing
    assert at[20][lk] == pytest.approx(0.8) and at[540][lk] == 0.9  # linear, then held
    assert at[540][nk] == 0.2 and at[1040][nk] == -0.3  # the neck jumps at its next number


def test_first_pose_after_zero_is_held_from_the_start_as_webots_holds_it():
    m = parse_webots_motion("#WEBOTS_MOTION,V1.0,left_knee,neck\n00:00:213,Pose1,*,0.5\n"
                            "00:00:266,Pose2,0.7,0.4\n")
    assert dict(m.start_pose) == {"left_knee": None, "neck": 0.5}
    (seq,) = m.sequences
    assert seq.times == (0.213, 0.266)
    assert dict(seq.values) == {"left_knee": (None, 0.7), "neck": (0.5, 0.4)}
    t, q_t = _ours(m, "linear")
    neck = QRIO.index["neck"]
    assert q_t[0, neck] == 0.5 and q_t[213, neck] == 0.5 and q_t[266, neck] == 0.4
    # and it exports back without a 00:00:000 pose: the same file
    assert webots_motion_bytes(m).decode().splitlines()[1].startswith("00:00:213,Pose1,*,0.5,")


def test_what_the_webots_reader_accepts():
    """motion.c: times [[min:]s:]ms, fields split at ',' and '\\r' with empty fields skipped,
    leading blanks before a number, the first blank line ending the poses."""
    text = ("#WEBOTS_MOTION,V1.0,left_knee,,neck,\r\n"
            "0,a,0.6,0.1\r\n"            # ms only
            "40,b, 0.61,,0.2\r\n"         # empty field skipped, leading blank before a number
            "1:040,c,6.2e-1,-.3\r\n"      # s:ms
            "00:01:1500,d,0.63,0.0\r\n"   # m:s:ms, fields not range-checked: 2.5 s
            "\r\n\n,\n")                  # blank lines (',' alone is blank for strtok) at the end
    m = parse_webots_motion(text)
    assert m.joints == ("left_knee", "neck")
    assert dict(m.start_pose) == {"left_knee": 0.6, "neck": 0.1}
    assert m.sequences[0].times == (0.04, 1.04, 2.5)
    assert m.sequences[0].values["left_knee"] == (0.61, 0.62, 0.63)


def test_a_motor_named_twice_plays_the_column_webots_uses():
    """Webots sets the target from every column in header order: the last one that commands
    the motor wins; '*' commands nothing."""
    text = ("#WEBOTS_MOTION,V1.0,neck,left_knee,neck\n"
            "00:00:000,a,0.1,0.5,0.3\n"
            "00:00:040,b,0.2,0.6,0.4\n"
            "00:00:080,c,*,0.7,0.5\n")
    m = parse_webots_motion(text, source="dup.motion")
    assert m.joints == ("neck", "left_knee")
    assert m.start_pose["neck"] == 0.3 and m.sequences[0].values["neck"] == (0.4, 0.5)
    assert "neck x2" in m.sequences[0].comment
    assert _played_alike(m, webots_motion_bytes(m), "linear") < 1e-12
    # a column of '*' leaves every step to the other one
    text2 = ("#WEBOTS_MOTION,V1.0,neck,neck\n00:00:000,a,0.1,*\n00:00:040,b,0.2,*\n00:00:080,c,0.3,*\n")
    m2 = parse_webots_motion(text2)
    assert m2.start_pose["neck"] == 0.1 and m2.sequences[0].values["neck"] == (0.2, 0.3)
    # the second column takes over at the last pose only: Webots plays the first column's
    # line to 0.3, then jumps to 0.6; no one column plays that
    # a mix one column cannot play is refused, naming the motor
    text3 = ("#WEBOTS_MOTION,V1.0,neck,neck\n00:00:000,a,0.1,*\n00:00:040,b,0.2,*\n00:00:080,c,0.3,0.6\n")
    with pytest.raises(MotionError, match="motor 'neck' is named 2 times.*line 4"):
        parse_webots_motion(text3)


def test_bytes_that_are_not_utf8_are_read_as_webots_reads_them():
    """Webots compares bytes: a pose name may be anything; a motor name that is not UTF-8 is an
    unknown motor."""
    m = parse_webots_motion(b"#WEBOTS_MOTION,V1.0,neck\n0,Pose\xe9,0.1\n40,\xff\xfe,0.2\n")
    assert m.sequences[0].values["neck"] == (0.2,)
    with pytest.raises(MotionError, match="unknown Webots motor .*neck"):
        parse_webots_motion(b"#WEBOTS_MOTION,V1.0,neck\xe9\n0,p,0.1\n40,q,0.2\n", robot="qrio")


# --------------------------------------------------------------------------------------------
# Export: every motor, and what Webots then commands is what we command


def test_exported_sway_names_every_motor_and_webots_commands_what_we_command():
    """HOAP-2's sway defines 8 of 25 joints: the other 17 are written at the value we hold them
    at, and Webots' straight lines between the exported poses (via points and samples of the
    simple cubic) are within EXPORT_TOLERANCE of our targets at every millisecond."""
    spec = robot_spec("hoap2")
    sway = read_motion(MOTIONS / "hoap2" / "sway.xml")
    assert len(sway.joints) == 8
    data = webots_motion_bytes(sway)
    header = data.decode().splitlines()[0].split(",")[2:]
    assert len(header) == 25 and set(header) == set(spec.webots_motors.values())
    assert header[:8] == [spec.webots_motors[j] for j in sway.joints]
    knee = header.index("lleg_joint_4")
    first = data.decode().splitlines()[1].split(",")
    assert float(first[2 + knee]) == pytest.approx(spec.pose()[spec.index["left_knee"]])  # 40 deg, not 0
    worst = _played_alike(sway, data, "simple")
    assert worst <= EXPORT_TOLERANCE + 1e-6, worst
    # the via points alone (what a linear export writes) are 19 mrad from the simple cubic
    assert _played_alike(sway, webots_motion_bytes(sway, interp="linear"), "simple") > 0.015


@pytest.mark.parametrize("name", ["walk.xml", "walk_tuned.xml", "sway.xml", "stand.xml"])
def test_shipped_qrio_motions_export_as_we_play_them(tmp_path, name):
    motion = read_motion(MOTIONS / name)
    out = tmp_path / "walk.motion"
    write_webots_motion(motion, out)
    header = out.read_text().splitlines()[0].split(",")
    assert header[:2] == ["#WEBOTS_MOTION", "V1.0"]
    assert len(header[2:]) == 22  # every motor
    assert header[2:2 + len(motion.joints)] == [QRIO.webots_motors[j] for j in motion.joints]
    assert _played_alike(motion, out.read_bytes(), "simple") <= EXPORT_TOLERANCE + 1e-6
    back = read_webots_motion(out)
    assert back.robot == motion.robot and back.interp == "linear"
    assert back.joints[:len(motion.joints)] == motion.joints and len(back.joints) == 22
    # the file read back plays (linear) what it says, and exports to the same bytes
    assert _played_alike(back, out.read_bytes(), "linear") < 1e-12
    assert webots_motion_bytes(back) == out.read_bytes()


def _same_file_poses(a: str, b: str) -> None:
    """Same times, pose count and, column by column, the same values and '*'."""
    na, ta, pa = _webots_load(a)
    nb, tb, pb = _webots_load(b)
    assert ta == tb
    for j, name in enumerate(na):
        k = nb.index(name)
        assert [row[j] for row in pa] == [row[k] for row in pb], name


# HOAP-2 files built from the structure of Webots' own (projects/robots/softbank/nao/motions:
# WipeForehead's first pose at 00:00:213 and uneven spacing, Forwards' 40 ms rows from
# 00:00:000) with '*' where a motor is left alone, and one motor named twice.
REAL_LIKE = [
    "#WEBOTS_MOTION,V1.0,rarm_joint_1,rarm_joint_2,rarm_joint_4,head_joint_1,head_joint_2\n"
    "00:00:213,Pose1,1.2,-0.3,-0.8,-0.062,*\n"
    "00:00:266,Pose2,1.1,-0.35,-0.9,-0.148,*\n"
    "00:00:320,Pose3,0.9,*,-1.1,-0.235,0.1\n"
    "00:00:453,Pose4,0.6,*,-1.5,-0.45,0.2\n"
    "00:00:986,Pose5,*,-0.6,-1.6,-0.215,0.3\n"
    "00:01:693,Pose6,1.4,-0.2,-0.5,-0.037,*\n",
    "#WEBOTS_MOTION,V1.0,lleg_joint_3,lleg_joint_4,lleg_joint_5,rleg_joint_3,rleg_joint_4,rleg_joint_5,body_joint_1\n"
    + "".join(f"00:{ms // 1000:02d}:{ms % 1000:03d},Pose{k + 1},{-0.35 - 0.01 * (k % 3)!r},"
              f"{0.7 + 0.02 * (k % 3)!r},{-0.35 - 0.01 * (k % 3)!r},-0.35,0.7,-0.35,"
              f"{'*' if k % 4 else repr(0.01 * k)}\n"
              for k, ms in enumerate(range(0, 1000, 40))),
    "#WEBOTS_MOTION,V1.0,head_joint_1,head_joint_1,larm_joint_1\n"
    "00:00:000,Pose1,0.1,0.2,*\n00:00:500,Pose2,0.3,0.4,1.2\n00:01:000,Pose3,0.5,0.6,1.4\n",
]


@pytest.mark.parametrize("text", REAL_LIKE, ids=["late-start", "walk-rows", "duplicate"])
def test_round_trip_through_figure_4_1_keeps_poses_values_and_stars(tmp_path, text):
    """.motion -> Figure 4.1 XML -> .motion: the same poses, values and '*' in the file's own
    columns (a duplicate as the one column Webots uses), the robot's other motors added at the
    value we hold them at; and Webots plays the result as we play the motion."""
    first = read_webots_motion(_write(tmp_path, text))
    xml = tmp_path / "m.xml"
    write_motion(first, xml)
    assert b'interp="linear"' in xml.read_bytes() and b" * " in xml.read_bytes()
    middle = read_motion(xml)
    assert middle == first and middle.interp == "linear"
    out = webots_motion_bytes(middle).decode()
    names, _, _ = _webots_load(out)
    assert len(names) == 25
    if "head_joint_1,head_joint_1" not in text:
        _same_file_poses(text, out)
    assert _played_alike(middle, out.encode(), "linear") < 1e-12
    assert webots_motion_bytes(read_webots_motion(_write(tmp_path, out, "again.motion"))).decode() == out


def test_values_are_written_repr_exact(tmp_path):
    values = (0.1 + 0.2, -1e-17, 2.5, -0.0, 1 / 3)
    m = Motion(("left_knee",), (Sequence.explicit("S", (0.001, 0.002, 0.5, 60.0, 119.999),
                                                  {"left_knee": values}),), interp="linear")
    back = parse_webots_motion(webots_motion_bytes(m))
    assert back.sequences[0].values["left_knee"] == values
    assert np.signbit(back.sequences[0].values["left_knee"][3])
    assert "01:59:999" in webots_motion_bytes(m).decode()


def test_repeats_are_unrolled():
    m = Motion(("neck",), (Sequence.explicit("NOD", (0.1, 0.2), {"neck": (0.3, -0.3)}),),
               (PlayItem("NOD", 3),), start_pose={"neck": 0.0}, interp="linear")
    lines = webots_motion_bytes(m).decode().splitlines()
    assert [line.split(",")[0] for line in lines[1:]] == [
        "00:00:000", "00:00:100", "00:00:200", "00:00:300", "00:00:400", "00:00:500", "00:00:600"]
    assert [float(line.split(",")[2]) for line in lines[1:]] == [0.0] + [0.3, -0.3] * 3
    assert _played_alike(m, "\n".join(lines).encode(), "linear") < 1e-12


def test_time_that_is_not_a_whole_millisecond_is_refused():
    m = Motion(("neck",), (Sequence.explicit("A", (0.5,), {"neck": (0.1,)}),
                           Sequence.explicit("FINE", (0.25, 0.2505), {"neck": (0.2, 0.3)})),
               source="fine.xml")
    with pytest.raises(MotionError) as err:
        webots_motion_bytes(m)
    msg = str(err.value)
    assert "fine.xml" in msg and "SEQ 'FINE'" in msg and "1 ms resolution" in msg
    assert "via point 1" in msg
    # within 1e-9 s of a millisecond is fine
    ok = Motion(("neck",), (Sequence.explicit("A", (0.5 + 4e-10,), {"neck": (0.1,)}),))
    assert "00:00:500" in webots_motion_bytes(ok).decode()


def test_failed_export_leaves_the_existing_file(tmp_path):
    out = tmp_path / "keep.motion"
    out.write_bytes(b"old")
    m = Motion(("neck",), (Sequence.explicit("A", (0.0005,), {"neck": (0.1,)}),))
    with pytest.raises(MotionError):
        write_webots_motion(m, out)
    assert out.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["keep.motion"]  # no temp file left
    write_webots_motion(Motion(("neck",), (Sequence.explicit("A", (0.5,), {"neck": (0.1,)}),)), out)
    assert read_webots_motion(out).sequences[0].times[-1] == 0.5


# --------------------------------------------------------------------------------------------
# Robots


def test_robot_given_names_an_unknown_motor(tmp_path):
    path = _write(tmp_path, "#WEBOTS_MOTION,V1.0,left_knee,HeadYaw\n0,p,0.1,0.2\n40,q,0.1,0.2\n")
    with pytest.raises(MotionError) as err:
        read_webots_motion(path, robot="qrio")
    msg = str(err.value)
    assert str(path) in msg and "'HeadYaw'" in msg and "robot qrio" in msg and "(line 1)" in msg
    with pytest.raises(MotionError) as err:
        read_webots_motion(path)  # detection: no robot has HeadYaw
    assert "match no robot" in str(err.value) and "(line 1)" in str(err.value)
    with pytest.raises(MotionError, match="unknown robot 'nao'"):
        read_webots_motion(path, robot="nao")


HOAP2_FILE = """\
#WEBOTS_MOTION,V1.0,lleg_joint_3,lleg_joint_4,lleg_joint_5,rarm_joint_1,body_joint_1
00:00:000,Pose1,-0.35,0.7,-0.35,*,0
00:00:500,Pose2,-0.4,0.8,-0.4,1.2,*
00:01:000,Pose3,*,0.9,*,1.3,0.1
"""


def test_hoap2_file_is_detected_and_mapped(tmp_path):
    spec = robot_spec("hoap2")
    m = read_webots_motion(_write(tmp_path, HOAP2_FILE))
    assert m.robot == "hoap2"
    assert m.joints == ("left_hip_3", "left_knee", "left_ankle_1", "right_shoulder_1", "back_1")
    assert dict(m.start_pose) == {"left_hip_3": -0.35, "left_knee": 0.7, "left_ankle_1": -0.35,
                                  "right_shoulder_1": None, "back_1": 0.0}
    assert m.sequences[0].values["left_hip_3"] == (-0.4, None)
    assert m.sequences[0].values["back_1"] == (None, 0.1)
    init = float(spec.pose()[spec.index["right_shoulder_1"]])
    assert _keyframes(m).q[0, spec.index["right_shoulder_1"]] == init
    # QRIO does not know these motors
    with pytest.raises(MotionError, match="lleg_joint_3.*robot qrio"):
        parse_webots_motion(HOAP2_FILE, robot="qrio")
    data = webots_motion_bytes(m)
    assert data.decode().splitlines()[0].startswith(HOAP2_FILE.splitlines()[0] + ",")
    _same_file_poses(HOAP2_FILE, data.decode())
    assert _played_alike(m, data, "linear") < 1e-12


def test_hoap2_shipped_motions_export_as_we_play_them(tmp_path):
    spec = robot_spec("hoap2")
    shipped = sorted((MOTIONS / spec.walk_files).glob("*.xml"))
    assert [p.name for p in shipped] == ["stand.xml", "sway.xml", "walk.xml", "walk_tuned.xml"]
    for path in shipped:
        motion = read_motion(path)
        assert motion.robot == "hoap2" and motion.interp == ("linear" if "walk" in path.name else None)
        out = tmp_path / "h.motion"
        write_webots_motion(motion, out)
        header = out.read_text().splitlines()[0].split(",")[2:]
        assert len(header) == 25 and header[:len(motion.joints)] == [spec.webots_motors[j] for j in motion.joints]
        played = motion.interp or "simple"  # the walks play linear: exported as their own via points
        assert _played_alike(motion, out.read_bytes(), played) <= EXPORT_TOLERANCE + 1e-6, path.name
        if played == "linear":
            assert len(out.read_text().splitlines()) - 1 == len(_keyframes(motion).times)


# --------------------------------------------------------------------------------------------
# Bad input: one line, naming the file and the line

H = "#WEBOTS_MOTION,V1.0,left_knee,neck\n"
BAD = [
    ("empty", "", None, "is empty"),
    ("blank first line", "\n00:00:000,p,0,0\n", 1, "missing header"),
    ("not a header", "left_knee,neck\n0,p,0,0\n", 1, "malformed header"),
    ("header with spaces", "#WEBOTS_MOTION ,V1.0,neck\n0,p,0\n", 1, "malformed header"),
    ("no version", "#WEBOTS_MOTION\n", 1, "no version"),
    ("bad version", "#WEBOTS_MOTION,V2.0,neck\n0,p,0\n", 1, "unsupported version 'V2.0'"),
    ("byte order mark", "\ufeff" + H + "0,p,0,0\n", 1, "byte order mark"),
    ("no motors", "#WEBOTS_MOTION,V1.0\n0,p\n", 1, "names no motor"),
    ("no poses", H, None, "has no poses"),
    ("too few fields", H + "00:00:000,p,0.1,0.2\n00:00:040,q,0.1\n", 3, "has 3 fields; expected 4"),
    ("too many fields", H + "00:00:040,q,0.1,0.2,0.3\n", 2, "has 5 fields; expected 4"),
    ("no pose name", H + "00:00:040\n", 2, "has 1 field;"),
    ("bad time", H + "00:00:000,p,0,0\n00:0a:040,q,0,0\n", 3, "bad time '00:0a:040'"),
    ("time with a space", H + " 40,q,0,0\n", 2, "bad time"),
    ("time with four fields", H + "0:0:0:40,q,0,0\n", 2, "bad time"),
    ("negative time", H + "-40,q,0,0\n", 2, "bad time"),
    ("non-numeric value", H + "00:00:040,q,0.1,abc\n", 2, "non-numeric value 'abc'"),
    ("trailing garbage", H + "00:00:040,q,0.1rad,0\n", 2, "non-numeric value '0.1rad'"),
    ("spaced star", H + "00:00:040,q, *,0\n", 2, "non-numeric value"),
    ("nan", H + "00:00:040,q,nan,0\n", 2, "non-finite value"),
    ("overflow", H + "00:00:040,q,1e999,0\n", 2, "non-finite value"),
    ("equal times", H + "00:00:040,p,0,0\n00:00:040,q,0,0\n", 3, "strictly increasing"),
    ("decreasing times", H + "00:01:000,p,0,0\n00:00:999,q,0,0\n", 3, "strictly increasing"),
    ("too long", H + "00:00:040,q,0,0\n02:00:001,q,0,0\n", 3, "MAX_DURATION_S"),
    ("only the start pose", H + "00:00:000,p,0,0\n", 2, "only the pose at 00:00:000"),
    ("pose after a blank line", H + "0,p,0,0\n40,q,0,0\n\n80,r,0,0\n", 5, "blank line 4"),
    ("NUL byte", H + "00:00:040,q,0\x00,0\n", 2, "NUL byte"),
    ("time over 9 digits", H + "1234567890,q,0,0\n", 2, "more than 9 digits"),
    ("line too long", H + "00:00:040,q,0," + "0" * MAX_LINE_BYTES + "\n", 2, "at most 4094 bytes"),
]


@pytest.mark.parametrize("text, line, words", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_is_one_line_naming_file_and_line(tmp_path, text, line, words):
    path = _write(tmp_path, text)
    with pytest.raises(MotionError) as err:
        read_webots_motion(path, robot="qrio")
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: "), msg
    assert words in msg, msg
    if line is not None:
        assert msg.endswith(f"(line {line})"), msg


def test_input_over_the_size_limit_is_refused(tmp_path):
    path = _write(tmp_path, H + "0,p,0,0\n" * (MAX_FILE_BYTES // 8 + 1))
    with pytest.raises(MotionError, match=r"over the \d+-byte limit \(MAX_FILE_BYTES\)") as err:
        read_webots_motion(path)
    assert str(path) in str(err.value)
    with pytest.raises(MotionError, match="MAX_FILE_BYTES"):
        parse_webots_motion(path.read_bytes())


def test_unreadable_file_is_a_motion_error(tmp_path):
    with pytest.raises(MotionError, match="cannot read file"):
        read_webots_motion(tmp_path / "missing.motion")
    with pytest.raises(MotionError, match="not a regular file"):
        read_webots_motion(tmp_path)


def test_value_outside_the_limits_names_the_joint_and_line(tmp_path):
    path = _write(tmp_path, H + "00:00:000,p,0.5,0\n00:00:040,q,2.6,0\n")
    with pytest.raises(MotionError) as err:
        read_webots_motion(path)
    msg = str(err.value)
    assert str(path) in msg and "JOINT 'left_knee'" in msg and "2.6" in msg
    assert "outside the limits [-0.2, 2.5]" in msg and msg.endswith("(line 3)")


def test_number_forms_and_the_limits_themselves_are_read_and_a_late_bad_field_named():
    """The reader's fast path (a number within the limits) and its checks agree: the values are
    Python's float of the fields, left_knee's limits [-0.2, 2.5] are themselves accepted, and a
    field the fast path does not take, after many it did, is named with its line."""
    forms = ["+0.1", " .5", "1.", "2e-1", "-0", "2.5", "-0.2", "*"]
    text = H + "00:00:000,p,0,0\n" + "".join(f"00:00:{40 * (i + 1):03d},q{i},{f},*\n"
                                             for i, f in enumerate(forms))
    seq = parse_webots_motion(text, source="f.motion").sequences[0]
    assert list(seq.values["left_knee"]) == [None if f == "*" else float(f) for f in forms]
    assert list(seq.values["neck"]) == [None] * len(forms)
    many = "".join(f"00:{i // 1000:02d}:{i % 1000:03d},q,0.1,0\n" for i in range(40, 39_000, 40))
    for bad, words in [("2.5000001", "outside the limits [-0.2, 2.5]"), ("0.1x", "non-numeric value '0.1x'"),
                       ("1e999", "non-finite value '1e999'")]:
        with pytest.raises(MotionError) as err:
            parse_webots_motion(H + "00:00:000,p,0,0\n" + many + f"00:39:000,q,{bad},0\n", source="f.motion")
        line = 3 + many.count("\n")  # after the header, the first pose and the many
        assert words in str(err.value) and str(err.value).endswith(f"(line {line})"), str(err.value)


def test_hoap2_value_outside_the_limits_names_joint_motor_and_line():
    with pytest.raises(MotionError) as err:
        parse_webots_motion("#WEBOTS_MOTION,V1.0,lleg_joint_4\n0,p,0.1\n40,q,3.0\n", source="h.motion")
    msg = str(err.value)
    assert "JOINT 'left_knee'" in msg and "motor 'lleg_joint_4'" in msg and msg.endswith("(line 3)")


# --------------------------------------------------------------------------------------------
# counterbalance convert


def _convert_args(*argv: str) -> argparse.Namespace:
    from app.cli import convert as convert_cmd

    parser = argparse.ArgumentParser()
    convert_cmd.add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["convert", *argv])


def test_convert_run_both_directions(tmp_path, capsys):
    from app.cli import convert as convert_cmd

    motion_out, xml_out = tmp_path / "walk.motion", tmp_path / "walk.xml"
    assert convert_cmd.run(_convert_args(str(MOTIONS / "walk.xml"), str(motion_out))) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(motion_out) in err[0] and "22 joints" in err[0] and "qrio" in err[0]
    assert convert_cmd.run(_convert_args(str(motion_out), str(xml_out), "--robot", "qrio")) == 0
    back = read_motion(xml_out)
    assert back.interp == "linear" and back.sequences[0].id == WEBOTS_SEQ_ID
    assert _played_alike(read_motion(MOTIONS / "walk.xml"), motion_out.read_bytes(), "simple") <= EXPORT_TOLERANCE + 1e-6
    # same-format conversions
    assert convert_cmd.run(_convert_args(str(xml_out), str(tmp_path / "again.xml"))) == 0
    assert read_motion(tmp_path / "again.xml") == back
    assert convert_cmd.run(_convert_args(str(motion_out), str(tmp_path / "again.motion"))) == 0
    assert (tmp_path / "again.motion").read_bytes() == motion_out.read_bytes()


@pytest.mark.parametrize("make, argv, words", [
    (None, ("in.txt", "out.motion"), "use .motion (Webots) or .xml"),
    ("xml", ("in.xml", "out.csv"), "'.csv'"),
    (None, ("missing.xml", "out.motion"), "cannot read file"),
    ("motion", ("in.motion", "out.xml", "--robot", "robbie"), "unknown robot 'robbie'"),
    ("bad", ("in.motion", "out.xml"), "bad time"),
    ("hoap2-xml", ("in.xml", "out.motion", "--robot", "qrio"), "disagrees"),
])
def test_convert_run_errors_leave_the_output(tmp_path, monkeypatch, make, argv, words):
    from app.cli import convert as convert_cmd

    monkeypatch.chdir(tmp_path)
    if make == "xml":
        write_motion(read_motion(MOTIONS / "stand.xml"), "in.xml")
    elif make == "motion":
        Path("in.motion").write_text(HAND_WRITTEN)
    elif make == "bad":
        Path("in.motion").write_text(H + "0,p,0,0\n4O,q,0,0\n")
    elif make == "hoap2-xml":
        write_motion(Motion(("neck",), (Sequence.explicit("A", (0.5,), {"neck": (0.1,)}),),
                            robot="hoap2"), "in.xml")
    out = Path(argv[1])
    out.write_bytes(b"existing")
    with pytest.raises((MotionError, ValueError)) as err:
        convert_cmd.run(_convert_args(*argv))
    assert words in str(err.value) and "\n" not in str(err.value)
    assert out.read_bytes() == b"existing"


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app", "convert", *args], check=False, cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_cli_convert_end_to_end(tmp_path):
    out = tmp_path / "walk.motion"
    done = _cli(str(MOTIONS / "walk.xml"), str(out))
    assert done.returncode == 0, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "wrote" in done.stderr
    back = read_webots_motion(out)
    xml = tmp_path / "walk.xml"
    done = _cli(str(out), str(xml))
    assert done.returncode == 0, done.stderr
    assert read_motion(xml) == back


def test_cli_convert_bad_input_exits_2_and_keeps_the_output(tmp_path):
    bad = _write(tmp_path, H + "00:00:000,p,0,0\n00:00:040,q,0.1,x\n")
    out = tmp_path / "out.xml"
    out.write_bytes(b"<keep/>")
    done = _cli(str(bad), str(out))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "(line 3)" in lines[0], done.stderr
    assert out.read_bytes() == b"<keep/>"
    done = _cli(str(bad), str(tmp_path / "out.json"))
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "'.json'" in done.stderr


def test_an_export_too_big_to_read_back_is_refused_naming_the_limit(tmp_path):
    """A 100 s walk played simple needs ~3,500 sampled poses for Webots' straight lines; over
    MAX_FILE_BYTES the export says so (our readers could not read it back) and writes nothing."""
    walk = read_motion(MOTIONS / "walk.xml")
    long = Motion(walk.joints, walk.sequences, tuple(walk.play_order()) * 7, robot=walk.robot)
    out = tmp_path / "long.motion"
    with pytest.raises(MotionError, match="over the 2000000-byte limit .*as linear"):
        write_webots_motion(long, out)
    assert not out.exists()
    write_webots_motion(long, out, interp="linear")  # its via points alone fit
    assert read_webots_motion(out).interp == "linear"
