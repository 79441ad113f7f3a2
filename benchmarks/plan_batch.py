"""Batch planning: serial vs a 2-worker Dask LocalCluster, on the example recipes and seed variants.

    .venv/bin/python benchmarks/plan_batch.py [--seeds recipe,1,2] [--workers 2] [--no-warmup-check]
                                              [--scheduler tcp://HOST:PORT]

Both paths run the same jobs through controller/cli/batch_tasks.py (run_serial in this process,
run_dask on a fresh LocalCluster: the cluster's start and close are in its wall time) and
must give the same plan digests (checked, exit 1 if not). CPU: this process's for serial;
for Dask this process (client and scheduler) plus every worker and nanny process, read
while they live. The warm-up check plans stepped_block in two fresh processes, one with an
empty numba cache (cold: every kernel compiled) and one with the on-disk cache, and then a
second time in each (steady state): what a new worker pays on its first task.
With --scheduler the tasks run on that scheduler's workers (e.g. `dask scheduler` and
`dask worker --nthreads 1` started with setsid: each its own session, so the kernel's
per-session CPU share, sched_autogroup, gives each worker its own share).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.cli.batch_tasks import PlanJob, run_dask, run_serial  # noqa: E402
from controller.cli.defaults import cell_path  # noqa: E402

_PROBE = """
import json, sys, time
from controller.cli.batch_tasks import PlanJob, plan_one
t = time.perf_counter(); import planner.coverage; imp = time.perf_counter() - t
job = PlanJob(sys.argv[1], sys.argv[2], sys.argv[3])
a = plan_one(job); b = plan_one(job)
print(json.dumps({"import_s": imp, "first_s": a.seconds, "second_s": b.seconds, "same": a.digest == b.digest}))
"""


def jobs_for(out: Path, seeds: list) -> list[PlanJob]:
    cell = cell_path(None)
    return [PlanJob(str(r), str(out / f"{r.stem}{'' if s is None else f'.seed{s}'}.yaml"), cell, s)
            for r in sorted((ROOT / "config" / "recipes").glob("*.yaml")) for s in seeds]


class ChildCpu:
    """CPU seconds of this process's descendants (the cluster's nannies and workers), the
    last reading of each kept, so a process that exits before the end still counts."""
    def __init__(self):
        import psutil
        self.psutil, self.seen = psutil, {}

    def sample(self, *_):
        for c in self.psutil.Process().children(recursive=True):
            try:
                t = c.cpu_times()
                self.seen[c.pid] = t.user + t.system
            except self.psutil.Error:
                pass

    def total(self) -> float:
        return sum(self.seen.values())


def timed(fn):
    cpu0, t0 = time.process_time(), time.perf_counter()
    res = fn()
    return res, time.perf_counter() - t0, time.process_time() - cpu0


def warmup_check(tmp: Path) -> dict:
    rec = str(ROOT / "config" / "recipes" / "stepped_block.yaml")
    out = {}
    for name, env in (("cold", {"NUMBA_CACHE_DIR": str(tmp / "empty_numba_cache")}), ("warm", {})):
        p = subprocess.run([sys.executable, "-c", _PROBE, rec, str(tmp / f"probe_{name}.yaml"), cell_path(None)],
                           cwd=ROOT, env={**os.environ, **env}, capture_output=True, text=True, timeout=600)
        out[name] = json.loads(p.stdout.strip().splitlines()[-1]) if p.returncode == 0 else {"error": p.stderr[-300:]}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", default="recipe,1,2", help="seed variants per recipe ('recipe' = the recipe's own)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scheduler", help="a running scheduler instead of a LocalCluster (CPU: the tasks' own only)")
    ap.add_argument("--no-warmup-check", action="store_true")
    a = ap.parse_args()
    seeds = [None if s == "recipe" else int(s) for s in a.seeds.split(",")]
    tmp = Path(tempfile.mkdtemp(prefix="plan_batch_"))
    (tmp / "serial").mkdir()
    (tmp / "dask").mkdir()
    print(f"load average before: {os.getloadavg()}  ({os.cpu_count()} cores)")
    if not a.no_warmup_check:
        w = warmup_check(tmp)
        for k, v in w.items():
            print(f"first use, {k} numba cache: " + ("  ".join(f"{x} {y:.1f} s" if isinstance(y, float) else f"{x} {y}"
                                                             for x, y in v.items())))
    serial, ws, cs = timed(lambda: run_serial(jobs_for(tmp / "serial", seeds)))
    print(f"load average after serial: {os.getloadavg()}")
    child = ChildCpu()
    dask, wd, cd = timed(lambda: run_dask(jobs_for(tmp / "dask", seeds), scheduler=a.scheduler, workers=a.workers,
                                        on_result=child.sample))
    cd = cd + child.total() if not a.scheduler else sum(r.cpu_seconds for r in dask)   # remote: the tasks' CPU
    print(f"load average after dask: {os.getloadavg()}")
    print(f"\n{'job':<28} {'serial s':>9} {'CPU s':>6} {'dask s':>8} {'CPU s':>6}  worker (first task)  same digest")
    same = True
    for s, d in zip(serial, dask):
        name = Path(s.recipe).stem + ("" if s.plan is None else Path(s.plan).stem.removeprefix(Path(s.recipe).stem))
        ok = s.ok and d.ok and s.digest == d.digest
        same &= ok
        print(f"{name:<28} {s.seconds:9.1f} {s.cpu_seconds:6.1f} {d.seconds:8.1f} {d.cpu_seconds:6.1f}  {d.worker.split(':')[-1]:>7} "
              f"{'(first)' if d.first else '       '}    {'yes' if ok else 'NO: ' + str(s.error or d.error)}")
    tasks = sum(r.seconds for r in serial)
    bound = max(tasks / a.workers, max(r.seconds for r in serial))
    print(f"\n{len(serial)} jobs; serial wall {ws:.1f} s (CPU {cs:.1f} s); {a.workers}-worker Dask wall {wd:.1f} s "
          f"(CPU {cd:.1f} s, {'the tasks only' if a.scheduler else 'workers and nannies included'}); "
          f"speed-up {ws / wd:.2f}x")
    print(f"sum of serial task times {tasks:.1f} s; ideal {a.workers}-worker makespan max(sum/{a.workers}, slowest task)"
          f" = {bound:.1f} s ({ws / bound:.2f}x)")
    print(f"task wall / CPU sums: serial {tasks:.1f} / {sum(r.cpu_seconds for r in serial):.1f} s, Dask "
          f"{sum(r.seconds for r in dask):.1f} / {sum(r.cpu_seconds for r in dask):.1f} s")
    try:
        autogroup = Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1"
    except OSError:
        autogroup = False
    print(f"cores used (CPU / wall): serial {cs / ws:.2f}, Dask {cd / wd:.2f}"
          + ("; the kernel shares CPU per session (sched_autogroup), so under others' load the "
             "workers share one session's share" if autogroup else ""))
    print(f"plan digests equal: {'yes' if same else 'NO'}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
