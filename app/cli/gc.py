"""``counterbalance gc``: remove the files of old jobs from a workspace (``app.jobs.retention``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from app.cli.common import UsageError


def add_parser(sub) -> None:
    """Register the ``gc`` subcommand on an argparse subparsers object."""
    p = sub.add_parser("gc", help="remove the files of old jobs (oldest first) from a workspace")
    p.add_argument("--workspace", default="workspace", metavar="DIR", help="the workspace (default ./workspace)")
    p.add_argument("--max-mb", type=float, metavar="MB", help="keep the ended jobs' files within this many MB")
    p.add_argument("--older-than-days", type=float, metavar="DAYS", help="remove files of jobs ended longer ago")
    p.add_argument("--keep-last", type=int, default=1, metavar="N",
                   help="the newest N ended jobs keep their files whatever the bounds (default 1)")
    p.add_argument("--dry-run", action="store_true", help="say what would go, remove nothing")


def run(args: argparse.Namespace) -> int:
    """Apply the flags' policy to a workspace no server holds."""
    from app.errors import AppError
    from app.jobs.retention import Policy, collect
    from app.store.storage import Storage

    if args.max_mb is None and args.older_than_days is None:
        raise UsageError("gc: give --max-mb and/or --older-than-days (the policy)")
    try:
        policy = Policy(max_bytes=None if args.max_mb is None else int(args.max_mb * 1e6),
                        older_than_s=None if args.older_than_days is None else args.older_than_days * 86400.0,
                        keep_last=args.keep_last)
    except ValueError as exc:
        raise UsageError(f"gc: {exc}") from None
    if not Path(args.workspace).is_dir():
        raise UsageError(f"gc: {args.workspace}: no such workspace")
    storage = Storage(Path(args.workspace))
    try:
        storage.acquire()  # never beside a server: it would be writing those folders
    except AppError as exc:
        storage.release()
        raise UsageError(f"gc: {exc}; stop it first, or serve with --quota-mb") from None
    try:
        collect(storage, policy, dry_run=args.dry_run)
    finally:
        storage.release()
    return 0
