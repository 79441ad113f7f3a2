"""Seed 001 Table III rerun: the GA's parameter grid (crossover Pc, mutation Pm, population N),
the paper's columns next to ours, for each reading of the paper's open choices.

Paper (seed 001 sec. 5, experiment 1): 5 runs on each of 10 entities per row (50
optimizations), rotation variance 0.003 rad^2, accuracy 98 %; columns: probability of 98 % or
above accuracy, number of generations, processing time (s). Its parts (Figs. 9-10) and the
decision variables' bounds are not given.

Here: ``--runs`` runs on each of ``--entities`` (seed 000's reconstructed H12 and W10, seen by
seed 000's camera), same variances and accuracy; the GA's fitness is the default error model
with the shipped optimizer's coarse search rule (planner/optimize/default.py
COARSE_QUADRATURE, P within ~1e-3 of the full rule; ``--fitness-model full`` for the full one);
constraints resolution + focus + sensor rectangle; the box of make_problem's default bounds.
"P" is the full default model's P at the run's reported pose, a run that reports no feasible
pose counting 0 (``inf`` counts them); "P/P*" divides by the entity's best known P (the shipped
optimizer's); "other" is P/P* of the same runs under the other ``result`` reading (the fittest of
the final population where the variant reports the best seen, and the reverse). Generations: until seed 001's convergence test (total fitness changes < delta for
``--patience`` generations) or the cap.

``--variant`` (repeatable) picks the GA's reading of each open choice
(planner/optimize/ga.py VARIANTS), e.g. ``--variant mutation=chromosome,infeasible=revert``;
the named presets are in PRESETS. ``--landscape`` prints P over random feasible poses with
the paper model and the default model (what any GA's answer is bounded by).

Usage: python benchmarks/ga_table3.py [--runs 2] [--max-generations 400] [--rows 2,6,...]
       [--variant NAME|key=value,...] [--entities H12,W10] [--landscape]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.camera import seed_camera  # noqa: E402
from planner.model import MeasurementNoise, PoseError  # noqa: E402
from planner.optimize.default import coarse_problem, optimize_default  # noqa: E402
from planner.optimize.ga import VARIANTS, optimize_ga  # noqa: E402
from planner.optimize.problem import make_problem  # noqa: E402

TABLE_III = [  # Pc, Pm, N, P(98 %), generations, seconds (seed 001 Table III)
    (0.9, 0.1, 110, 0.95, 104, 135), (0.9, 0.1, 100, 0.95, 105, 136), (0.9, 0.1, 90, 0.95, 109, 141),
    (0.9, 0.1, 70, 0.95, 114, 148), (0.9, 0.1, 50, 0.95, 132, 168), (0.9, 0.1, 20, 0.95, 189, 242),
    (0.7, 0.3, 100, 0.93, 252, 328), (0.7, 0.3, 50, 0.92, 288, 373), (0.7, 0.3, 20, 0.92, 579, 754),
    (0.5, 0.5, 100, 0.92, 507, 660), (0.5, 0.5, 50, 0.90, 522, 677), (0.5, 0.5, 20, 0.89, 927, 1208),
    (0.3, 0.7, 100, 0.80, 738, 958), (0.3, 0.7, 50, 0.78, 492, 642), (0.3, 0.7, 20, 0.70, 366, 473),
    (0.1, 0.9, 100, 0.50, 431, 561), (0.1, 0.9, 50, 0.45, 298, 389), (0.1, 0.9, 20, 0.30, 135, 173),
]
PRESETS = {
    "viper": {},                                              # the defaults: the readings in ga.py
    "final": {"result": "final"},
    "chromosome": {"mutation": "chromosome", "result": "final"},
    "chromosome-revert": {"mutation": "chromosome", "infeasible": "revert", "result": "final"},
    "bit-revert": {"infeasible": "revert", "result": "final"},
    "random-init": {"init": "random", "result": "final"},
    "decrease": {"stop": "decrease", "result": "final"},
}
ENTITIES = {"H12": (np.array([[0.0, 200.0, 400.0]]), np.array([[100.0, 200.0, 400.0]])),
            "W10": (np.array([[0.0, 200.0, 200.0]]), np.array([[0.0, 200.0, 400.0]]))}
PE = PoseError((0.03, 0.03, 0.03), (0.003, 0.003, 0.003))


def parse_variant(text: str) -> tuple[str, dict[str, str]]:
    """A preset name or ``key=value,...`` over ga.VARIANTS -> (label, keyword arguments)."""
    if text in PRESETS:
        return text, dict(PRESETS[text])
    kw = {}
    for item in text.split(","):
        key, _, value = item.partition("=")
        if key not in VARIANTS or value not in VARIANTS[key]:
            raise SystemExit(f"--variant {text!r}: {item!r} is not a preset ({', '.join(PRESETS)}) nor "
                             f"key=value over {VARIANTS}")
        kw[key] = value
    return text, kw


def landscape(n: int = 20000) -> None:
    """P at random feasible poses of the box, paper model and default model, per entity."""
    rng = np.random.default_rng(0)
    for name, (A, B) in ENTITIES.items():
        for model in ("paper", "default"):
            P = make_problem(A, B, seed_camera(), PE, MeasurementNoise(), 0.98, model=model)
            X = P.lower + rng.random((n, 6)) * (P.upper - P.lower)
            ok = np.all(P.info["margins"](X) <= 0, axis=1)
            p = -P.evaluate(X[ok])[0]
            q = np.quantile(p, [0.1, 0.5, 0.9]) if ok.any() else [np.nan] * 3
            print(f"{name} {model:8s}: {ok.sum()} of {n} random poses feasible ({ok.mean():.2e}); their P "
                  f"10/50/90 %: {q[0]:.3f} / {q[1]:.3f} / {q[2]:.3f}")


def boxed(P, x, r_mm: float, a_rad: float):
    """The same problem on the box x +- (r_mm, a_rad), inside P's own; prints the share of random
    settings in it that satisfy the constraints."""
    half = np.r_[np.full(3, r_mm), np.full(3, a_rad)]
    i = P.info
    Q = make_problem(i["A"], i["B"], i["camera"], i["pose_error"], i["noise"], i["accuracy"],
                     bounds=(np.maximum(x - half, P.lower), np.minimum(x + half, P.upper)))
    X = Q.lower + np.random.default_rng(0).random((20000, 6)) * (Q.upper - Q.lower)
    ok = np.all(Q.info["margins"](X) <= 0, axis=1)
    print(f"  box +- {r_mm} mm, +- {a_rad} rad around the best known pose: {ok.mean():.3f} of random settings feasible")
    return Q


def run_row(row: int, probs, args, kw) -> dict[str, list[float]]:
    pc, pm, n, *_ = TABLE_III[row - 1]
    out: dict[str, list[float]] = {"P": [], "rel": [], "gens": [], "s": [], "conv": [], "none": [], "alt": []}
    for e, (full, search, best) in enumerate(probs):
        for run in range(args.runs):
            t = time.process_time()
            r = optimize_ga(search, np.random.default_rng(1000 * row + 100 * e + run), pc=pc, pm=pm, population=n,
                            bits=args.bits, max_generations=args.max_generations, patience=args.patience,
                            delta=args.delta_per_chromosome * n, constraints_first=True, **kw)
            out["s"].append(time.process_time() - t)
            f, g = full.evaluate(r.x[None])
            ok = r.feasible and bool(np.all(g <= 0))
            p = -float(f[0]) if ok else 0.0
            out["P"].append(p)
            xo = r.extra.get("final_x", r.extra.get("best_seen_x"))
            fo, go = full.evaluate(xo[None]) if xo is not None else (np.zeros(1), np.ones((1, 1)))
            out["alt"].append(-float(fo[0]) / best if np.all(go <= 0) else 0.0)
            out["rel"].append(p / best)
            out["gens"].append(r.iterations)
            out["conv"].append(float("converged" in r.message))
            out["none"].append(float(not ok))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=2, help="runs per entity and row (default 2)")
    ap.add_argument("--max-generations", type=int, default=400)
    ap.add_argument("--patience", type=int, default=5)
    ap.add_argument("--delta-per-chromosome", type=float, default=0.005,
                    help="delta = this x N (the total fitness of N chromosomes; default 0.005)")
    ap.add_argument("--bits", type=int, default=12)
    ap.add_argument("--rows", default="", help="comma-separated row numbers (1-18), default all")
    ap.add_argument("--entities", default="H12,W10")
    ap.add_argument("--variant", action="append", default=[], help=f"preset ({', '.join(PRESETS)}) or key=value,...")
    ap.add_argument("--fitness-model", choices=("coarse", "full"), default="coarse")
    ap.add_argument("--landscape", action="store_true", help="only the P over random feasible poses")
    ap.add_argument("--box", default="", help="R,A: the genes' box the entity's best known pose +- R mm and +- A rad "
                    "(default: make_problem's box, where about 5e-4 of random settings are feasible)")
    args = ap.parse_args(argv)
    if args.landscape:
        landscape()
        return
    rows = [int(x) for x in args.rows.split(",") if x] or list(range(1, 19))
    probs = []
    for name in args.entities.split(","):
        A, B = ENTITIES[name]
        full = make_problem(A, B, seed_camera(), PE, MeasurementNoise(), 0.98)
        opt = optimize_default(full, 0)
        best = -opt.objective
        if args.box:
            full = boxed(full, opt.x, *(float(v) for v in args.box.split(",")))
        probs.append((full, coarse_problem(full) if args.fitness_model == "coarse" else full, best))
        print(f"{name}: best known P {best:.4f} (the shipped optimizer)")
    for text in args.variant or ["viper"]:
        label, kw = parse_variant(text)
        print(f"\n== variant {label}: {kw or 'the defaults'}; {args.runs} runs x {len(probs)} entities per row, "
              f"{args.bits} bits/gene, cap {args.max_generations}, delta {args.delta_per_chromosome} N, "
              f"patience {args.patience}; +- is the sd over the runs")
        print(f"{'row':>3} {'Pc':>4} {'Pm':>4} {'N':>4} | {'paper P':>7} {'gens':>5} {'s':>6} | "
              f"{'P':>13} {'P/P*':>5} {'other':>5} {'gens':>10} {'s CPU':>6} {'conv':>5} {'none':>5}")
        for row in rows:
            pc, pm, n, pp, pg, ps = TABLE_III[row - 1]
            o = run_row(row, probs, args, kw)
            k = len(o["P"])
            print(f"{row:>3} {pc:>4} {pm:>4} {n:>4} | {pp:>7.2f} {pg:>5} {ps:>6} | "
                  f"{np.mean(o['P']):.3f} +-{np.std(o['P']):.3f} {np.mean(o['rel']):>5.2f} {np.mean(o['alt']):>5.2f} "
                  f"{np.mean(o['gens']):>4.0f} +-{np.std(o['gens']):>3.0f} {np.mean(o['s']):>6.1f} "
                  f"{sum(o['conv']):>2.0f}/{k} {sum(o['none']):>2.0f}/{k}", flush=True)


if __name__ == "__main__":
    main()
