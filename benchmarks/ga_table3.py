"""Seed 001 Table III rerun: the GA's parameter grid (crossover Pc, mutation Pm, population N)
on our example entities, printing the paper's columns next to ours.

Paper: 5 runs on each of 10 entities per row (50 optimizations), rotation variance 0.003 rad^2;
columns: probability of 98 % or above accuracy, number of generations, processing time (s).
Here: ``--runs`` runs on each of ``--entities`` (default: seed 000's reconstructed H12 and the
stepped block's e1 and e6), same rotation variance, default error model for the fitness;
"P" is the Monte Carlo probability (50 000 samples, lost endpoints count as failures) of the
final pose, "P model" what the GA's own fitness model claims. Generations: until seed 001's
convergence test (total fitness changes < delta for ``--patience`` generations) or the cap.

Usage: python benchmarks/ga_table3.py [--runs 2] [--max-generations 200] [--rows 1,2,...]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.error_model import models as error_models  # noqa: E402
from planner.camera import seed_camera  # noqa: E402
from planner.model import MeasurementNoise, PoseError  # noqa: E402
from planner.optimize.ga import optimize_ga  # noqa: E402
from planner.optimize.problem import make_problem  # noqa: E402

TABLE_III = [  # Pc, Pm, N, P(98 %), generations, seconds (seed 001 Table III)
    (0.9, 0.1, 110, 0.95, 104, 135), (0.9, 0.1, 100, 0.95, 105, 136), (0.9, 0.1, 90, 0.95, 109, 141),
    (0.9, 0.1, 70, 0.95, 114, 148), (0.9, 0.1, 50, 0.95, 132, 168), (0.9, 0.1, 20, 0.95, 189, 242),
    (0.7, 0.3, 100, 0.93, 252, 328), (0.7, 0.3, 50, 0.92, 288, 373), (0.7, 0.3, 20, 0.92, 579, 754),
    (0.5, 0.5, 100, 0.92, 507, 660), (0.5, 0.5, 50, 0.90, 522, 677), (0.5, 0.5, 20, 0.89, 927, 1208),
    (0.3, 0.7, 100, 0.80, 738, 958), (0.3, 0.7, 50, 0.78, 492, 642), (0.3, 0.7, 20, 0.70, 366, 473),
    (0.1, 0.9, 100, 0.50, 431, 561), (0.1, 0.9, 50, 0.45, 298, 389), (0.1, 0.9, 20, 0.30, 135, 173),
]


def entities():
    from controller.recipe import load_recipe
    root = Path(__file__).resolve().parents[1]
    out = [("seed000 H12", np.array([[0.0, 200.0, 400.0]]), np.array([[100.0, 200.0, 400.0]]), seed_camera())]
    r = load_recipe(root / "config/recipes/stepped_block.yaml")
    A, B = r.endpoints
    for name in ("e1", "e6"):
        j = [e.name for e in r.entities].index(name)
        out.append((f"stepped {name}", A[j:j + 1], B[j:j + 1], r.camera))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--max-generations", type=int, default=200)
    ap.add_argument("--patience", type=int, default=5)
    ap.add_argument("--delta-per-chromosome", type=float, default=0.005,
                    help="delta = this x N (the total fitness of N chromosomes; default 0.005)")
    ap.add_argument("--bits", type=int, default=12)
    ap.add_argument("--rows", default="", help="comma-separated row numbers (1-18), default all")
    ap.add_argument("--entities", type=int, default=3, help="how many of the entities to use (1-3)")
    args = ap.parse_args(argv)
    rows = [int(x) for x in args.rows.split(",") if x] or list(range(1, 19))
    pe = PoseError((0.03, 0.03, 0.03), (0.003, 0.003, 0.003))
    nz = MeasurementNoise()
    ents = entities()[: args.entities]
    probs = [make_problem(A, B, cam, pe, nz, 0.98) for _, A, B, cam in ents]
    print(f"seed 001 Table III rerun: {args.runs} runs x {len(ents)} entities ({', '.join(e[0] for e in ents)}), "
          f"{args.bits} bits/gene, cap {args.max_generations} generations, delta {args.delta_per_chromosome} N")
    print(f"{'row':>3} {'Pc':>4} {'Pm':>4} {'N':>4} | {'paper P':>7} {'gens':>5} {'s':>6} | "
          f"{'P (MC)':>7} {'P model':>7} {'gens':>6} {'s':>7} {'converged':>9}")
    for row in rows:
        pc, pm, n, pp, pg, ps = TABLE_III[row - 1]
        P_mc, P_md, G, S, conv = [], [], [], [], 0
        for (_, A, B, cam), prob in zip(ents, probs):
            for run in range(args.runs):
                t = time.perf_counter()
                r = optimize_ga(prob, np.random.default_rng(1000 * row + run), pc=pc, pm=pm, population=n,
                                bits=args.bits, max_generations=args.max_generations, patience=args.patience,
                                delta=args.delta_per_chromosome * n)
                S.append(time.perf_counter() - t)
                G.append(r.iterations)
                conv += int("converged" in r.message)
                T = prob.cam_T_world_fn(r.x[None])
                mc = error_models.evaluate(T, A, B, cam, pe, nz, 0.98, model="montecarlo", rng=run, samples=50_000)
                P_mc.append(float(mc.probability.min()) if r.feasible else 0.0)
                P_md.append(-r.objective if r.feasible else 0.0)
        print(f"{row:>3} {pc:>4} {pm:>4} {n:>4} | {pp:>7.2f} {pg:>5} {ps:>6} | {np.mean(P_mc):>7.3f} "
              f"{np.mean(P_md):>7.3f} {np.mean(G):>6.0f} {np.mean(S):>7.2f} {conv:>4}/{len(S)}", flush=True)


if __name__ == "__main__":
    main()
