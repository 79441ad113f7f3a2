"""Accuracy of controller.measure.edges.measure_edges against the Cramer-Rao bound.

Rendered images with known truth: convex quadrilaterals with exact pixel-area coverage
(sim/render_polygon.py), Gaussian blur (0.5, 1, 2 px), noise sd 0.5 / 1 / 2 % of the edge
contrast, 8-bit rounding; the predicted polygon (what the planned pose gives) is off by a
random shift, rotation and per-vertex jitter of up to 3 px in all. Each side is an entity,
its endpoints the corners with the neighbouring sides. Printed per noise/blur group:
RMS endpoint error (2-D, px) and RMS length error (px) next to the bound's RMS, and the
ratios. Then the pooled ratio. Usage: python benchmarks/measure_accuracy.py [trials]
(`python benchmarks/measure_accuracy.py caps [trials]`: the max_pixels_per_edge study, cap_study)
"""
from __future__ import annotations

import sys
import time

import numpy as np

from controller.measure.edges import EdgeTarget, measure_edges
from controller.measure.crb import polygon_bounds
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


def run_group(noise_frac, blur, trials, rng, options=None):
    contrast = HIGH - LOW
    sd = noise_frac * contrast
    e_end, e_len, b_end, b_len, fails = [], [], [], [], 0
    for _ in range(trials):
        V = random_quad(rng)
        img = blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=blur)
        img = quantize(img + rng.normal(0, sd, img.shape))
        res = measure_edges(img, targets_for(predicted(V, rng)), options=options)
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


def baseline_parabola(trials=12, seed=5, noise_frac=0.01, blur=1.0):
    """The classic alternative for scale: per caliper profile (every px, width 3) the
    gradient peak refined by a parabola, a robust TLS line through the peaks, corners by
    intersection. Same images and bound as one group of main()."""
    from controller.measure.fit import caliper_points, intersect, line_frame, line_from_points, robust_line
    rng = np.random.default_rng(seed)
    sd = noise_frac * (HIGH - LOW)
    e2, b2 = [], []
    for _ in range(trials):
        V = random_quad(rng)
        img = quantize(blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=blur)
                       + rng.normal(0, sd, (H, W))).astype(float)
        P = predicted(V, rng)
        lines = []
        for i in range(4):
            p, q = P[i], P[(i + 1) % 4]
            th, rho = line_from_points(p, q)
            _, d = line_frame(th)
            m = 3.0 * blur + 6.0
            cal = caliper_points(img, th, rho, d @ p + m, d @ q - m, half_range=8.0, spacing=1.0,
                                 max_stations=2000)
            th2, rho2, _ = robust_line(cal.points, ref_theta=th)
            lines.append((th2, rho2))
        bd = polygon_bounds(V, level_in=HIGH, level_out=LOW, blur_px=blur, noise_sd=sd, shape=(H, W))
        for i in range(4):
            C = intersect(lines[(i - 1) % 4], lines[i])[0]
            e2.append(np.sum((C - V[i]) ** 2))
            b2.append(bd["corner_rms"][i] ** 2)
    return np.sqrt(np.mean(e2)), np.sqrt(np.mean(b2))


def main(trials=12, seed=6):
    rng = np.random.default_rng(seed)
    print(f"quadrilaterals {W}x{H}, sides 150-350 px, contrast {HIGH - LOW:.0f} DN, 8-bit, "
          f"prediction off <= 3 px, {trials} images x 4 sides per group")
    print(f"{'noise%':>6} {'blur':>5} | {'RMS end':>8} {'CRB end':>8} {'ratio':>6} | "
          f"{'RMS len':>8} {'CRB len':>8} {'ratio':>6} | fails")
    allE, allL, worst = [], [], 0.0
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
    rb, bb = baseline_parabola(trials)
    print(f"for scale, gradient-peak parabola per profile + robust line (1 % noise, 1 px blur): "
          f"RMS endpoint {rb:.4f} px vs bound {bb:.4f} px, ratio {rb / bb:.1f}")
    return rows, pooled_end, pooled_len, worst


def rendered_parts(trials=8, seed=7):
    """The pocket block rendered by sim/render.py (mesh, supersampled edges, thin-lens
    defocus, shot + read noise, 8 bit) from displaced poses; the four rim edges of the
    pocket, predicted from the planned pose. Bound: the closed-form corner bound
    (planner/error_model/measurement_noise.py) with each edge's measured contrast, the true blur and the
    sensor noise at the edge's mean level; the corner's 2-D variance is the sum of its two
    edges' (right-angle corners)."""
    from pathlib import Path

    import trimesh

    from controller.measure.edges import targets_from_cad
    from planner.camera import CameraModel
    from planner.geometry import cam_T_world_look_at, matrix_from_rotvec, transform
    from planner.error_model.measurement_noise import corner_sd_bound_px
    from sim.render import Light, Scene, SensorModel, render

    root = Path(__file__).resolve().parents[1]
    rim = [(100, 75, 200), (300, 75, 200), (300, 225, 200), (100, 225, 200)]
    ents = [("rim_front", rim[0], rim[1]), ("rim_right", rim[1], rim[2]),
            ("rim_back", rim[2], rim[3]), ("rim_left", rim[3], rim[0])]
    scene = Scene.from_trimesh(trimesh.load(root / "config/parts/pocket_block.stl"), albedo=0.75, background=0.1,
                               light=Light(direction_part=(0.35, 0.6, 0.75)),
                               entities={n: (a, b) for n, a, b in ents})
    cam = CameraModel((0.01, 0.01), 640, 480, 16.0, f_number=8.0)
    sensor = SensorModel()
    rng = np.random.default_rng(seed)
    e2, b2, l2, lb2, fails, blurs = [], [], [], [], 0, []
    for _ in range(trials):
        target = np.array([200.0, 150.0, 150.0]) + rng.uniform(-15, 15, 3)
        eye = target + np.array([rng.uniform(-60, 60), rng.uniform(-60, 60), rng.uniform(1000, 1150)])
        planned = cam_T_world_look_at(eye, target, up=(0.0, 1.0, 0.0))
        actual = transform(matrix_from_rotvec(rng.normal(0, 1e-3, 3)), rng.normal(0, 0.3, 3)) @ planned
        D = float(np.linalg.norm(eye - target)) * rng.uniform(0.55, 0.95)   # focused short: defocus
        N = rng.choice([2.8, 4.0])
        r = render(scene, cam, actual, focus_distance_mm=D, f_number=N, exposure_us=3000.0 * (N / 8) ** 2,
                   sensor=sensor, rng=rng)
        K = np.asarray(r.truth["K"])
        res = measure_edges(r.image, targets_from_cad(ents, planned, K), K, planned)
        gain = r.truth["dn_per_radiance"]
        var_end = {}
        for name, _, _ in ents:
            m = res[name]
            if not m.ok:
                continue
            q = m.quality
            level = q["background_dn"] + q["contrast_dn"] / 2
            e = level * sensor.e_per_dn
            noise = np.sqrt(e + sensor.read_noise_e ** 2) / sensor.e_per_dn
            tr = r.truth["entities"][name]
            blur = 0.5 * (tr["p1_blur_sd_px"] + tr["p2_blur_sd_px"])
            blurs.append(blur)
            var_end[name] = corner_sd_bound_px(tr["length_px"], q["contrast_dn"], blur, noise) ** 2
        del gain
        for i, (name, _, _) in enumerate(ents):
            m = res[name]
            if not m.ok:
                fails += 1
                continue
            prev, nxt = ents[(i - 1) % 4][0], ents[(i + 1) % 4][0]
            if prev not in var_end or nxt not in var_end:
                continue
            tr = r.truth["entities"][name]
            e2 += [np.sum((np.array(m.quality["p1_px"]) - tr["p1_px"]) ** 2),
                   np.sum((np.array(m.quality["p2_px"]) - tr["p2_px"]) ** 2)]
            b2 += [var_end[name] + var_end[prev], var_end[name] + var_end[nxt]]
            l2.append((m.length_px - tr["length_px"]) ** 2)
            lb2.append(var_end[prev] + var_end[nxt])
    print(f"rendered pocket block (640 x 480, f/2.8-4, focused 5-45 % short: blur {min(blurs):.2f}-{max(blurs):.2f} px, "
          f"shot + read noise, 8 bit), {trials} images x 4 rim edges, {fails} failed:")
    print(f"  RMS endpoint {np.sqrt(np.mean(e2)):.4f} px (bound {np.sqrt(np.mean(b2)):.4f}, ratio "
          f"{np.sqrt(np.mean(np.array(e2) / np.array(b2))):.2f}); RMS length {np.sqrt(np.mean(l2)):.4f} px "
          f"(bound {np.sqrt(np.mean(lb2)):.4f}, ratio {np.sqrt(np.mean(np.array(l2) / np.array(lb2))):.2f})")


def cap_study(trials=12, seed=6, caps=(3000, 6000, 12000, None)):
    """MeasureOptions.max_pixels_per_edge chosen by measurement: per cap, the same images (one
    seed per group) at each noise level with 1 and 2 px blur (a 2-px-blurred 350-px side has
    ~9000 band pixels, so a cap thins it), RMS length error / bound per group and pooled."""
    from controller.measure.edges import MeasureOptions
    print(f"max_pixels_per_edge: RMS length error / bound ({trials} images x 4 sides per group)")
    for cap in caps:
        cells, pooled = [], []
        for gi, (nf, blur) in enumerate((nf, b) for nf in (0.005, 0.01, 0.02, 0.10) for b in (1.0, 2.0)):
            g = run_group(nf, blur, trials, np.random.default_rng([seed, gi]), MeasureOptions(max_pixels_per_edge=cap))
            cells.append(f"{nf * 100:g}%/{blur:g}px {g['rms_len'] / g['crb_len']:.2f}" + (f" ({g['fails']} failed)"
                                                                                         if g["fails"] else ""))
            pooled += list(np.array(g["e_len"]) / np.array(g["b_len"]))
        print(f"  cap {cap}: pooled {np.sqrt(np.mean(pooled)):.2f}; " + ", ".join(cells))


if __name__ == "__main__":
    if sys.argv[1:2] == ["caps"]:
        cap_study(int(sys.argv[2]) if len(sys.argv) > 2 else 12)
        sys.exit(0)
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 12)
    rendered_parts(int(sys.argv[2]) if len(sys.argv) > 2 else 8)
