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

    (Path(log_dir) / f"{x}.pid").write_text(str(os.getpid()))
    time.sleep(60)
    return x
