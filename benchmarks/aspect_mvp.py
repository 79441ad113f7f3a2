"""Aspect graph, MVP optimizer and swept volumes: the figures of docs/aspect_and_mvp.md.

- aspect graph build time and size for the example parts;
- MVP (planner.optimize.mvp) against the shipped optimizer (planner.optimize.default) on the
  candidate groups of the pocket block's aspect graph: objective (-min P, default model)
  reached, feasibility, wall time;
- how conservative the swept volume is: its volume (Monte Carlo) against the volume the
  obstacle really sweeps (union of the obstacle at 1001 times), for a translating bar and a
  rotating arm;
- the moving-bar schedule (temporal interval search with MVP viewpoints).

Usage: python benchmarks/aspect_mvp.py [--quick]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.recipe import load_recipe  # noqa: E402
from planner.aspect_graph import aspect_graph_from_recipe, candidate_groups  # noqa: E402
from planner.mesh import mesh_from_recipe  # noqa: E402
from planner.obstacles import parse_obstacles, swept_volume  # noqa: E402
from planner.optimize.default import optimize_default  # noqa: E402
from planner.optimize.mvp import optimize_mvp  # noqa: E402
from planner.schedule import plan_schedule  # noqa: E402
from planner.optimize.problem import problem_from_recipe  # noqa: E402
from planner.visibility import VisibilityModel  # noqa: E402


def bench_aspect():
    print("== aspect graph")
    for name in ("stepped_block", "pocket_block"):
        r = load_recipe(ROOT / "config" / "recipes" / f"{name}.yaml")
        t = time.perf_counter()
        g = aspect_graph_from_recipe(r)
        dt = time.perf_counter() - t
        print(f"{name}: {len(r.entities)} entities, {len(g.planes)} planes, {g.n_cells} cells, "
              f"{len(g.domains)} nodes, {len(g.adjacency)} adjacent pairs, {dt:.2f} s")


def bench_optimizers(quick: bool, stress: bool = False):
    from dataclasses import replace

    from planner.model import PoseError
    r = load_recipe(ROOT / "config" / "recipes" / "pocket_block.yaml")
    if stress:        # seed 001's robot error: 0.03 mm^2, 0.003 rad^2 (P is no longer 1 everywhere)
        r = replace(r, pose_error=PoseError((0.03, 0.03, 0.03), (0.003, 0.003, 0.003)))
    print(f"== MVP vs default optimizer (objective = -min P, default model; lower is better; robot error "
          f"{'seed 001 (0.003 rad^2)' if stress else 'the recipe (UR5e class)'})")
    mesh = mesh_from_recipe(r)
    g = aspect_graph_from_recipe(r, part=mesh)
    names = [e.name for e in r.entities]
    A, B = r.endpoints
    groups = candidate_groups(g)
    groups += [["floor_front", "floor_left", "floor_back", "floor_right"], ["top_front", "top_left", "height"]]
    if quick:
        groups = groups[-2:]
    print(f"{'group':<60} {'method':<8} {'objective':>10} {'feasible':>8} {'time s':>7}")
    for grp in groups:
        idx = [names.index(n) for n in grp]
        vm = VisibilityModel(mesh, A[idx], B[idx], grp)
        for label, fn in (("default", lambda p: optimize_default(p, 0)), ("mvp", lambda p: optimize_mvp(p, 0))):
            p = problem_from_recipe(r, entities=idx, visibility_model=vm)
            res = fn(p)
            print(f"{', '.join(grp)[:60]:<60} {label:<8} {res.objective:>10.6f} {str(res.feasible):>8} "
                  f"{res.time_s:>7.2f}")


def bench_swept(rng):
    print("== swept volume: represented / true swept volume (Monte Carlo, 100k points; true = union of the obstacle at 1001 times)")
    specs = [
        {"name": "bar (translation)", "box": [80, 1400, 60],
         "trajectory": [{"t": 0.0, "pose": [-160, 150, 290, 0, 0, 0]}, {"t": 10.0, "pose": [560, 150, 290, 0, 0, 0]}]},
        {"name": "arm (rotation 2.5 rad + translation)", "box": [400, 60, 40],
         "trajectory": [{"t": 0, "pose": [200, 0, 400, 0, 0, 0]}, {"t": 2, "pose": [250, 50, 450, 0, 0, 1.2]},
                        {"t": 3, "pose": [300, 0, 420, 0.4, 0, 2.5]}]},
    ]
    for spec in specs:
        ob = parse_obstacles([spec])[0]
        t0, t1 = ob.times[0], ob.times[-1]
        sv = swept_volume(ob, t0, t1)
        pts = np.concatenate([p.points for p in sv.pieces])
        lo, hi = pts.min(axis=0) - 5, pts.max(axis=0) + 5
        X = rng.uniform(lo, hi, size=(100_000, 3))
        rep = sv.contains(X)
        true = np.zeros(len(X), bool)
        for t in np.linspace(t0, t1, 1001):
            R, p = ob.pose_at([t])
            local = (X - p[0]) @ R[0]                 # obstacle frame
            half = np.abs(ob.vertices).max(axis=0)
            true |= np.all(np.abs(local) <= half, axis=1)
        box = np.prod(hi - lo)
        print(f"{spec['name']}: {len(sv.pieces)} pieces, growth {sv.growth_mm:.2f} mm; represented "
              f"{rep.mean() * box / 1e6:.1f} L, true {true.mean() * box / 1e6:.1f} L, ratio "
              f"{rep.sum() / max(true.sum(), 1):.3f}; true points outside the representation: {int((true & ~rep).sum())}")


def bench_schedule():
    print("== moving bar: temporal interval search, MVP viewpoints (floor_right of the pocket block)")
    r = load_recipe(ROOT / "config" / "recipes" / "pocket_block.yaml")
    mesh = mesh_from_recipe(r)
    A, B = r.endpoints
    i = [e.name for e in r.entities].index("floor_right")
    vm = VisibilityModel(mesh, A[[i]], B[[i]], ["floor_right"])
    obs = parse_obstacles([{"name": "bar", "box": [80, 1400, 60],
                            "trajectory": [{"t": 0.0, "pose": [-160, 150, 290, 0, 0, 0]},
                                           {"t": 10.0, "pose": [560, 150, 290, 0, 0, 0]}]}])
    t = time.perf_counter()
    s = plan_schedule(A[[i]], B[[i]], r.camera, obs, 0.0, 10.0, 1.0, visibility_model=vm)
    print(f"{s.message}; attempts {[(a, b, ok) for a, b, ok in s.attempts]}; {time.perf_counter() - t:.2f} s")
    for e in s.entries:
        print(f"  [{e.t0:g}, {e.t1:g}] s: camera at {np.round(e.setting.position).tolist()} mm, "
              f"{e.setting.distance:.1f} mm from the boundary, d = {e.setting.optics['d_optimal_mm']:.3f} mm")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    bench_aspect()
    bench_optimizers(args.quick)
    bench_optimizers(args.quick, stress=True)
    bench_swept(np.random.default_rng(0))
    bench_schedule()


if __name__ == "__main__":
    main()
