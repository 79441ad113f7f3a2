"""Rendering speed of sim/render.py on the example part (config/parts/pocket_block.stl).

5 MP (2448 x 2048, 3.45 um pixels, 25 mm lens, f/8) and the seeds' 512 x 480 camera
(10 x 13 um pixels, 25 mm, f/16), focus on the part, defocus, shot + read noise, 8 bit.
Prints the median CPU time (process_time; one thread: OMP_NUM_THREADS=1 etc. are set
before numpy is imported) and wall time of 5 renders.
Usage: python benchmarks/render_speed.py [-o out_dir]
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from planner.camera import CameraModel, seed_camera  # noqa: E402
from planner.geometry import cam_T_world_look_at  # noqa: E402
from sim.render import Light, Scene, render  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def example_scene():
    mesh = trimesh.load(ROOT / "config/parts/pocket_block.stl")
    ents = {"top_front": ((0.0, 0.0, 200.0), (400.0, 0.0, 200.0)),
            "top_left": ((0.0, 0.0, 200.0), (0.0, 300.0, 200.0))}
    return Scene.from_trimesh(mesh, albedo=0.7, background=0.1,
                              light=Light(direction_part=(0.3, -0.5, 0.8)), entities=ents)


def views():
    target = np.array([200.0, 150.0, 100.0])
    cam5 = CameraModel((0.00345, 0.00345), 2448, 2048, 25.0, f_number=8.0)
    eye5 = target + np.array([350.0, -550.0, 1700.0])
    cams = cam5, seed_camera()
    eyes = eye5, target + np.array([450.0, -700.0, 2300.0])
    out = [(c, cam_T_world_look_at(e, target), float(np.linalg.norm(e - target)), "in focus")
           for c, e in zip(cams, eyes)]
    # the 5 MP view again, f/2.8 focused 10 % and 5 % short: defocus blur up to 1.5 and 0.9 px
    cam5d = CameraModel((0.00345, 0.00345), 2448, 2048, 25.0, f_number=2.8)
    out.append((cam5d, out[0][1], 0.9 * out[0][2], "defocused"))
    out.append((cam5d, out[0][1], 0.95 * out[0][2], "slightly defocused"))
    out.append((cam5d, out[0][1], 0.95 * out[0][2], "slightly defocused, fine_defocus"))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("-o", "--out", help="write the rendered images (PNG) here")
    a = ap.parse_args()
    scene = example_scene()
    rng = np.random.default_rng(0)
    for cam, T, D, what in views():
        times, cpu = [], []
        for _ in range(5):
            t, c = time.perf_counter(), time.process_time()
            r = render(scene, cam, T, focus_distance_mm=D, exposure_us=4000.0 * (cam.f_number / 8.0) ** 2, rng=rng,
                       fine_defocus=True if "fine_defocus" in what else None)
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        print(f"{cam.width_px} x {cam.height_px} {what}, f/{cam.f_number:g}: CPU median {np.median(cpu):.3f} s (wall median "
              f"{np.median(times):.3f} s, min {min(times):.3f} s; load {os.getloadavg()[0]:.1f}; 5 renders; "
              f"levels {r.image.min()}..{r.image.max()}, "
              f"blur sd {r.truth.get('blur_sd_px_min', 0):.2f}..{r.truth.get('blur_sd_px_max', 0):.2f} px)")
        if a.out:
            import cv2
            Path(a.out).mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(Path(a.out) / f"render_{cam.width_px}x{cam.height_px}_{what.replace(' ', '_')}.png"),
                        r.image)


if __name__ == "__main__":
    main()
