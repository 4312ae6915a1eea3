"""Motion files from and to the browser, without a browser: the session's motion as XML or
Webots .motion, and an uploaded file of either kind stored (validated) and loaded."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from app.errors import InvalidInput
from sim.errors import MotionError
from sim.motion import parse_motion, parse_webots_motion
from sim.robots import robot_spec
from tests.test_web_view import USER
from web.motion_files import motion_download, store_upload, upload_name


def test_the_sessions_motion_downloads_in_both_formats_playing_the_same(view):
    from sim.motion.webots_export import EXPORT_TOLERANCE
    from sim.runner import RunConfig, motion_targets

    storage = view.session.storage
    name, xml = motion_download(storage, "sway", "Figure 4.1 XML")
    assert name == "sway.xml" and xml == storage.read_motion("sway").raw
    name, webots = motion_download(storage, "sway", "Webots .motion", interp="simple")
    assert name == "sway.motion" and webots.startswith(b"#WEBOTS_MOTION,V1.0,")
    a, b = parse_motion(xml), parse_webots_motion(webots)
    assert b.interp == "linear" and len(b.joints) == len(robot_spec(a.robot).joint_names)
    # the .motion's straight lines are the sway's simple cubic, to EXPORT_TOLERANCE at every step
    (_, qa), (_, qb) = motion_targets(a, RunConfig(interp="simple"), 0.001), motion_targets(b, RunConfig(interp="linear"), 0.001)
    assert qa.shape == qb.shape and abs(qa - qb).max() <= EXPORT_TOLERANCE + 1e-6
    # played linear here, it downloads as its via points exactly
    _, exact = motion_download(storage, "sway", "Webots .motion", interp="linear")
    ka, kb = (m.keyframes(robot_spec(m.robot).pose()) for m in (a, parse_webots_motion(exact)))
    assert ka.q.shape == kb.q.shape and (ka.q == kb.q).all()


def test_an_uploaded_webots_file_is_stored_and_loaded_and_a_bad_one_is_refused(view):
    storage = view.session.storage
    _, webots = motion_download(storage, "walk", "Webots .motion")
    c = view.controls
    c.g_upload._impl.value = SimpleNamespace(name="my walk.motion", content=webots)
    c._on_upload(USER)
    assert view.session.motion == "my_walk" and storage.exists("my_walk")
    assert storage.read_motion("my_walk").motion.robot == "qrio"
    with pytest.raises(MotionError, match="bad.motion"):
        store_upload(storage, "bad.motion", b"#WEBOTS_MOTION,V2.0,back_1\n00:00:000,P,0\n")
    assert not storage.exists("bad")
    with pytest.raises(InvalidInput, match="upload a Figure 4.1 .xml or a Webots .motion"):
        store_upload(storage, "notes.txt", b"hello")
    assert upload_name("../../x y.xml") == "x_y"
