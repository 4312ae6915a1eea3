"""The run history: one SQLite row per job (its record, state, progress, summary and files)."""

from __future__ import annotations

import builtins
import json
import sqlite3
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from app.jsonsafe import dumps

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id        INTEGER PRIMARY KEY AUTOINCREMENT,
    kind      TEXT NOT NULL,
    motion    TEXT NOT NULL,
    preset    TEXT,
    request   TEXT NOT NULL,          -- JSON: the run specification the job ran (sim.spec.RunSpec)
    state     TEXT NOT NULL,          -- queued | running | done | failed | cancelled
    progress  TEXT,                   -- JSON: fraction, iteration, fzmp_count (last known)
    summary   TEXT,                   -- JSON: the keys of `counterbalance run --json`
    error     TEXT,
    files     TEXT NOT NULL DEFAULT '[]',  -- JSON list of file names in jobs/<id>/
    created   REAL NOT NULL,
    started   REAL,
    finished  REAL
);
"""
_JSON_COLUMNS = ("request", "progress", "summary", "files")
_COLUMNS = ("id", "kind", "motion", "preset", "request", "state", "progress", "summary", "error",
            "files", "created", "started", "finished")


class History:
    """The SQLite run history: one row per job. Thread-safe (one connection, one lock)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._lock = threading.Lock()
        self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.executescript(_SCHEMA)

    def close(self) -> None:
        with self._lock:
            self._db.close()

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")

    def insert(self, *, kind: str, motion: str, preset: str | None, request: dict) -> int:
        """A new queued job; returns its id (ids are never reused)."""
        with self._tx() as db:
            cur = db.execute(
                "INSERT INTO jobs (kind, motion, preset, request, state, created) "
                "VALUES (?, ?, ?, ?, 'queued', ?)",
                (kind, motion, preset, dumps(request), time.time()))
            assert cur.lastrowid is not None  # set by the INSERT
            return int(cur.lastrowid)

    def update(self, job_id: int, **fields: Any) -> None:
        """Set columns of a job (JSON columns are given as Python objects)."""
        if not fields:
            return
        unknown = set(fields) - set(_COLUMNS)
        if unknown:
            raise ValueError(f"unknown history columns {sorted(unknown)}")
        values = [dumps(v) if k in _JSON_COLUMNS and v is not None else v
                  for k, v in fields.items()]
        assignments = ", ".join(f"{k} = ?" for k in fields)
        with self._tx() as db:
            db.execute(f"UPDATE jobs SET {assignments} WHERE id = ?", (*values, int(job_id)))

    def get(self, job_id: int) -> dict[str, Any] | None:
        with self._lock:
            row = self._db.execute(f"SELECT {', '.join(_COLUMNS)} FROM jobs WHERE id = ?",
                                   (int(job_id),)).fetchone()
        return None if row is None else _row(row)

    def list(self, *, limit: int = 100, offset: int = 0) -> list[dict[str, Any]]:
        """Jobs, newest first."""
        with self._lock:
            rows = self._db.execute(f"SELECT {', '.join(_COLUMNS)} FROM jobs ORDER BY id DESC "
                                    "LIMIT ? OFFSET ?", (int(limit), int(offset))).fetchall()
        return [_row(r) for r in rows]

    # builtins.list in the annotations below: in the class, ``list`` is the method above
    def ids(self, *, limit: int = 100, offset: int = 0) -> builtins.list[int]:
        """The ids of :meth:`list`'s rows, newest first (nothing else read)."""
        with self._lock:
            rows = self._db.execute("SELECT id FROM jobs ORDER BY id DESC LIMIT ? OFFSET ?",
                                    (int(limit), int(offset))).fetchall()
        return [int(r[0]) for r in rows]

    def ids_and_states(self) -> builtins.list[tuple[int, str, str, float | None]]:
        """(id, kind, state, finished) of every job, oldest first."""
        with self._lock:
            rows = self._db.execute("SELECT id, kind, state, finished FROM jobs ORDER BY id").fetchall()
        return [(int(r[0]), r[1], r[2], r[3]) for r in rows]

    def get_many(self, ids: builtins.list[int]) -> builtins.list[dict[str, Any]]:
        """The rows of ``ids`` that exist (in no particular order)."""
        out: list[dict[str, Any]] = []
        for start in range(0, len(ids), 500):  # SQLite's host-parameter limit
            part = [int(i) for i in ids[start:start + 500]]
            with self._lock:
                rows = self._db.execute(f"SELECT {', '.join(_COLUMNS)} FROM jobs WHERE id IN "
                                        f"({', '.join('?' * len(part))})", part).fetchall()
            out += [_row(r) for r in rows]
        return out

    def interrupt_active(self, reason: str) -> int:
        """Mark jobs left queued or running by a server that stopped as failed; returns how many."""
        with self._tx() as db:
            cur = db.execute("UPDATE jobs SET state = 'failed', error = ?, finished = ? "
                             "WHERE state IN ('queued', 'running')", (reason, time.time()))
            return cur.rowcount


def _row(row: tuple) -> dict[str, Any]:
    out = dict(zip(_COLUMNS, row))
    for key in _JSON_COLUMNS:
        out[key] = json.loads(out[key]) if out[key] is not None else None
    return out
