"""``viper plan-batch``: plan many recipes (and seeds or optimizers of each) as Dask tasks.

Each task plans one recipe file to one plan file exactly as ``viper plan RECIPE -o FILE``
does (controller/cli/batch_tasks.py:plan_one, shared by the serial path and the Dask tasks:
the same plan bytes and digests). A LocalCluster of --workers processes (one thread each)
by default; --scheduler ADDRESS uses a running scheduler and its workers (they need this
checkout and the files at the same paths). --workers 0 plans serially in this process.

Plan files: OUTPUT/<recipe stem>[.<optimizer>][.seed<N>].yaml. A recipe's failure is
reported on its own line and the batch goes on.

Exit codes: 0 every plan written; 2 bad input (an option, a path, the cell, an unreachable
scheduler: nothing planned; or some recipe malformed: its file, field and reason, the
others planned); 3 some recipe cannot be fully planned (no file for it; the others
planned); 4 some task failed (a bug, a lost worker, the batch timeout). When several
apply: 4, then 2, then 3.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from controller.cli.defaults import DEFAULT_CELL, cell_path
from controller.cli.text import fail as _fail
from planner.optimize.result import OPTIMIZERS


def register(subparsers) -> None:
    p = subparsers.add_parser("plan-batch", help="plan many recipes (seeds, optimizers) as Dask tasks",
                              description=__doc__)
    p.add_argument("inputs", nargs="+", metavar="RECIPE_OR_FOLDER",
                   help="recipe files, or folders of them (every *.yaml / *.yml in it)")
    p.add_argument("-o", "--output", default="plans", help="folder of the plan files (default plans/, created)")
    p.add_argument("--cell", help=f"cell config (default {DEFAULT_CELL}, as viper plan)")
    p.add_argument("--no-cell", action="store_true", help="plan for no cell (optics only; see viper plan)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler (tcp://host:8786); "
                                                          "default: a local cluster of --workers processes")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2; 0 = serial in "
                                                          "this process; ignored with --scheduler)")
    p.add_argument("--seeds", metavar="N,N,...", help="plan each recipe once per seed (default: the recipe's)")
    p.add_argument("--optimizers", metavar="NAME,...", help=f"plan each recipe once per optimizer "
                                                            f"({', '.join(OPTIMIZERS)}; default: the recipe's)")
    p.add_argument("--groups", choices=("auto", "aspect", "none"), default="auto", help="as viper plan")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to reach the scheduler or start the local cluster (default 10)")
    p.add_argument("--timeout", type=float, default=3600.0, metavar="S",
                   help="seconds for the whole batch; unfinished tasks are then cancelled (default 3600)")
    p.add_argument("--json", action="store_true", help="print one JSON record per task on stdout")
    p.set_defaults(func=run)




def recipe_files(inputs: list[str]) -> list[Path]:
    """The recipe files named or in the named folders (sorted per folder); ValueError for a
    path that is neither, an empty folder, or two recipes with the same file stem (their
    plan files would collide)."""
    files: list[Path] = []
    for given in inputs:
        p = Path(given)
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() in (".yaml", ".yml") and q.is_file())
            if not found:
                raise ValueError(f"{given}: no recipe files (*.yaml) in this folder")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise ValueError(f"{given}: no such recipe file or folder")
    stems: dict[str, Path] = {}
    for f in files:
        if f.stem in stems and stems[f.stem].resolve() != f.resolve():
            raise ValueError(f"{stems[f.stem]} and {f}: two recipes named {f.stem!r} (their plan files would "
                             "collide; plan them in two batches)")
        stems[f.stem] = f
    return list({f.resolve(): f for f in files}.values())


def _list(text: str | None, what: str, conv, allowed=None) -> list:
    if not text:
        return [None]
    try:
        vals = [conv(v.strip()) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{what}: expected a comma-separated list, got {text!r}") from None
    bad = [v for v in vals if (allowed is not None and v not in allowed) or (conv is int and v < 0)]
    if bad or not vals:
        raise ValueError(f"{what}: {bad[0] if bad else text!r} is not "
                         f"{'one of ' + ', '.join(allowed) if allowed else 'a seed >= 0'}")
    return vals


def make_jobs(args):
    """The batch's jobs (recipe x optimizer x seed) from the parsed arguments (ValueError)."""
    from controller.cli.batch_tasks import PlanJob
    seeds = _list(args.seeds, "--seeds", int)
    opts = _list(args.optimizers, "--optimizers", str, OPTIMIZERS)
    cell = None if args.no_cell else str(Path(cell_path(args.cell)).resolve())
    out = Path(args.output)
    jobs = []
    for f in recipe_files(args.inputs):
        for opt in opts:
            for seed in seeds:
                name = f.stem + (f".{opt}" if opt else "") + ("" if seed is None else f".seed{seed}")
                jobs.append(PlanJob(str(f.resolve()), str((out / f"{name}.yaml").resolve()), cell, seed, opt,
                                    args.groups))
    return jobs


def _line(r) -> str:
    if r.ok:
        return f"ok    {Path(r.recipe).name} -> {r.plan}  {r.digest[:19]}  {r.seconds:.1f} s  ({r.worker})"
    kind = {2: "BAD", 3: "INCOMPLETE"}.get(r.code, "FAILED")
    return f"{kind:<5} {r.error}"


def exit_code(results) -> int:
    codes = {r.code for r in results}
    return next((c for c in (4, 2, 3) if c in codes), 0)


def run(args) -> int:
    from controller.cli.batch_tasks import SchedulerError, run_dask, run_serial
    from drivers.errors import ConfigError
    from controller.cli.plan import load_cell
    if args.cell and args.no_cell:
        return _fail("--cell and --no-cell: give one")
    if args.workers < 0 or (args.workers == 0 and args.scheduler):
        return _fail(f"--workers must be >= 1 with a cluster (0 = serial, no --scheduler), got {args.workers}")
    if not (args.connect_timeout > 0 and args.timeout > 0):
        return _fail("--connect-timeout and --timeout must be > 0 seconds")
    try:
        jobs = make_jobs(args)
        if jobs[0].cell:
            load_cell(jobs[0].cell)         # a bad cell is one error before any task, not one per task
    except (ValueError, ConfigError) as exc:
        return _fail(str(exc))
    try:
        Path(args.output).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return _fail(f"-o {args.output}: cannot create the folder: {exc.strerror or exc}")
    if not args.no_cell and not args.cell:
        print(f"viper: planning for the default cell {DEFAULT_CELL} (--cell FILE for another)", file=sys.stderr)
    where = ("serially in this process" if args.workers == 0 else f"on {args.scheduler}" if args.scheduler
             else f"on a local cluster of {args.workers} worker processes")
    print(f"viper: {len(jobs)} plan task(s) {where}", file=sys.stderr)
    from tqdm import tqdm  # type: ignore[import-untyped]
    tqdm.monitor_interval = 0           # no monitor thread: the bar is updated from this thread only
    bar = tqdm(total=len(jobs), unit="plan", file=sys.stderr, disable=None, dynamic_ncols=True)

    def on_result(r):
        for w in r.warnings:
            bar.write(f"viper: warning: {w}", file=sys.stderr)
        bar.write(_line(r), file=sys.stderr)
        bar.update(1)

    t0 = time.perf_counter()
    try:
        if args.workers == 0:
            results = run_serial(jobs, on_result)
        else:
            results = run_dask(jobs, scheduler=args.scheduler, workers=args.workers,
                               connect_timeout_s=args.connect_timeout, batch_timeout_s=args.timeout,
                               on_result=on_result)
    except SchedulerError as exc:
        return _fail(str(exc))
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    if args.json:
        for r in results:
            print(json.dumps({"recipe": r.recipe, "plan": r.plan, "digest": r.digest, "seconds": r.seconds,
                              "error": r.error, "code": r.code, "worker": r.worker, "first": r.first}))
    n = {c: sum(r.code == c for r in results) for c in (0, 2, 3, 4)}
    print(f"viper: {n[0]} of {len(results)} planned, {n[2]} bad input, {n[3]} incomplete, {n[4]} failed; "
          f"{wall:.1f} s", file=sys.stderr)
    return exit_code(results)
