"""A process that forks the pool's workers ready to work: the imports and the first run's cost
paid once per starting process, not once per worker.

A worker started as a fresh ``python -m app.jobs.pool`` spends about 1.2 CPU-s before its first
task does anything: 0.6 s of imports (MuJoCo, numpy, scipy, numba, the simulation) and 0.6 s at
its first run, mostly numba loading its compiled kernels. The zygote (``python -m
app.jobs.zygote FD``) pays both once, with ``PRELOAD`` and one 20-step run, and then forks each
worker it is asked for: a forked worker is ready in milliseconds and shares the zygote's memory
pages until it writes them.

One zygote per process that starts workers (``launch`` makes it on first use). It talks to that
process over a Unix socket (``FD``, a ``SOCK_SEQPACKET`` pair: one pickled message per packet):

* in: ``("fork", ticket, target, flags, env, cwd)`` with the worker's stdin, stdout and stderr
  as passed descriptors;
* out: ``("forked", ticket, pid)`` or ``("refused", ticket, line)``, and ``("exit", ticket,
  returncode)`` when that worker has ended (``Popen.returncode``'s convention: negative is the
  signal). By ticket, not pid: pids come round again (32768 of them here), tickets do not.

A forked worker runs ``app.jobs.pool`` as ``python -m app.jobs.pool`` would (``runpy``), with
the starting process's environment and working directory of the moment it asked. Its parent is
the zygote, and the zygote ends as soon as its starting process is gone (the socket's end; a
changed parent within ``PARENT_CHECK_S``), so a worker still ends within about
``app.jobs.pool.PARENT_CHECK_S`` when the process that started it is gone. ``ps`` shows a forked
worker with the zygote's command line.

Linux only (descriptor passing, ``fork`` of a process that has loaded MuJoCo and numba);
elsewhere, or if the zygote cannot start, ``launch`` starts a plain process.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from typing import Any

PRELOAD = ("app.jobs.execution", "app.jobs.kinds", "sim.sweep", "sim.trace_io")
"""What the zygote imports before it forks: what the server's jobs and a sweep's cells import."""
LOST = 1
"""The exit status said for a worker whose zygote died before it reported it (the worker ends
too, its parent gone; how is not known)."""
PARENT_CHECK_S = 0.25
"""How often the zygote looks whether its starting process is still there [s], beside the
socket's end (which a fork of that process could keep open)."""
_PACKET = 1 << 20  # the largest message: an environment of a few kB, with room to spare
SUPPORTED = sys.platform.startswith("linux") and hasattr(socket, "send_fds")


# --------------------------------------------------------------------------------------------
# The zygote's side


def warm_up() -> None:
    """Import ``PRELOAD`` and play 20 steps on the default robot: numba's kernels loaded."""
    import importlib

    for module in PRELOAD:
        try:
            importlib.import_module(module)
        except Exception:  # noqa: BLE001  a worker that needs it says why, as a plain process would
            pass
    try:
        import numpy as np

        from sim.robot import Robot
        from sim.runner import RunConfig, run

        robot = Robot.load(0.0)
        t = np.arange(20) * float(robot.model.opt.timestep)
        run(None, RunConfig(), robot=robot, targets=(t, np.zeros((len(t), len(robot.qpos_index)))))
    except Exception:  # noqa: BLE001  an unwarmed worker pays at its first run, nothing worse
        pass


def _child(fds: list[int], target: str, flags: list[str], env: dict, cwd: str) -> int:
    """In the forked process: become ``python -m app.jobs.pool TARGET FLAGS``; its exit status."""
    for fd, std in zip(fds, (0, 1, 2), strict=True):
        os.dup2(fd, std)
        os.close(fd)
    os.environ.clear()
    os.environ.update(env)
    os.chdir(cwd)
    sys.path[0] = cwd  # as ``python -m`` puts the working directory first
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    import runpy

    sys.argv = ["-m", target, *flags]  # runpy puts the module's file first
    try:
        runpy.run_module("app.jobs.pool", run_name="__main__", alter_sys=True)  # = python -m app.jobs.pool
        return 0
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1
    except BaseException:  # noqa: BLE001  as the interpreter would: the traceback, status 1
        traceback.print_exc()
        return 1


def _fork(sock: socket.socket, wake: tuple[int, int], msg: tuple, fds: list[int], live: dict[int, int]) -> None:
    """Fork one worker for ``msg`` (a "fork" request) and say its pid (or why not)."""
    _, ticket, target, flags, env, cwd = msg
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        pid = os.fork()
    except OSError as exc:
        for fd in fds:
            os.close(fd)
        _say(sock, ("refused", ticket, f"fork failed: {exc}"))
        return
    if pid == 0:
        code = 1
        try:
            sock.close()
            for fd in wake:
                os.close(fd)
            signal.set_wakeup_fd(-1)
            signal.signal(signal.SIGCHLD, signal.SIG_DFL)
            code = _child(fds, target, flags, env, cwd)
        finally:
            try:
                sys.stdout.flush()
                sys.stderr.flush()
            finally:
                os._exit(code)
    for fd in fds:
        os.close(fd)
    live[pid] = ticket
    _say(sock, ("forked", ticket, pid))


def _say(sock: socket.socket, msg: tuple) -> None:
    try:
        sock.send(pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL))
    except OSError:  # the starting process is gone: so is the reason to be
        os._exit(0)


def _reap(sock: socket.socket, live: dict[int, int]) -> None:
    """Report every worker that has ended (``live``: the running ones' tickets by pid)."""
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        if pid in live:
            _say(sock, ("exit", live.pop(pid), os.waitstatus_to_exitcode(status)))


def serve(fd: int) -> None:
    """The zygote's loop (module docstring); returns when its starting process is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C is for the process that started it
    sock = socket.socket(fileno=fd)
    ppid = os.getppid()
    warm_up()
    wake = os.pipe()  # SIGCHLD wakes the select below
    os.set_blocking(wake[1], False)
    signal.set_wakeup_fd(wake[1])
    signal.signal(signal.SIGCHLD, lambda *_: None)
    live: dict[int, int] = {}
    while True:
        ready, _, _ = select.select([sock.fileno(), wake[0]], [], [], PARENT_CHECK_S)
        if os.getppid() != ppid:
            return
        if wake[0] in ready:
            os.read(wake[0], 4096)
            _reap(sock, live)
        if sock.fileno() in ready:
            data, fds, _, _ = socket.recv_fds(sock, _PACKET, 3)
            if not data:  # the starting process closed its end
                return
            _fork(sock, wake, pickle.loads(data), fds, live)


# --------------------------------------------------------------------------------------------
# The starting process's side


class Zygote:
    """The starting process's handle on its zygote: ``fork`` asks for a worker, a thread collects
    the answers and the exit statuses."""

    def __init__(self, env: dict[str, str]) -> None:
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self._sock = ours
        # Its stdout is nobody's: a worker gets its own pipes, and the zygote does not hold the
        # starting process's stdout open (a reader waiting for its end would wait for it too).
        self.proc = subprocess.Popen([sys.executable, "-m", "app.jobs.zygote", str(theirs.fileno())],
                                     pass_fds=[theirs.fileno()], stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, env=env)
        theirs.close()
        self.owner = os.getpid()
        self._cond = threading.Condition()
        self._tickets = 0
        self._answers: dict[int, tuple] = {}
        self._exits: dict[int, int] = {}
        self._send = threading.Lock()
        self.gone = False
        self.forked_any = False  # whether it ever forked: one that died before is no zygote to use
        threading.Thread(target=self._collect, name="zygote", daemon=True).start()

    def _collect(self) -> None:
        while True:
            try:
                data = self._sock.recv(_PACKET)
            except OSError:
                data = b""
            with self._cond:
                if not data:
                    self.gone = True
                    self._cond.notify_all()
                    break
                msg = pickle.loads(data)
                if msg[0] == "exit":
                    self._exits[msg[1]] = msg[2]
                else:
                    self._answers[msg[1]] = msg
                self._cond.notify_all()
        self.proc.wait()  # reaped: no zombie for the rest of this process's life

    def fork(self, argv: list[str], env: dict[str, str], stdio: tuple[int, int, int]) -> tuple[int, int]:
        """A worker ``python -m app.jobs.pool *argv`` on ``stdio`` (stdin, stdout, stderr); its
        (ticket, pid).

        Raises:
            OSError: the zygote is gone or could not fork.
        """
        with self._cond:
            self._tickets += 1
            ticket = self._tickets
        msg = ("fork", ticket, argv[0], argv[1:], env, os.getcwd())
        with self._send:
            try:
                socket.send_fds(self._sock, [pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL)], list(stdio))
            except OSError as exc:
                raise OSError(f"the workers' zygote is gone: {exc}") from None
        with self._cond:
            while ticket not in self._answers and not self.gone:
                self._cond.wait()
            answer = self._answers.pop(ticket, None)
        if answer is None:
            raise OSError("the workers' zygote is gone")
        if answer[0] == "refused":
            raise OSError(answer[2])
        self.forked_any = True
        return ticket, int(answer[2])

    def returncode(self, ticket: int, pid: int, timeout: float | None = 0.0) -> int | None:
        """The exit status of the worker forked for ``ticket`` (process ``pid``) once it has
        ended, waiting up to ``timeout`` s (None: until it ends); None while it runs."""
        with self._cond:
            self._cond.wait_for(lambda: ticket in self._exits or self.gone, timeout)
            if ticket in self._exits:
                return self._exits[ticket]
        if self.gone:  # no report will come: it ends by itself, its parent gone
            return LOST if _wait_ended(pid, timeout) else None
        return None


def _wait_ended(pid: int, timeout: float | None) -> bool:
    """Whether process ``pid`` has ended (gone, or a zombie) within ``timeout`` s."""
    from app.probe import gone  # only once a zygote has died

    deadline = None if timeout is None else time.monotonic() + timeout
    while not gone(pid):
        if deadline is not None and time.monotonic() >= deadline:
            return False
        time.sleep(0.02)
    return True


class ForkedProcess:
    """A forked worker, with the part of ``subprocess.Popen``'s interface the pool uses."""

    def __init__(self, zygote: Zygote, ticket: int, pid: int, stdin: Any, stdout: Any) -> None:
        self._zygote = zygote
        self._ticket = ticket
        self.pid = pid
        self.stdin = stdin
        self.stdout = stdout
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            self.returncode = self._zygote.returncode(self._ticket, self.pid)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if self.returncode is None:
            self.returncode = self._zygote.returncode(self._ticket, self.pid, timeout)
        if self.returncode is None:
            raise subprocess.TimeoutExpired(f"worker {self.pid}", timeout or 0.0)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        # Not once its end is known: the zygote has reaped it, and the pid may be another's.
        if self.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


_zygote: Zygote | None = None
_lock = threading.Lock()
_broken = False  # a zygote died before it forked anything: plain processes from then on


def launch(argv: list[str], env: dict[str, str], *, fork: bool = True) -> subprocess.Popen | ForkedProcess:
    """A worker process ``python -m app.jobs.pool *argv`` with ``env``, its stdin and stdout
    unbuffered pipes, its stderr this process's: forked by this process's zygote where it can
    be, else a plain process (not ``fork``, not ``SUPPORTED``, a zygote that would not start, a
    refused fork)."""
    if fork and SUPPORTED and not _broken:
        proc = _forked(_current(env), argv, env)
        if proc is not None:
            return proc
    # unbuffered: a buffered reader could read ahead a message that select() then never sees
    return subprocess.Popen([sys.executable, "-m", "app.jobs.pool", *argv], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, env=env, bufsize=0)


def _current(env: dict[str, str]) -> Zygote:
    """This process's zygote, started if there is none (or it has gone, or was a parent's)."""
    global _zygote
    with _lock:
        if _zygote is None or _zygote.owner != os.getpid() or _zygote.gone:
            _zygote = Zygote(env)
        return _zygote


def _forked(zygote: Zygote, argv: list[str], env: dict[str, str]) -> ForkedProcess | None:
    """A worker forked by ``zygote``, None if it could not."""
    global _broken
    stdin_r, stdin_w = os.pipe()
    stdout_r, stdout_w = os.pipe()
    try:
        ticket, pid = zygote.fork(argv, env, (stdin_r, stdout_w, 2))
    except OSError:
        pid = None
    finally:
        os.close(stdin_r)  # the worker has its own copies now (or there is no worker)
        os.close(stdout_w)
    if pid is None:
        os.close(stdin_w)
        os.close(stdout_r)
        if zygote.gone and not zygote.forked_any:
            _broken = True
        return None
    return ForkedProcess(zygote, ticket, pid, open(stdin_w, "wb", buffering=0), open(stdout_r, "rb", buffering=0))


if __name__ == "__main__":
    serve(int(sys.argv[1]))
