"""The session layer without the web: validated settings, persistence, job submission rules."""

from __future__ import annotations

import pytest

from app.errors import InvalidInput, NotFound, QueueFull
from app.jobs.manager import JobManager
from app.session import Session, updated
from app.store.storage import Storage
from sim.counterbalance import CorrectionConfig
from sim.environment import Environment
from tests.test_api_support import SHORT


class _NoWorker:
    """Stands in for a worker process that never starts (jobs stay queued)."""

    def __init__(self) -> None:
        raise AssertionError("no worker in these tests")


@pytest.fixture
def session(tmp_path):
    storage = Storage(tmp_path)
    s = Session(storage, JobManager(storage, max_queue=2, worker_factory=_NoWorker))
    yield s
    s.storage.release()


def test_defaults_are_valid():
    env, cfg = Environment(), CorrectionConfig()
    assert env.to_dict() == {"wind": [0.0, 0.0, 0.0], "wind_mode": "force", "slope": 0.0, "pushes": []}
    assert cfg.alpha == 0.5 and cfg.iterations == 5 and cfg.interp == "simple"
    assert cfg.jacobian == "table-analytic"


@pytest.mark.parametrize("changes, field", [
    ({"alpha": 0.0}, "alpha"), ({"alpha": float("nan")}, "alpha"), ({"alpha": True}, "alpha"),
    ({"zeta": -0.1}, "zeta"), ({"iterations": 0}, "iterations"), ({"iterations": 2.5}, "iterations"),
    ({"joints": "back_1"}, "joints"), ({"joints": ["back_1", "back_1"]}, "joints"),
    ({"joints": ["hip"]}, "joints"), ({"interp": "cubic"}, "interp"),
    ({"jacobian": "table"}, "jacobian"), ({"speed": 1}, "speed"),
])
def test_settings_refusals_name_the_field(changes, field):
    with pytest.raises(InvalidInput) as info:
        updated(CorrectionConfig(), changes, "settings")
    assert info.value.field == field and field in str(info.value)


@pytest.mark.parametrize("changes, field", [
    ({"wind": (1, 2)}, "wind"), ({"wind": "abc"}, "wind"), ({"wind": (0, 0, float("inf"))}, "wind"),
    ({"wind": (5000, 0, 0)}, "wind"), ({"wind_mode": "gust"}, "wind_mode"), ({"slope": 0.31}, "slope"),
    ({"slope": "0.1"}, "slope"),
])
def test_environment_refusals_name_the_field(changes, field):
    with pytest.raises(InvalidInput) as info:
        updated(Environment(), changes, "environment")
    assert field in str(info.value)


def test_alpha_one_and_zeta_zero_are_allowed():
    cfg = updated(CorrectionConfig(), {"alpha": 1, "zeta": 0, "iterations": 50}, "settings")
    assert cfg.alpha == 1.0 and isinstance(cfg.alpha, float) and cfg.zeta == 0.0


def test_state_survives_a_new_session(session, tmp_path):
    session.storage.save_motion_xml("short", SHORT.encode())
    session.load_motion("short")
    session.set_environment({"wind": [-0.2, 0, 0]})
    session.set_settings({"joints": ["back_1"], "alpha": 0.2})
    again = Session(Storage(tmp_path), JobManager(session.storage, worker_factory=_NoWorker))
    assert again.motion == "short" and again.environment.wind == (-0.2, 0.0, 0.0)
    assert again.settings.joints == ("back_1",) and again.settings.alpha == 0.2


def test_a_corrupt_state_file_falls_back_to_defaults(tmp_path):
    (tmp_path / "session.json").write_text('{"settings": {"alpha": 7}, "motion": "../x"}')
    s = Session(Storage(tmp_path), JobManager(Storage(tmp_path), worker_factory=_NoWorker))
    assert s.settings == CorrectionConfig() and s.motion == "stand"


def test_submit_rules(session):
    with pytest.raises(InvalidInput, match="unknown job kind"):
        session.submit("walk")
    with pytest.raises(NotFound):
        session.submit("regular", motion="nowhere")
    with pytest.raises(InvalidInput, match="only experiment jobs take a preset"):
        session.submit("regular", preset="exp1")
    with pytest.raises(InvalidInput, match="experiment jobs need a preset"):
        session.submit("experiment")


def test_the_queue_is_bounded_and_a_queued_job_can_be_cancelled(session):
    # the manager is not started: nothing runs, jobs wait
    first = session.submit("regular", motion="stand")
    session.submit("regular", motion="stand", environment={"slope": 0.1})
    with pytest.raises(QueueFull, match="job queue is full"):
        session.submit("regular")
    assert session.jobs.cancel(first["id"])["state"] == "cancelled"
    third = session.submit("regular", settings={"interp": "akima"})
    assert third["state"] == "queued" and third["settings"]["interp"] == "akima"
    assert session.settings.interp == "simple"
    row = session.storage.history.get(third["id"])
    assert row["request"]["settings"]["interp"] == "akima" and row["state"] == "queued"
    assert (session.storage.jobs_dir / str(third["id"]) / "motion.xml").read_bytes() == \
        session.storage.read_motion("stand").raw


def test_a_job_record_is_read_only_all_the_way_down_and_answers_the_snapshot(session):
    from app.service import JobRecord

    snapshot = session.submit("regular", motion="stand", environment={"wind": [0.5, 0.0, 0.0]})
    record = JobRecord.of(snapshot)
    with pytest.raises(TypeError):
        record.spec["environment"]["wind"] = [1.0, 0.0, 0.0]
    with pytest.raises(TypeError):
        record.progress["fraction"] = 1.0
    assert record.spec["environment"]["wind"] == (0.5, 0.0, 0.0)
    snapshot["environment"]["wind"][0] = 9.0  # a later change of the snapshot reaches no record
    assert record.spec["environment"]["wind"][0] == 0.5
    answer = record.to_dict()
    assert answer["environment"]["wind"] == [0.5, 0.0, 0.0] and type(answer["settings"]) is dict
    answer["environment"]["wind"][0] = 9.0  # the answer is the caller's own copy
    assert record.to_dict()["environment"]["wind"] == [0.5, 0.0, 0.0]


def test_a_motion_that_records_its_interpolation_plays_with_it(session):
    """A Webots .motion (stored as XML recording interp="linear") and HOAP-2's walks play linear
    when the session loads them, and in a job for another motion; other motions keep the
    session's choice."""
    from sim.motion.webots import parse_webots_motion

    motion = parse_webots_motion("#WEBOTS_MOTION,V1.0,neck\n00:00:000,a,0\n00:00:500,b,0.3\n", source="n.motion")
    session.storage.save_motion("nod", motion)
    session.set_settings({"interp": "akima"})
    spec, _ = session.spec("regular", motion="nod")  # another motion: its own interpolation
    assert spec.settings.interp == "linear"
    spec, _ = session.spec("regular", motion="stand")
    assert spec.settings.interp == "akima"
    session.load_motion("nod")
    assert session.settings.interp == "linear"
    session.load_motion("stand")  # records none: the session's choice stays
    assert session.settings.interp == "linear"
    session.set_settings({"interp": "simple"})
    spec, _ = session.spec("experiment", preset="exp1")  # QRIO's walk records none
    assert spec.settings.interp == "simple"
    session.set_robot("hoap2")
    spec, _ = session.spec("experiment", preset="exp1")  # HOAP-2's walk records linear
    assert spec.settings.interp == "linear" and spec.motion == "walk"
