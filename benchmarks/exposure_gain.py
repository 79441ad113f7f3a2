"""What the planned exposure (planner/exposure.py, ``exposure: peak``) buys, predicted and measured.

For each setting of the committed stepped-block plan (config/plans/stepped_block.yaml, its
planned poses and focus) and a stopped-down copy of each (f/16, the same focus): the setting's
exposure scale from the predicted brightest part surface, then N rendered images (sim/render.py,
the sim cell's sensor: 2000 us at f/8 = 166 DN per unit radiance, shot and read noise; no robot
error, the CAD part) at the cell's fixed exposure and at the planned one, each measured by viper's
edge measurement with the CAD's corners. Prints per entity the brightest pixel (DN, noise
included) at both exposures, the sd over the renders of its endpoint coordinates (px: what the
sensor noise does; the fit's bias at a fixed view is common to every render) at both, and the
ratio of the two against the edge model's predicted ratio (floor 0).

Usage: python benchmarks/exposure_gain.py [N=8]
"""
from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.measure.corners import adjacent_candidates  # noqa: E402
from controller.measure.edges import measure_edges, targets_from_cad  # noqa: E402
from controller.recipe import load_recipe  # noqa: E402
from planner.assessment import edge_sigma  # noqa: E402
from planner.exposure import setting_exposure_scale  # noqa: E402
from planner.geometry import image_distance_thin_lens  # noqa: E402
from planner.mesh import mesh_from_recipe  # noqa: E402
from planner.plan_model import Plan  # noqa: E402
from sim.render import Scene, render  # noqa: E402

EXPOSURE_US = 2000.0     # config/cells/sim.yaml camera.exposure_us


def _endpoints_px(out, names) -> dict:
    """entity -> its measured endpoint coordinates (4,) (NaN: not measured)."""
    return {n: (np.r_[out[n].quality["p1_px"], out[n].quality["p2_px"]] if out[n].ok else np.full(4, np.nan))
            for n in names}


def _noise_sd(rows) -> float:
    """The sd over the renders of each endpoint coordinate, pooled (RMS) over the four: the part
    of the error the sensor noise makes (the corner fit's bias at this view is common to all)."""
    X = np.array(rows, float)
    X = X[~np.isnan(X).any(axis=1)]
    return float(np.sqrt(np.mean(np.var(X, axis=0, ddof=1)))) if len(X) > 2 else float("nan")


def main(argv):
    n_rep = int(argv[0]) if argv else 8
    t0 = time.perf_counter()
    recipe = load_recipe(ROOT / "config" / "recipes" / "stepped_block.yaml")
    noise = dataclasses.replace(recipe.planner.measurement_noise, exposure="peak", floor_px=0.0)
    recipe = dataclasses.replace(recipe, planner=dataclasses.replace(recipe.planner, measurement_noise=noise))
    plan = Plan.load(ROOT / "config" / "plans" / "stepped_block.yaml", motion=False)
    pm = mesh_from_recipe(recipe)
    cam = recipe.camera
    ents = {e.name: (i, e.a, e.b) for i, e in enumerate(recipe.entities)}
    scene = Scene(pm.mesh.vertices, pm.mesh.faces, entities={n: (a, b) for n, (_, a, b) in ents.items()})
    print(f"stepped block, {n_rep} renders per setting and exposure, floor_px 0 (the bound alone)")
    print(f"{'setting':>9} {'f/':>4} {'scale':>6} {'entity':>6}  {'peak DN fixed/planned':>22}  "
          f"{'noise sd px fixed/planned':>26}  {'measured ratio':>14}  {'predicted ratio':>15}")
    for st in plan.settings:
        T, D = np.asarray(st.cam_T_part, float), float(st.focus_distance_mm)
        names = list(st.entities)
        K = cam.intrinsics(image_distance_thin_lens(cam.focal_length_mm, D))
        mine = [(n, ents[n][1], ents[n][2]) for n in names]
        c = adjacent_candidates(pm, mine, T, K, (cam.height_px, cam.width_px))
        targets = [dataclasses.replace(t, corners1_px=c[t.name][0][0], corners2_px=c[t.name][0][1],
                                       off_square_deg=c[t.name][1]) for t in targets_from_cad(mine, T, K, corners=False)]
        idx = [ents[n][0] for n in names]
        for N in (8.0, 16.0):
            scale = float(setting_exposure_scale(T, recipe, pm, N) or 1.0)
            pred = [edge_sigma(T[None], recipe, pm, entities=idx, image_distance_mm=float(st.image_distance_mm),
                               f_number=N, exposure_scale=k)[0] for k in (1.0, scale)]
            errs, peaks = [], []
            for k in (1.0, scale):
                e_all: dict = {n: [] for n in names}      # entity -> endpoint coordinates per render
                top = 0.0
                for rep in range(n_rep):
                    res = render(scene, cam, T, focus_distance_mm=D, f_number=N, exposure_us=EXPOSURE_US * k,
                                 rng=np.random.default_rng([int(st.index), int(N), rep]))
                    top = max(top, float(res.image.max()))
                    out = measure_edges(res.image, targets, K, T)
                    for n, v in _endpoints_px(out, names).items():
                        e_all[n].append(v)
                errs.append({n: _noise_sd(v) for n, v in e_all.items()})
                peaks.append(top)
            for j, n in enumerate(names):
                print(f"{st.index:>9} {N:>4g} {scale:>6.2f} {n:>6}  {peaks[0]:>10.0f} / {peaks[1]:<9.0f}  "
                      f"{errs[0][n]:>12.4f} / {errs[1][n]:<11.4f}  {errs[1][n] / errs[0][n]:>14.3f}  "
                      f"{pred[1][j] / pred[0][j]:>15.3f}")
    print(f"{time.perf_counter() - t0:.0f} s wall")


if __name__ == "__main__":
    main(sys.argv[1:])
