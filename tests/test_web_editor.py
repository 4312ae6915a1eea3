"""The via-point editor panel (web.editor) on a real view and workspace, without a browser."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from app.service import Service
from app.session import Session
from app.store.storage import Storage
from web import plots
from web.view import View

USER = SimpleNamespace(client=object())  # an event from a browser (not our own assignment)


@pytest.fixture
def view(tmp_path):
    session = Session(Storage(tmp_path / "ws"))  # jobs never started: no worker process
    session.storage.acquire()
    session.load_motion("sway")
    v = View(Service(session), port=0)
    v.open_tab(v.server.gui, "no browser")  # a tab's controls, without a browser
    v._sync_from_session(force=True)
    yield v
    v.close()
    session.storage.release()


def _seq(view, seq_id):
    return view.session.storage.read_motion(view.session.motion).motion.sequence(seq_id)


def test_add_remove_and_undo_go_through_storage(view):
    ed = view.controls.editor
    ed.g_seq.value = "SHIFT_LEFT"
    ed.show()
    original = view.session.storage.read_motion("sway").raw
    before = _seq(view, "SHIFT_LEFT")
    ed.g_new_time.value = 1.8
    ed._on_add(USER)
    added = _seq(view, "SHIFT_LEFT")
    assert added.times == (before.times[0], 1.8, before.times[1])
    ed.g_index.value = 0
    ed._on_remove(USER)
    assert _seq(view, "SHIFT_LEFT").times == (1.8, before.times[1])
    ed._on_undo(USER)
    assert _seq(view, "SHIFT_LEFT") == added
    ed._on_undo(USER)
    assert view.session.storage.read_motion("sway").raw == original
    assert ed.g_undo.disabled


def test_undo_after_someone_else_edited_is_refused_and_loses_nothing(view):
    ed = view.controls.editor
    ed.g_seq.value = "SHIFT_LEFT"
    ed.show()
    ed.g_new_time.value = 1.7
    ed._on_add(USER)
    # an edit through the API's path, after ours
    view.session.storage.update_motion(
        "sway", lambda m: m.with_point("SHIFT_LEFT", "left_hip_3", 0, value=-0.2))
    theirs = view.session.storage.read_motion("sway").raw
    ed._on_undo(USER)
    assert view.session.storage.read_motion("sway").raw == theirs
    assert not ed.g_undo.disabled  # still undoable once the conflict is resolved


def test_an_invalid_new_point_is_refused_and_nothing_changes(view):
    ed = view.controls.editor
    ed.g_seq.value = "SHIFT_LEFT"
    ed.show()
    raw = view.session.storage.read_motion("sway").raw
    ed.g_new_time.value = _seq(view, "SHIFT_LEFT").times[0]  # an existing via point's time
    ed._on_add(USER)
    assert view.session.storage.read_motion("sway").raw == raw
    assert ed.g_undo.disabled


def test_the_curve_follows_the_dragged_value_before_it_is_applied(view):
    ed = view.controls.editor
    ed.g_seq.value, ed.g_index.value = "SHIFT_LEFT", 0
    ed.show()
    ed.g_joint.value = "left_hip_3"
    ed.show()
    x, curve, vias, _ = (np.asarray(d) for d in ed.g_curve.data)
    marked = np.flatnonzero(vias < plots.OFF_CHART)  # the chart's missing values sit off-chart
    assert vias[marked[0]] == pytest.approx(-0.24)
    raw = view.session.storage.read_motion("sway").raw
    ed.g_value.value = -0.1
    ed._on_value(USER)
    x2, curve2, vias2, _ = (np.asarray(d) for d in ed.g_curve.data)
    assert vias2[marked[0]] == pytest.approx(-0.1)
    assert view.session.storage.read_motion("sway").raw == raw  # a preview, not saved


def test_save_as_copies_the_motion_and_makes_it_the_sessions(view):
    ed = view.controls.editor
    ed.g_save_name.value = "sway_mine"
    ed._on_save_as(USER)
    assert view.session.motion == "sway_mine"
    assert (view.session.storage.read_motion("sway_mine").motion
            == view.session.storage.read_motion("sway").motion)
    ed._on_save_as(USER)  # the name exists now: refused, the session keeps its motion
    assert view.session.motion == "sway_mine"
    ed.g_save_name.value = "../escape"
    ed._on_save_as(USER)
    assert view.session.motion == "sway_mine"


def test_a_via_point_made_a_star_is_saved_shown_and_played_linear(view):
    """The editor's '*' (not commanded): saved through storage, shown as not commanded with the
    held value on the slider, no mark on the curve; the panel names the peak commanded speed."""
    ed = view.controls.editor
    ed.g_seq.value, ed.g_joint.value, ed.g_index.value = "SHIFT_LEFT", "left_hip_3", 1
    ed.show()
    assert "peak commanded speed (simple)" in ed.g_speed.content and "within its motor's 10 rad/s" in ed.g_speed.content
    ed.g_star.value = True
    ed._on_apply(USER)
    seq = _seq(view, "SHIFT_LEFT")
    assert seq.values["left_hip_3"] == (-0.24, None)
    ed.show()
    assert ed.g_star.value is True and ed.g_value.value == pytest.approx(-0.24)  # the held value
    chart = plots.curve_chart(view.session.storage.read_motion("sway").motion, "SHIFT_LEFT", "left_hip_3", 1,
                              interp="linear")
    marks = chart.data[2][~np.isnan(chart.data[2])]
    assert len(marks) == 1 and marks[0] == pytest.approx(-0.24)  # the '*' is not marked
    ed.g_star.value = False
    ed.g_value.value = -0.2
    ed._on_apply(USER)
    assert _seq(view, "SHIFT_LEFT").values["left_hip_3"] == (-0.24, -0.2)
