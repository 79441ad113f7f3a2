"""Accuracy of controller.measure.measure_edges against the Cramer-Rao bound.

Rendered images with known truth: convex quadrilaterals with exact pixel-area coverage
(sim/render_polygon.py), Gaussian blur (0.5, 1, 2 px), noise sd 0.5 / 1 / 2 % of the edge
contrast, 8-bit rounding; the predicted polygon (what the planned pose gives) is off by a
random shift, rotation and per-vertex jitter of up to 3 px in all. Each side is an entity,
its endpoints the corners with the neighbouring sides. Printed per noise/blur group:
RMS endpoint error (2-D, px) and RMS length error (px) next to the bound's RMS, and the
ratios. Then the pooled ratio. Usage: python benchmarks/measure_accuracy.py [trials]
"""
from __future__ import annotations

import sys
import time

import numpy as np

from controller.measure import EdgeTarget, measure_edges
from controller.measure_crb import polygon_bounds
from sim.render_polygon import blurred_polygon_image, quantize

W, H = 512, 480
LOW, HIGH = 50.0, 210.0


def random_quad(rng):
    c = np.array([W / 2, H / 2]) + rng.uniform(-20, 20, 2)
    ang = np.sort(rng.uniform(0, 2 * np.pi, 1))[0] + np.array([0, 0.5, 1.0, 1.5]) * np.pi \
        + rng.uniform(-0.25, 0.25, 4)
    r = rng.uniform(110, 190, 4)
    return c + np.stack([r * np.cos(ang), r * np.sin(ang)], -1)


def predicted(V, rng, max_off=3.0):
    a = rng.uniform(-0.006, 0.006)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    c = V.mean(0)
    P = (V - c) @ R.T + c + rng.uniform(-1.2, 1.2, 2) + rng.uniform(-0.8, 0.8, V.shape)
    off = np.linalg.norm(P - V, axis=1)
    scale = np.minimum(1.0, max_off / np.maximum(off, 1e-9))
    return V + (P - V) * scale[:, None]


def targets_for(Vp):
    n = len(Vp)
    return [EdgeTarget(f"s{i}", tuple(Vp[i]), tuple(Vp[(i + 1) % n]),
                       adjacent1_px=tuple(Vp[(i - 1) % n]), adjacent2_px=tuple(Vp[(i + 2) % n]))
            for i in range(n)]


def run_group(noise_frac, blur, trials, rng):
    contrast = HIGH - LOW
    sd = noise_frac * contrast
    e_end, e_len, b_end, b_len, fails = [], [], [], [], 0
    for _ in range(trials):
        V = random_quad(rng)
        img = blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=blur)
        img = quantize(img + rng.normal(0, sd, img.shape))
        res = measure_edges(img, targets_for(predicted(V, rng)))
        bd = polygon_bounds(V, level_in=HIGH, level_out=LOW, blur_px=blur, noise_sd=sd, shape=(H, W))
        for i in range(4):
            m = res[f"s{i}"]
            if not m.ok:
                fails += 1
                continue
            p1 = np.array(m.quality["p1_px"])
            p2 = np.array(m.quality["p2_px"])
            e_end += [np.sum((p1 - V[i]) ** 2), np.sum((p2 - V[(i + 1) % 4]) ** 2)]
            b_end += [bd["corner_rms"][i] ** 2, bd["corner_rms"][(i + 1) % 4] ** 2]
            e_len.append((m.length_px - np.hypot(*(V[(i + 1) % 4] - V[i]))) ** 2)
            b_len.append(bd["length_sd"][i] ** 2)
    return dict(rms_end=np.sqrt(np.mean(e_end)), crb_end=np.sqrt(np.mean(b_end)),
                rms_len=np.sqrt(np.mean(e_len)), crb_len=np.sqrt(np.mean(b_len)), fails=fails,
                n=len(e_len), e_end=e_end, b_end=b_end, e_len=e_len, b_len=b_len)


def main(trials=12, seed=6):
    rng = np.random.default_rng(seed)
    print(f"quadrilaterals {W}x{H}, sides 150-350 px, contrast {HIGH - LOW:.0f} DN, 8-bit, "
          f"prediction off <= 3 px, {trials} images x 4 sides per group")
    print(f"{'noise%':>6} {'blur':>5} | {'RMS end':>8} {'CRB end':>8} {'ratio':>6} | "
          f"{'RMS len':>8} {'CRB len':>8} {'ratio':>6} | fails")
    allE, allB, allL, allBL, worst = [], [], [], [], 0.0
    t = time.perf_counter()
    rows = []
    for nf in (0.005, 0.01, 0.02):
        for blur in (0.5, 1.0, 2.0):
            g = run_group(nf, blur, trials, rng)
            re, rl = g["rms_end"] / g["crb_end"], g["rms_len"] / g["crb_len"]
            worst = max(worst, re, rl)
            rows.append((nf, blur, g))
            print(f"{nf * 100:6.1f} {blur:5.1f} | {g['rms_end']:8.4f} {g['crb_end']:8.4f} {re:6.2f} | "
                  f"{g['rms_len']:8.4f} {g['crb_len']:8.4f} {rl:6.2f} | {g['fails']}")
            allE += list(np.array(g["e_end"]) / np.array(g["b_end"]))
            allL += list(np.array(g["e_len"]) / np.array(g["b_len"]))
    pooled_end = np.sqrt(np.mean(allE))
    pooled_len = np.sqrt(np.mean(allL))
    print(f"pooled (RMS of error/bound): endpoint {pooled_end:.2f}, length {pooled_len:.2f}; "
          f"worst group ratio {worst:.2f}; {time.perf_counter() - t:.1f} s")
    return rows, pooled_end, pooled_len, worst


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 12)
