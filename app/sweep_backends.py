"""Where a sweep's cells run: this machine's cores (``local``) or a Ray cluster (``ray``), behind
one map function.

``backend.map(tasks, on_result)`` runs ``sim.sweep.run_cell(*args)`` for every (key, args) task
and calls ``on_result(key, result, error)`` from the caller's thread as each one ends (``error``
is None or one line saying why it failed). A task whose worker dies (a crash, not an exception)
is run once more on a fresh worker, then reported as failed; an exception fails it at once (the
cell is deterministic: it would fail again). The sweep goes on either way.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import traceback
from collections.abc import Callable, Sequence
from multiprocessing.connection import wait
from typing import Any

Task = tuple[str, tuple]
OnResult = Callable[[str, Any, "str | None"], None]


def _call(target: str, args: tuple) -> Any:
    module, name = target.split(":")
    import importlib

    return getattr(importlib.import_module(module), name)(*args)


def _worker(conn, target: str) -> None:
    """A local worker: run each task it is sent, send back (key, result, error)."""
    while True:
        msg = conn.recv()
        if msg is None:
            return
        key, args = msg
        try:
            conn.send((key, _call(target, args), None))
        except Exception as exc:  # reported as the cell's failure, the worker goes on
            last = traceback.format_exception_only(type(exc), exc)[-1].strip()
            conn.send((key, None, last))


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
        self._ctx = mp.get_context("spawn")  # no inherited threads or locks (the app's server has some)

    def _start(self):
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker, args=(child, self.target), daemon=True)
        proc.start()
        child.close()
        return proc, parent

    def map(self, tasks: Sequence[Task], on_result: OnResult) -> None:
        pending = list(tasks)[::-1]  # popped from the end: in order
        tries: dict[str, int] = {}
        workers = [self._start() for _ in range(min(self.workers, len(pending)))]
        busy: dict[int, Task] = {}  # worker index -> its task
        try:
            while pending or busy:
                for w, (proc, conn) in enumerate(workers):
                    if w not in busy and pending:
                        task = pending.pop()
                        tries[task[0]] = tries.get(task[0], 0) + 1
                        conn.send(task)
                        busy[w] = task
                if not busy:
                    continue
                ready = wait([workers[w][1] for w in busy] + [workers[w][0].sentinel for w in busy])
                for w in list(busy):
                    proc, conn = workers[w]
                    if conn in ready or conn.poll():
                        try:
                            key, result, error = conn.recv()
                        except EOFError:
                            key = None
                        if key is not None:
                            del busy[w]
                            on_result(key, result, error)
                            continue
                    if proc.sentinel in ready or not proc.is_alive():
                        key, args = busy.pop(w)
                        code = proc.exitcode
                        conn.close()
                        workers[w] = self._start()
                        if tries[key] < 2:
                            pending.append((key, args))  # once more, on a fresh worker
                        else:
                            on_result(key, None, f"the worker died twice (exit code {code})")
        finally:
            for proc, conn in workers:
                try:
                    conn.send(None)
                except (OSError, BrokenPipeError):
                    pass
            for proc, conn in workers:
                proc.join(timeout=2)
                if proc.is_alive():
                    proc.terminate()
                    proc.join(timeout=2)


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
