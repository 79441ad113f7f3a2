"""Error-model benchmark: speed of the default and paper models, Monte Carlo throughput,
and the largest |P_model - P_montecarlo| over a spread of cases.

    .venv/bin/python benchmarks/error_model.py [--quick]

Cases: the seed 000 camera (512 x 480, 0.01 x 0.013 mm pixels, f = 25 mm) and a 5 MP
camera (2448 x 2048, 3.45 um, f = 25 mm); camera 300-2000 mm from a segment that
fills 20-80 % of the sensor, seen at obliquities 0-65 deg, offset from the image centre;
rotation variances 1e-8 rad^2 (a UR5e-class arm: accuracies 0.998, 0.999, where P does not
saturate) and the seeds' 0.0003 and 0.003 rad^2 (accuracies 0.98, 0.99); translations
0.03 mm^2; the pixel measurement-noise model.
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


def make_cases(rng, n, camera):
    """n aimed pose-entity pairs: returns cam_T_world (n,4,4), A (n,3), B (n,3)."""
    w, h = camera.sensor_mm
    Z = rng.uniform(300, 2000, n)
    fill = rng.uniform(0.2, 0.8, n)
    obl = rng.uniform(0, np.radians(65), n)
    az = rng.uniform(0, 2 * np.pi, n)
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
        t0 = time.perf_counter()
        # one entity per pose: N pairs
        for i0 in range(0, len(T), 2000):
            sl = slice(i0, i0 + 2000)
            _pairs(model, T[sl], A[sl], B[sl], camera, pe, noise, acc)
        best = min(best, time.perf_counter() - t0)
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
    args = ap.parse_args(argv)
    n_cases = args.cases or (12 if args.quick else 48)
    samples = args.samples or (100_000 if args.quick else 400_000)
    noise = MeasurementNoise()
    rng = np.random.default_rng(2026)

    # warm up the compiled kernel
    cam = seed_camera()
    T, A, B = make_cases(rng, 50, cam)
    _pairs("default", T, A, B, cam, PoseError(), noise, 0.98)

    print("== speed (one core, batch of 10,000 pose-entity pairs)")
    for cname, camera in cameras().items():
        T, A, B = make_cases(np.random.default_rng(1), 10_000, camera)
        for rv in (1e-8, 0.0003, 0.003):
            pe = PoseError((0.03,) * 3, (rv,) * 3)
            for model in ("default", "paper"):
                rate = time_model(model, T, A, B, camera, pe, noise, 0.98, reps=2)
                print(f"  {cname:8s} rot var {rv:<7} {model:8s} {rate:10.0f} pairs/s")
    camera = seed_camera()
    T, A, B = make_cases(np.random.default_rng(3), 1, camera)
    t0 = time.perf_counter()
    evaluate(T, A, B, camera, PoseError((0.03,) * 3, (0.003,) * 3), noise, 0.98, "montecarlo",
             rng=np.random.default_rng(0), samples=1_000_000)
    dt = time.perf_counter() - t0
    print(f"  montecarlo: 10^6 samples in {dt:.2f} s ({1e6 / dt:,.0f} samples/s)")

    print(f"== accuracy against Monte Carlo ({n_cases} cases per setting, {samples} samples each)")
    worst = {"default": 0.0, "paper": 0.0}
    worst_rel = 0.0
    for cname, camera in cameras().items():
        for rv in (1e-8, 0.0003, 0.003):
            for acc in ((0.998, 0.999) if rv < 1e-6 else (0.98, 0.99)):
                pe = PoseError((0.03,) * 3, (rv,) * 3)
                T, A, B = make_cases(np.random.default_rng(int(rv * 1e4) + int(acc * 100)), n_cases, camera)
                mc = np.array([_mc(T[i], A[i], B[i], camera, pe, noise, acc, samples, rng) for i in range(n_cases)])
                row = []
                for model in ("default", "paper"):
                    p = _pairs(model, T, A, B, camera, pe, noise, acc).probability[0]
                    err = np.abs(p - mc[:, 0])
                    worst[model] = max(worst[model], err.max())
                    if model == "default":
                        # in standard errors; where P_mc is 0 or 1 its se is 0: use 1/samples
                        worst_rel = max(worst_rel, np.max(err / np.maximum(mc[:, 1], 1.0 / samples)))
                    row.append(f"{model} max|dP| {err.max():.4f}")
                print(f"  {cname:8s} rot var {rv:<7} acc {acc}: P_mc in [{mc[:, 0].min():.3f}, {mc[:, 0].max():.3f}], "
                      f"se <= {mc[:, 1].max():.4f}; " + "; ".join(row))
    print(f"  largest |P_default - P_mc| = {worst['default']:.4f}   (largest in MC standard errors: {worst_rel:.1f})")
    print(f"  largest |P_paper   - P_mc| = {worst['paper']:.4f}")


def _mc(T, A, B, camera, pe, noise, acc, samples, rng):
    r = evaluate(T[None], A[None], B[None], camera, pe, noise, acc, "montecarlo", rng=rng, samples=samples)
    return r.probability[0, 0], r.extra["probability_se"][0, 0]


if __name__ == "__main__":
    main()
