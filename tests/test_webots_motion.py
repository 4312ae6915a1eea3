"""Webots .motion import/export (sim.motion.webots) and ``counterbalance convert``: real files."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.errors import MotionError
from sim.motion import Motion, PlayItem, Sequence, read_motion, write_motion
from sim.motion.webots import (
    MAX_LINE_BYTES,
    WEBOTS_SEQ_ID,
    parse_webots_motion,
    read_webots_motion,
    webots_motion_bytes,
    write_webots_motion,
)
from sim.motion.xml_io import MAX_FILE_BYTES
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


def _assert_same_poses(a: Motion, b: Motion) -> None:
    """Same keyframes: values bit for bit; times on the same milliseconds (the file writes ms,
    and reading gives the nearest float to each, where a multi-SEQ motion's sums may be an ulp
    away)."""
    ka, kb = _keyframes(a), _keyframes(b)
    assert ka.q.shape == kb.q.shape
    assert np.array_equal(ka.q, kb.q)
    assert np.array_equal(np.rint(ka.times * 1000), np.rint(kb.times * 1000))
    assert np.max(np.abs(ka.times - kb.times)) < 1e-12


# --------------------------------------------------------------------------------------------
# Import


def test_hand_written_file_gives_start_pose_and_via_points(tmp_path):
    path = _write(tmp_path, HAND_WRITTEN)
    m = read_webots_motion(path)
    assert m.robot == "qrio"  # detected: the header's motors are QRIO's (identity map)
    assert m.joints == ("left_knee", "right_knee", "neck")
    # pose at 00:00:000 -> START_POSE, for the commanded motors only
    assert dict(m.start_pose) == {"left_knee": 0.7, "neck": 0.2}
    (seq,) = m.sequences
    assert seq.id == WEBOTS_SEQ_ID and seq.time_type == "explicit"
    assert seq.times == (0.04, 1.04)
    assert "in.motion" in seq.comment and "Webots" in seq.comment
    rk0 = float(Q0[QRIO.index["right_knee"]])
    # '*' holds the previous value: previous pose, else start pose, else the initial pose
    assert dict(seq.values) == {
        "left_knee": (0.9, 0.9),
        "right_knee": (0.8, 0.8),
        "neck": (0.2, -0.3),
    }
    kf = _keyframes(m)
    assert kf.times.tolist() == [0.0, 0.04, 1.04]
    assert kf.q[0, QRIO.index["right_knee"]] == rk0  # '*' at t = 0: the initial pose
    # joints the header does not name are not in the motion; they keep the initial pose
    assert "left_hip_2" not in m.joints
    assert np.all(kf.q[:, QRIO.index["left_hip_2"]] == Q0[QRIO.index["left_hip_2"]])


def test_first_pose_after_zero_is_a_via_point_and_star_takes_the_initial_pose():
    m = parse_webots_motion("#WEBOTS_MOTION,V1.0,left_knee,neck\n00:00:213,Pose1,*,0.5\n")
    assert m.start_pose is None
    (seq,) = m.sequences
    assert seq.times == (0.213,)
    assert dict(seq.values) == {"left_knee": (float(Q0[QRIO.index["left_knee"]]),), "neck": (0.5,)}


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


@pytest.mark.parametrize("name", ["walk.xml", "walk_tuned.xml", "sway.xml", "stand.xml"])
def test_shipped_qrio_motion_round_trips(tmp_path, name):
    motion = read_motion(MOTIONS / name)
    out = tmp_path / "walk.motion"
    write_webots_motion(motion, out)
    text = out.read_text()
    header = text.splitlines()[0].split(",")
    assert header[:2] == ["#WEBOTS_MOTION", "V1.0"]
    assert header[2:] == [QRIO.webots_motors[j] for j in motion.joints]
    assert text.splitlines()[1].startswith("00:00:000,Pose1,")
    back = read_webots_motion(out)
    assert back.robot == motion.robot and back.joints == motion.joints
    assert len(text.splitlines()) == 1 + len(_keyframes(motion).times)
    _assert_same_poses(motion, back)


def test_motion_file_round_trip_keeps_every_pose(tmp_path):
    """.motion -> Motion -> .motion: same times and values (the '*'s filled with what they
    held); a canonical file comes back byte for byte."""
    first = read_webots_motion(_write(tmp_path, HAND_WRITTEN))
    data = webots_motion_bytes(first)
    assert data.decode().splitlines() == [
        "#WEBOTS_MOTION,V1.0,left_knee,right_knee,neck",
        f"00:00:000,Pose1,0.7,{float(Q0[QRIO.index['right_knee']])!r},0.2",
        "00:00:040,Pose2,0.9,0.8,0.2",
        "00:01:040,Pose3,0.9,0.8,-0.3",
    ]
    again = parse_webots_motion(data, source="again.motion")
    _assert_same_poses(first, again)
    assert webots_motion_bytes(again) == data


def test_values_are_written_repr_exact(tmp_path):
    values = (0.1 + 0.2, -1e-17, 2.5, -0.0, 1 / 3)
    m = Motion(("left_knee",), (Sequence.explicit("S", (0.001, 0.002, 0.5, 60.0, 119.999),
                                                  {"left_knee": values}),))
    back = parse_webots_motion(webots_motion_bytes(m))
    assert back.sequences[0].values["left_knee"] == values
    assert np.signbit(back.sequences[0].values["left_knee"][3])
    assert "01:59:999" in webots_motion_bytes(m).decode()
    _assert_same_poses(m, back)


def test_repeats_are_unrolled():
    m = Motion(("neck",), (Sequence.explicit("NOD", (0.1, 0.2), {"neck": (0.3, -0.3)}),),
               (PlayItem("NOD", 3),), start_pose={"neck": 0.0})
    lines = webots_motion_bytes(m).decode().splitlines()
    assert [line.split(",")[0] for line in lines[1:]] == [
        "00:00:000", "00:00:100", "00:00:200", "00:00:300", "00:00:400", "00:00:500", "00:00:600"]
    assert [float(line.split(",")[2]) for line in lines[1:]] == [0.0] + [0.3, -0.3] * 3
    _assert_same_poses(m, parse_webots_motion("\n".join(lines)))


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
    assert read_webots_motion(out).sequences[0].times == (0.5,)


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
                                  "back_1": 0.0}
    assert m.sequences[0].values["left_hip_3"] == (-0.4, -0.4)
    assert m.sequences[0].values["back_1"] == (0.0, 0.1)
    init = float(spec.pose()[spec.index["right_shoulder_1"]])
    assert _keyframes(m).q[0, spec.index["right_shoulder_1"]] == init
    # QRIO does not know these motors
    with pytest.raises(MotionError, match="lleg_joint_3.*robot qrio"):
        parse_webots_motion(HOAP2_FILE, robot="qrio")
    data = webots_motion_bytes(m)
    assert data.decode().splitlines()[0] == HOAP2_FILE.splitlines()[0]
    _assert_same_poses(m, parse_webots_motion(data))


def test_hoap2_motion_round_trips(tmp_path):
    spec = robot_spec("hoap2")
    shipped = sorted((MOTIONS / spec.walk_files).glob("*.xml"))
    assert [p.name for p in shipped] == ["stand.xml", "sway.xml", "walk.xml", "walk_tuned.xml"]
    motions = [read_motion(p) for p in shipped]
    assert {m.robot for m in motions} == {"hoap2"}
    joints = ("left_hip_3", "left_knee", "left_ankle_1", "right_hip_3", "right_knee",
              "right_ankle_1", "neck")
    k = 25
    t = np.arange(1, k + 1) * 0.02
    wave = 0.1 * np.sin(np.linspace(0, np.pi, k))
    values = {j: tuple(float(spec.pose()[spec.index[j]]) + (-wave if "ankle" in j else wave))
              for j in joints}
    motions.append(Motion(joints, (Sequence.explicit("BOB", t.tolist(), values),
                                   Sequence.interval("BACK", (0.04,), {"neck": (0.2, 0.0)})),
                          (PlayItem("BOB", 2), PlayItem("BACK", 1)), robot="hoap2",
                          start_pose={"neck": 0.1}))
    for motion in motions:
        out = tmp_path / "h.motion"
        write_webots_motion(motion, out)
        header = out.read_text().splitlines()[0].split(",")[2:]
        assert header == [spec.webots_motors[j] for j in motion.joints]
        assert "lleg_joint_4" in header or motion is not motions[-1]
        back = read_webots_motion(out)
        assert back.robot == "hoap2"
        _assert_same_poses(motion, back)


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
    ("duplicate motor", "#WEBOTS_MOTION,V1.0,neck,neck\n0,p,0,0\n", 1, "named twice"),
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
    ("not UTF-8", H.encode() + b"00:00:040,q\xff,0,0\n", 2, "not UTF-8"),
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


def test_hoap2_value_outside_the_limits_names_joint_motor_and_line():
    with pytest.raises(MotionError) as err:
        parse_webots_motion("#WEBOTS_MOTION,V1.0,lleg_joint_4\n0,p,0.1\n40,q,3.0\n", source="h.motion")
    msg = str(err.value)
    assert "JOINT 'left_knee'" in msg and "motor 'lleg_joint_4'" in msg and msg.endswith("(line 3)")


# --------------------------------------------------------------------------------------------
# counterbalance convert


def _convert_args(*argv: str) -> argparse.Namespace:
    from app import convert_cmd

    parser = argparse.ArgumentParser()
    convert_cmd.add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["convert", *argv])


def test_convert_run_both_directions(tmp_path, capsys):
    from app import convert_cmd

    motion_out, xml_out = tmp_path / "walk.motion", tmp_path / "walk.xml"
    assert convert_cmd.run(_convert_args(str(MOTIONS / "walk.xml"), str(motion_out))) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(motion_out) in err[0] and "22 joints" in err[0] and "qrio" in err[0]
    assert convert_cmd.run(_convert_args(str(motion_out), str(xml_out), "--robot", "qrio")) == 0
    back = read_motion(xml_out)
    _assert_same_poses(read_motion(MOTIONS / "walk.xml"), back)
    assert back.sequences[0].id == WEBOTS_SEQ_ID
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
    from app import convert_cmd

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
    _assert_same_poses(read_motion(MOTIONS / "walk.xml"), back)
    xml = tmp_path / "walk.xml"
    done = _cli(str(out), str(xml))
    assert done.returncode == 0, done.stderr
    _assert_same_poses(back, read_motion(xml))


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
