"""Storage: names, atomic writes (killed mid-save), preconditions, templates, history."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time

import pytest

from app.errors import Conflict, InvalidInput, NotFound, PreconditionFailed, TooLarge, WorkspaceBusy
from app.store.history import History
from app.store.names import atomic_write, check_file_name, check_name
from app.store.preconditions import check_preconditions, etag_of
from app.store.storage import Storage
from sim.errors import MotionError
from sim.motion import Motion, Sequence, motion_to_bytes, parse_motion
from tests.test_api_support import ROOT, SHORT, TEMPLATES


@pytest.fixture
def storage(tmp_path):
    s = Storage(tmp_path / "ws")
    yield s
    s.release()


@pytest.mark.parametrize("name", ["walk", "walk_tuned", "A-1", "x" * 64])
def test_allowed_names(name):
    assert check_name(name) == name


@pytest.mark.parametrize("name", ["", "x" * 65, "../x", "a/b", "a.b", "a b", ".", "..", "\u00e9", "a\x00",
                                  None, 5])
def test_refused_names(name):
    with pytest.raises(InvalidInput, match="is not allowed"):
        check_name(name)


@pytest.mark.parametrize("name", ["..", ".x", "a/b", "", "x" * 65, "a..b"])
def test_refused_file_names(name):
    with pytest.raises(InvalidInput):
        check_file_name(name)


def test_templates_are_read_and_never_written(storage):
    before = hashlib.sha256((TEMPLATES / "stand.xml").read_bytes()).hexdigest()
    stored = storage.read_motion("stand")
    assert stored.origin == "template" and stored.has_template
    lean = stored.motion.with_point("HOLD", "back_1", 0, value=0.1)
    edited, created = storage.save_motion("stand", lean, if_match=stored.etag)
    assert not created and edited.origin == "workspace" and edited.etag != stored.etag
    assert storage.read_motion("stand").motion == lean
    assert hashlib.sha256((TEMPLATES / "stand.xml").read_bytes()).hexdigest() == before
    assert storage.delete_motion("stand", if_match=edited.etag) is True
    assert storage.read_motion("stand").origin == "template"


def test_listing_ignores_other_files(storage):
    (storage.motions_dir / "bad name.xml").write_text(SHORT)
    (storage.motions_dir / ".short.xml.abc.tmp").write_text("half")
    (storage.motions_dir / "notes.txt").write_text("x")
    storage.save_motion_xml("short", SHORT.encode())
    names = [m.name for m in storage.list_motions()]
    assert "short" in names and "stand" in names and "bad name" not in names
    storage.acquire()  # opening the workspace tidies stray temp files
    assert not list(storage.motions_dir.glob(".*.tmp"))


def test_preconditions():
    check_preconditions('"a"', if_match='"a"')
    check_preconditions('"a"', if_match='"b", "a"')
    check_preconditions('"a"', if_match="*")
    check_preconditions(None, if_none_match="*")
    for current, kw in [('"a"', {"if_match": '"b"'}), ('"a"', {"if_match": 'W/"a"'}),
                        (None, {"if_match": "*"}), ('"a"', {"if_none_match": "*"})]:
        with pytest.raises(PreconditionFailed):
            check_preconditions(current, **kw)


def test_stale_write_changes_nothing(storage):
    first, created = storage.save_motion_xml("short", SHORT.encode())
    assert created
    second = storage.update_motion("short", lambda m: m.with_point("HOLD", "back_1", 1, value=0.1),
                                   if_match=first.etag)
    with pytest.raises(PreconditionFailed):
        storage.update_motion("short", lambda m: m.with_point("HOLD", "back_1", 1, value=0.2),
                              if_match=first.etag)
    with pytest.raises(PreconditionFailed):
        storage.save_motion_xml("short", SHORT.encode(), if_match=first.etag)
    assert storage.read_motion("short").raw == second.raw


def test_invalid_and_oversized_uploads_are_refused(storage):
    with pytest.raises(MotionError, match="short: SEQ 'HOLD'"):
        storage.save_motion_xml("short", SHORT.replace("0.25 0.5", "0.5 0.25").encode())
    with pytest.raises(TooLarge):
        storage.save_motion_xml("short", b" " * 2_000_001)
    with pytest.raises(NotFound):
        storage.read_motion("short")


def test_copy_refuses_an_existing_name(storage):
    storage.copy_motion("stand", "mine")
    assert storage.read_motion("mine").raw == (TEMPLATES / "stand.xml").read_bytes()
    with pytest.raises(Conflict):
        storage.copy_motion("stand", "sway")
    with pytest.raises(InvalidInput):
        storage.copy_motion("stand", "../up")


def test_atomic_write_leaves_no_temp_file(tmp_path):
    target = tmp_path / "f.bin"
    atomic_write(target, b"one")
    atomic_write(target, b"two")
    assert target.read_bytes() == b"two" and os.listdir(tmp_path) == ["f.bin"]


def test_a_write_that_fails_midway_keeps_the_old_file(storage, monkeypatch):
    old, _ = storage.save_motion_xml("short", SHORT.encode())

    def broken(src, dst):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "replace", broken)
    with pytest.raises(OSError):
        storage.save_motion("short", old.motion.with_point("HOLD", "back_1", 1, value=0.3))
    monkeypatch.undo()
    assert storage.read_motion("short").raw == old.raw
    assert [p.name for p in storage.motions_dir.iterdir()] == ["short.xml"]


def test_one_server_per_workspace(tmp_path):
    a, b = Storage(tmp_path), Storage(tmp_path)
    a.acquire()
    with pytest.raises(WorkspaceBusy, match=f"pid {os.getpid()}"):
        b.acquire()
    a.release()
    b.acquire()
    b.release()


_WRITER = """
import sys
from sim.motion import parse_motion
from app.store.storage import Storage
storage = Storage(sys.argv[1])
versions = [parse_motion(open(p, 'rb').read()) for p in sys.argv[2:4]]
i = 0
while True:
    storage.save_motion("big", versions[i % 2])
    i += 1
    if i == 2:
        print("writing", flush=True)
"""


def _big_motion(value: float) -> Motion:
    k = 4000
    values = {name: [value] * k for name in ("back_1", "back_2", "left_knee", "right_knee")}
    seq = Sequence.explicit("BIG", [0.001 * (i + 1) for i in range(k)], values)
    return Motion(tuple(values), (seq,))


def test_killing_a_process_during_a_save_leaves_a_readable_motion(tmp_path):
    a, b = _big_motion(0.1), _big_motion(0.2)  # about 400 kB each: a kill often lands mid-write
    pa, pb = tmp_path / "a.xml", tmp_path / "b.xml"
    pa.write_bytes(motion_to_bytes(a))
    pb.write_bytes(motion_to_bytes(b))
    workspace = tmp_path / "ws"
    for delay in (0.05, 0.09, 0.13, 0.21, 0.31):
        proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(workspace), str(pa), str(pb)],
                                cwd=ROOT, stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "writing"
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        proc.stdout.close()
        raw = (workspace / "motions" / "big.xml").read_bytes()
        assert parse_motion(raw) in (a, b)
    storage = Storage(workspace)
    storage.acquire()
    assert storage.read_motion("big").motion in (a, b)
    assert not list((workspace / "motions").glob(".*.tmp"))
    storage.release()


def test_history_rows(tmp_path):
    history = History(tmp_path / "h.sqlite3")
    first = history.insert(kind="regular", motion="stand", preset=None, request={"x": float("nan")})
    second = history.insert(kind="regular", motion="sway", preset=None, request={})
    history.update(first, state="done", summary={"steps": 3, "min_margin_m": float("inf")},
                   files=["trace.csv"])
    row = history.get(first)
    assert row["state"] == "done" and row["summary"] == {"steps": 3, "min_margin_m": None}
    assert row["request"] == {"x": None} and row["files"] == ["trace.csv"]
    assert [r["id"] for r in history.list()] == [second, first]
    assert history.interrupt_active("gone") == 1 and history.get(second)["error"] == "gone"
    assert history.get(12345) is None
    with pytest.raises(ValueError):
        history.update(first, nonsense=1)
    history.close()


def test_etag_is_content_based():
    assert etag_of(b"a") == etag_of(b"a") != etag_of(b"b")
    assert etag_of(b"a").startswith('"') and etag_of(b"a").endswith('"')
