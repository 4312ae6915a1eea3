"""Tests of sim.motion: the Figure 4.1 motion file format, its validation, playing and writing."""

from __future__ import annotations

import math
import os
import pickle
import re
import struct
import time
from pathlib import Path

import numpy as np
import pytest

import sim.motion as motion_mod
from sim.errors import MotionError
from sim.motion import (
    MAX_FILE_BYTES,
    Motion,
    PlayItem,
    Sequence,
    Span,
    motion_to_bytes,
    parse_motion,
    read_motion,
    validate,
    write_motion,
)
from sim.robots.qrio.table import BY_NAME, JOINT_INDEX, JOINT_NAMES

DATA = Path(__file__).parent / "data" / "motion"
N = len(JOINT_NAMES)


# ---------------------------------------------------------------------------------------------
# Helpers


def _doc(motion_def: str, *, define: str | None = None, extra: str = "") -> str:
    """A GLOBAL_DEF document. By default DEFINE holds back_1 (0), left_knee (1), neck (2)."""
    if define is None:
        define = (
            '<JOINT_DEF number="0"> back_1 </JOINT_DEF>\n'
            '<JOINT_DEF number="1"> left_knee </JOINT_DEF>\n'
            '<JOINT_DEF number="2"> neck </JOINT_DEF>\n'
        )
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n<GLOBAL_DEF>\n'
        f"<DEFINE>\n{define}</DEFINE>\n<MOTION_DEF>\n{motion_def}</MOTION_DEF>\n{extra}"
        "</GLOBAL_DEF>\n"
    )


def _seq(seq_id: str = "S", joints: str = '<JOINT id="left_knee"> 0.1 0.2 </JOINT>',
         time_def: str = '<TIME_DEF type="explicit"> 0.5 1.0 </TIME_DEF>') -> str:
    return f'<SEQ id="{seq_id}" comment="c">\n{joints}\n{time_def}\n</SEQ>\n'


def _write(tmp_path: Path, text: str | bytes, name: str = "m.xml") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def test_every_number_form_and_star_read_as_python_reads_them_and_a_late_bad_token_is_named():
    """The parser checks a whole valid list at once (sim.motion.xml_elements): the values are
    Python's floats of the tokens, and a bad token, however far in, is still found and named."""
    tokens = "+0.1 -.15 1. 2e-1 .25E+0 *\t0\n-0"
    times = " ".join(f"{0.1 * (k + 1):.1f}" for k in range(8))
    m = parse_motion(_doc(_seq(joints=f'<JOINT id="left_knee"> {tokens} </JOINT>',
                               time_def=f'<TIME_DEF type="explicit"> {times} </TIME_DEF>')))
    assert m.sequence("S").values["left_knee"] == (0.1, -0.15, 1.0, 0.2, 0.25, None, 0.0, -0.0)
    many = " ".join(["0.5"] * 5000)
    for bad, says in (("0.1x", "non-numeric value '0.1x' at position 5000"),
                      ("1e999", "non-finite value '1e999' at position 5000"),
                      ("2.7", "value 2.7 at via point 5000 is outside the limits")):
        times = " ".join(str(k + 1) for k in range(5001))
        doc = _doc(_seq(joints=f'<JOINT id="left_knee"> {many} {bad} </JOINT>',
                        time_def=f'<TIME_DEF type="explicit"> {times} </TIME_DEF>'))
        with pytest.raises(MotionError, match=re.escape(says)):
            parse_motion(doc)


def _sample_motion() -> Motion:
    """Interval (one value and per-point list) and explicit SEQs, with PLAY repeats."""
    step = Sequence.interval("STEP", [0.25],
                             {"left_knee": [0.2, 0.4, 0.6], "back_1": [0.1, 0.1, 0.0]},
                             comment="one period")
    sway = Sequence.interval("SWAY", [0.1, 0.3], {"back_2": [0.05, -0.05]}, comment="")
    hold = Sequence.explicit("HOLD", [1 / 3, 0.7, 1.1], {"left_knee": [0.5, 0.1 + 0.2, 1e-17]},
                             comment='quotes " and <tags> & newline\nkept')
    return Motion(
        ("back_1", "back_2", "left_knee"),
        (step, sway, hold),
        (PlayItem("STEP", 1), PlayItem("SWAY", 3), PlayItem("HOLD", 2)),
    )


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


# ---------------------------------------------------------------------------------------------
# Round trip and the Figure 4.1 example


def test_round_trip_file_and_bytes_fixed_point(tmp_path: Path) -> None:
    m = _sample_motion()
    path = tmp_path / "walk.xml"
    write_motion(m, path)
    back = read_motion(path)
    assert back == m
    step = back.sequence("STEP")
    assert step.time_type == "interval" and step.intervals == (0.25,)
    assert back.sequence("SWAY").intervals == (0.1, 0.3)
    assert back.sequence("HOLD").comment == m.sequence("HOLD").comment
    knee_read = back.sequence("HOLD").values["left_knee"]
    for a, b in zip(knee_read, m.sequence("HOLD").values["left_knee"]):
        assert _bits(a) == _bits(b)  # repr floats read back bit-identical
    data = path.read_bytes()
    assert data.startswith(b'<?xml version="1.0" encoding="UTF-8"?>\n')
    assert motion_to_bytes(parse_motion(data)) == data
    assert b"<PLAY>" in data and b'repeat="3"' in data


def test_no_play_written_when_absent_and_str_input() -> None:
    m = Motion(("neck",), (Sequence.explicit("A", [0.5], {"neck": [0.3]}),))
    data = motion_to_bytes(m)
    assert b"PLAY" not in data
    assert parse_motion(data.decode("utf-8")) == m


def test_figure_4_1_example_parses_and_plays_in_document_order() -> None:
    path = DATA / "figure_4_1.xml"
    m = read_motion(path)
    assert m.joints == ("left_knee", "left_ankle_1", "right_hip_2", "right_ankle_1")
    assert m.play is None
    assert [i.seq for i in m.play_order()] == ["FIRST_STEP", "WALK_LEFT"]
    assert all(i.repeat == 1 for i in m.play_order())
    first, walk = m.sequences
    assert first.comment == "Start from standing; right leg forward"
    assert first.times == (0.512, 2 * 0.512, 3 * 0.512)
    assert first.values["left_knee"] == (0.2, 0.15, 0.0)
    assert walk.time_type == "explicit" and walk.times == (0.512, 1.024, 1.280)
    assert m.duration() == pytest.approx(1.536 + 1.280)


def test_joint_id_may_be_define_number_and_is_written_as_name() -> None:
    text = _doc(_seq(joints='<JOINT id="1"> 0.1 0.2 </JOINT><JOINT id="neck"> 0 0 </JOINT>'))
    m = parse_motion(text)
    assert set(m.sequence("S").values) == {"left_knee", "neck"}
    assert b'<JOINT id="left_knee">' in motion_to_bytes(m)


def test_define_numbers_order_joints() -> None:
    define = '<JOINT_DEF number="7"> neck </JOINT_DEF><JOINT_DEF number="3"> left_knee </JOINT_DEF>'
    m = parse_motion(_doc(_seq(joints='<JOINT id="7"> 0 0 </JOINT>'), define=define))
    assert m.joints == ("left_knee", "neck")
    assert set(m.sequence("S").values) == {"neck"}


# ---------------------------------------------------------------------------------------------
# Data model


def test_sequence_values_are_immutable_hashable_and_comparable() -> None:
    a = Sequence.explicit("A", [0.5, 1.0], {"neck": [0.1, 0.2], "back_1": (0, 1)})
    b = Sequence.explicit("A", (0.5, 1.0), {"back_1": [0.0, 1.0], "neck": (0.1, 0.2)})
    assert a == b and hash(a) == hash(b)
    with pytest.raises(TypeError):
        a.values["neck"] = (0.0, 0.0)  # type: ignore[index]
    with pytest.raises(AttributeError):
        a.id = "B"  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(a)) == a
    assert a.values["back_1"] == (0.0, 1.0)


def test_motion_constructor_validates_with_its_source() -> None:
    bad = Sequence.explicit("A", [0.5], {"neck": [9.0]})
    with pytest.raises(MotionError, match=r"^<motion>: SEQ 'A': JOINT 'neck': value 9.0 .*outside"):
        Motion(("neck",), (bad,))
    good = Motion(("neck",), (Sequence.explicit("A", [0.5], {"neck": [0.0]}),))
    validate(good, source="x.xml")


# ---------------------------------------------------------------------------------------------
# keyframes()


def test_keyframes_accumulate_hold_and_spans() -> None:
    m = _sample_motion()
    q0 = np.linspace(-0.1, 0.1, N)
    kf = m.keyframes(q0)
    # 1 initial row + STEP 3 + SWAY 3x2 + HOLD 2x3
    assert kf.times.shape == (16,) and kf.q.shape == (16, N)
    assert kf.times[0] == 0.0 and np.array_equal(kf.q[0], q0)
    assert np.all(np.diff(kf.times) > 0)
    assert [(s.seq, s.repeat_index) for s in kf.spans] == [
        ("STEP", 0), ("SWAY", 0), ("SWAY", 1), ("SWAY", 2), ("HOLD", 0), ("HOLD", 1)]
    np.testing.assert_allclose(kf.times[1:4], [0.25, 0.5, 0.75])
    np.testing.assert_allclose(kf.times[4:10], 0.75 + np.array([0.1, 0.4, 0.5, 0.8, 0.9, 1.2]))
    np.testing.assert_allclose(kf.times[10:13], 1.95 + np.array([1 / 3, 0.7, 1.1]))
    # Spans chain: each starts where the previous ends; t_end is the span's last via time.
    row = 1
    t_prev = 0.0
    for span in kf.spans:
        k = m.sequence(span.seq).n_points
        assert span.t_start == t_prev and span.t_end == kf.times[row + k - 1]
        t_prev, row = span.t_end, row + k
    assert kf.times[-1] == m.duration() == kf.spans[-1].t_end
    knee, back, back2, neck = (JOINT_INDEX[n] for n in ("left_knee", "back_1", "back_2", "neck"))
    np.testing.assert_array_equal(kf.q[1:4, knee], [0.2, 0.4, 0.6])
    # left_knee is not in SWAY: it holds STEP's last value; back_2 holds q0 during STEP.
    np.testing.assert_array_equal(kf.q[4:10, knee], 0.6)
    np.testing.assert_array_equal(kf.q[1:4, back2], q0[back2])
    # back_1 is not in HOLD: it holds 0.0 from STEP through SWAY and HOLD.
    np.testing.assert_array_equal(kf.q[4:, back], 0.0)
    # neck is never named: it holds the initial pose everywhere.
    np.testing.assert_array_equal(kf.q[:, neck], q0[neck])
    assert not kf.q.flags.writeable and not kf.times.flags.writeable


def test_keyframes_without_play_and_bad_initial() -> None:
    m = read_motion(DATA / "figure_4_1.xml")
    kf = m.keyframes(np.zeros(N))
    assert [s.seq for s in kf.spans] == ["FIRST_STEP", "WALK_LEFT"]
    assert kf.spans[1] == Span("WALK_LEFT", 0, kf.spans[0].t_end, kf.spans[0].t_end + 1.28)
    with pytest.raises(MotionError, match=r"shape \(22,\)"):
        m.keyframes(np.zeros(3))
    bad = np.zeros(N)
    bad[4] = np.nan
    with pytest.raises(MotionError, match="non-finite"):
        m.keyframes(bad)


# ---------------------------------------------------------------------------------------------
# Invalid files: each case with the SEQ / joint it must name and a problem-specific word

J2 = '<JOINT id="left_knee"> 0.1 0.2 </JOINT>'
T2 = '<TIME_DEF type="explicit"> 0.5 1.0 </TIME_DEF>'

INVALID = [
    # (case id, document, SEQ expected in message, joint expected, problem substrings)
    ("malformed", _doc(_seq()).replace("</MOTION_DEF>", "</MOTION>"), None, None,
     ["malformed XML", "line "]),
    ("wrong-root", '<?xml version="1.0"?><MOTIONS><MOTION_DEF/></MOTIONS>', None, None,
     ["root element", "GLOBAL_DEF"]),
    ("missing-motion-def", '<GLOBAL_DEF><DEFINE/></GLOBAL_DEF>', None, None,
     ["missing <MOTION_DEF>"]),
    ("missing-define", "<GLOBAL_DEF><MOTION_DEF/></GLOBAL_DEF>", None, None, ["missing <DEFINE>"]),
    ("two-motion-defs", "<GLOBAL_DEF><DEFINE/><MOTION_DEF/><MOTION_DEF/></GLOBAL_DEF>", None, None,
     ["more than one <MOTION_DEF>"]),
    ("unknown-joint-in-define", _doc("", define='<JOINT_DEF number="0"> left_kne </JOINT_DEF>'),
     None, None, ["DEFINE", "unknown joint 'left_kne'", "did you mean 'left_knee'"]),
    ("unknown-joint-id", _doc(_seq(joints='<JOINT id="elbow_9"> 0.1 0.2 </JOINT>')), "S", None,
     ["unknown joint 'elbow_9'", "back_1"]),
    ("joint-not-in-define", _doc(_seq(joints='<JOINT id="right_knee"> 0.1 0.2 </JOINT>')), "S",
     "right_knee", ["not in DEFINE"]),
    ("joint-number-not-in-define", _doc(_seq(joints='<JOINT id="9"> 0.1 0.2 </JOINT>')), "S", "9",
     ["is not a DEFINE number"]),
    ("duplicate-define-number", _doc("", define='<JOINT_DEF number="0"> neck </JOINT_DEF>'
                                                '<JOINT_DEF number="0"> back_1 </JOINT_DEF>'),
     None, None, ["DEFINE", "duplicate JOINT_DEF number 0"]),
    ("duplicate-define-name", _doc("", define='<JOINT_DEF number="0"> neck </JOINT_DEF>'
                                              '<JOINT_DEF number="1"> neck </JOINT_DEF>'),
     None, None, ["duplicate JOINT_DEF name 'neck'"]),
    ("bad-define-number", _doc("", define='<JOINT_DEF number="-1"> neck </JOINT_DEF>'), None, None,
     ["number '-1' is not a non-negative integer"]),
    ("duplicate-joint-in-seq", _doc(_seq(joints=J2 + '<JOINT id="1"> 0.3 0.4 </JOINT>')), "S",
     "left_knee", ["duplicate JOINT"]),
    ("count-explicit", _doc(_seq(time_def='<TIME_DEF type="explicit"> 0.5 1.0 1.5 </TIME_DEF>')),
     "S", "left_knee", ["has 2 values", "3 via points"]),
    ("count-single-interval", _doc(_seq(joints=J2 + '<JOINT id="neck"> 0 0 0 </JOINT>',
                                        time_def='<TIME_DEF type="interval"> 0.5 </TIME_DEF>')),
     "S", "neck", ["has 3 values", "2 via points"]),
    ("count-interval-list",
     _doc(_seq(time_def='<TIME_DEF type="interval"> 0.5 0.5 0.5 </TIME_DEF>')),
     "S", "left_knee", ["has 2 values", "3 via points"]),
    ("missing-time-def", _doc(_seq(time_def="")), "S", None, ["missing <TIME_DEF>"]),
    ("two-time-defs", _doc(_seq(time_def=T2 + T2)), "S", None, ["more than one <TIME_DEF>"]),
    ("unknown-time-type", _doc(_seq(time_def='<TIME_DEF type="relative"> 0.5 1 </TIME_DEF>')),
     "S", None, ["unknown TIME_DEF type 'relative'"]),
    ("missing-time-type", _doc(_seq(time_def="<TIME_DEF> 0.5 1 </TIME_DEF>")), "S", None,
     ["no 'type' attribute"]),
    ("times-not-increasing", _doc(_seq(time_def='<TIME_DEF type="explicit"> 0.5 0.5 </TIME_DEF>')),
     "S", None, ["strictly increasing", "via point 1"]),
    ("first-time-zero", _doc(_seq(time_def='<TIME_DEF type="explicit"> 0 1.0 </TIME_DEF>')),
     "S", None, ["first time must be > 0"]),
    ("interval-not-positive",
     _doc(_seq(time_def='<TIME_DEF type="interval"> 0.5 -0.1 </TIME_DEF>')),
     "S", None, ["intervals must be > 0"]),
    ("nan-value", _doc(_seq(joints='<JOINT id="left_knee"> 0.1 nan </JOINT>')), "S", "left_knee",
     ["non-finite value 'nan'"]),
    ("inf-time", _doc(_seq(time_def='<TIME_DEF type="explicit"> 0.5 inf </TIME_DEF>')), "S", None,
     ["non-finite time 'inf'"]),
    ("overflow-value", _doc(_seq(joints='<JOINT id="left_knee"> 0.1 1e999 </JOINT>')), "S",
     "left_knee", ["non-finite value '1e999'"]),
    ("non-numeric", _doc(_seq(joints='<JOINT id="left_knee"> 0.1 abc </JOINT>')), "S", "left_knee",
     ["non-numeric value 'abc'"]),
    ("decimal-comma", _doc(_seq(joints='<JOINT id="left_knee"> 0,1 0.2 </JOINT>')), "S",
     "left_knee", ["non-numeric value '0,1'"]),
    ("outside-limits", _doc(_seq(joints='<JOINT id="left_knee"> 0.1 2.7 </JOINT>')), "S",
     "left_knee", ["value 2.7 at via point 1 is outside the limits [-0.2, 2.5] rad (Table 3.3)"]),
    ("duplicate-seq", _doc(_seq("S") + _seq("S")), "S", None, ["duplicate SEQ id"]),
    ("play-unknown-seq", _doc(_seq(), extra='<PLAY><ITEM seq="NOPE"/></PLAY>'), "NOPE", None,
     ["PLAY", "unknown SEQ"]),
    ("repeat-zero", _doc(_seq(), extra='<PLAY><ITEM seq="S" repeat="0"/></PLAY>'), "S", None,
     ["repeat '0' is not a positive integer"]),
    ("repeat-fraction", _doc(_seq(), extra='<PLAY><ITEM seq="S" repeat="1.5"/></PLAY>'), "S", None,
     ["repeat '1.5' is not a positive integer"]),
    ("repeat-negative", _doc(_seq(), extra='<PLAY><ITEM seq="S" repeat="-2"/></PLAY>'), "S", None,
     ["repeat '-2' is not a positive integer"]),
    ("repeat-huge", _doc(_seq(), extra='<PLAY><ITEM seq="S" repeat="100000000"/></PLAY>'), "S",
     None, ["MAX_PLAYED_POINTS"]),
    ("seq-without-joints", _doc(_seq(joints="")), "S", None, ["no via points", "no JOINT"]),
    ("seq-empty-via-points", _doc(_seq(joints='<JOINT id="neck"> </JOINT>',
                                       time_def='<TIME_DEF type="explicit"> </TIME_DEF>')),
     "S", None, ["no via points"]),
    ("unexpected-element", _doc(_seq(joints=J2 + '<JOINTS id="neck">0 0</JOINTS>')), "S", None,
     ["unexpected element <JOINTS>"]),
    ("unexpected-attribute", _doc(_seq(), extra='<PLAY><ITEM seq="S" repeats="2"/></PLAY>'), None,
     None, ["unexpected attribute 'repeats'"]),
    ("stray-text", _doc(_seq(joints="oops " + J2)), "S", None, ["unexpected text 'oops'"]),
    ("doctype-without-entities", '<?xml version="1.0"?><!DOCTYPE GLOBAL_DEF><GLOBAL_DEF/>', None,
     None, ["DTDs and entities are not allowed"]),
]


@pytest.mark.parametrize(("case", "text", "seq", "joint", "needles"), INVALID,
                         ids=[c[0] for c in INVALID])
def test_invalid_file_raises_one_line_error(
    tmp_path: Path, case: str, text: str, seq: str | None, joint: str | None, needles: list[str],
) -> None:
    path = _write(tmp_path, text, name=f"{case}.xml")
    with pytest.raises(MotionError) as info:
        read_motion(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ")
    assert "\n" not in message
    if seq is not None:
        assert f"SEQ '{seq}'" in message
    if joint is not None:
        assert f"JOINT '{joint}'" in message
    for needle in needles:
        assert needle in message


def test_malformed_xml_reports_lxml_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "<GLOBAL_DEF>\n<DEFINE>\n</GLOBAL_DEF>\n")
    with pytest.raises(MotionError, match="malformed XML at line 3"):
        read_motion(path)


def test_value_error_names_line_of_joint(tmp_path: Path) -> None:
    path = _write(tmp_path, _doc(_seq(joints='<JOINT id="left_knee"> 0.1 2.7 </JOINT>')))
    line = path.read_text().splitlines().index('<JOINT id="left_knee"> 0.1 2.7 </JOINT>') + 1
    with pytest.raises(MotionError, match=rf"\(line {line}\)$"):
        read_motion(path)


def test_limits_are_inclusive() -> None:
    lo, hi = BY_NAME["left_knee"].lower, BY_NAME["left_knee"].upper
    m = parse_motion(_doc(_seq(joints=f'<JOINT id="left_knee"> {lo!r} {hi!r} </JOINT>')))
    assert m.sequence("S").values["left_knee"] == (lo, hi)


def test_oversize_input_refused_before_parsing(tmp_path: Path) -> None:
    with pytest.raises(MotionError, match="over the 2000000-byte limit"):
        parse_motion(b" " * (MAX_FILE_BYTES + 1), source="big.xml")
    path = tmp_path / "big.xml"
    with open(path, "wb") as handle:  # sparse NUL file: it would be malformed XML if it were read
        handle.truncate(MAX_FILE_BYTES + 1)
    with pytest.raises(MotionError, match=r"big\.xml: file is 2000001 bytes, over the"):
        read_motion(path)


def test_missing_file_is_motion_error(tmp_path: Path) -> None:
    path = tmp_path / "absent.xml"
    with pytest.raises(MotionError, match=r"absent\.xml: cannot read file"):
        read_motion(path)


# ---------------------------------------------------------------------------------------------
# Security


@pytest.mark.parametrize("encoding", ["utf-8", "utf-16"])
def test_xxe_is_refused_and_reads_nothing(tmp_path: Path, encoding: str) -> None:
    secret = "SECRET-7c1f0e9a-motion"
    secret_file = tmp_path / "secret.txt"
    secret_file.write_text(secret)
    text = _doc(_seq(joints='<JOINT id="left_knee">&e;</JOINT>')).replace(
        '<?xml version="1.0" encoding="UTF-8"?>\n',
        f'<?xml version="1.0" encoding="{encoding}"?>\n'
        f'<!DOCTYPE x [<!ENTITY e SYSTEM "{secret_file.as_uri()}">]>\n')
    path = _write(tmp_path, text.encode(encoding), name="xxe.xml")
    with pytest.raises(MotionError) as info:
        read_motion(path)
    assert "DTDs and entities are not allowed" in str(info.value)
    assert secret not in str(info.value) and secret not in repr(info.value.__cause__)


def test_xxe_refused_even_past_the_byte_scan(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With the byte scan disabled, the post-parse check refuses, and lxml loaded nothing."""
    secret = "SECRET-post-parse-check"
    secret_file = tmp_path / "secret.txt"
    secret_file.write_text(secret)
    monkeypatch.setattr(motion_mod.safe_input, "_DTD_MARKERS", ())
    text = (f'<!DOCTYPE x [<!ENTITY e SYSTEM "{secret_file.as_uri()}">]>'
            + _doc(_seq(joints='<JOINT id="left_knee">&e;</JOINT>')).split("?>\n", 1)[1])
    with pytest.raises(MotionError, match="DTDs and entities are not allowed") as info:
        parse_motion(text, source="x.xml")
    assert secret not in str(info.value)


def test_billion_laughs_refused_quickly() -> None:
    entities = '<!ENTITY lol "lol">' + "".join(
        f'<!ENTITY lol{i} "{("&lol%s;" % (i - 1 if i > 1 else "")) * 10}">' for i in range(1, 10))
    text = (f'<?xml version="1.0"?><!DOCTYPE GLOBAL_DEF [{entities}]>'
            "<GLOBAL_DEF><DEFINE/><MOTION_DEF>&lol9;</MOTION_DEF></GLOBAL_DEF>")
    start = time.perf_counter()
    with pytest.raises(MotionError, match="DTDs and entities are not allowed"):
        parse_motion(text, source="lol.xml")
    assert time.perf_counter() - start < 1.0


# ---------------------------------------------------------------------------------------------
# Atomic writing


@pytest.mark.parametrize("failing", ["os.replace", "os.fsync", "serializer"])
def test_write_motion_failure_keeps_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, failing: str,
) -> None:
    path = tmp_path / "walk.xml"
    write_motion(_sample_motion(), path)
    old = path.read_bytes()
    new = Motion(("neck",), (Sequence.explicit("N", [0.5], {"neck": [0.1]}),))

    def boom(*args: object, **kwargs: object) -> None:
        raise OSError(28, "No space left on device")

    def broken_serializer(m: Motion) -> bytes:
        raise RuntimeError("serializer broke")

    if failing == "serializer":
        monkeypatch.setattr(motion_mod.xml_io, "motion_to_bytes", broken_serializer)
        expected: type[BaseException] = RuntimeError
    else:
        monkeypatch.setattr(motion_mod.xml_io.os, failing.split(".")[1], boom)
        expected = MotionError
    with pytest.raises(expected):
        write_motion(new, path)
    monkeypatch.undo()
    assert path.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.xml"]


def test_write_motion_replaces_and_keeps_mode(tmp_path: Path) -> None:
    path = tmp_path / "walk.xml"
    path.write_bytes(b"old")
    os.chmod(path, 0o640)
    m = _sample_motion()
    write_motion(m, path)
    assert read_motion(path) == m
    assert (path.stat().st_mode & 0o777) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.xml"]


# ---------------------------------------------------------------------------------------------
# with_point / with_sequence


def test_with_point_changes_one_value() -> None:
    m = _sample_motion()
    m2 = m.with_point("STEP", "left_knee", 1, value=1.25)
    assert m2.sequence("STEP").values["left_knee"] == (0.2, 1.25, 0.6)
    assert m2.sequence("STEP").time_type == "interval"  # a value change keeps the TIME_DEF form
    assert m.sequence("STEP").values["left_knee"] == (0.2, 0.4, 0.6)  # original untouched
    assert m2.sequence("HOLD") == m.sequence("HOLD") and m2.play == m.play


def test_with_point_time_converts_to_explicit() -> None:
    m = _sample_motion()
    m2 = m.with_point("STEP", None, 1, time=0.6)
    seq = m2.sequence("STEP")
    assert seq.time_type == "explicit" and seq.intervals is None
    assert seq.times == (0.25, 0.6, 0.75)
    assert b'<TIME_DEF type="explicit"> 0.25 0.6 0.75 </TIME_DEF>' in motion_to_bytes(m2)


@pytest.mark.parametrize(("kwargs", "needles"), [
    (dict(seq="STEP", joint="left_knee", index=2, value=2.7),
     ["SEQ 'STEP': JOINT 'left_knee': value 2.7 at via point 2 is outside the limits [-0.2, 2.5]"]),
    (dict(seq="STEP", joint="left_knee", index=2, value=math.nan), ["non-finite value nan"]),
    (dict(seq="STEP", joint="left_knee", index=1, time=0.8),
     ["strictly increasing", "via point 2"]),
    (dict(seq="STEP", joint=None, index=0, time=0.0), ["first time must be > 0"]),
    (dict(seq="STEP", joint="left_knee", index=3, value=0.1), ["via point 3 does not exist"]),
    (dict(seq="STEP", joint="neck", index=0, value=0.1),
     ["JOINT 'neck': is not named in this SEQ"]),
    (dict(seq="NOPE", joint="neck", index=0, value=0.1), ["SEQ 'NOPE': no such SEQ"]),
    (dict(seq="STEP", joint="left_knee", index=0), ["needs a value or a time"]),
])
def test_with_point_refuses_invalid(kwargs: dict, needles: list[str]) -> None:
    m = parse_motion(motion_to_bytes(_sample_motion()), source="walk.xml")
    seq, joint, index = kwargs.pop("seq"), kwargs.pop("joint"), kwargs.pop("index")
    with pytest.raises(MotionError) as info:
        m.with_point(seq, joint, index, **kwargs)
    assert str(info.value).startswith("walk.xml: ")
    for needle in needles:
        assert needle in str(info.value)


def test_with_sequence_replaces_or_appends() -> None:
    m = _sample_motion()
    new_hold = Sequence.explicit("HOLD", [0.5], {"back_1": [0.3]})
    replaced = m.with_sequence(new_hold)
    assert [s.id for s in replaced.sequences] == ["STEP", "SWAY", "HOLD"]
    assert replaced.sequence("HOLD") == new_hold
    appended = m.with_sequence(Sequence.explicit("EXTRA", [0.5], {"back_1": [0.3]}))
    assert [s.id for s in appended.sequences] == ["STEP", "SWAY", "HOLD", "EXTRA"]
    with pytest.raises(MotionError, match="JOINT 'neck': is not in DEFINE"):
        m.with_sequence(Sequence.explicit("X", [0.5], {"neck": [0.3]}))


def test_adding_a_via_point_interpolates_every_joint_and_keeps_the_rest() -> None:
    m = _sample_motion()
    added = m.with_point_added("HOLD", 0.9)  # between 0.7 and 1.1
    seq = added.sequence("HOLD")
    assert seq.times == (1 / 3, 0.7, 0.9, 1.1) and seq.time_type == "explicit"
    assert seq.values["left_knee"][2] == pytest.approx(0.3 + (0.9 - 0.7) / 0.4 * (1e-17 - 0.3))
    before = added.with_point_added("STEP", 0.1).sequence("STEP")  # before the first point: held
    assert before.times[0] == 0.1 and before.values["left_knee"][0] == 0.2
    assert added.sequence("STEP") == m.sequence("STEP")
    assert added.without_point("HOLD", 2) == m


@pytest.mark.parametrize("seq, time, words", [
    ("HOLD", 0.7, "exists already"),
    ("HOLD", 0.0, "finite time > 0"),
    ("HOLD", math.nan, "finite time > 0"),
    ("HOLD", "soon", "is not a number"),
    ("NOPE", 0.5, "no such SEQ"),
])
def test_adding_a_bad_via_point_names_the_problem(seq, time, words) -> None:
    with pytest.raises(MotionError, match=words):
        _sample_motion().with_point_added(seq, time)


def test_removing_via_points() -> None:
    m = _sample_motion()
    step = m.without_point("STEP", 0).sequence("STEP")  # an interval SEQ becomes explicit
    assert step.times == (0.5, 0.75) and step.values["back_1"] == (0.1, 0.0)
    assert step.time_type == "explicit"
    with pytest.raises(MotionError, match="via point 3 does not exist"):
        m.without_point("STEP", 3)
    one = m.without_point("SWAY", 0)
    with pytest.raises(MotionError, match="only via point"):
        one.without_point("SWAY", 0)


# ---------------------------------------------------------------------------------------------
# START_POSE: the pose at t = 0 for the joints it names


def _with_start(doc: str, start: str) -> str:
    """``doc`` with ``<START_POSE>start</START_POSE>`` between DEFINE and MOTION_DEF."""
    return doc.replace("</DEFINE>\n", f"</DEFINE>\n<START_POSE>\n{start}</START_POSE>\n", 1)


def _posed_motion() -> Motion:
    """The sample motion with a START_POSE of values that need all 17 digits."""
    m = _sample_motion()
    return Motion(m.joints, m.sequences, m.play, start_pose={"left_knee": 0.1 + 0.2,
                                                              "back_2": -1 / 3})


def test_start_pose_round_trip_is_bit_exact(tmp_path: Path) -> None:
    m = _posed_motion()
    data = motion_to_bytes(m)
    assert data.index(b"</DEFINE>") < data.index(b"<START_POSE>") < data.index(b"<MOTION_DEF>")
    assert b'<JOINT id="left_knee"> 0.30000000000000004 </JOINT>' in data
    back = parse_motion(data)
    assert back == m and hash(back) == hash(m)
    assert list(back.start_pose) == ["left_knee", "back_2"]  # written and read in stored order
    for name, value in m.start_pose.items():
        assert _bits(back.start_pose[name]) == _bits(value)
    assert motion_to_bytes(back) == data
    path = tmp_path / "posed.xml"
    write_motion(m, path)
    assert read_motion(path) == m and path.read_bytes() == data


def test_start_pose_joint_ids_resolve_through_define() -> None:
    text = _with_start(_doc(_seq()), '<JOINT id="2"> -0.5 </JOINT>\n'
                                     '<JOINT id=" back_1 "> 1e-3 </JOINT>\n')
    m = parse_motion(text)
    assert dict(m.start_pose) == {"neck": -0.5, "back_1": 0.001}
    assert b'<JOINT id="neck"> -0.5 </JOINT>' in motion_to_bytes(m)  # written by name


def test_start_pose_is_row_0_of_the_keyframes_and_held_until_a_seq_names_the_joint() -> None:
    m = _posed_motion()
    q0 = np.linspace(-0.1, 0.1, N)
    kf = m.keyframes(q0)
    plain = _sample_motion().keyframes(q0)
    knee, back2 = JOINT_INDEX["left_knee"], JOINT_INDEX["back_2"]
    expected = q0.copy()
    expected[knee], expected[back2] = 0.1 + 0.2, -1 / 3
    assert kf.times[0] == 0.0 and np.array_equal(kf.q[0], expected)
    assert np.array_equal(q0, np.linspace(-0.1, 0.1, N))  # the caller's pose is not changed
    # back_2 is first named by SWAY (rows 4..9): it holds the start pose through STEP.
    np.testing.assert_array_equal(kf.q[1:4, back2], -1 / 3)
    # left_knee is named by STEP, so from row 1 on the rows are those without a START_POSE.
    np.testing.assert_array_equal(kf.q[1:, knee], plain.q[1:, knee])
    others = [i for i in range(N) if i not in (knee, back2)]
    np.testing.assert_array_equal(kf.q[:, others], plain.q[:, others])
    np.testing.assert_array_equal(kf.times, plain.times)
    assert m.duration() == _sample_motion().duration() == kf.times[-1]


def test_a_file_without_start_pose_parses_as_before() -> None:
    m = read_motion(DATA / "figure_4_1.xml")
    assert m.start_pose is None
    q0 = np.linspace(-0.1, 0.1, N)
    assert np.array_equal(m.keyframes(q0).q[0], q0)
    assert b"START_POSE" not in motion_to_bytes(m)
    same = Motion(m.joints, m.sequences, m.play, start_pose={})  # empty: no START_POSE
    assert same.start_pose is None and same == m and hash(same) == hash(m)
    assert b"START_POSE" not in motion_to_bytes(same)


def test_start_pose_is_immutable_hashable_and_pickles() -> None:
    m = _posed_motion()
    with pytest.raises(TypeError):
        m.start_pose["neck"] = 0.0  # type: ignore[index]
    assert pickle.loads(pickle.dumps(m)) == m
    swapped = Motion(m.joints, m.sequences, m.play, start_pose={"back_2": -1 / 3,
                                                                 "left_knee": 0.1 + 0.2})
    assert swapped == m and hash(swapped) == hash(m)  # equality ignores order
    other = Motion(m.joints, m.sequences, m.play, start_pose={"left_knee": 0.3})
    assert other != m and other != _sample_motion()


def test_edits_keep_the_start_pose() -> None:
    m = _posed_motion()
    edits = [
        m.with_point("STEP", "left_knee", 1, value=1.25),
        m.with_point("STEP", None, 1, time=0.6),
        m.with_point_added("HOLD", 0.9),
        m.without_point("STEP", 0),
        m.with_sequence(Sequence.explicit("EXTRA", [0.5], {"back_1": [0.3]})),
    ]
    for edited in edits:
        assert edited.start_pose == m.start_pose
        assert b"<START_POSE>" in motion_to_bytes(edited)


SP = "START_POSE"
INVALID_START = [
    # (case id, START_POSE content, joint expected in message, problem substrings)
    ("unknown-joint", '<JOINT id="elbow_9"> 0.1 </JOINT>', None, ["unknown joint 'elbow_9'"]),
    ("misspelt-joint", '<JOINT id="nek"> 0.1 </JOINT>', None, ["did you mean 'neck'"]),
    ("not-in-define", '<JOINT id="right_knee"> 0.1 </JOINT>', "right_knee", ["not in DEFINE"]),
    ("number-not-in-define", '<JOINT id="9"> 0.1 </JOINT>', "9", ["is not a DEFINE number"]),
    ("outside-limits", '<JOINT id="left_knee"> 2.7 </JOINT>', "left_knee",
     ["value 2.7 is outside the limits [-0.2, 2.5] rad (Table 3.3)"]),
    ("below-limits", '<JOINT id="neck"> -2.5 </JOINT>', "neck", ["outside the limits"]),
    ("duplicate", '<JOINT id="neck"> 0.1 </JOINT><JOINT id="neck"> 0.2 </JOINT>', "neck",
     ["duplicate JOINT in START_POSE"]),
    ("duplicate-by-number", '<JOINT id="neck"> 0.1 </JOINT><JOINT id="2"> 0.1 </JOINT>', "neck",
     ["duplicate JOINT in START_POSE"]),
    ("nan", '<JOINT id="neck"> nan </JOINT>', "neck", ["non-finite value 'nan'"]),
    ("inf", '<JOINT id="neck"> -inf </JOINT>', "neck", ["non-finite value '-inf'"]),
    ("overflow", '<JOINT id="neck"> 1e999 </JOINT>', "neck", ["non-finite value '1e999'"]),
    ("non-numeric", '<JOINT id="neck"> abc </JOINT>', "neck", ["non-numeric value 'abc'"]),
    ("two-values", '<JOINT id="neck"> 0.1 0.2 </JOINT>', "neck", ["has 2 values", "exactly one"]),
    ("no-value", '<JOINT id="neck"> </JOINT>', "neck", ["has 0 values", "exactly one"]),
    ("no-joints", "", None, ["has no JOINT elements"]),
    ("missing-id", "<JOINT> 0.1 </JOINT>", None, ["<JOINT> has no 'id' attribute"]),
    ("unexpected-attribute", '<JOINT id="neck" time="0"> 0.1 </JOINT>', None,
     ["unexpected attribute 'time'"]),
    ("unexpected-element", '<JOINT_DEF number="0"> neck </JOINT_DEF>', None,
     ["unexpected element <JOINT_DEF> in <START_POSE>"]),
    ("stray-text", 'oops <JOINT id="neck"> 0.1 </JOINT>', None, ["unexpected text 'oops'"]),
    ("nested-element", '<JOINT id="neck"> 0.1 <X/></JOINT>', "neck",
     ["unexpected element inside <JOINT>"]),
]


@pytest.mark.parametrize(("case", "start", "joint", "needles"), INVALID_START,
                         ids=[c[0] for c in INVALID_START])
def test_invalid_start_pose_raises_one_line_error(
    tmp_path: Path, case: str, start: str, joint: str | None, needles: list[str],
) -> None:
    path = _write(tmp_path, _with_start(_doc(_seq()), start + "\n"), name=f"{case}.xml")
    with pytest.raises(MotionError) as info:
        read_motion(path)
    message = str(info.value)
    assert message.startswith(f"{path}: START_POSE: ")
    assert "\n" not in message and "SEQ" not in message
    assert message.endswith(")") and "(line " in message
    if joint is not None:
        assert f"JOINT '{joint}'" in message
    for needle in needles:
        assert needle in message


def test_start_pose_error_names_the_line_of_the_joint(tmp_path: Path) -> None:
    path = _write(tmp_path, _with_start(_doc(_seq()), '<JOINT id="neck"> 0.1 </JOINT>\n'
                                                      '<JOINT id="left_knee"> 2.7 </JOINT>\n'))
    line = path.read_text().splitlines().index('<JOINT id="left_knee"> 2.7 </JOINT>') + 1
    with pytest.raises(MotionError, match=rf"^{path}: START_POSE: JOINT 'left_knee': value 2\.7 "
                                          rf".*\(line {line}\)$"):
        read_motion(path)


def test_start_pose_element_rules(tmp_path: Path) -> None:
    doc = _with_start(_doc(_seq()), '<JOINT id="neck"> 0.1 </JOINT>\n')
    twice = doc.replace("<MOTION_DEF>", "<START_POSE/>\n<MOTION_DEF>", 1)
    with pytest.raises(MotionError, match="more than one <START_POSE> element"):
        parse_motion(twice)
    with pytest.raises(MotionError, match=r"START_POSE: unexpected attribute 'at' on <START_POSE>"):
        parse_motion(doc.replace("<START_POSE>", '<START_POSE at="0">', 1))
    lo, hi = BY_NAME["left_knee"].lower, BY_NAME["neck"].upper
    edges = _with_start(_doc(_seq()), f'<JOINT id="left_knee"> {lo!r} </JOINT>\n'
                                      f'<JOINT id="neck"> {hi!r} </JOINT>\n')
    assert dict(parse_motion(edges).start_pose) == {"left_knee": lo, "neck": hi}  # inclusive


@pytest.mark.parametrize(("pose", "words"), [
    ({"neck": 9.0}, r"^<motion>: START_POSE: JOINT 'neck': value 9\.0 is outside the limits"),
    ({"neck": math.nan}, r"^<motion>: START_POSE: JOINT 'neck': non-finite value nan$"),
    ({"neck": math.inf}, r"^<motion>: START_POSE: JOINT 'neck': non-finite value inf$"),
    ({"right_knee": 0.1}, r"^<motion>: START_POSE: JOINT 'right_knee': is not in DEFINE"),
    ({"elbow_9": 0.1}, r"^<motion>: START_POSE: unknown joint 'elbow_9'"),
    ({3: 0.1}, r"^<motion>: START_POSE: unknown joint '3'"),
    ({"neck": "abc"}, r"^<motion>: START_POSE: JOINT 'neck': value 'abc' is not a number$"),
    ({"neck": "x"}, r"^<motion>: START_POSE: JOINT 'neck': value 'x' is not a number$"),
    ([("neck", 0.1)], r"^<motion>: START_POSE: start_pose must map joint names to values"),
])
def test_motion_constructor_validates_the_start_pose(pose: object, words: str) -> None:
    with pytest.raises(MotionError, match=words):
        Motion(("neck",), (Sequence.explicit("A", [0.5], {"neck": [0.0]}),),
               start_pose=pose)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------
# '*' (Webots' "not commanded") and the recorded interpolation


def test_star_values_and_interp_round_trip_through_xml() -> None:
    text = (_doc(_seq(joints='<JOINT id="left_knee"> 0.1 * 0.3 </JOINT>\n<JOINT id="neck"> * 0.2 * </JOINT>',
                      time_def='<TIME_DEF type="explicit"> 0.5 1.0 1.5 </TIME_DEF>'))
            .replace("<GLOBAL_DEF>", '<GLOBAL_DEF interp="linear">')
            .replace("</DEFINE>", '</DEFINE>\n<START_POSE><JOINT id="back_1"> * </JOINT></START_POSE>'))
    m = parse_motion(text)
    assert m.interp == "linear" and m.start_pose == {"back_1": None}
    assert m.sequences[0].values["left_knee"] == (0.1, None, 0.3)
    assert m.sequences[0].values["neck"] == (None, 0.2, None)
    back = parse_motion(motion_to_bytes(m))
    assert back == m and back.interp == "linear"
    kf = m.keyframes(np.zeros(N))
    k = JOINT_INDEX["left_knee"]
    assert kf.q[:, k].tolist() == [0.0, 0.1, 0.1, 0.3] and kf.commanded[:, k].tolist() == [True, True, False, True]
    assert not kf.commanded[0, JOINT_INDEX["back_1"]]


def test_star_is_the_only_token_besides_numbers_and_interp_must_be_known() -> None:
    with pytest.raises(MotionError, match="non-numeric value '\\*\\*'"):
        parse_motion(_doc(_seq(joints='<JOINT id="left_knee"> ** 0.2 </JOINT>')))
    with pytest.raises(MotionError, match="unknown interp 'cubic'.*linear"):
        parse_motion(_doc(_seq()).replace("<GLOBAL_DEF>", '<GLOBAL_DEF interp="cubic">'))
    with pytest.raises(MotionError, match="non-numeric time"):
        parse_motion(_doc(_seq(time_def='<TIME_DEF type="explicit"> * 1.0 </TIME_DEF>')))


def test_editing_sets_and_keeps_stars() -> None:
    m = Motion(("left_knee", "neck"), (Sequence.explicit("S", (0.5, 1.0), {"left_knee": (0.1, 0.2),
                                                                          "neck": (0.0, None)}),),
               interp="linear")
    starred = m.with_point("S", "left_knee", 0, uncommanded=True)
    assert starred.sequences[0].values["left_knee"] == (None, 0.2) and starred.interp == "linear"
    assert starred.with_point("S", "left_knee", 0, value=0.3).sequences[0].values["left_knee"] == (0.3, 0.2)
    added = m.with_point_added("S", 0.75)
    assert added.sequences[0].values["left_knee"] == (0.1, pytest.approx(0.15), 0.2)
    assert added.sequences[0].values["neck"] == (0.0, None, None)  # beside a '*': a '*'
    with pytest.raises(MotionError, match="a number or '\\*', not both"):
        m.with_point("S", "neck", 0, value=0.1, uncommanded=True)
