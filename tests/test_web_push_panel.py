"""The push editor of a tab, without a browser: pushes added, changed and removed go to the
session's environment (checked there), the list and the replay's timeline show them."""

from __future__ import annotations

from tests.test_web_view import USER
from web.push_panel import NEW, push_label, timeline_marks


def test_a_push_added_changed_and_removed_in_the_view_is_the_sessions(view):
    panel = view.controls.pushes
    panel.g_start.value, panel.g_body.value = 3.3, "body"
    panel.g_force.value, panel.g_duration.value = (5.94, 0.0, 0.0), 0.2
    panel._write(USER, panel._pushes + [panel._fields()])
    (push,) = view.session.environment.pushes
    assert (push.start_s, push.body, push.force, push.duration_s) == (3.3, "body", (5.94, 0.0, 0.0), 0.2)
    label = push_label(0, push.to_dict())
    assert tuple(panel.g_list.options) == (NEW, label) and label == "1: body (+5.94, +0, +0) N, 3.3-3.5 s"
    panel.g_list.value = label
    panel._on_pick(USER)
    panel.g_force.value = (-8.0, 0.0, 0.0)
    panel._edit(USER, replace=True)
    assert view.session.environment.pushes[0].force == (-8.0, 0.0, 0.0)
    panel.g_list.value = tuple(panel.g_list.options)[1]
    panel._edit(USER, replace=False)
    assert view.session.environment.pushes == () and tuple(panel.g_list.options) == (NEW,)


def test_a_push_on_a_body_the_robot_lacks_is_refused_and_nothing_changes(view):
    panel = view.controls.pushes
    assert "left_shoulder_link" not in panel.g_body.options
    fields = dict(panel._fields(), body="left_shoulder_link")
    panel._write(USER, [fields])
    assert view.session.environment.pushes == ()
    # the bodies offered are the session robot's
    view.session.set_robot("hoap2")
    view._sync_from_session(force=True)
    from app.session import body_names

    assert tuple(panel.g_body.options) == body_names("hoap2") and panel.g_body.value == "body"


def test_the_replays_timeline_marks_each_push_start():
    pushes = [{"start_s": 3.3, "body": "body", "force": [5, 0, 0], "duration_s": 0.2},
              {"start_s": 7.25, "body": "waist", "force": [0, 3, 0], "duration_s": 0.1}]
    assert timeline_marks(pushes) == ((3.3, "push 1"), (7.25, "push 2"))
    assert timeline_marks([]) is None
