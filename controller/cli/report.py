"""``viper report``: yield, histograms, run charts, Cg/Cgk, Cp/Cpk, drift flag; one
self-contained report.html and report.pdf per selection (a run, a date range, a cell)."""
from __future__ import annotations

import argparse
import re
import sys
import time
from datetime import datetime
from pathlib import Path

from controller.cli.folders import unwritable_folder

DEFAULT_DB = "results/viper.db"


def parse_since(text: str | None, now: float | None = None) -> float | None:
    """ISO date/time (local time if no zone) or a relative age: 30m, 12h, 7d."""
    if text is None:
        return None
    now = time.time() if now is None else now
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([smhd])\s*", text)
    if m:
        return now - float(m.group(1)) * {"s": 1, "m": 60, "h": 3600, "d": 86400}[m.group(2)]
    try:
        return datetime.fromisoformat(text).timestamp()
    except ValueError:
        raise ValueError(f"--since {text!r}: not an ISO date/time (2026-12-01, 2026-12-01T08:00) "
                         "nor an age (30m, 12h, 7d)") from None


def _reference(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        if not sep or not name:
            raise ValueError
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--reference {text!r}: expected ENTITY=MM") from None


def register(subparsers) -> None:
    p = subparsers.add_parser("report", help="report on the results store (plots, CSV, JSON)",
                              description=__doc__)
    p.add_argument("--db", default=DEFAULT_DB,
                   help=f"results store: a SQLite file, sqlite:///PATH or postgresql://USER@HOST/DB "
                        f"(default {DEFAULT_DB})")
    p.add_argument("--cell", default=None, help="only this cell's parts (default: every cell in the store)")
    p.add_argument("--since", help="only parts started since: ISO date/time or age (30m, 12h, 7d)")
    p.add_argument("--run", default=None, metavar="RUN_ID",
                   help="only this run's parts (the run id `viper run` prints)")
    p.add_argument("-o", "--out", default="report", help="output folder (default report/)")
    p.add_argument("--type1-min", type=int, default=10,
                   help="a part id measured at least this often is a type-1 study (default 10)")
    p.add_argument("--reference", action="append", type=_reference, default=[],
                   metavar="ENTITY=MM", help="calibrated value of the type-1 master (repeatable)")
    p.add_argument("--max-remeasure", type=int, default=2,
                   help="re-measurements the rule allowed, for the risk figures (default 2)")
    p.set_defaults(func=run)


def run(args) -> int:
    from controller.report import build_report, format_summary, write_report
    from controller.store import ResultsStore, StoreOpenError
    from controller.store.backends import SqliteBackend, backend_for

    try:
        since = parse_since(args.since)
    except ValueError as e:
        print(f"viper: {e}", file=sys.stderr)
        return 2
    if args.type1_min < 2:
        print(f"viper: --type1-min {args.type1_min} must be >= 2", file=sys.stderr)
        return 2
    why = unwritable_folder(Path(args.out))
    if why is not None:         # bad input: before the database is read
        print(f"viper: --out {args.out}: cannot write the report there ({why})", file=sys.stderr)
        return 2
    try:
        backend = backend_for(args.db, timeout_s=10.0, cell=None)
        if isinstance(backend, SqliteBackend) and not backend.path.is_file():
            print(f"viper: results database not found: {backend.path}", file=sys.stderr)
            return 2
        with ResultsStore(args.db, image_policy="none") as store:
            if args.cell is not None and args.cell not in store.cells():
                known = ", ".join(repr(c) for c in store.cells()) or "none"
                print(f"viper: {store.name}: --cell {args.cell!r}: no part of that cell in the store "
                      f"(cells: {known})", file=sys.stderr)
                return 2
            rep = build_report(store, since, type1_min=args.type1_min, cell=args.cell,
                               references=dict(args.reference), max_remeasure=args.max_remeasure,
                               run_id=args.run)
            if args.run is not None and not rep.parts:
                print(f"viper: {store.name}: --run {args.run!r}: no part of that run in the selection",
                      file=sys.stderr)
                return 2
        files = write_report(rep, args.out)
    except StoreOpenError as e:   # a bad URL, no server, refused credentials, a newer schema
        print(f"viper: {e}", file=sys.stderr)
        return 2
    except Exception as e:      # a damaged database or an unwritable folder: say which
        print(f"viper: report failed: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    print(format_summary(rep))
    print(f"wrote {len(files)} files to {args.out}/; the report: {args.out}/report.html and {args.out}/report.pdf")
    return 0
