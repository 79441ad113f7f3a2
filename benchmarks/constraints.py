"""Constraint evaluations per second: 10,000 poses x 10 entities of the pocket block.

Prints pose-entity evaluations per second for each constraint and for all of them
except exact visibility (target >= 100,000/s on one core), for exact visibility
(ray casting, target >= 10,000/s) and for the smooth visibility margin.

    .venv/bin/python benchmarks/constraints.py [--poses 10000] [--samples 9] [--engine embree|rtree]
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from controller.recipe import load_recipe  # noqa: E402
from planner import constraints as C  # noqa: E402
from planner.geometry import cam_T_world_look_at  # noqa: E402
from planner.mesh import load_mesh  # noqa: E402
from planner.visibility import VisibilityModel  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def poses(n, centre, rng):
    d = rng.normal(size=(n, 3))
    d[:, 2] = np.abs(d[:, 2]) + 0.3
    eye = centre + rng.uniform(500, 900, (n, 1)) * d / np.linalg.norm(d, axis=1, keepdims=True)
    return cam_T_world_look_at(eye, centre + rng.normal(scale=20, size=(n, 3)))


def timed(fn, reps=3):
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=10_000)
    ap.add_argument("--samples", type=int, default=9, help="sample points per edge for visibility")
    ap.add_argument("--engine", default=None, help="ray engine: embree (default when installed) or rtree")
    ap.add_argument("--smooth-poses", type=int, default=500, help="poses for the smooth visibility margin")
    a = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    recipe = load_recipe(os.path.join(ROOT, "config", "recipes", "pocket_block.yaml"))
    A, B = recipe.endpoints
    k = len(A)
    assert k == 10, f"the benchmark recipe should have 10 entities, has {k}"
    cam = recipe.camera
    T = poses(a.poses, 0.5 * (A + B).mean(axis=0), rng)
    n = a.poses * k
    pm = load_mesh(recipe.mesh_path, engine=a.engine)
    vm = VisibilityModel(pm, A, B, [e.name for e in recipe.entities])
    rows = []
    d = C.image_distance_for(T, A, B, cam)
    for name, fn in [
        ("image distance (seed 002 eq. 11)", lambda: C.image_distance_for(T, A, B, cam)),
        ("resolution (seed 000 eq. 26)", lambda: C.resolution_margin(T, A, B, cam, 1.0, None, d)),
        ("focus (seed 000 eqs. 27-28)", lambda: C.focus_margins(T, A, B, cam)),
        ("fov cone (seed 000 eqs. 29-30)", lambda: C.fov_cone_margin(T, A, B, cam, d)),
        ("sensor rectangle", lambda: C.sensor_margin(T, A, B, cam, d)),
        ("all except exact visibility", lambda: C.all_margins(T, A, B, cam, 1.0)),
    ]:
        t, _ = timed(fn)
        rows.append((name, t, n / t))
    t, vis = timed(lambda: vm.visible(T, n_samples=a.samples), reps=1)
    rows.append((f"exact visibility ({pm.engine}, {a.samples} rays/edge)", t, n / t))
    m = min(a.smooth_poses, a.poses)
    t, _ = timed(lambda: vm.smooth_margin(T[:m], n_samples=a.samples), reps=1)
    rows.append((f"smooth visibility ({len(pm.triangles)} triangles)", t, m * k / t))
    print(f"{a.poses} poses x {k} entities of {recipe.name}; {pm.engine} ray engine; "
          f"{vis.mean():.1%} of entity views visible")
    print(f"{'constraint':48s} {'seconds':>9s} {'pose-entity evals/s':>20s}")
    for name, t, r in rows:
        print(f"{name:48s} {t:9.4f} {r:20,.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
