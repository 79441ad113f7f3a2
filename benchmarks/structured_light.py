"""Benchmark: running time of the seed 003 algorithms against the number of
hull points n (all points on the hull: n points on a 40 deg circle).

Prints, per n: the rotating-cutting-plane hull (Algorithms 1-2, O(n F) = O(n^2)
here), the independent LP + gnomonic hull, the minimal enclosing circle
(Welzl), and the min-max twist (Algorithms 3-4, 2 cameras, O(n^2 m)), then the
log-log slope of each between the first and last n (2 = quadratic).

    .venv/bin/python benchmarks/structured_light.py [--max-n 3200]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from planner.structured_light.enclosing_circle import minimal_enclosing_cap
from planner.structured_light.gaussian_map import tangent_frame
from planner.structured_light.spherical_hull import spherical_convex_hull, spherical_convex_hull_gnomonic
from planner.structured_light.twist import min_max_twist


def ring(n: int, rng: np.random.Generator) -> np.ndarray:
    c = np.array([0.3, -0.2, 0.93])
    c /= np.linalg.norm(c)
    e1, e2 = tangent_frame(c)
    a = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = np.radians(40.0)
    return np.cos(r) * c + np.sin(r) * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2)


def best_of(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--max-n", type=int, default=3200)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    ns = [n for n in (100, 200, 400, 800, 1600, 3200, 6400) if n <= args.max_n]
    rows = []
    print(f"{'n':>6} {'F':>6} {'hull Alg.2 s':>13} {'gnomonic s':>11} {'circle s':>9} {'twist Alg.4 s':>14} {'pieces':>7}")
    for n in ns:
        P = ring(n, rng)
        rep = 3 if n <= 800 else 1
        h = spherical_convex_hull(P)
        t_h = best_of(lambda: spherical_convex_hull(P), rep)
        t_g = best_of(lambda: spherical_convex_hull_gnomonic(P), rep)
        t_c = best_of(lambda: minimal_enclosing_cap(P, 0), rep)
        cap = minimal_enclosing_cap(P, 0)
        tw = min_max_twist(P, cap.center, np.radians([20.0, 20.0]), np.radians([0.0, 180.0]))
        t_t = best_of(lambda: min_max_twist(P, cap.center, np.radians([20.0, 20.0]), np.radians([0.0, 180.0])), rep)
        rows.append((n, t_h, t_g, t_c, t_t))
        print(f"{n:>6} {h.n_vertices:>6} {t_h:>13.4f} {t_g:>11.4f} {t_c:>9.4f} {t_t:>14.4f} {tw.envelope.curve.size:>7}")
    r = np.array(rows)
    span = np.log(r[-1, 0] / r[0, 0])
    # slope over the upper half of the range (small n are dominated by per-call overhead)
    k = len(r) // 2
    span2 = np.log(r[-1, 0] / r[k, 0])
    for j, name in enumerate(("hull Alg.2", "gnomonic", "circle", "twist Alg.4"), start=1):
        s_all = np.log(r[-1, j] / r[0, j]) / span
        s_hi = np.log(r[-1, j] / r[k, j]) / span2
        print(f"log-log slope {name:<12}: {s_all:5.2f} over n = {int(r[0, 0])}..{int(r[-1, 0])}, "
              f"{s_hi:5.2f} over n = {int(r[k, 0])}..{int(r[-1, 0])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
