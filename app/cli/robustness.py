"""``counterbalance robustness``: the robustness suite (``sim/suites/robustness.toml``), every
disturbed walk played as an experiment on the sweep machinery, and its table.

    counterbalance robustness                                  # the whole suite, every core
    counterbalance robustness --only "qrio side" --json        # the cases whose name has it
    counterbalance robustness --doc docs/robustness.md         # and the docs' table, re-made
    counterbalance robustness --set method=optimize --out workspace/robustness-optimize

The folder (``--out``, default ``workspace/robustness``) keeps a journal like a sweep's, so the
same command again only runs the cases it has not finished, or whose specification or code (the
``sim`` package's sources and models) changed since.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

from app.cli.common import UsageError

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "robustness.md"
BASELINE = ROOT / "docs" / "robustness" / "f962740.json"
COLUMNS = ("fzmp_episodes", "edge_time_s", "edge_events", "max_sole_tilt_deg", "fell", "duration_s", "distance_m")


def add_parser(sub) -> None:
    p = sub.add_parser("robustness", help="run the robustness suite (disturbed walks on both robots) "
                                          "and tabulate how the counterbalance does")
    p.add_argument("--suite", metavar="FILE.toml", help="the suite (default sim/suites/robustness.toml)")
    p.add_argument("--only", metavar="TEXT", action="append",
                   help="run only the cases whose name contains TEXT (repeatable: any of them)")
    p.add_argument("--set", metavar="FIELD=VALUE", action="append", default=[],
                   help="a correction setting for every case (CorrectionConfig field; repeatable)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="where the cases run (default local: every core)")
    p.add_argument("--workers", type=int, help="local worker processes (default: every core)")
    p.add_argument("--ray-address", default="auto", help="Ray cluster address (default auto)")
    p.add_argument("--out", metavar="DIR", default="workspace/robustness",
                   help="the suite's folder: journal, results.csv (default workspace/robustness)")
    p.add_argument("--doc", metavar="FILE.md", help="also write the table as markdown to FILE "
                                                    "(docs/robustness.md: the docs' page)")
    p.add_argument("--baseline", metavar="FILE.json", default=str(BASELINE),
                   help="an earlier measurement to set beside (default docs/robustness/f962740.json)")
    p.add_argument("--record", metavar="FILE.json", help="also write each case's summaries and outcome to FILE "
                                                         "(docs/robustness/now.json: what --against reads)")
    p.add_argument("--against", metavar="FILE.json", help="compare with an earlier record: exit 1 naming every "
                                                          "case whose outcome got worse (a case that passed "
                                                          "must not start failing)")
    p.add_argument("--compare", metavar="LABEL=FILE.json", action="append", default=[],
                   help="with --doc: a column for another record (e.g. optimize=docs/robustness/optimize.json)")
    p.add_argument("--json", action="store_true", help="print the rows as JSON")


def _settings(pairs: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for pair in pairs:
        if "=" not in pair:
            raise UsageError(f"--set {pair!r}: give FIELD=VALUE")
        key, value = pair.split("=", 1)
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value  # a bare name, e.g. method=optimize
    return out


def row(case, result: dict | None, error: str | None) -> dict[str, Any]:
    """The flat row of a case: what it is, how it ended, both summaries' main figures."""
    from sim.robustness import outcome, summary_of

    r: dict[str, Any] = {"case": case.name, "group": case.group, "robot": case.spec.robot,
                         "disturbance": case.disturbance, "status": "failed" if error else "done",
                         "error": error or ""}
    regular, actual = summary_of((result or {}).get("regular")), summary_of((result or {}).get("actual"))
    r["outcome"] = outcome(regular, actual) if regular and actual else ""
    for part, s in (("regular", regular), ("actual", actual)):
        for c in COLUMNS:
            r[f"{part}_{c}"] = getattr(s, c) if s is not None else None
    r["iterations"] = (result or {}).get("iterations", 0)
    r["wall_s"] = (result or {}).get("wall_s")
    r["spec"] = json.dumps(case.spec.to_dict(), sort_keys=True)
    for part in ("regular", "actual"):  # whole, for judging against other measurements
        r[f"{part}_summary"] = json.dumps((result or {}).get(part), sort_keys=True)
    return r


def execute(cases, out: Path, backend, definition: dict, *, log=sys.stderr) -> tuple[list[dict], bool]:
    """Run the cases not yet in ``out``'s journal; returns (rows in suite order, complete)."""
    from app.jobs.sweep_run import Tally
    from app.store.sweep_store import SweepStore
    from sim.robustness import outcome, summary_of

    store = SweepStore(out, definition)
    done = store.done()
    code = code_digest()  # a case done by other code is not done: the suite guards code changes
    keys = {c.name: hashlib.sha256(f"{c.key()} {code}".encode()).hexdigest()[:16] for c in cases}
    rows = {c.name: done[keys[c.name]] for c in cases if keys[c.name] in done}
    for r in rows.values():  # the outcome as read today
        regular, actual = (summary_of(json.loads(r.get(f"{p}_summary") or "null")) for p in ("regular", "actual"))
        r["outcome"] = outcome(regular, actual) if regular and actual else ""
    todo = [c for c in cases if keys[c.name] not in done]
    by_key = {keys[c.name]: c for c in todo}
    order = [c.name for c in cases]
    tally = Tally(total=len(cases), done=len(rows))
    if rows:
        print(f"resuming: {len(rows)} of {len(cases)} cases already done in {out}", file=log)

    def ordered() -> list[dict]:
        return [rows[n] for n in order if n in rows]

    def on_result(key, result, error):
        case = by_key[key]
        rows[case.name] = r = row(case, result, error)
        store.append(key, r)
        if error:
            tally.failed += 1
            print(f"\ncase {case.name!r} failed: {error}", file=log)
        else:
            tally.done += 1
        store.write_csv(ordered())
        print("\r" + tally.line().replace("cells", "cases"), end="", file=log, flush=True)

    complete = True
    try:
        print("\r" + tally.line().replace("cells", "cases"), end="", file=log, flush=True)
        backend.map([(keys[c.name], c.task()) for c in todo], on_result)
    except KeyboardInterrupt:
        complete = False
    finally:
        print(file=log)
        if rows:
            store.write_csv(ordered())
    return ordered(), complete


def code_digest() -> str:
    """A digest of what a case's result depends on besides its specification: the sim package's
    sources and models."""
    h = hashlib.sha256()
    for path in sorted((ROOT / "sim").rglob("*")):
        if path.suffix in (".py", ".xml", ".toml") and "__pycache__" not in path.parts:
            h.update(path.relative_to(ROOT).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:16]


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    """Play the suite's cases not yet done, print (or write) the table; 1 if a case failed or got worse."""
    from app.jobs.backends import backend as make_backend
    from sim.checks import SpecError
    from sim.robustness import SUITE, load_suite

    suite = Path(args.suite) if args.suite else SUITE
    try:
        cases = load_suite(suite, _settings(args.set))
    except SpecError as exc:
        raise UsageError(str(exc)) from None
    if args.only:
        cases = tuple(c for c in cases if any(text in c.name for text in args.only))
        if not cases:
            raise UsageError(f"--only: no case's name contains {' or '.join(map(repr, args.only))}")
    try:
        backend = make_backend(args.backend, workers=args.workers, address=args.ray_address)
    except RuntimeError as exc:
        raise UsageError(str(exc)) from None
    out = Path(args.out)
    print(f"robustness: {len(cases)} cases of {suite.name}, backend {backend.name}, folder {out}", file=sys.stderr)
    definition = {"suite": "robustness", "format": 1}  # the journal's keys carry each case's spec
    previous = signal.signal(signal.SIGTERM, _interrupt)
    start = time.monotonic()
    try:
        rows, complete = execute(cases, out, backend, definition)
    finally:
        signal.signal(signal.SIGTERM, previous)
    wall = time.monotonic() - start
    baseline = _baseline(Path(args.baseline)) if args.baseline else {}
    _write_files(args, rows, baseline, suite.name)
    worse = regressions(rows, _baseline(Path(args.against))) if args.against else []
    for line in worse:
        print(f"worse: {line}", file=sys.stderr)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        counts = tally_outcomes(rows)
        print(f"{len(rows)} of {len(cases)} cases in {out / 'results.csv'} ({wall:.0f} s): "
              + ", ".join(f"{n} {k}" for k, n in counts.items() if n))
    if not complete:
        print("counterbalance: stopped; the same command goes on where it stopped", file=sys.stderr)
        return 130
    if worse:
        print(f"counterbalance: {len(worse)} case(s) worse than {args.against}", file=sys.stderr)
        return 1
    return 0 if all(r["status"] == "done" for r in rows) else 1


def _write_files(args: argparse.Namespace, rows: list[dict], baseline: dict[str, dict], suite: str) -> None:
    """The docs' table (``--doc``, beside each ``--compare`` record) and the record (``--record``)."""
    from sim.files import atomic_write

    if args.doc:
        compare = {}
        for item in args.compare:
            label, sep, path = item.partition("=")
            if not sep:
                raise UsageError(f"--compare {item!r}: give LABEL=FILE.json")
            compare[label] = _baseline(Path(path))
        text = markdown(rows, baseline, suite, " ".join(["counterbalance robustness"] + sys.argv[2:]), compare)
        atomic_write(Path(args.doc), text.encode(), mode=0o644)
        print(f"table: {args.doc}", file=sys.stderr)
    if args.record:
        atomic_write(Path(args.record), (json.dumps(record(rows), indent=1, sort_keys=True) + "\n").encode(),
                     mode=0o644)


RANK = {"met": 3, "rescued": 2, "clean": 2, "improved": 1, "unchanged": 0, "fell": 0}
"""How good an outcome is, for --against: met > rescued, clean > improved > unchanged, fell."""


def record(rows: list[dict]) -> dict:
    """The record --record writes and --against reads: per case, both summaries and the outcome."""
    cases = {}
    for r in rows:
        if r["status"] != "done":
            continue
        cases[r["case"]] = {"regular": json.loads(r["regular_summary"]), "actual": json.loads(r["actual_summary"]),
                            "outcome": r["outcome"]}
    return {"command": "counterbalance robustness --record", "cases": cases}


def regressions(rows: list[dict], before: dict[str, dict]) -> list[str]:
    """One line per case whose outcome is worse than in ``before`` (a record, or a baseline such as
    docs/robustness/f962740.json, whose outcome is read against today's regular run)."""
    from sim.robustness import outcome, summary_of

    out = []
    for r in rows:
        b = before.get(r["case"])
        if not b or r["status"] != "done":
            continue
        old = b.get("outcome") or outcome(summary_of(json.loads(r["regular_summary"])), summary_of(b["actual"]))
        if RANK[r["outcome"]] < RANK[old]:
            out.append(f"{r['case']}: {old} -> {r['outcome']}")
    return out


def _baseline(path: Path) -> dict[str, dict]:
    if not path.is_file():
        return {}
    return json.loads(path.read_text(encoding="utf-8")).get("cases", {})


def tally_outcomes(rows) -> dict[str, int]:
    from sim.robustness import OUTCOMES

    counts = {k: 0 for k in OUTCOMES}
    for r in rows:
        if r.get("outcome") in counts:
            counts[r["outcome"]] += 1
    return counts


def _fig(r: dict, part: str) -> str:
    """'episodes / edge s / tilt deg / fell or distance' of one run of a row."""
    if r.get(f"{part}_fzmp_episodes") is None:
        return "-"
    end = (f"**fell {r[f'{part}_duration_s']:.1f} s**" if r[f"{part}_fell"]
           else f"{r[f'{part}_distance_m']:.2f} m")
    return (f"{r[f'{part}_fzmp_episodes']} / {r[f'{part}_edge_time_s']:.2f} / "
            f"{r[f'{part}_max_sole_tilt_deg']:.2f} / {end}")


def _intro(suite: str, command: str, compare: list[str]) -> list[str]:
    """docs/robustness.md's heading and what its table shows (lines)."""
    return [
        "# The robustness suite",
        "",
        f"Every disturbed walk of `sim/suites/{suite}` played as an experiment (regular run, the "
        "correction, actual run) on the default settings. Made by one command:",
        "",
        f"    {command}",
        "",
        "Each run: FZMP episodes / edge time [s] / largest loaded-sole tilt [deg] / distance walked, or "
        "the time of the fall. Outcomes (`sim.robustness.outcome`): **met** (no fall, >= 90% fewer "
        "episodes, >= 80% less edge time, tilt no larger than the regular run's + 0.05 deg), "
        "**rescued** (the regular run falls, the actual run does not, a target missed), **improved** "
        "(no fall, and the judge `better` ranks it above the regular run), **clean** (nothing to "
        "correct), **unchanged** (no fall, no gain), **fell** (the actual run falls).",
        "",
        "The f962740 column is the thesis loop of commit f962740 (before the held lean's size was "
        "changed), run on the cases that commit can play (QRIO without pushes) by "
        "`python docs/robustness/at_commit.py f962740`, its corrected motions replayed here with "
        "today's yardstick; n/a where it cannot run the case. \"now\" is the thesis loop today"
        + ("; " + ", ".join(f"\"{label}\" the record {label}" for label in compare) if compare else "") + ".",
        "",
    ]


def markdown(rows: list[dict], baseline: dict[str, dict], suite: str, command: str,
             compare: dict[str, dict[str, dict]] | None = None) -> str:
    """docs/robustness.md: the suite's table (regular, the baseline's corrected run, today's, and
    each compared record's), the counts of each outcome and of the falling walks each rescued."""
    from sim.robustness import outcome, summary_of

    compare = compare or {}

    def other(record: dict[str, dict], r: dict):
        """A record's actual run of row ``r``'s case, as a row, and its outcome against today's
        regular run (the physics of the regular runs is the same)."""
        b = record.get(r["case"])
        regular = summary_of(json.loads(r.get("regular_summary") or "null"))
        if not b or b.get("actual") is None or regular is None:
            return None, ""
        act = summary_of(b["actual"])
        return {f"actual_{c}": getattr(act, c) for c in COLUMNS}, outcome(regular, act)

    falling = [r for r in rows if r.get("regular_fell")]
    rescued_now = sum(1 for r in falling if r.get("actual_fell") is False)
    rescued = {label: sum(1 for r in falling if (o := other(rec, r)[0]) is not None and not o["actual_fell"])
               for label, rec in compare.items()}
    met = {label: sum(1 for r in rows if other(rec, r)[1] == "met") for label, rec in compare.items()}
    rescued_base = 0
    lines = []
    for r in rows:
        b, b_out = other(baseline, r)
        if b is not None and r.get("regular_fell") and not b["actual_fell"]:
            rescued_base += 1
        extra = ""
        for rec in compare.values():
            o, o_out = other(rec, r)
            extra += f" {_fig(o, 'actual') if o else '-'} | **{o_out or '-'}** |"
        lines.append(f"| {r['case']} | {_fig(r, 'regular')} | {_fig(b, 'actual') if b else 'n/a'} | "
                     f"{b_out or '-'} | {_fig(r, 'actual')} | **{r.get('outcome') or r.get('error')}** |{extra}")
    with_base = [r for r in rows if other(baseline, r)[0] is not None]
    both = sum(1 for r in with_base if r.get("regular_fell") and r.get("actual_fell") is False)
    counts = tally_outcomes(rows)
    more = "".join(f" Rescued by {label}: **{rescued[label]}** of the {len(falling)}; met by {label}: "
                   f"{met[label]} of {len(rows)}." for label in compare)
    head = [
        *_intro(suite, command, list(compare)),
        f"Falling regular walks: {len(falling)} of {len(rows)}; rescued now: **{rescued_now}**; rescued by "
        f"f962740: **{rescued_base}** of the {sum(1 for r in with_base if r.get('regular_fell'))} it can run "
        f"(now: {both} of those).{more} "
        "Outcomes now: " + ", ".join(f"{k} {n}" for k, n in counts.items() if n) + ".",
        "",
        "| case | regular | f962740 actual | f962740 | actual now | now |"
        + "".join(f" {label} actual | {label} |" for label in compare),
        "|---|---|---|---|---|---|" + "---|---|" * len(compare),
    ]
    return "\n".join(head + lines) + "\n"

