"""Running a sweep's cells on a backend, resumable: the cells its folder's journal lacks run, each
row is journalled and results.csv re-written as it ends. The command line's ``sweep`` and the
sweep job kind both run a sweep through :func:`execute`.
"""

from __future__ import annotations

import hashlib
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from sim import sweep as sw


def definition(sweep: sw.Sweep) -> dict:
    """What identifies a sweep (its folder's sweep.json)."""
    return {"kind": sweep.kind, "base": sweep.base.to_dict(), "gait": sweep.gait,
            "motion_sha256": hashlib.sha256(sweep.motion_xml.encode()).hexdigest() if sweep.motion_xml else None,
            "axes": [{"name": a.name, "values": [list(v) if isinstance(v, tuple) else v for v in a.values]}
                     for a in sweep.axes],
            "sample": sweep.sample, "seed": sweep.seed}


def execute(sweep: sw.Sweep, cells: list, out: Path, backend, *, log=sys.stderr,
            on_row=None, should_stop=None) -> tuple[list[dict], bool]:
    """Run the cells not yet done in ``out``'s journal on ``backend``; returns (rows in grid order,
    whether every cell ran). Ctrl-C (or SIGTERM) stops it: the cells done so far are kept, the
    running ones end at once. ``on_row(rows)`` is told the rows so far (grid order) after each
    cell; what it raises stops the sweep as Ctrl-C does, and is raised again. ``should_stop()``
    (asked several times a second, ``app.jobs.backends.POLL_S``) stops it too, mid-cell."""
    from app.store.sweep_store import SweepStore

    store = SweepStore(out, definition(sweep))
    done = store.done()
    keys = {c.index: c.key(sweep.kind, sweep.motion_xml) for c in cells}
    rows = {c.index: done[keys[c.index]] for c in cells if keys[c.index] in done}
    todo = [c for c in cells if keys[c.index] not in done]
    by_key = {keys[c.index]: c for c in todo}
    tally = Tally(total=len(cells), done=len(rows))
    if rows:
        print(f"resuming: {len(rows)} of {len(cells)} cells already done in {out}", file=log)

    def on_result(key, result, error):
        cell = by_key[key]
        r = sw.row(cell, sweep.kind, result, error)
        rows[cell.index] = r
        store.append(key, r)
        if error:
            tally.failed += 1
            print(f"\ncell {cell.index} {cell.values} failed: {error}", file=log)
        else:
            tally.done += 1
        store.write_csv([rows[i] for i in sorted(rows)])
        print("\r" + tally.line(), end="", file=log, flush=True)
        if on_row is not None:
            on_row([rows[i] for i in sorted(rows)])

    tasks = [(keys[c.index], (sweep.kind, c.spec.to_dict(), c.gait, sweep.motion_xml)) for c in todo]
    complete = True
    try:
        print("\r" + tally.line(), end="", file=log, flush=True)
        if should_stop is None:
            backend.map(tasks, on_result)  # a backend of the plain interface
        else:
            complete = backend.map(tasks, on_result, should_stop) is not False
    except KeyboardInterrupt:
        complete = False
    finally:
        print(file=log)
        ordered = [rows[i] for i in sorted(rows)]
        if ordered:
            store.write_csv(ordered)
            store.write_parquet(ordered)
    return [rows[i] for i in sorted(rows)], complete


@dataclass
class Tally:
    """Cells done and failed so far, for a progress line."""

    total: int
    done: int = 0
    failed: int = 0
    started: float = field(default_factory=time.monotonic)

    def line(self) -> str:
        finished = self.done + self.failed
        elapsed = time.monotonic() - self.started
        left = (self.total - finished) * elapsed / finished if finished else math.nan
        width = 30
        filled = int(width * finished / max(1, self.total))
        eta = f"{left:.0f} s left" if math.isfinite(left) else "time left unknown"
        return (f"[{'#' * filled}{'.' * (width - filled)}] {finished}/{self.total} cells, "
                f"{self.done} done, {self.failed} failed, {eta}")
