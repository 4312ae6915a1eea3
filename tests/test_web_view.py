"""The view bound to a session, without a browser: edits go to the session, session changes
come back to the GUI (every tab's), a trace replays (one scene update per frame), one tab holds
control and the others watch."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from sim.motion import read_motion
from sim.runner import RunConfig, run
from sim.trace_io import read_trace, write_trace_csv
from web.controls import Tabs
from web.frame_loop import FRAME_S, frame_pause
from web.replay import Replay

USER = SimpleNamespace(client=object())  # an event from a browser (not our own assignment)


def test_gui_edits_go_through_the_session(view):
    s = view.session
    s.load_motion("sway")
    view._sync_from_session(force=True)
    c = view.controls
    ed = c.editor
    seq = ed.g_seq.value
    joint = ed.g_joint.value
    ed.g_value.value = ed.g_value.value + 0.05
    expected = ed.g_value.value
    ed._on_apply(USER)
    motion = s.storage.read_motion("sway").motion
    got = next(q for q in motion.sequences if q.id == seq).values[joint][0]
    assert got == pytest.approx(expected)
    c.g_joints["neck"].value = True  # our own assignment: ignored
    assert "neck" not in s.settings.joints
    c._on_joint_box(USER)
    assert "neck" in s.settings.joints
    c.g_wind.value = (-1.0, 0.0, 0.0)
    c._on_environment(USER)
    assert s.environment.wind == (-1.0, 0.0, 0.0)


def test_an_invalid_edit_is_refused_and_the_gui_shows_the_session_again(view):
    c = view.controls
    for box in c.g_joints.values():
        box.value = False
    c._on_joint_box(USER)  # no joint at all: refused by the session
    assert view.session.settings.joints == ("back_1", "back_2")
    assert c.g_joints["back_1"].value and c.g_joints["back_2"].value


def test_api_side_changes_show_in_the_gui(view):
    view.session.set_settings({"joints": ["left_hip_3"], "alpha": 0.25})
    view.session.set_environment({"wind": [0.0, 2.0, 0.0], "slope": 0.05})
    view._sync_from_session()
    c = view.controls
    assert c.g_joints["left_hip_3"].value and not c.g_joints["back_1"].value
    assert c.g_alpha.value == 0.25 and tuple(c.g_wind.value) == (0.0, 2.0, 0.0)
    assert view.scene.robot.frame.slope == pytest.approx(0.05)


def test_a_trace_replays_one_atomic_update_per_frame(view, tmp_path, motions_dir):
    motion = read_motion(motions_dir / "stand.xml")
    result = run(motion, RunConfig(tail_s=0.0))
    path = tmp_path / "trace.csv"
    write_trace_csv(result.trace.truncate(400), path)
    view.replay = Replay({"id": 1, "environment": {"wind": [-1.0, 0, 0], "slope": 0.0}},
                         read_trace(path))
    before = view.scene.updates
    for i in (0, 100, 399):
        view.show_frame(i)
    assert view.scene.updates == before + 3
    contacts, polygon = view.scene.contacts()
    assert len(contacts) == 8 and len(polygon) >= 4  # both soles flat: all corners touch
    # the trunk's centre of mass is where the trace has it
    trunk = view.scene.robot.frame.to_ground(view.scene.data.xipos[view.scene.robot.trunk])
    assert np.allclose(trunk, view.replay.trunk[399], atol=1e-6)
    assert view.scene.h_wind.visible


def test_the_followed_camera_keeps_its_offset_and_the_framing_is_the_initial_view():
    from web.camera import CAMERA_LOOK_AT, CAMERA_POSITION, follow_camera, framing

    pos, look = follow_camera((1.0, -1.0, 0.6), (0.2, 0.0, 0.15), (0.7, 0.1, 0.3))
    assert np.allclose(look, (0.7, 0.1, 0.15)) and np.allclose(pos - look, (0.8, -1.0, 0.45))
    pos, look = framing((0.0, 0.0, 0.3))  # looks at the waist's ground point, at the initial view's height
    assert np.allclose(look, (0.0, 0.0, CAMERA_LOOK_AT[2]))
    assert np.allclose(pos - look, np.subtract(CAMERA_POSITION, CAMERA_LOOK_AT))  # from the initial view's side
    pos2, look2 = framing((2.0, 0.5, 0.3))
    assert np.allclose(pos2 - pos, (2.0, 0.5, 0.0)) and np.allclose(look2 - look, (2.0, 0.5, 0.0))


def test_control_passes_to_the_longest_open_tab_when_the_holder_closes():
    tabs = Tabs()
    for key in "abc":
        tabs.open(key, key.upper())
    assert tabs.holder == "A" and len(tabs) == 3
    tabs.take("C")
    assert tabs.holder == "C"
    tabs.close("c")  # the holder closes: the longest-open tab left holds control
    assert tabs.holder == "A"
    tabs.close("a")
    assert tabs.holder == "B" and list(tabs) == ["B"] and tabs.opened == 3
    tabs.take("Z")  # not open: nothing changes
    assert tabs.holder == "B"
    tabs.close("b")
    assert tabs.holder is None


def test_a_watching_tab_is_disabled_refused_and_kept_in_sync_until_it_takes_control(view):
    first = view.controls
    second = view.open_tab(view.server.gui, "second")  # opened later: it watches
    assert view.controls is first and first.in_control and not second.in_control
    assert second.g_who.content == "Watching — tab 1 has control"
    assert first.g_who.content.startswith("**You have control**")
    assert second.g_alpha.disabled and second.g_regular.disabled and second.editor.g_value.disabled
    assert second.g_joints["back_1"].disabled and second.sweep.g_start.disabled and second.g_play.disabled
    assert not second.g_take.disabled and not second.downloads.g_download.disabled  # downloads stay
    assert not first.g_alpha.disabled and first.g_take.disabled
    second.g_alpha.value = 0.9
    second._on_settings(USER)  # an edit from the watcher: refused, its field shows the session again
    assert view.session.settings.alpha == 0.5 and second.g_alpha.value == 0.5
    view.session.set_settings({"alpha": 0.3})  # through the API: shows in every tab
    view._sync_from_session()
    assert first.g_alpha.value == second.g_alpha.value == 0.3
    view.take_control(second, USER)
    assert view.controls is second and not second.g_alpha.disabled and first.g_alpha.disabled
    assert first.g_who.content == "Watching — tab 2 has control"
    second.g_alpha.value = 0.4
    second._on_settings(USER)
    assert view.session.settings.alpha == 0.4 and first.g_alpha.value == 0.4
    view.close_tab("second")
    assert view.controls is first and not first.g_alpha.disabled


def test_a_run_that_fell_in_the_settle_or_outran_its_motors_is_named_so():
    """The view's words for a summary's outcome and its speed report (results table, job line)."""
    from web.results_panel import outcome_text, speed_text, table

    summary = {"outcome": "fell_in_settle", "fell": True, "peak_speed_rad_s": 12.5, "peak_speed_joint": "left_knee",
               "peak_speed_t_s": 2.02, "over_speed_joints": 2, "fzmp_episodes": 1}
    assert outcome_text(summary) == "fell in the settle, before the motion started"
    assert speed_text(summary) == "12.50 rad/s, left_knee at 2.020 s (**2 joint(s) over their motors' limit**)"
    text = table({"id": 3, "kind": "regular", "motion": "m", "summary": summary}, None)
    assert "| outcome | fell in the settle, before the motion started |" in text


def test_the_frame_loop_pauses_the_rest_of_the_period_and_never_less_than_a_frame_took():
    # viser sends nothing while a thread is inside an atomic block: a slow frame is followed by
    # a pause as long as itself, so the sender gets half the time (web.frame_loop.frame_pause)
    assert frame_pause(0.004) == pytest.approx(FRAME_S - 0.004)
    assert frame_pause(FRAME_S / 2) == pytest.approx(FRAME_S / 2)
    assert frame_pause(0.05) == pytest.approx(0.05)
    assert frame_pause(0.05) > FRAME_S - 0.05  # where the old pause was none


def test_serve_without_the_environment_map_lights_the_scene_without_it(tmp_path, monkeypatch):
    """``serve --no-environment-map`` reaches viser: the scene's environment map is set to none
    (the default keeps viser's own)."""
    import viser

    from app.cli.parser import build_parser
    from app.service import Service
    from app.session import Session
    from app.store.storage import Storage
    from web.view import View

    assert build_parser().parse_args(["serve", "--no-environment-map"]).environment_map is False
    assert build_parser().parse_args(["serve"]).environment_map is True
    calls: list[object] = []
    real = viser.ViserServer

    class Spied(real):  # type: ignore[misc, valid-type]
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            monkeypatch.setattr(self.scene, "configure_environment_map", lambda hdri, **kw: calls.append(hdri))

    monkeypatch.setattr(viser, "ViserServer", Spied)
    for environment_map, expected in ((True, []), (False, [None])):
        calls.clear()
        session = Session(Storage(tmp_path / f"ws{environment_map}"))
        session.storage.acquire()
        v = View(Service(session), port=0, environment_map=environment_map)
        try:
            assert calls == expected
        finally:
            v.close()
            session.storage.release()
