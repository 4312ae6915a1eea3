"""Worker processes on this machine: the one kind of process that runs the server's jobs and a
sweep's (or an optimiser's) cells, and the one rule for a task whose worker dies.

A worker is ``python -m app.jobs.pool TARGET [--events] [--warm MODULES]``. It imports the
target (and the modules to warm), then runs each task it reads on stdin and writes what happens
on stdout. Both ways the messages are length-prefixed pickles:

* in: ``(key, args)`` a task; ``("cancel",)`` asks the running task to stop; None: leave.
* out: ``("ready", pid)`` once, when imported; then for each task ``("started", key)``, with
  ``--events`` any number of ``("event", key, message)``, and ``("result", key, value, error)``:
  ``error`` None, or one line (the last of an exception's: the task failed, the worker goes on).

With ``--events`` a task is called ``target(*args, emit, cancelled)``: ``emit(message)`` sends an
event, ``cancelled()`` is True once a cancel has come for it. Without, ``target(*args)``.

A worker ignores Ctrl-C (whoever started it ends it), ends within ``PARENT_CHECK_S`` when the
process that started it is gone, mid-task too, and leaves quietly when nobody reads its output.
A process of its own, not multiprocessing's: a job's worker starts a sweep's cell workers, and
multiprocessing lets a daemonic process have no children. On Linux it is forked by the starting
process's zygote (``app.jobs.zygote``: the imports and the first run's cost paid once, not per
worker), elsewhere started as a fresh interpreter.
"""

from __future__ import annotations

import os
import pickle
import queue
import select
import signal
import struct
import subprocess
import sys
import threading
import time
import traceback
from typing import Any

from app.jobs.zygote import launch

PARENT_CHECK_S = 0.25
"""How often a worker looks whether the process that started it is still there [s]."""
MAX_ATTEMPTS = 2
"""A task is handed to a worker at most this often (``run_again``)."""
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # holds app/


def run_again(attempts: int, started: bool, exitcode: int | None, *, cancelled: bool = False) -> bool:
    """The retry rule, for jobs and cells alike: whether a task whose worker died goes to a fresh
    worker.

    Never a cancelled task, and at most ``MAX_ATTEMPTS`` handings in all. A task the worker never
    took up (it died before it said "started": killed while idle, say) goes again. One it took
    up goes again only if its worker crashed (an exit status, a fault such as SIGSEGV), not if
    something ended the worker on purpose (SIGKILL, SIGTERM: a person, a stop, the kernel's OOM
    killer): a deliberate end is not second-guessed. An exception in a task is not a death: it
    fails the task at once (a task is deterministic and would fail again).

    Args:
        attempts: How often the task has been handed to a worker.
        started: Whether the worker said it started the task.
        exitcode: The worker's exit status (negative: the signal that ended it; None: unknown).
        cancelled: Whether the task was asked to stop.
    """
    if cancelled or attempts >= MAX_ATTEMPTS:
        return False
    if not started:
        return True
    return exitcode is not None and -exitcode not in (signal.SIGKILL, signal.SIGTERM)


def exit_reason(exitcode: int | None) -> str:
    """How a process ended (``Popen.returncode``), for an error message."""
    if exitcode is None:
        return "is still running"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"was killed by {name}"
    return f"exited with status {exitcode}"


def _send(fh, obj) -> None:
    body = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    data = memoryview(struct.pack("<Q", len(body)) + body)
    while data:  # an unbuffered pipe may take part of a write
        data = data[fh.write(data):]
    fh.flush()


def _read(fh, size: int) -> bytes:
    """``size`` bytes of ``fh`` (an unbuffered pipe returns what has come so far)."""
    parts, left = [], size
    while left:
        part = fh.read(left)
        if not part:
            raise EOFError
        parts.append(part)
        left -= len(part)
    return b"".join(parts)


def _recv(fh):
    return pickle.loads(_read(fh, struct.unpack("<Q", _read(fh, 8))[0]))


def resolve(target: str):
    """The function ``module:function`` names."""
    import importlib

    module, name = target.split(":")
    return getattr(importlib.import_module(module), name)


# --------------------------------------------------------------------------------------------
# The worker's side


def _watch_parent(ppid: int) -> None:
    """End this process at once when the process that started it is gone (its parent changes)."""
    while True:
        time.sleep(PARENT_CHECK_S)
        if os.getppid() != ppid:
            # No flush, no clean-up: nobody reads the output any more, and nothing of the task
            # is worth keeping.
            os._exit(0)


def serve(target: str, *, events: bool = False, warm: tuple[str, ...] = ()) -> None:
    """A worker's loop (module docstring)."""
    import importlib

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(os.getppid(),), name="parent-watch", daemon=True).start()
    inp = sys.stdin.buffer
    # The messages keep a descriptor of their own; fd 1 goes to stderr, so that nothing a task
    # prints (C code's printf included) can corrupt their stream.
    out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    sys.stdout.flush()
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    sys.stdout = sys.stderr
    fn = resolve(target)
    for module in warm:  # the first task does not pay for these imports
        importlib.import_module(module)
    lock = threading.Lock()  # the task's thread and this one both write

    def send(obj) -> None:
        with lock:
            try:
                _send(out, obj)
            except (BrokenPipeError, OSError):  # nobody reads: leave without a traceback
                os._exit(0)

    tasks: queue.Queue = queue.Queue()
    cancel = threading.Event()

    def read() -> None:  # stdin in order: a task clears the cancel, a cancel after it sets it
        while True:
            try:
                msg = _recv(inp)
            except (EOFError, OSError):
                msg = None
            if msg is None:
                tasks.put(None)
                return
            if msg == ("cancel",):
                cancel.set()
                continue
            cancel.clear()
            tasks.put(msg)

    threading.Thread(target=read, name="tasks", daemon=True).start()
    send(("ready", os.getpid()))
    while True:
        msg = tasks.get()
        if msg is None:
            return
        key, args = msg
        send(("started", key))
        try:
            if events:
                value = fn(*args, lambda m, key=key: send(("event", key, m)), cancel.is_set)
            else:
                value = fn(*args)
            reply: tuple = ("result", key, value, None)
        except Exception as exc:  # reported as the task's failure, the worker goes on
            reply = ("result", key, None, traceback.format_exception_only(type(exc), exc)[-1].strip())
        send(reply)


# --------------------------------------------------------------------------------------------
# The starting process's side


class Worker:
    """One worker process and its pipes (module docstring).

    Args:
        target: ``module:function`` each task calls.
        events: Tasks send events and can be cancelled (``--events``).
        warm: Modules the worker imports before it says it is ready.
        fork: Forked by this process's zygote where it can be (``app.jobs.zygote``); False: a
            fresh interpreter.
    """

    def __init__(self, target: str, *, events: bool = False, warm: tuple[str, ...] = (), fork: bool = True) -> None:
        env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
        # A worker never renders. Without a GL backend MuJoCo's import starts no GLFW version
        # probe (a `python -c` child; 0.14 s less a start, and no orphan printing a
        # BrokenPipeError to the server's stderr when a worker is killed as it imports). A
        # user's MUJOCO_GL is kept.
        env.setdefault("MUJOCO_GL", "disable")
        argv = [target]
        if events:
            argv.append("--events")
        if warm:
            argv += ["--warm", ",".join(warm)]
        self.proc = launch(argv, env, fork=fork)  # forked ready-imported where it can be (app.jobs.zygote)
        self.pid: int = self.proc.pid
        self.task: tuple[Any, tuple] | None = None  # the task (key, args) handed to it, until its result
        self.started = False  # whether it said it started that task
        self._spent = False

    def fileno(self) -> int:
        assert self.proc.stdout is not None  # a pipe (Popen above)
        return self.proc.stdout.fileno()

    def alive(self) -> bool:
        return not self._spent and self.proc.poll() is None

    @property
    def exitcode(self) -> int | None:
        return self.proc.poll()

    def exit_reason(self) -> str:
        """How the process ended, for a task's error message."""
        return exit_reason(self.proc.poll())

    def hand(self, task: tuple[Any, tuple]) -> None:
        """Give it a task (key, args). A worker that died meanwhile is seen at its next read."""
        self.task, self.started = task, False
        self._write(task)

    def cancel(self) -> None:
        """Ask its running task to stop (a target with events sees ``cancelled()`` True)."""
        self._write(("cancel",))

    def _write(self, obj) -> None:
        try:
            _send(self.proc.stdin, obj)
        except (BrokenPipeError, OSError, ValueError):
            pass  # it died (or its pipe is closed): seen at the next read

    def read(self) -> tuple:
        """The next message, waiting for it (call once ``fileno`` is readable); a "started" or
        "result" of its task updates ``started`` and ``task``.

        Raises:
            EOFError: the process has gone (and all it wrote has been read).
        """
        assert self.proc.stdout is not None  # a pipe (Popen above)
        try:
            msg = _recv(self.proc.stdout)
        except (OSError, ValueError):
            raise EOFError from None
        if msg[0] == "started":
            self.started = True
        elif msg[0] == "result":
            self.task = None
        return msg

    def poll(self, timeout: float) -> tuple | None:
        """The next message within ``timeout`` s, or None (none came, or the process has gone)."""
        if self._spent:
            return None
        try:
            ready, _, _ = select.select([self], [], [], timeout)
            return self.read() if ready else None
        except (EOFError, OSError, ValueError):
            return None

    def stop(self, timeout: float = 1.0, *, abandon: bool = True) -> None:
        """End the process: an idle one is told to leave, and waited for ``timeout`` s; a busy one
        too if not ``abandon`` (it leaves once its task ends), else its task is abandoned (SIGTERM
        now). Then ``kill``."""
        if self.alive():
            if self.task is not None and abandon:
                self.proc.terminate()
            else:
                self._write(None)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                pass
        self.kill()

    def kill(self) -> None:
        """End the process now (SIGTERM, then SIGKILL), reap it and close its pipes."""
        if self._spent:
            return
        for end in (self.proc.terminate, self.proc.kill):
            if self.proc.poll() is None:
                end()
                try:
                    self.proc.wait(timeout=1.0)
                except subprocess.TimeoutExpired:
                    pass
        for stream in (self.proc.stdin, self.proc.stdout):
            try:
                if stream is not None:
                    stream.close()
            except (OSError, ValueError):
                pass
        self._spent = True


def _main(argv: list[str]) -> None:
    target, flags = argv[0], argv[1:]
    warm: tuple[str, ...] = ()
    if "--warm" in flags:
        warm = tuple(m for m in flags[flags.index("--warm") + 1].split(",") if m)
    serve(target, events="--events" in flags, warm=warm)


if __name__ == "__main__":
    _main(sys.argv[1:])
