"""A sweep's folder: the journal that makes it resumable, and its results as CSV and Parquet.

Layout of ``DIR`` (``counterbalance sweep --out DIR``; default ``workspace/sweeps/<digest>``, beside
the server's run history)::

    sweep.json        the sweep's definition (its axes, kind, base specification)
    journal.jsonl     one line per finished cell: its key, row (status done or failed); appended
                      and flushed as each cell ends, so a sweep stopped at any point keeps them
    results.csv       one row per cell, in grid order (rewritten atomically after each cell)
    results.parquet   the same table (written when the sweep ends or is stopped)

A sweep started again on the same folder skips every cell whose key (``sim.sweep.Cell.key``) the
journal holds as done; failed cells run again.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from app import extras
from app.jsonsafe import dumps
from sim.files import atomic_write


class SweepStore:
    """The folder of one sweep."""

    def __init__(self, root: Path, definition: Mapping[str, Any]) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.journal = self.root / "journal.jsonl"
        doc = dumps(definition, indent=2, sort_keys=True)
        defn = self.root / "sweep.json"
        if defn.exists() and json.loads(defn.read_text()) != json.loads(doc):
            raise ValueError(f"{defn}: this folder holds another sweep; give a new --out")
        if not defn.exists():
            atomic_write(defn, doc.encode(), mode=0o644)

    def done(self) -> dict[str, dict]:
        """key -> row of every cell the journal holds as done (the last line of a key wins; a
        torn last line, from a stop mid-write, is skipped)."""
        out: dict[str, dict] = {}
        if not self.journal.exists():
            return out
        for line in self.journal.read_text().splitlines():
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue
            if entry["row"]["status"] == "done":
                out[entry["key"]] = entry["row"]
            else:
                out.pop(entry["key"], None)
        return out

    def append(self, key: str, row: Mapping[str, Any]) -> None:
        """Journal one finished cell (flushed to disk before this returns)."""
        with open(self.journal, "a", encoding="utf-8") as fh:
            fh.write(dumps({"key": key, "row": row}) + "\n")  # strict JSON: None, never NaN
            fh.flush()
            os.fsync(fh.fileno())

    def write_csv(self, rows: Sequence[Mapping[str, Any]]) -> Path:
        path = self.root / "results.csv"
        buf = io.StringIO(newline="")
        if rows:
            w = csv.DictWriter(buf, fieldnames=list(rows[0]))
            w.writeheader()
            for r in rows:
                w.writerow(r)
        atomic_write(path, buf.getvalue().encode(), mode=0o644)
        return path

    def write_parquet(self, rows: Sequence[Mapping[str, Any]]) -> Path | None:
        """results.parquet, or None without the parquet extra (``app.extras``)."""
        if not extras.has(extras.PARQUET):
            return None
        import pyarrow as pa
        import pyarrow.parquet as pq

        path = self.root / "results.parquet"
        tmp = self.root / ".results.parquet.tmp"
        columns = list(rows[0]) if rows else []
        table = pa.table({c: [r.get(c) for r in rows] for c in columns})
        pq.write_table(table, tmp)
        os.replace(tmp, path)
        return path
