"""Toy targets for the sweep backends' tests (imported by their worker processes)."""

import os
from pathlib import Path


def work(x: int, log_dir: str) -> int:
    """2 x; an exception for 3; the worker process dies for 5. Each call is logged in log_dir."""
    with open(Path(log_dir) / f"{x}.calls", "a") as fh:
        fh.write("call\n")
    if x == 3:
        raise ValueError("three is refused")
    if x == 5:
        os._exit(7)
    return 2 * x


def slow(x: int, log_dir: str) -> int:
    """x after a minute (a cell only a stop can end early); its process id is logged at the start."""
    import time

    from sim.files import atomic_write

    # written whole, then named: a test that sees the file reads the id (a stop can kill the
    # process between a file's creation and its write)
    atomic_write(Path(log_dir) / f"{x}.pid", str(os.getpid()).encode())
    time.sleep(60)
    return x


def counting(limit: int, emit, cancelled) -> int:
    """Emits 0, 1, 2, ... (one each 5 ms) until ``limit`` or a cancel; returns how many it sent
    (a task of a worker with events: ``app.jobs.pool``)."""
    import time

    sent = 0
    while sent < limit and not cancelled():
        emit(sent)
        sent += 1
        time.sleep(0.005)
    return sent


def noisy(x: int) -> int:
    """x, after writing to the process's standard output at the descriptor level (as C code's
    printf would)."""
    os.write(1, b"printed by the task\n")
    print("and by Python")
    return x


def where() -> dict:
    """What a worker process runs with: its directory, a marker of its environment, its parent,
    and whether the simulation's compiled kernels are loaded before its first run."""
    import sys

    modules = [sys.modules.get(f"sim.engine.{name}") for name in ("contacts", "supports")]
    kernels = [v for m in modules if m is not None for v in vars(m).values() if hasattr(v, "signatures")]
    return {"cwd": os.getcwd(), "mark": os.environ.get("COUNTERBALANCE_TEST_MARK"), "ppid": os.getppid(),
            "kernels_loaded": sum(1 for k in kernels if k.signatures)}
