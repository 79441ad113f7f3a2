"""``viper calibrate hand-eye`` on the simulated cell over many seeds (issue 17's proof).

The sim cell (config/cells/sim.yaml) with a true hand-eye and fixture a few mm and degrees off the
config's nominal values (camera.sim.true_tcp_T_cam / true_base_T_part); each seed draws new image
noise and new arm errors (random repeatability and the per-pose systematic part: robot_error.seed).
Per seed the full calibration runs through the cell's drivers (controller/calibrate/hand_eye_run.py).

Printed: the methods chosen; per component of tcp_T_cam and base_T_part the largest |error / reported
sd| and the fraction within 3 sd; the Monte Carlo check of the reported sd: the spread of the estimates
over the seeds against the mean bootstrap sd; the residual RMS and the time per calibration.
Usage: python benchmarks/hand_eye_calibration.py [seeds=20]
"""
from __future__ import annotations

import collections
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from common.charuco import load_target
from common.transforms import matrix_from_pose6
from controller.calibrate.hand_eye import local_deviation
from controller.calibrate.hand_eye_run import DEFAULT_FIXTURE_T_TARGET, run_hand_eye
from drivers.cell_config import load_cell_config

TRUE_TCP_T_CAM = [1.5, -2.0, 63.0, 0.02, -0.015, 0.03]
TRUE_BASE_T_PART = [-132.5, -488.2, 1.0, 0.01, 0.012, -0.02]
NAMES = ("x", "y", "z", "rx", "ry", "rz")


def cell_file(folder: Path, seed: int) -> str:
    text = Path("config/cells/sim.yaml").read_text()
    text = text.replace("    seed: 7\n", f"    seed: {seed}\n    true_tcp_T_cam: {TRUE_TCP_T_CAM}\n"
                                          f"    true_base_T_part: {TRUE_BASE_T_PART}\n", 1)
    text = text.replace("  seed: 0\nobstacles", f"  seed: {seed}\nobstacles", 1)
    path = folder / f"cell_{seed}.yaml"
    path.write_text(text)
    return str(path)


def main(seeds: int) -> None:
    target = load_target("config/targets/charuco_9x7_10mm.yaml")
    F = matrix_from_pose6(DEFAULT_FIXTURE_T_TARGET)
    X, Y = matrix_from_pose6(TRUE_TCP_T_CAM), matrix_from_pose6(TRUE_BASE_T_PART)
    err = {"tcp_T_cam": [], "base_T_part": []}
    sd = {"tcp_T_cam": [], "base_T_part": []}
    methods: collections.Counter = collections.Counter()
    res_rms, times, views = [], [], []
    with tempfile.TemporaryDirectory() as d:
        for s in range(seeds):
            cfg = load_cell_config(cell_file(Path(d), 100 + s))
            t0 = time.perf_counter()
            res, acq = run_hand_eye(cfg, target, fixture_T_target=F, seed=s)
            times.append(time.perf_counter() - t0)
            methods[(res.hand_eye_method, res.robot_world_method)] += 1
            err["tcp_T_cam"].append(local_deviation(res.tcp_T_cam, X))
            err["base_T_part"].append(local_deviation(res.base_T_fixture, Y))
            sd["tcp_T_cam"].append(res.tcp_T_cam_sd)
            sd["base_T_part"].append(res.base_T_fixture_sd)
            res_rms.append(float(np.sqrt(np.mean(res.residual_mm ** 2))))
            views.append(len(acq.views))
    print(f"{seeds} seeds, {np.mean(views):.1f} views each; methods chosen: "
          + ", ".join(f"{a}+{b} x{n}" for (a, b), n in methods.most_common()))
    for key in err:
        e, s = np.array(err[key]), np.array(sd[key])
        z = e / s
        unit = ["mm"] * 3 + ["mrad"] * 3
        scale = np.r_[1, 1, 1, 1e3, 1e3, 1e3]
        print(f"{key}: component  mean reported sd  MC sd (spread over seeds)  MC/reported  mean error  max|z|"
              "  within 3 sd")
        for j, n in enumerate(NAMES):
            print(f"  {n:3s} {s[:, j].mean() * scale[j]:9.4f} {unit[j]:4s} {e[:, j].std(ddof=1) * scale[j]:9.4f}"
                  f"      {e[:, j].std(ddof=1) / s[:, j].mean():6.2f}   {e[:, j].mean() * scale[j]:+8.4f}"
                  f"   {np.abs(z[:, j]).max():5.2f}"
                  f"   {np.mean(np.abs(z[:, j]) < 3) * 100:5.1f} %")
    zs = np.abs(np.c_[np.array(err["tcp_T_cam"]) / np.array(sd["tcp_T_cam"]),
                      np.array(err["base_T_part"]) / np.array(sd["base_T_part"])])
    print(f"all: {np.sum(zs < 3)} of {zs.size} components within 3 sd (a normal expects "
          f"{zs.size * 0.9973:.1f}), largest |z| {zs.max():.2f}")
    print(f"residual RMS (corner spread in the base) {np.mean(res_rms):.3f} mm; "
          f"{np.mean(times):.2f} s per calibration (median {np.median(times):.2f} s)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
