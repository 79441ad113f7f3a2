"""Edge measurement on the rendered example parts, with the CAD's corners.

The stepped and pocket blocks (config/recipes/*.yaml, their 2448 x 2048 camera) rendered
at the views of tests/unit/test_measure_parts.py (the rounded poses of their plans), then
at poses displaced from them (robot-like error, N renders per view, parts scaled with sd
0.15 %), measured with the targets predicted at the undisplaced pose and corner candidates
from controller/measure/corners.py. Prints per entity measured - truth (mm) at the planned
pose, and over the displaced renders the worst endpoint error (px, against the renderer's
truth: independent of the pose error) of the entities reported ok, and the failure reasons.

Usage: python benchmarks/measure_parts.py [N=3] [translation_sd_mm=0.3] [rotation_sd_rad=3e-4]
"""
from __future__ import annotations

import dataclasses
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "unit"))

from test_measure_parts import POCKET, STEPPED, cam_T_part  # noqa: E402

from controller.measure.edges import measure_edges, targets_from_cad  # noqa: E402
from controller.measure.corners import adjacent_candidates  # noqa: E402
from controller.recipe import load_recipe  # noqa: E402
from planner.geometry import image_distance_thin_lens, matrix_from_pose6  # noqa: E402
from planner.mesh import mesh_from_recipe  # noqa: E402
from sim.render import Scene, render  # noqa: E402


def main(argv):
    n_rep = int(argv[0]) if argv else 3
    st = float(argv[1]) if len(argv) > 1 else 0.3
    sr = float(argv[2]) if len(argv) > 2 else 3e-4
    t_start = time.perf_counter()
    for part, views in (("stepped_block", STEPPED), ("pocket_block", POCKET)):
        r = load_recipe(ROOT / "config" / "recipes" / f"{part}.yaml")
        pm = mesh_from_recipe(r)
        cam = r.camera
        ents = [(e.name, e.a, e.b) for e in r.entities]
        planned, worst, fails, n_ok, n_all = [], [], Counter(), 0, 0
        for vi, (eye, axis, down, D, names) in enumerate(views):
            T = cam_T_part(eye, axis, down)
            K = cam.intrinsics(image_distance_thin_lens(cam.focal_length_mm, D))
            mine = [e for e in ents if e[0] in names]
            c = adjacent_candidates(pm, mine, T, K, (cam.height_px, cam.width_px))
            targets = [dataclasses.replace(t, corners1_px=c[t.name][0][0], corners2_px=c[t.name][0][1],
                                           off_square_deg=c[t.name][1])
                       for t in targets_from_cad(mine, T, K, corners=False)]
            for rep in range(n_rep + 1):
                g = np.random.default_rng([vi, rep])
                if rep == 0:
                    dT, sc = np.eye(4), 1.0
                else:
                    dT = matrix_from_pose6(np.r_[g.normal(0, st, 3), g.normal(0, sr, 3)])
                    sc = 1.0 + 0.0015 * g.standard_normal()
                res = render(Scene(pm.mesh.vertices * sc, pm.mesh.faces,
                                   entities={n: (a * sc, b * sc) for n, a, b in ents}),
                             cam, dT @ T, focus_distance_mm=D, f_number=8.0, exposure_us=2000, rng=g)
                out = measure_edges(res.image, targets, K, T)
                for t in targets:
                    m, tr = out[t.name], res.truth["entities"][t.name]
                    if rep == 0:
                        planned.append((t.name, f"{m.length_mm - tr['length_mm']:+.4f}" if m.ok
                                        else "failed: " + m.reason))
                        continue
                    n_all += 1
                    if m.ok:
                        n_ok += 1
                        e = max(np.hypot(*np.subtract(m.quality["p1_px"], tr["p1_px"])),
                                np.hypot(*np.subtract(m.quality["p2_px"], tr["p2_px"])))
                        worst.append((float(e), t.name))
                    else:
                        fails[(t.name, m.reason.split(" (")[0][:70])] += 1
        print(f"{part}: at the planned pose, measured - truth (mm):")
        for name, txt in planned:
            print(f"  {name:13s} {txt}")
        worst.sort(reverse=True)
        print(f"  displaced ({n_rep} per view, sd {st} mm / {sr} rad): {n_ok}/{n_all} ok; worst endpoint "
              f"error of the ok ones {worst[0][0]:.3f} px ({worst[0][1]})" if worst else "  no ok measurement")
        for (name, why), k in fails.most_common():
            print(f"    failed {k}x {name}: {why}")
    print(f"{time.perf_counter() - t_start:.1f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
