"""Issue 17 item 6: the cell's calibration sd (camera.calibration.sd and hand_eye_calibration's
tcp_T_cam_sd / base_T_part_sd) enters the plan's error budget (the ``calibration`` term,
planner/calibration_term.py calibration_sd) and its U95. The cell is read as `viper plan`,
`viper run` and `viper plan-batch` read it (controller/cli/plan.py planning_cell); the term at the
planned setting is checked against a Monte Carlo of the measurement's own back-projection
(controller/measure/edges.py) with the frames drawn from their sd."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from common.transforms import invert, matrix_from_pose6
from controller.calibrate.budget import budget_calibration
from controller.cli.plan import planning_cell
from controller.measure.edges import back_project_to_line
from controller.recipe import load_recipe
from drivers.cell_config import load_cell_config
from planner.calibration_term import CalibrationSd, calibration_sd
from planner.capability_record import capability_of
from planner.coverage import plan_recipe
from planner.geometry import cam_T_world_look_at

sys.path.insert(0, str(Path(__file__).parent))
from test_plan_cli import _recipe  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SD_X = [0.09, 0.09, 0.12, 1.4e-4, 1.3e-4, 1.9e-4]     # the sim cell's calibrated sd, 13 views (mm, rad)
SD_Y = [0.04, 0.05, 0.08, 1.4e-4, 1.2e-4, 1.8e-4]


def calibrated_cell(tmp_path, scale: float = 1.0) -> Path:
    raw = yaml.safe_load((ROOT / "config/cells/sim.yaml").read_text())
    raw["hand_eye_calibration"] = {
        "tcp_T_cam_sd": [scale * v for v in SD_X], "base_T_part_sd": [scale * v for v in SD_Y],
        "provenance": {"date": "2026-12-20T10:00:00+00:00", "method": "HORAUD + SHAH", "views": [{"pose": 0}],
                       "residual_rms_mm": 0.15}}
    p = tmp_path / "calibrated.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def _mc_frames_sd(T, A, B, K, n=2000, seed=1) -> float:
    """sd of the length the measurement reads when the config's frames are off by draws of their
    sd: the pixels where the true pose puts the endpoints, back-projected with the config's pose
    E(dx)^-1 T E(dy) (hand-eye X E(dx), fixture Y E(dy); cam_T_part = X^-1 base_T_tcp^-1 Y)."""
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    uv, _ = cv2.projectPoints(np.array([A, B]), rvec, T[:3, 3], K, None)
    uv = uv.reshape(2, 2)
    rng = np.random.default_rng(seed)
    L = []
    for _ in range(n):
        Tm = invert(matrix_from_pose6(rng.normal(0, SD_X))) @ T @ matrix_from_pose6(rng.normal(0, SD_Y))
        Xa, _ = back_project_to_line(uv[0], K, Tm, A, B)
        Xb, _ = back_project_to_line(uv[1], K, Tm, A, B)
        L.append(np.linalg.norm(Xb - Xa))
    return float(np.std(L, ddof=1))


def test_a_calibrated_cell_plans_with_the_term_and_a_larger_u95(tmp_path):
    cell, tables, cal = planning_cell(str(calibrated_cell(tmp_path)))
    assert isinstance(cal, CalibrationSd) and cal.camera is None and cal.tcp_T_cam_sd == tuple(SD_X)
    recipe = load_recipe(_recipe(tmp_path, "box", 2e-5, 0.95))
    plan = plan_recipe(recipe, cell=cell, lens_tables=tables, camera_calibration=cal)
    assert plan.complete
    got = plan.model["capability"]["entities"]["top_front"]
    plain = capability_of(plan.settings, recipe, None)["entities"]["top_front"]
    st = plan.settings[got["setting"]]
    T = np.asarray(st.cam_T_part)
    A, B = recipe.endpoints[0][0], recipe.endpoints[1][0]
    term = got["budget"]["calibration"]
    mc = _mc_frames_sd(T, A, B, recipe.camera.intrinsics(st.image_distance_mm))
    assert plain["budget"]["calibration"] == 0.0 and term == pytest.approx(mc, rel=0.1), (term, mc)
    # U95 grows by the term in quadrature (GUM), the other terms as they were
    assert got["u95_mm"] == pytest.approx(math.hypot(plain["u95_mm"], 1.959964 * term), rel=1e-6)
    assert got["u95_mm"] > plain["u95_mm"] and got["shared_sd_mm"] > plain["shared_sd_mm"]
    assert {**got["budget"], "calibration": 0.0} == plain["budget"]


def test_the_term_is_zero_without_calibration_and_scales_with_the_sd(tmp_path):
    assert budget_calibration(load_cell_config(str(ROOT / "config/cells/sim.yaml"))) is None
    recipe = load_recipe(_recipe(tmp_path, "box", 2e-5, 0.95))
    T = cam_T_world_look_at(np.array([100.0, -500.0, 400.0]), np.array([100.0, 0.0, 100.0]), up=(0.0, 0.0, 1.0))
    A, B = recipe.endpoints[0][0], recipe.endpoints[1][0]
    one = calibration_sd(T, A, B, budget_calibration(load_cell_config(str(calibrated_cell(tmp_path)))), 25.6,
                         recipe.camera)
    three = calibration_sd(T, A, B, budget_calibration(load_cell_config(str(calibrated_cell(tmp_path, 3.0)))),
                           25.6, recipe.camera)
    assert one > 0 and three == pytest.approx(3 * one, rel=1e-3)
    assert calibration_sd(T, A, B, None, 25.6, recipe.camera) == 0.0
    assert calibration_sd(T, A, B, CalibrationSd(), 25.6, recipe.camera) == 0.0
