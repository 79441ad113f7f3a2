"""Planning time and memory of the example recipes: ``viper plan`` per recipe, in a child process.

    .venv/bin/python benchmarks/plan_time.py [--recipes config/recipes/*.yaml] [--blas-threads 1]
                                             [--repeats 1] [--profile N] [--cell config/cells/sim.yaml]

Per recipe: wall time, CPU time (user + system of the child, from its rusage: the machine is
shared, so CPU time is the figure to compare), peak RSS, the planning time ``viper plan`` prints,
and the plan digest (a speed change must leave it alone). A first row times the start-up alone
(``viper plan --help``: the imports every plan pays). ``--blas-threads`` sets OMP_NUM_THREADS,
OPENBLAS_NUM_THREADS, MKL_NUM_THREADS and NUMBA_NUM_THREADS in the child (1: the one-core
figure). ``--profile N`` also runs each recipe under cProfile with a CPU-time clock and prints
the N largest cumulative entries of the planner (and the imports), to see where the time goes.
``--cell``: the cell the plans are made for (default config/cells/sim.yaml, no collision model;
config/cells/sim_motion.yaml adds the arm's motion check, the cell of the committed sim_motion plans).
Run it twice after an edit of a compiled kernel: the first run fills numba's disk cache.
``--split``: also, per recipe, one child that times the phases in process (CPU s, ``time.process_time``):
the imports, the recipe load, the cell load, ``plan_recipe`` once, the plan file, and
``plan_recipe`` again in the same process (warm: imports, numba's kernels and the part's derived
mesh data loaded; what a resident planner would pay per plan). The child gets PYTHONDONTWRITEBYTECODE
unset (an install keeps its .pyc files; without them every run compiles ~120 project modules again,
~0.3 s): the header says whether the environment had it set.
"""
from __future__ import annotations

import argparse
import glob
import os
import re
import subprocess
import sys
import tempfile
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
VIPER = os.path.join(os.path.dirname(sys.executable), "viper")
CELL = os.path.join(ROOT, "config", "cells", "sim.yaml")

_PROFILE = """
import cProfile, pstats, sys, time
out, n = sys.argv[1], int(sys.argv[2])
sys.argv = ["viper"] + sys.argv[3:]
pr = cProfile.Profile(time.process_time)
pr.enable()
try:
    from controller.cli.main import main
    main()
except SystemExit:
    pass
pr.disable()
st = pstats.Stats(pr, stream=sys.stderr)
st.sort_stats("cumulative").print_stats(r"planner|controller|scipy.optimize|trimesh/__init__|matplotlib/__init__", n)
"""


_SPLIT = """
import sys, time
T = time.process_time
recipe_path, cell_path, out = sys.argv[1:4]
t = [T()]
import controller.cli.main  # noqa: F401  (what `viper plan` imports before it plans)
from controller.cli.plan import planning_cell
from controller.recipe import load_recipe
from planner.coverage import plan_recipe
t.append(T())
recipe = load_recipe(recipe_path)
t.append(T())
cell, tables, cal = planning_cell(cell_path)
t.append(T())
kw = dict(cell=cell, optimizer=recipe.planner.optimizer, lens_tables=tables, camera_calibration=cal)
plan = plan_recipe(recipe, **kw)
t.append(T())
plan.dump(out)
t.append(T())
plan_recipe(recipe, **kw)
t.append(T())
print(" ".join(f"{b - a:.2f}" for a, b in zip(t, t[1:])), f"{t[5]:.2f}")
"""


def _env(blas_threads):
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)        # an install has its .pyc files (module doc)
    if blas_threads:
        for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
            env[k] = str(blas_threads)
    return env


def run_child(cmd, env):
    """Run cmd -> (wall s, CPU s, peak RSS MB, stdout, stderr, returncode)."""
    t0 = time.perf_counter()
    p = _Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=ROOT, text=True)
    out, err = p.communicate(timeout=1800)
    wall = time.perf_counter() - t0
    ru = p.rusage
    return wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024.0, out, err, p.returncode


class _Popen(subprocess.Popen):
    """A Popen that reaps its child with os.wait4, keeping that child's own rusage (CPU time
    and peak RSS of this child alone, which RUSAGE_CHILDREN does not give)."""

    rusage = None

    def _try_wait(self, wait_flags):
        try:
            pid, sts, ru = os.wait4(self.pid, wait_flags)
        except ChildProcessError:
            return self.pid, 0
        if pid == self.pid:
            self.rusage = ru
        return pid, sts


def _digest(path):
    import yaml
    try:
        with open(path) as f:
            return str(yaml.safe_load(f).get("plan_digest", ""))[:16]
    except (OSError, AttributeError):
        return "-"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recipes", nargs="*", default=None, help="default: config/recipes/*.yaml")
    ap.add_argument("--blas-threads", type=int, default=1, help="threads in the child (0: leave the environment)")
    ap.add_argument("--repeats", type=int, default=1, help="runs per recipe (the least CPU time is printed)")
    ap.add_argument("--profile", type=int, default=0, metavar="N", help="also print the N largest cumulative entries")
    ap.add_argument("--split", action="store_true", help="also time the phases in process, and a second "
                                                          "plan in the same process (module doc)")
    ap.add_argument("--cell", default=CELL, help="cell config (default config/cells/sim.yaml; "
                                                  "config/cells/sim_motion.yaml adds the arm's motion check)")
    args = ap.parse_args(argv)
    recipes = args.recipes or sorted(glob.glob(os.path.join(ROOT, "config", "recipes", "*.yaml")))
    env = _env(args.blas_threads)
    print(f"blas threads: {args.blas_threads or 'environment'}; cell: {os.path.relpath(args.cell, ROOT)}; "
          f"load: {os.getloadavg()[0]:.2f} (1 min); bytecode cache: on in the child"
          f"{' (PYTHONDONTWRITEBYTECODE was set here)' if os.environ.get('PYTHONDONTWRITEBYTECODE') else ''}")
    print(f"{'recipe':16s} {'wall s':>7s} {'CPU s':>7s} {'peak RSS MB':>11s} {'printed s':>9s}  plan digest")
    wall, cpu, rss, _, _, _ = run_child([VIPER, "plan", "--help"], env)
    print(f"{'(start-up)':16s} {wall:7.2f} {cpu:7.2f} {rss:11.0f} {'-':>9s}  -")
    with tempfile.TemporaryDirectory() as tmp:
        for recipe in recipes:
            name = os.path.splitext(os.path.basename(recipe))[0]
            out_path = os.path.join(tmp, name + ".plan.yaml")
            cmd = [VIPER, "plan", recipe, "--cell", args.cell, "-o", out_path]
            best = None
            for _ in range(max(1, args.repeats)):
                r = run_child(cmd, env)
                if r[5] not in (0, 3):
                    print(f"{name:16s} failed (exit {r[5]}): {r[4].strip().splitlines()[-1:]}")
                    break
                if best is None or r[1] < best[1]:
                    best = r
            if best is None:
                continue
            wall, cpu, rss, out, _, _ = best
            m = re.search(r"planning time ([0-9.]+) s", out)
            printed = f"{float(m.group(1)):9.1f}" if m else f"{'-':>9s}"
            print(f"{name:16s} {wall:7.2f} {cpu:7.2f} {rss:11.0f} {printed}  {_digest(out_path)}", flush=True)
            if args.profile:
                prof = [sys.executable, "-c", _PROFILE, os.path.join(tmp, name + ".prof"), str(args.profile),
                        "plan", recipe, "--cell", args.cell, "-o", out_path + ".prof.yaml"]
                _, _, _, _, err, _ = run_child(prof, env)
                print("\n".join(ln for ln in err.splitlines() if ln.strip() and "%|" not in ln))
    if args.split:
        _split(recipes, args.cell, env)
    print(f"load at the end: {os.getloadavg()[0]:.2f} (1 min)")


def _split(recipes, cell, env):
    """The in-process phases per recipe (CPU s; module doc)."""
    print(f"\nin process, CPU s: {'recipe':16s} {'imports':>7s} {'recipe':>6s} {'cell':>5s} {'plan':>5s} "
          f"{'file':>5s} {'total':>6s} | {'plan again':>10s}  plan digest")
    with tempfile.TemporaryDirectory() as tmp:
        for recipe in recipes:
            name = os.path.splitext(os.path.basename(recipe))[0]
            out = os.path.join(tmp, name + ".yaml")
            r = run_child([sys.executable, "-c", _SPLIT, recipe, cell, out], env)
            if r[5] != 0:
                print(f"{name:16s} failed (exit {r[5]}): {r[4].strip().splitlines()[-1:]}")
                continue
            imp, rec, cel, plan, dump, again, total = (float(v) for v in r[3].split())
            print(f"{'':18s}{name:16s} {imp:7.2f} {rec:6.2f} {cel:5.2f} {plan:5.2f} {dump:5.2f} {total:6.2f} | "
                  f"{again:10.2f}  {_digest(out)}", flush=True)


if __name__ == "__main__":
    main()
