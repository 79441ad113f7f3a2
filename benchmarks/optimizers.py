"""Optimizer comparison, side by side in one process (docs/planning.md).

For each case (seed 000's reconstructed H12 and H12+W10 at seed 001's rotation variance
0.003 rad^2, accuracies 0.98 and 0.99; entities of our example parts at the same variance):

- default: the shipped optimizer (aimed starts + CMA-ES), objective min P (default model);
- nlp: SLSQP (seed 000 eq. 31 machinery) from the best aimed start, same objective;
- ga: seed 001's GA (Pc 0.9, Pm 0.1, N 100, fitness eq. 22), timed as the paper does,
  population set-up included, ``--ga-runs`` runs;
- de: scipy.optimize.differential_evolution on the same objective (constraints as penalties).

Times are CPU seconds (time.process_time; every method runs on one BLAS thread), so they
hold under a loaded machine. Yardsticks, the same for every method: the Monte Carlo P of the final pose (smallest over the
entities, lost endpoints counted as failures; 200 000 samples, its standard error printed)
and the paper's total MSE (seed 000 eqs. 17 + 22 + 23) at the final pose; plus, for the MSE
claim, default / nlp / de run again with the total-MSE objective (paper model).

Also (``--printed-starts``, alone): seed 000's NLP from its two printed starts (experiments
6.1 and 6.2, both infeasible), SLSQP's plain run (a figure: its path follows the machine's
numerics) and minimize_nlp as shipped (with its feasibility phase), against GRG2's printed optimum.

Usage: python benchmarks/optimizers.py [--ga-runs 20] [--ga-generations 105] [--quick] [--printed-starts]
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
from planner.optimize.de import optimize_de  # noqa: E402
from planner.optimize.run import best_aimed_start  # noqa: E402
from planner.model import MeasurementNoise, PoseError  # noqa: E402
from planner.optimize.default import optimize_default  # noqa: E402
from planner.optimize.ga import optimize_ga  # noqa: E402
from planner.optimize.mvp import optimize_mvp  # noqa: E402
from planner.optimize.nlp import minimize_nlp  # noqa: E402
from planner.optimize.problem import make_problem  # noqa: E402

H12 = (np.array([[0.0, 200.0, 400.0]]), np.array([[100.0, 200.0, 400.0]]))
HW = (np.array([[0.0, 200.0, 400.0], [0.0, 200.0, 200.0]]), np.array([[100.0, 200.0, 400.0], [0.0, 200.0, 400.0]]))


PRINTED_STARTS = {"6.1 H12": (H12, [-550, 375, -900, 0, 0, 0], 1.734526e-5),
                  "6.2 H12+W10": (HW, [-1500, 750, -1700, -1.5708, 0, -0.78540], 3.641912e-5)}


def printed_starts(out):
    """SLSQP from seed 000's printed starts: the plain run and the shipped one (CPU time)."""
    from planner.optimize.problem import CONSTRAINT_SETS
    print("seed 000 eq. (31), paper model, total MSE, from the printed starts (GRG2's optimum printed):", file=out)
    for label, ((A, B), start, printed) in PRINTED_STARTS.items():
        c = 0.5 * (A + B).mean(axis=0)
        bounds = (np.r_[c - 2500, -np.pi, -np.pi / 2, -np.pi], np.r_[c + 2500, np.pi, np.pi / 2, np.pi])
        P = make_problem(A, B, seed_camera(), PoseError(), MeasurementNoise(), 0.98, objective="total_mse",
                         model="paper", constraints=CONSTRAINT_SETS["seed000"], bounds=bounds,
                         resolution_placement="seed")
        for name, phase in (("SLSQP plain", False), ("minimize_nlp", True)):
            t0 = time.process_time()
            r = minimize_nlp(P, start, feasibility_phase=phase)
            dt = time.process_time() - t0
            print(f"  {label:12s} {name:13s} MSE {r.objective:.6e} (printed {printed:.6e}, ratio "
                  f"{r.objective / printed:.4f}), feasible {r.feasible}, {r.iterations} iterations, {dt:.2f} s CPU",
                  file=out)


def example_case(recipe_file, names):
    from controller.recipe import load_recipe
    r = load_recipe(recipe_file)
    idx = [i for i, e in enumerate(r.entities) if e.name in names]
    A, B = r.endpoints
    return A[idx], B[idx], r.camera


def yardsticks(T, A, B, cam, pe, nz, acc, seed):
    mc = error_models.evaluate(T[None], A, B, cam, pe, nz, acc, model="montecarlo", rng=seed, samples=200_000)
    j = int(np.argmin(mc.probability[0]))
    paper = error_models.evaluate(T[None], A, B, cam, pe, nz, acc, model="paper")
    return float(mc.probability[0, j]), float(mc.extra["probability_se"][0, j]), float(paper.total_mse_mm2[0])


def run_case(label, A, B, cam, acc, args, out):
    pe = PoseError((0.03, 0.03, 0.03), (0.003, 0.003, 0.003))
    nz = MeasurementNoise()
    P = make_problem(A, B, cam, pe, nz, acc, objective="min_probability", model="default")
    rows = []

    def record(name, fn, seed=0):
        t0 = time.process_time()              # CPU time: every method runs on one thread
        res = fn()
        cpu = time.process_time() - t0
        T = P.cam_T_world_fn(res.x[None])[0]
        p, se, mse = yardsticks(T, A, B, cam, pe, nz, acc, 1000 + seed)
        rows.append((name, cpu, p, se, mse, res.feasible, -res.objective))
        return rows[-1]

    record("default", lambda: optimize_default(P, 0))
    record("nlp", lambda: minimize_nlp(P, best_aimed_start(P)))
    record("de", lambda: optimize_de(P, np.random.default_rng(0), maxiter=args.de_iter))
    record("mvp", lambda: optimize_mvp(P, np.random.default_rng(0)))
    ga_rows = []
    for s in range(args.ga_runs):
        ga_rows.append(record(f"ga[{s}]", lambda s=s: optimize_ga(P, np.random.default_rng(s), pc=0.9, pm=0.1,
                                                                   population=100, bits=12,
                                                                   max_generations=args.ga_generations), s))
    # the MSE yardstick: minimise the paper's total MSE with each method
    Pm = make_problem(A, B, cam, pe, nz, acc, objective="total_mse", model="paper")
    mse_rows = []
    for name, fn in (("default", lambda: optimize_default(Pm, 0)),
                     ("nlp", lambda: minimize_nlp(Pm, best_aimed_start(Pm))),
                     ("de", lambda: optimize_de(Pm, np.random.default_rng(0), maxiter=args.de_iter))):
        t0 = time.process_time()
        r = fn()
        mse_rows.append((name, time.process_time() - t0, r.objective if r.feasible else np.inf))
    # ---- print
    print(f"\n== {label}, accuracy {acc}, rotation variance 0.003 rad^2, {len(A)} entit{'y' if len(A) == 1 else 'ies'}",
          file=out)
    print(f"{'method':<10} {'CPU s':>9} {'MC P (min)':>11} {'+-SE':>8} {'paper MSE mm2':>14} {'claimed P':>10} feasible",
          file=out)
    for name, ts, p, se, mse, feas, claim in rows:
        print(f"{name:<10} {ts:>9.3f} {p:>11.5f} {se:>8.5f} {mse:>14.6e} {claim:>10.5f} {feas}", file=out)
    d = rows[0]
    ga_t = np.array([r[1] for r in ga_rows])
    ga_p = np.array([r[2] for r in ga_rows])
    de = rows[2]            # rows: default, nlp, de, mvp, ga[...]
    if ga_rows:
        best = int(np.argmax(ga_p))
        print(f"GA: {len(ga_rows)} runs, mean CPU {ga_t.mean():.2f} s, best MC P {ga_p[best]:.5f} "
              f"(+-{ga_rows[best][3]:.5f}), mean MC P {ga_p.mean():.5f}", file=out)
        print(f"default vs best GA: dP = {d[2] - ga_p[best]:+.5f} (combined SE {np.hypot(d[3], ga_rows[best][3]):.5f}); "
              f"speed-up vs one GA run {ga_t.mean() / d[1]:.0f}x", file=out)
    print(f"default vs DE: dP = {d[2] - de[2]:+.5f}; speed-up {de[1] / d[1]:.1f}x", file=out)
    best_mse = min(r[2] for r in mse_rows)
    all_mse = min(best_mse, min(r[4] for r in rows))
    print("total-MSE objective (paper model): " + ", ".join(
        f"{n} {m:.6e} ({t:.2f} s)" for n, t, m in mse_rows)
        + f"; default / best any method = {mse_rows[0][2] / all_mse:.5f}", file=out)
    out.flush()
    return rows, mse_rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ga-runs", type=int, default=20, help="GA runs for the first case (default 20)")
    ap.add_argument("--ga-runs-other", type=int, default=5, help="GA runs for the other cases (default 5)")
    ap.add_argument("--ga-generations", type=int, default=105,
                    help="GA generation cap (default 105, seed 001 Table III row 2)")
    ap.add_argument("--de-iter", type=int, default=300)
    ap.add_argument("--quick", action="store_true", help="1 GA run of 20 generations per case (smoke test)")
    ap.add_argument("--cases", default="", help="comma-separated case numbers 1-5 (default all)")
    ap.add_argument("--printed-starts", action="store_true", help="only the NLP from seed 000's printed starts")
    args = ap.parse_args(argv)
    if args.printed_starts:
        printed_starts(sys.stdout)
        return
    if args.quick:
        args.ga_runs = args.ga_runs_other = 1
        args.ga_generations = 20
        args.de_iter = 30
    root = Path(__file__).resolve().parents[1]
    cam = seed_camera()
    cases = [("seed 000 H12", *H12, cam, 0.98), ("seed 000 H12", *H12, cam, 0.99),
             ("seed 000 H12+W10", *HW, cam, 0.98), ("seed 000 H12+W10", *HW, cam, 0.99)]
    A, B, c = example_case(root / "config/recipes/stepped_block.yaml", ["e1", "e2"])
    cases.append(("stepped_block e1+e2", A, B, c, 0.98))
    # warm-up outside the timings: loading (or compiling) the error-model kernels costs about
    # a second in a fresh process, and would otherwise be charged to the first method timed
    warm = make_problem(*H12, cam, PoseError((0.03,) * 3, (0.003,) * 3), MeasurementNoise(), 0.98,
                        objective="min_probability", model="default")
    optimize_default(warm, 0)
    minimize_nlp(warm, best_aimed_start(warm), maxiter=3)
    first = True
    sel = [int(x) for x in args.cases.split(",") if x]
    if sel:
        cases = [cases[i - 1] for i in sel]
    for label, A, B, c, acc in cases:
        runs = args.ga_runs if first else args.ga_runs_other
        first = False
        a2 = argparse.Namespace(**vars(args))
        a2.ga_runs = runs
        run_case(label, A, B, c, acc, a2, sys.stdout)


if __name__ == "__main__":
    main()
