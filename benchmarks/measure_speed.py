"""Speed of controller.measure.edges.measure_edges: 5 entities in a 5 MP image, one core.

The example part (config/parts/pocket_block.stl) rendered by sim/render.py with the
camera of config/recipes/pocket_block.yaml (2448 x 2048, 3.45 um, 16 mm, f/8) from 700 mm
above the pocket; the entities are the four rim edges of the pocket opening and the
front floor edge (its corners from the floor's side edges). The targets are predicted
from a planned pose that differs from the true one (the robot's displacement: about
1-3 px in the image). Image decoding excluded. Prints the first call's time (numba's
kernels: compiled once, then loaded from the on-disk cache), the median of 10 runs after
it and the endpoint / length errors against the renderer's ground truth. CPU time
(process_time, one thread) is the figure to quote on a shared machine; wall time is
printed too.
Usage: python benchmarks/measure_speed.py
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from controller.measure.edges import MeasureOptions, measure_edges, targets_from_cad  # noqa: E402
from planner.camera import CameraModel  # noqa: E402
from planner.geometry import cam_T_world_look_at, matrix_from_rotvec, transform  # noqa: E402
from sim.render import Light, Scene, render  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RIM = [(100, 75, 200), (300, 75, 200), (300, 225, 200), (100, 225, 200)]
ENTITIES = [("rim_front", RIM[0], RIM[1]), ("rim_right", RIM[1], RIM[2]),
            ("rim_back", RIM[2], RIM[3]), ("rim_left", RIM[3], RIM[0]),
            ("floor_front", (100, 75, 100), (300, 75, 100))]
EXTRA = [((100, 75, 100), (100, 225, 100)), ((300, 75, 100), (300, 225, 100))]


def setup(rng):
    mesh = trimesh.load(ROOT / "config/parts/pocket_block.stl")
    scene = Scene.from_trimesh(mesh, albedo=0.75, background=0.1,
                               light=Light(direction_part=(0.35, 0.6, 0.75)),
                               entities={n: (a, b) for n, a, b in ENTITIES})
    cam = CameraModel((0.00345, 0.00345), 2448, 2048, 16.0, f_number=8.0)
    target = np.array([200.0, 150.0, 150.0])
    eye = target + np.array([20.0, 40.0, 700.0])
    planned = cam_T_world_look_at(eye, target, up=(0.0, 1.0, 0.0))
    dT = transform(matrix_from_rotvec(rng.normal(0, 3e-4, 3)), rng.normal(0, 0.15, 3))
    actual = dT @ planned
    return scene, cam, planned, actual, float(np.linalg.norm(eye - target))


def main():
    rng = np.random.default_rng(3)
    scene, cam, planned, actual, D = setup(rng)
    r = render(scene, cam, actual, focus_distance_mm=D, exposure_us=3000.0, rng=rng)
    K = np.asarray(r.truth["K"])
    targets = targets_from_cad(ENTITIES, planned, K, adjacent_edges=EXTRA)
    cap = MeasureOptions().max_pixels_per_edge
    # the first call pays numba's kernels (controller/measure/edge_kernel.py, band_kernel.py):
    # compiled once per install (NUMBA_CACHE_DIR empty), then loaded from the on-disk cache
    t, c = time.perf_counter(), time.process_time()
    measure_edges(r.image, targets, K, planned)
    print(f"first call (numba kernels compiled or loaded from the cache): CPU {time.process_time() - c:.2f} s, "
          f"wall {time.perf_counter() - t:.2f} s")
    for opts, label in ((MeasureOptions(), f"default (max_pixels_per_edge {cap})"),
                        (MeasureOptions(max_pixels_per_edge=6000), "max_pixels_per_edge 6000"),
                        (MeasureOptions(max_pixels_per_edge=None), "all band pixels")):
        times, cpu = [], []
        for _ in range(10):
            t, c = time.perf_counter(), time.process_time()
            res = measure_edges(r.image, targets, K, planned, options=opts)
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        print(f"{label}: 5 entities in {cam.width_px} x {cam.height_px}: CPU median {1e3 * np.median(cpu):.1f} ms "
              f"(wall median {1e3 * np.median(times):.1f} ms, min {1e3 * min(times):.1f} ms; machine load "
              f"{os.getloadavg()[0]:.1f})")
    for name, m in res.items():
        tr = r.truth["entities"][name]
        if not m.ok:
            print(f"  {name}: FAILED {m.reason}")
            continue
        e1 = np.hypot(*(np.array(m.quality["p1_px"]) - tr["p1_px"]))
        e2 = np.hypot(*(np.array(m.quality["p2_px"]) - tr["p2_px"]))
        print(f"  {name}: length {m.length_px:.3f} px (true {tr['length_px']:.3f}, err {m.length_px - tr['length_px']:+.4f}), "
              f"endpoint err {e1:.4f} / {e2:.4f} px, {m.length_mm:.3f} mm at the planned pose "
              f"(CAD {tr['length_mm']:.1f}), contrast {m.quality['contrast_dn']:.0f} DN, blur {m.quality['blur_px']:.2f} px")


if __name__ == "__main__":
    main()
