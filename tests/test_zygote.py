"""The workers' zygote (app.jobs.zygote): real forked workers, real signals, real processes."""

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

from app.jobs import zygote
from app.jobs.pool import Worker, _recv
from app.probe import children, gone
from tests.test_api_support import wait_for

ROOT = Path(__file__).resolve().parents[1]


def _result(w: Worker, task: tuple):
    w.hand(task)
    while (msg := w.read())[0] != "result":
        pass
    return msg[2:]


def test_a_forked_worker_runs_as_asked_now_with_the_kernels_loaded_and_its_end_is_reported(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # after this process's zygote may have started: what counts is now
    monkeypatch.setenv("COUNTERBALANCE_TEST_MARK", "asked")
    w = Worker("tests.sweep_targets:where")
    try:
        assert isinstance(w.proc, zygote.ForkedProcess)
        value, error = _result(w, ("w", ()))
        assert error is None
        assert value["cwd"] == str(tmp_path) and value["mark"] == "asked"
        assert value["ppid"] == zygote._current({}).proc.pid  # the zygote is its parent
        assert value["kernels_loaded"] >= 3  # the zygote's 20 steps loaded them before the fork
        w.stop()
        assert not w.alive() and w.exitcode == 0  # it left when told, and the zygote said so
    finally:
        w.kill()
    k = Worker("tests.sweep_targets:where")
    try:
        os.kill(k.pid, signal.SIGKILL)
        assert k.proc.wait(timeout=30) == -signal.SIGKILL and k.exit_reason() == "was killed by SIGKILL"
    finally:
        k.kill()
    assert k.proc.stdout.closed and k.proc.stdin.closed


STARTER = textwrap.dedent("""
    import sys, time
    from app.jobs.pool import Worker, _recv
    from app.jobs import zygote
    w = Worker("tests.sweep_targets:slow")
    w.hand(("s", (1, sys.argv[1])))
    assert w.read()[0] == "ready" and w.read()[0] == "started"
    print(w.pid, zygote._current({}).proc.pid, flush=True)
    time.sleep(600)
""")


def test_the_zygote_and_its_workers_end_when_the_process_that_started_them_is_killed(tmp_path):
    starter = subprocess.Popen([sys.executable, "-c", STARTER, str(tmp_path)], cwd=ROOT, stdout=subprocess.PIPE,
                               text=True)
    try:
        worker, zyg = map(int, starter.stdout.readline().split())
        assert children(starter.pid) == [worker]  # seen through the zygote, as the process it started
        starter.kill()  # mid-task: nobody is left to stop them
        starter.wait(30)
        wait_for(lambda: gone(zyg) and gone(worker), timeout=30)
    finally:
        starter.kill()
        starter.stdout.close()


def test_a_zygote_that_died_forks_nothing_and_workers_start_as_plain_interpreters(monkeypatch):
    monkeypatch.setattr(zygote, "_broken", False)  # restored after: this process's later workers fork
    dead = zygote.Zygote(dict(os.environ, PYTHONPATH=str(ROOT)))
    dead.proc.kill()
    wait_for(lambda: dead.gone, timeout=30)
    assert zygote._forked(dead, ["tests.sweep_targets:where"], dict(os.environ)) is None
    assert zygote._broken  # it never forked: the next workers do not wait for another
    w = Worker("tests.sweep_targets:where")
    try:
        assert isinstance(w.proc, subprocess.Popen)
        value, error = _result(w, ("w", ()))
        assert error is None and value["ppid"] == os.getpid()  # a child of this process
    finally:
        w.stop()
    assert w.exitcode == 0


def test_a_worker_whose_zygote_dies_ends_too_and_reads_as_lost(tmp_path):
    z = zygote.Zygote(dict(os.environ, PYTHONPATH=str(ROOT)))
    proc = zygote._forked(z, ["tests.sweep_targets:slow"], dict(os.environ, PYTHONPATH=str(ROOT)))
    try:
        assert proc is not None and _recv(proc.stdout) == ("ready", proc.pid)  # its parent watch runs
        z.proc.kill()  # its parent gone, the worker's parent watch ends it; nobody reports how
        assert proc.wait(timeout=30) == zygote.LOST
        assert gone(proc.pid)
    finally:
        proc.kill()
        proc.stdin.close()
        proc.stdout.close()


def test_a_worker_not_to_fork_is_a_fresh_interpreter():
    w = Worker("tests.sweep_targets:where", fork=False)
    try:
        assert isinstance(w.proc, subprocess.Popen)
        value, error = _result(w, ("w", ()))
        assert error is None and value["ppid"] == os.getpid() and value["kernels_loaded"] == 0
    finally:
        w.stop()
