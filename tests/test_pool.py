"""The worker processes of jobs and cells (app.jobs.pool): the one retry rule, and a worker's
events, cancel and end, on a toy target."""

from __future__ import annotations

import signal

import pytest

from app.jobs.pool import MAX_ATTEMPTS, Worker, exit_reason, run_again


@pytest.mark.parametrize(("attempts", "started", "code", "cancelled", "again"), [
    (1, False, -signal.SIGKILL, False, True),   # killed while idle: the task never ran
    (1, True, -signal.SIGKILL, False, False),   # killed on purpose mid-task: not second-guessed
    (1, True, -signal.SIGTERM, False, False),
    (1, True, 7, False, True),                  # a crash: once more
    (1, True, -signal.SIGSEGV, False, True),
    (MAX_ATTEMPTS, True, 7, False, False),      # but only once
    (MAX_ATTEMPTS, False, -signal.SIGKILL, False, False),
    (1, False, 7, True, False),                 # never a cancelled task
])
def test_the_one_retry_rule(attempts, started, code, cancelled, again):
    assert run_again(attempts, started, code, cancelled=cancelled) is again


def test_exit_reasons_name_the_signal_or_the_status():
    assert exit_reason(-signal.SIGKILL) == "was killed by SIGKILL"
    assert exit_reason(3) == "exited with status 3"
    assert exit_reason(None) == "is still running"


def _until(worker: Worker, kind: str) -> tuple:
    while True:  # each read waits for the worker's next message
        msg = worker.read()
        if msg[0] == kind:
            return msg


def test_a_worker_with_events_streams_them_stops_on_a_cancel_and_takes_the_next_task():
    w = Worker("tests.sweep_targets:counting", events=True)
    try:
        assert _until(w, "ready")[1] == w.pid
        w.hand(("a", (10**6,)))
        assert _until(w, "started") == ("started", "a") and w.started
        seen = [_until(w, "event")[2] for _ in range(3)]
        assert seen == [0, 1, 2]
        w.cancel()
        key, value, error = _until(w, "result")[1:]
        assert key == "a" and error is None and 3 <= value < 10**6 and w.task is None
        w.hand(("b", (4,)))  # the cancel was the last task's only
        assert _until(w, "result")[1:] == ("b", 4, None)
        w.stop()
        assert not w.alive() and w.exitcode == 0  # it left when told
    finally:
        w.kill()


def test_a_task_that_raises_fails_alone_and_a_killed_worker_reads_as_gone():
    w = Worker("tests.sweep_targets:work")
    try:
        w.hand(("k3", (3, "/nonexistent")))  # the log file cannot be opened: an exception
        key, value, error = _until(w, "result")[1:]
        assert key == "k3" and value is None and error.startswith("FileNotFoundError")
        assert w.alive()
        w.proc.send_signal(signal.SIGKILL)
        with pytest.raises(EOFError):
            _until(w, "result")
        w.proc.wait()
        assert w.exit_reason() == "was killed by SIGKILL"
    finally:
        w.kill()
    assert not w.alive() and w.proc.stdout.closed


def test_what_a_task_prints_goes_to_stderr_not_into_the_messages(capfd):
    w = Worker("tests.sweep_targets:noisy")
    try:
        w.hand(("n", (5,)))
        assert _until(w, "result")[1:] == ("n", 5, None)
    finally:
        w.stop()
    # the worker's stderr is the test's (inherited); the messages' pipe carried only messages
    assert "printed by the task" in capfd.readouterr().err
