"""Error-model benchmark: speed of the default and paper models, Monte Carlo throughput,
and the largest |P_model - P_montecarlo| over a spread of cases.

    .venv/bin/python benchmarks/error_model.py [--quick] [--speed-only | --accuracy-only | --grid-limit]

Speeds are CPU time of this process (time.process_time; the machine is shared, wall time
is not the model's): run it with one BLAS thread (OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1)
for the one-core figure.

Cases: the seed 000 camera (512 x 480, 0.01 x 0.013 mm pixels, f = 25 mm) and a 5 MP
camera (2448 x 2048, 3.45 um, f = 25 mm); camera 300-2000 mm from a segment that
fills 20-80 % of the sensor, seen at obliquities 0-65 deg, offset from the image centre;
rotation variances 1e-8 rad^2 (a UR5e-class arm: accuracies 0.998, 0.999, where P does not
saturate) and the seeds' 0.0003 and 0.003 rad^2 (accuracies 0.98, 0.99); translations
0.03 mm^2; the pixel measurement-noise model.

--grid-limit: whether the one pixel grid can be replaced by its continuous limit (independent
phases) once the image motion is wide (:func:`_grid_limit`): it prints, for one axis, P within a
tolerance and the second moment on the lattice against the continuous law.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from planner.camera import CameraModel, seed_camera  # noqa: E402
from planner.error_model.models import evaluate  # noqa: E402
from planner.geometry import cam_T_world_look_at  # noqa: E402
from planner.model import MeasurementNoise, PoseError  # noqa: E402


def cameras():
    return {"seed000": seed_camera(),
            "5MP": CameraModel((0.00345, 0.00345), 2448, 2048, 25.0, f_number=8.0)}


FAMILIES = {"spread": "fill 20-80 %, any direction", "short": "fill 1-6 % (about 5-150 px)",
            "aligned": "fill 20-80 %, along a sensor axis (az a multiple of 90 deg), obliquity <= 20 deg"}


def make_cases(rng, n, camera, family="spread"):
    """n aimed pose-entity pairs of a family (FAMILIES): returns cam_T_world (n,4,4), A (n,3), B (n,3)."""
    w, h = camera.sensor_mm
    Z = rng.uniform(300, 2000, n)
    fill = rng.uniform(0.01, 0.06, n) if family == "short" else rng.uniform(0.2, 0.8, n)
    obl = rng.uniform(0, np.radians(20 if family == "aligned" else 65), n)
    az = rng.integers(0, 4, n) * (np.pi / 2) if family == "aligned" else rng.uniform(0, 2 * np.pi, n)
    half = 0.5 * fill * min(w, h) * (Z - camera.d) / camera.d
    seg = np.stack([np.cos(az) * np.cos(obl), np.sin(az) * np.cos(obl), np.sin(obl)], -1)
    off = rng.uniform(-0.15, 0.15, (n, 2)) * np.array([w, h]) * ((Z - camera.d) / camera.d)[:, None]
    centre = np.concatenate([off, np.zeros((n, 1))], -1)
    A = centre - seg * half[:, None]
    B = centre + seg * half[:, None]
    eye = np.stack([np.zeros(n), np.zeros(n), -Z], -1)
    T = cam_T_world_look_at(eye, np.zeros((n, 3)), up=(0.0, -1.0, 0.0))
    return T, A, B


def time_model(model, T, A, B, camera, pe, noise, acc, reps=1):
    best = np.inf
    for _ in range(reps):
        t0 = time.process_time()
        # one entity per pose: N pairs
        for i0 in range(0, len(T), 2000):
            sl = slice(i0, i0 + 2000)
            _pairs(model, T[sl], A[sl], B[sl], camera, pe, noise, acc)
        best = min(best, time.process_time() - t0)
    return len(T) / best


def _pairs(model, T, A, B, camera, pe, noise, acc):
    """Evaluate n (pose, entity) pairs: the models take N poses x k entities, so evaluate
    N x 1 by translating each entity to the common frame of its pose."""
    # express every entity in its own camera frame and use an identity pose batch
    from planner.geometry import apply
    Ac = apply(T, A)
    Bc = apply(T, B)
    I = np.broadcast_to(np.eye(4), (1, 4, 4))
    return evaluate(I, Ac, Bc, camera, pe, noise, acc, model)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer accuracy cases and samples")
    ap.add_argument("--cases", type=int, default=None)
    ap.add_argument("--samples", type=int, default=None)
    only = ap.add_mutually_exclusive_group()
    only.add_argument("--speed-only", action="store_true")
    only.add_argument("--accuracy-only", action="store_true")
    only.add_argument("--grid-limit", action="store_true", help="the lattice against its continuous limit")
    args = ap.parse_args(argv)
    if args.grid_limit:
        _grid_limit()
        return
    n_cases = args.cases or (12 if args.quick else 48)
    samples = args.samples or (100_000 if args.quick else 400_000)
    noise = MeasurementNoise()
    rng = np.random.default_rng(2026)

    # warm up the compiled kernel
    cam = seed_camera()
    T, A, B = make_cases(rng, 50, cam)
    _pairs("default", T, A, B, cam, PoseError(), noise, 0.98)

    if not args.accuracy_only:
        _speed(noise)
    if not args.speed_only:
        _accuracy(noise, n_cases, samples, rng)


def _speed(noise):
    print("== speed (CPU time, batch of 10,000 pose-entity pairs)")
    for cname, camera in cameras().items():
        T, A, B = make_cases(np.random.default_rng(1), 10_000, camera)
        for rv in (1e-8, 0.0003, 0.003):
            pe = PoseError((0.03,) * 3, (rv,) * 3)
            for model in ("default", "paper"):
                rate = time_model(model, T, A, B, camera, pe, noise, 0.98, reps=2)
                print(f"  {cname:8s} rot var {rv:<7} {model:8s} {rate:10.0f} pairs/s")
    camera = seed_camera()
    T, A, B = make_cases(np.random.default_rng(3), 1, camera)
    t0 = time.process_time()
    evaluate(T, A, B, camera, PoseError((0.03,) * 3, (0.003,) * 3), noise, 0.98, "montecarlo",
             rng=np.random.default_rng(0), samples=1_000_000)
    dt = time.process_time() - t0
    print(f"  montecarlo: 10^6 samples in {dt:.2f} s CPU ({1e6 / dt:,.0f} samples/s)")


def _accuracy(noise, n_cases, samples, rng):
    """Largest |dP| against the shared-grid Monte Carlo per camera, rotation variance, accuracy
    and case family; the default model both on the batch of cases (the benchmark's pairs) and
    on each case alone (as a planner evaluates one pose). Cases over RECHECK_ABOVE get a Monte
    Carlo with 4x the samples (:func:`_recheck`), which the row then reports against."""
    print(f"== accuracy against Monte Carlo ({n_cases} cases per setting and family, {samples} samples each)")
    worst = {"default": 0.0, "default alone": 0.0, "paper": 0.0}
    worst_rel = 0.0
    for family in FAMILIES:
        for cname, camera in cameras().items():
            for rv in (1e-8, 0.0003, 0.003):
                for acc in ((0.998, 0.999) if rv < 1e-6 else (0.98, 0.99)):
                    pe = PoseError((0.03,) * 3, (rv,) * 3)
                    seed = int(rv * 1e4) + int(acc * 100) + 1000 * list(FAMILIES).index(family)
                    T, A, B = make_cases(np.random.default_rng(seed), n_cases, camera, family)
                    mc = np.array([_mc(T[i], A[i], B[i], camera, pe, noise, acc, samples, rng) for i in range(n_cases)])
                    ps = {m: _pairs(m, T, A, B, camera, pe, noise, acc).probability[0] for m in ("default", "paper")}
                    ps["default alone"] = np.array([_pairs("default", T[i:i + 1], A[i:i + 1], B[i:i + 1], camera, pe,
                                                           noise, acc).probability[0, 0] for i in range(n_cases)])
                    mc = _recheck(mc, ps, T, A, B, camera, pe, noise, acc, samples, rng)
                    row = []
                    for model, p in ps.items():
                        err = np.abs(p - mc[:, 0])
                        worst[model] = max(worst[model], err.max())
                        if model != "paper":
                            # in standard errors; where P_mc is 0 or 1 its se is 0: use 1/samples
                            worst_rel = max(worst_rel, np.max(err / np.maximum(mc[:, 1], 1.0 / samples)))
                        row.append(f"{model} {err.max():.4f}")
                    print(f"  {family:7s} {cname:7s} rot var {rv:<7} acc {acc}: P_mc in [{mc[:, 0].min():.3f}, "
                          f"{mc[:, 0].max():.3f}], se <= {mc[:, 1].max():.4f}; max|dP| " + ", ".join(row), flush=True)
    print(f"  largest |P_default - P_mc| = {max(worst['default'], worst['default alone']):.4f} (batch "
          f"{worst['default']:.4f}, each case alone {worst['default alone']:.4f}; largest in MC standard errors: "
          f"{worst_rel:.1f})")
    print(f"  largest |P_paper   - P_mc| = {worst['paper']:.4f}")


def _grid_limit():
    """One axis of the one-grid law (shared_grid_lattice's): the measured length is a whole pixel n
    with P(n) = (tent * N(0, s^2))(n - mu), s the image motion's sd (px), against its continuous
    limit, the density (tent * N)(x - mu) (independent phases). By Poisson summation the two laws'
    characteristic functions differ by aliases of size exp(-2 pi^2 s^2), and so do their moments;
    P(|n - mu| <= dL) is a sum over a window with sharp edges, which takes every alias: it keeps
    a difference of the order of the law's density at the window's edges."""
    from scipy.stats import norm

    def law(x, s):
        ramp = lambda y: y * norm.cdf(y / s) + s * norm.pdf(y / s)       # noqa: E731
        return ramp(x + 1) - 2 * ramp(x) + ramp(x - 1)

    print("== one pixel grid against its continuous limit (one axis; mu over a pixel in 21 steps, "
          "dL in {1.3, 2 s, 3 s} px)")
    x = np.linspace(-60, 60, 240_001)
    n = np.arange(-80, 81)
    for s in (0.5, 1.0, 2.0, 4.0):
        dp, dm = 0.0, 0.0
        for dL in (1.3, 2.0 * s, 3.0 * s):
            for mu in np.linspace(0.0, 1.0, 21):
                pn, dens = law(n - mu, s), law(x - mu, s) * (x[1] - x[0])
                dp = max(dp, abs(pn[np.abs(n - mu) <= dL].sum() - dens[np.abs(x - mu) <= dL].sum()))
                m_c = np.sum(dens * (x - mu) ** 2)
                dm = max(dm, abs(np.sum(pn * (n - mu) ** 2) - m_c) / m_c)
        print(f"  s {s} px: max |P_grid - P_continuous| {dp:.3f}; second moment, relative {dm:.1e}; "
              f"exp(-2 pi^2 s^2) {np.exp(-2 * np.pi ** 2 * s * s):.1e}")


RECHECK_ABOVE = 0.004   # |P_default - P_mc| above which a case's Monte Carlo is rerun with 4x the samples


def _recheck(mc, ps, T, A, B, camera, pe, noise, acc, samples, rng):
    """The cases where a default-model |dP| exceeds RECHECK_ABOVE get their Monte Carlo again with
    4x the samples (its se halved): at 100,000 samples the se is up to 0.0016, so 0.005 is 3 se,
    and over ~430 cases one of 3.5-4 se is expected from the sampling alone. Says which it rechecked."""
    bad = np.flatnonzero(np.maximum(np.abs(ps["default"] - mc[:, 0]), np.abs(ps["default alone"] - mc[:, 0]))
                         > RECHECK_ABOVE)
    if bad.size == 0:
        return mc
    mc = mc.copy()
    for i in bad:
        mc[i] = _mc(T[i], A[i], B[i], camera, pe, noise, acc, 4 * samples, rng)
    print(f"    (rechecked cases {bad.tolist()} with {4 * samples} samples)")
    return mc


def _mc(T, A, B, camera, pe, noise, acc, samples, rng):
    r = evaluate(T[None], A[None], B[None], camera, pe, noise, acc, "montecarlo", rng=rng, samples=samples)
    return r.probability[0, 0], r.extra["probability_se"][0, 0]


if __name__ == "__main__":
    main()
