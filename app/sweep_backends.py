"""Where a sweep's cells run: this machine's cores (``local``) or a Ray cluster (``ray``), behind
one map function.

``backend.map(tasks, on_result)`` runs ``sim.sweep.run_cell(*args)`` for every (key, args) task
and calls ``on_result(key, result, error)`` from the caller's thread as each one ends (``error``
is None or one line saying why it failed). A task whose worker dies (a crash, not an exception)
is run once more on a fresh worker, then reported as failed; an exception fails it at once (the
cell is deterministic: it would fail again). The sweep goes on either way.
"""

from __future__ import annotations

import os
import pickle
import select
import struct
import subprocess
import sys
import traceback
from collections.abc import Callable, Sequence
from typing import Any

Task = tuple[str, tuple]
OnResult = Callable[[str, Any, "str | None"], None]


def _call(target: str, args: tuple) -> Any:
    module, name = target.split(":")
    import importlib

    return getattr(importlib.import_module(module), name)(*args)


def _send(fh, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    fh.write(struct.pack("<Q", len(data)) + data)
    fh.flush()


def _recv(fh):
    head = fh.read(8)
    if len(head) < 8:
        raise EOFError
    size = struct.unpack("<Q", head)[0]
    data = fh.read(size)
    if len(data) < size:
        raise EOFError
    return pickle.loads(data)


def serve(target: str) -> None:
    """A local worker's loop (``python -m app.sweep_backends TARGET``): run each task read from
    stdin, write (key, result, error) to stdout."""
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # what the cells print must not corrupt the results' stream
    while True:
        try:
            msg = _recv(inp)
        except EOFError:
            return
        if msg is None:
            return
        key, args = msg
        try:
            _send(out, (key, _call(target, args), None))
        except Exception as exc:  # reported as the cell's failure, the worker goes on
            last = traceback.format_exception_only(type(exc), exc)[-1].strip()
            _send(out, (key, None, last))


class _Worker:
    """One worker process and its pipes."""

    def __init__(self, target: str) -> None:
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))
        # a plain subprocess, not multiprocessing: a job's worker is itself a daemonic process,
        # which multiprocessing does not let have children
        self.proc = subprocess.Popen([sys.executable, "-m", "app.sweep_backends", target], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, env=env)
        self.task: Task | None = None

    def fileno(self) -> int:
        return self.proc.stdout.fileno()

    def stop(self) -> None:
        try:
            _send(self.proc.stdin, None)
            self.proc.stdin.close()
        except (OSError, ValueError):
            pass
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


class LocalBackend:
    """Worker processes on this machine, one task at a time each.

    Args:
        workers: Processes (default: every core).
        target: ``module:function`` each task calls (``sim.sweep:run_cell``).
    """

    name = "local"

    def __init__(self, workers: int | None = None, target: str = "sim.sweep:run_cell") -> None:
        self.workers = max(1, int(workers or len(os.sched_getaffinity(0))))
        self.target = target

    def map(self, tasks: Sequence[Task], on_result: OnResult) -> None:
        pending = list(tasks)[::-1]  # popped from the end: in order
        tries: dict[str, int] = {}
        workers = [_Worker(self.target) for _ in range(min(self.workers, len(pending)))]
        try:
            while pending or any(w.task is not None for w in workers):
                for w in workers:
                    if w.task is None and pending:
                        w.task = pending.pop()
                        tries[w.task[0]] = tries.get(w.task[0], 0) + 1
                        try:
                            _send(w.proc.stdin, w.task)
                        except (BrokenPipeError, OSError):
                            pass  # it died: seen below
                busy = [w for w in workers if w.task is not None]
                ready, _, _ = select.select(busy, [], [], 1.0)
                for k, w in enumerate(workers):
                    if w.task is None or (w not in ready and w.proc.poll() is None):
                        continue
                    try:
                        key, result, error = _recv(w.proc.stdout)
                    except EOFError:  # the worker died with the task
                        key, args = w.task
                        code = w.proc.wait()
                        workers[k] = _Worker(self.target)
                        if tries[key] < 2:
                            pending.append((key, args))  # once more, on a fresh worker
                        else:
                            on_result(key, None, f"the worker died twice (exit code {code})")
                        continue
                    w.task = None
                    on_result(key, result, error)
        finally:
            for w in workers:
                w.stop()


class RayBackend:
    """Ray tasks: a local Ray (``address`` "auto" joins a running one on this machine or starts
    one) or a cluster (``ray://host:10001`` or ``host:6379``).

    Raises:
        RuntimeError: naming the missing package if Ray is not installed.
    """

    name = "ray"

    def __init__(self, address: str = "auto", target: str = "sim.sweep:run_cell") -> None:
        try:
            import ray
        except ImportError:
            raise RuntimeError("the ray backend needs Ray: pip install -e '.[ray]'") from None
        self._ray = ray
        self.target = target
        if not ray.is_initialized():
            # Ray's workers import this project as the driver does: installed, or from this tree
            root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
            env = {"env_vars": {"PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}}
            try:
                ray.init(address=address, runtime_env=env, log_to_driver=False, include_dashboard=False)
            except ConnectionError:
                if address != "auto":
                    raise
                ray.init(runtime_env=env, log_to_driver=False, include_dashboard=False)  # start one here

    def map(self, tasks: Sequence[Task], on_result: OnResult) -> None:
        ray = self._ray
        remote = ray.remote(max_retries=1, retry_exceptions=False)(_call)
        refs = {remote.remote(self.target, args): key for key, args in tasks}
        waiting = list(refs)
        while waiting:
            ready, waiting = ray.wait(waiting, num_returns=1)
            ref = ready[0]
            key = refs[ref]
            try:
                on_result(key, ray.get(ref), None)
            except ray.exceptions.RayTaskError as exc:
                cause = exc.cause if getattr(exc, "cause", None) is not None else exc
                on_result(key, None, str(cause).strip().splitlines()[-1] if str(cause).strip() else type(cause).__name__)
            except ray.exceptions.WorkerCrashedError:
                on_result(key, None, "the worker died twice")
            except ray.exceptions.RayError as exc:
                on_result(key, None, f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")


def backend(name: str, *, workers: int | None = None, address: str = "auto",
            target: str = "sim.sweep:run_cell"):
    """The backend called ``name`` ("local" or "ray")."""
    if name == "local":
        return LocalBackend(workers, target)
    if name == "ray":
        return RayBackend(address, target)
    raise ValueError(f"unknown backend {name!r}; choose local or ray")


if __name__ == "__main__":
    serve(sys.argv[1])
