"""Where a sweep's cells run: this machine's cores (``local``) or a Ray cluster (``ray``), behind
one map function.

``backend.map(tasks, on_result, should_stop=None)`` runs ``sim.sweep.run_cell(*args)`` for every
(key, args) task and calls ``on_result(key, result, error)`` from the caller's thread as each one
ends (``error`` is None or one line saying why it failed). A task whose worker dies goes to a
fresh worker or fails by the one rule the server's jobs follow too (``app.jobs.pool.run_again``:
a crash once more, a deliberate kill not); an exception fails it at once (the cell is
deterministic: it would fail again). The sweep goes on either way. It
returns True once every task has ended, False if ``should_stop()`` (asked every ``POLL_S``)
said to stop: then the running cells are ended at once, mid-cell, and the others never start.

Local cells run on the pool's worker processes (``app.jobs.pool``), the kind the server's job
runs on: each watches its parent and ends within ``app.jobs.pool.PARENT_CHECK_S`` when it is gone (a killed
job worker, a stopped server), ignores Ctrl-C (the sweep that started it stops it: a cell's
traceback in the log is no news) and leaves quietly if nobody reads its result any more.
"""

from __future__ import annotations

import os
import select
from collections.abc import Callable, Sequence
from typing import Any

from app.jobs.pool import ROOT, Worker, exit_reason, resolve, run_again

Task = tuple[str, tuple]
OnResult = Callable[[str, Any, "str | None"], None]
ShouldStop = Callable[[], bool]

POLL_S = 0.1
"""How often a map asks ``should_stop`` and looks at its workers [s] (a cancel reaches a running
cell within about this)."""


def _call(target: str, args: tuple) -> Any:
    """A Ray task: ``target(*args)``."""
    return resolve(target)(*args)


def _died(attempts: int, code: int | None) -> str:
    """Why a cell whose worker died failed."""
    if attempts > 1:
        return f"the worker died twice (exit code {code})"
    return f"the worker {exit_reason(code)}"


CELL_BASE_BYTES = 200_000_000
"""Memory of a cell process before its cell [bytes]: Python with MuJoCo, numpy and the
simulation imported (190 MB of resident memory measured)."""
CELL_STEP_BYTES = {"regular": 3_000, "experiment": 8_000}
"""Memory a cell adds per physics step of its motion [bytes]: a run keeps its whole trace, and an
experiment several runs at once (measured, peak resident: a 60 s hold's regular run +136 MB,
walk.xml's experiment +100 MB for 13,500 steps)."""
MEMORY_SHARE = 0.8
"""The share of the memory available that a sweep's cells may take together."""


def cell_bytes(kind: str, duration_s: float, *, step_s: float = 0.001, settle_s: float = 1.0) -> int:
    """The most memory one cell of ``kind`` playing ``duration_s`` of motion takes [bytes]."""
    steps = (max(0.0, float(duration_s)) + settle_s) / step_s
    return int(CELL_BASE_BYTES + steps * CELL_STEP_BYTES.get(kind, CELL_STEP_BYTES["experiment"]))


def available_bytes() -> int | None:
    """Memory this process may still use [bytes]: the kernel's MemAvailable, within the cgroup's
    limit if one is set (None if neither can be read)."""
    found: list[int] = []
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    found.append(int(line.split()[1]) * 1024)
    except OSError:
        pass
    try:
        with open("/sys/fs/cgroup/memory.max") as fh:
            limit = fh.read().strip()
        with open("/sys/fs/cgroup/memory.current") as fh:
            used = int(fh.read().strip())
        if limit != "max":
            found.append(max(0, int(limit) - used))
    except (OSError, ValueError):
        pass
    return min(found) if found else None


def memory_workers(per_cell: int, *, cores: int | None = None, available: int | None = None) -> int:
    """Worker processes for cells of ``per_cell`` bytes each: one per core, fewer if their memory
    together would pass ``MEMORY_SHARE`` of what is available; at least one."""
    cores = int(cores or len(os.sched_getaffinity(0)))
    available = available_bytes() if available is None else available
    if available is None or per_cell <= 0:
        return max(1, cores)
    return max(1, min(cores, int(MEMORY_SHARE * available // per_cell)))


class LocalBackend:
    """Worker processes on this machine, one task at a time each.

    Args:
        workers: Processes (default: every core, as many as the memory available holds cells of
            ``cell_memory`` bytes, ``memory_workers``).
        target: ``module:function`` each task calls (``sim.sweep:run_cell``).
        cell_memory: The most memory one task takes [bytes] (``cell_bytes``); None: not known.
        keep: Keep the worker processes from one map to the next (a process's start, its imports
            and compiled kernels loaded, costs about a second: more than an optimiser's run);
            ``close()`` ends them.
    """

    name = "local"

    def __init__(self, workers: int | None = None, target: str = "sim.sweep:run_cell", *,
                 cell_memory: int | None = None, keep: bool = False) -> None:
        self.keep = keep
        self._pool: list[Worker] = []  # with ``keep``: the idle workers between maps
        if workers:
            self.workers = max(1, int(workers))
        elif cell_memory:
            self.workers = memory_workers(int(cell_memory))
        else:
            self.workers = max(1, len(os.sched_getaffinity(0)))
        self.target = target

    def map(self, tasks: Sequence[Task], on_result: OnResult, should_stop: ShouldStop | None = None) -> bool:
        pending = list(tasks)[::-1]  # popped from the end: in order
        tries: dict[str, int] = {}
        if self.keep:  # the workers of the last map, and more if this one has work for them
            workers = self._pool
            workers.extend(Worker(self.target) for _ in range(min(self.workers, len(pending)) - len(workers)))
        else:
            workers = [Worker(self.target) for _ in range(min(self.workers, len(pending)))]
        try:
            while pending or any(w.task is not None for w in workers):
                if should_stop is not None and should_stop():
                    return False  # the workers (and their cells) end in ``finally``
                for w in workers:
                    if w.task is None and pending:
                        task = pending.pop()
                        tries[task[0]] = tries.get(task[0], 0) + 1
                        w.hand(task)
                busy = [w for w in workers if w.task is not None]
                ready, _, _ = select.select(busy, [], [], POLL_S)
                for k, w in enumerate(workers):
                    if w.task is None or (w not in ready and w.proc.poll() is None):
                        continue
                    try:
                        msg = w.read()
                    except EOFError:  # the worker died with the task
                        key, args = w.task
                        code = w.proc.wait()
                        w.kill()  # reaped: its pipes closed
                        workers[k] = Worker(self.target)
                        if run_again(tries[key], w.started, code):
                            pending.append((key, args))  # on a fresh worker
                        else:
                            on_result(key, None, _died(tries[key], code))
                        continue
                    if msg[0] == "result":
                        on_result(msg[1], msg[2], msg[3])
            return True
        finally:
            for w in [w for w in workers if not self.keep or w.task is not None]:
                w.stop()  # kept workers stay unless stopped mid-task (should_stop, an error)
            workers[:] = [w for w in workers if w.task is None] if self.keep else []

    def close(self) -> None:
        """End the workers kept between maps (``keep``)."""
        pool, self._pool = self._pool, []
        for w in pool:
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
            env = {"env_vars": {"PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}}
            try:
                ray.init(address=address, runtime_env=env, log_to_driver=False, include_dashboard=False)
            except ConnectionError:
                if address != "auto":
                    raise
                ray.init(runtime_env=env, log_to_driver=False, include_dashboard=False)  # start one here

    def map(self, tasks: Sequence[Task], on_result: OnResult, should_stop: ShouldStop | None = None) -> bool:
        ray = self._ray
        remote = ray.remote(max_retries=1, retry_exceptions=False)(_call)
        refs = {remote.remote(self.target, args): key for key, args in tasks}
        waiting = list(refs)
        while waiting:
            if should_stop is not None and should_stop():
                for ref in waiting:
                    ray.cancel(ref, force=True)
                return False
            ready, waiting = ray.wait(waiting, num_returns=1, timeout=POLL_S)
            if not ready:
                continue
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
        return True


def backend(name: str, *, workers: int | None = None, address: str = "auto",
            target: str = "sim.sweep:run_cell", cell_memory: int | None = None):
    """The backend called ``name`` ("local" or "ray")."""
    if name == "local":
        return LocalBackend(workers, target, cell_memory=cell_memory)
    if name == "ray":
        return RayBackend(address, target)
    raise ValueError(f"unknown backend {name!r}; choose local or ray")
