"""Where a hand-eye calibrated cell's length error comes from (issue 17: the calibrated cell's
`viper run` lengths against the exact cell's, benchmarks/hand_eye_run_errors.py).

The simulated cell's camera is ideal (no `camera.calibration`: no intrinsics error), so the
calibration's share is the hand-eye's (tcp_T_cam) and the fixture's (base_T_part). For each seed:
`viper calibrate hand-eye` on the sim cell whose truth is a few mm and degrees off the nominal
(the API of the command, controller/calibrate/hand_eye_run.py), the calibrated frames' actual
errors dx, dy (X_cal = X E(dx), Y_cal = Y E(dy)), and at every setting of the committed stepped-block
plan each entity's length error the measurement makes with those frames (the pixels where the true
pose puts the endpoints, back-projected with the calibrated pose: planner/calibration_term.py),
with the hand-eye error alone, the fixture error alone and per component. Printed: RMS over the
plan's 7 lengths per seed and the component that contributes most, and the budget's predicted
sd (frames_length_sd with the reported sd). Usage:
    python benchmarks/hand_eye_error_sources.py [seeds=3] [views=15] [tilt_deg=40] [first_seed=0]
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from common.charuco import load_target
from common.transforms import invert, matrix_from_pose6, pose6_from_matrix
from controller.calibrate.hand_eye_run import DEFAULT_FIXTURE_T_TARGET, PoseSpec, run_hand_eye
from controller.plan_model import Plan
from controller.recipe import load_recipe
from drivers.cell_config import load_cell_config
from planner.calibration_term import _back_projected_length, _project, frames_length_sd, perturbed_pose

TRUE_TCP_T_CAM = [1.5, -2.0, 63.0, 0.02, -0.015, 0.03]
TRUE_BASE_T_PART = [-132.5, -488.2, 1.0, 0.01, 0.012, -0.02]
NAMES = ["X.x", "X.y", "X.z", "X.rx", "X.ry", "X.rz", "Y.x", "Y.y", "Y.z", "Y.rx", "Y.ry", "Y.rz"]


def sim_cell(folder: Path, seed: int) -> str:
    text = Path("config/cells/sim.yaml").read_text()
    text = text.replace("    seed: 7\n", f"    seed: {seed}\n    true_tcp_T_cam: {TRUE_TCP_T_CAM}\n"
                                          f"    true_base_T_part: {TRUE_BASE_T_PART}\n", 1)
    text = text.replace("  seed: 0\nobstacles", f"  seed: {seed}\nobstacles", 1)    # the arm's errors too
    path = folder / f"cell{seed}.yaml"
    path.write_text(text)
    return str(path)


def length_errors(dx, dy, plan, recipe) -> np.ndarray:
    """(entities,) the length error of each planned entity with the frames off by dx, dy."""
    names = [e.name for e in recipe.entities]
    A, B = recipe.endpoints
    out = []
    for st in plan.settings:
        T = np.asarray(st.cam_T_part, float)
        K = recipe.camera.intrinsics(st.image_distance_mm)
        th = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2], 0, 0, 0, 0, 0.0])
        for e in st.entities:
            j = names.index(e)
            ua, ub = _project(th, T, A[j]), _project(th, T, B[j])
            L0 = _back_projected_length(th, T, ua, ub, A[j], B[j])
            out.append(_back_projected_length(th, perturbed_pose(T, dx, dy), ua, ub, A[j], B[j]) - L0)
    return np.array(out)


def predicted_sd(sx, sy, plan, recipe) -> np.ndarray:
    names = [e.name for e in recipe.entities]
    A, B = recipe.endpoints
    return np.array([frames_length_sd(np.asarray(st.cam_T_part), A[names.index(e)], B[names.index(e)],
                                      recipe.camera.intrinsics(st.image_distance_mm), sx, sy)
                     for st in plan.settings for e in st.entities])


def rms(v) -> float:
    return float(np.sqrt(np.mean(np.square(v))))


def main(seeds: int, views: int, tilt_deg: float = 40.0, first_seed: int = 0) -> None:
    recipe = load_recipe("config/recipes/stepped_block.yaml")
    plan = Plan.load("config/plans/stepped_block.yaml")
    target = load_target("config/targets/charuco_9x7_10mm.yaml")
    X, Y = matrix_from_pose6(TRUE_TCP_T_CAM), matrix_from_pose6(TRUE_BASE_T_PART)
    z = np.zeros(6)
    print(f"{views} planned views tilted {tilt_deg:g} deg; length errors over the stepped-block plan's "
          f"{sum(len(s.entities) for s in plan.settings)} lengths (mm)")
    print("seed  views  hand-eye  fixture  both   predicted sd  largest components (mm of RMS)")
    tot = []
    with tempfile.TemporaryDirectory() as d:
        for seed in range(first_seed, first_seed + seeds):
            cfg = load_cell_config(sim_cell(Path(d), seed))
            res, acq = run_hand_eye(cfg, target, fixture_T_target=matrix_from_pose6(DEFAULT_FIXTURE_T_TARGET),
                                    spec=PoseSpec(views, tilt_deg=tilt_deg), seed=seed)
            dx = pose6_from_matrix(invert(X) @ res.tcp_T_cam)
            dy = pose6_from_matrix(invert(Y) @ res.base_T_fixture)
            ex, ey, both = (length_errors(dx, z, plan, recipe), length_errors(z, dy, plan, recipe),
                            length_errors(dx, dy, plan, recipe))
            per = []
            for i in range(12):
                d12 = np.zeros(12)
                d12[i] = np.r_[dx, dy][i]
                per.append(rms(length_errors(d12[:6], d12[6:], plan, recipe)))
            top = np.argsort(per)[::-1][:3]
            pred = predicted_sd(res.tcp_T_cam_sd, res.base_T_fixture_sd, plan, recipe)
            tot.append((rms(ex), rms(ey), rms(both), rms(pred)))
            print(f"{seed:4d}  {len(acq.views):5d}  {rms(ex):8.4f}  {rms(ey):7.4f}  {rms(both):6.4f}  {rms(pred):10.4f}"
                  "    " + ", ".join(f"{NAMES[i]} {per[i]:.4f} (err {np.r_[dx, dy][i]:+.4g}, "
                                     f"{np.r_[dx, dy][i] / np.r_[res.tcp_T_cam_sd, res.base_T_fixture_sd][i]:+.1f} sd)"
                                     for i in top))
    m = np.sqrt(np.mean(np.square(tot), axis=0))
    print(f"RMS over seeds: hand-eye {m[0]:.4f}, fixture {m[1]:.4f}, both {m[2]:.4f}, predicted sd {m[3]:.4f} mm")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3, int(sys.argv[2]) if len(sys.argv) > 2 else 15,
         float(sys.argv[3]) if len(sys.argv) > 3 else 40.0, int(sys.argv[4]) if len(sys.argv) > 4 else 0)
