"""The error budget's calibration term (planner/calibration_term.py): the sd of an entity's
length from the calibration's sd, by a Jacobian of the back-projected length, checked against
a Monte Carlo of the measurement's own path (OpenCV undistortion, controller back-projection)
with the intrinsics drawn from their sd."""
from __future__ import annotations

import datetime as dt
import math

import cv2
import numpy as np
import pytest

from controller.measure.edges import back_project_to_line
from drivers.cell_records import CameraCalibration
from planner.calibration_term import calibration_length_sd
from planner.camera import CameraModel
from planner.geometry import cam_T_world_look_at

CAM = CameraModel((0.00345, 0.00345), 2448, 2048, 16.0)
K0 = CAM.intrinsics()
SD = {"fx": 3.0, "fy": 3.0, "cx": 4.0, "cy": 3.5, "k1": 0.003, "k2": 0.03, "p1": 1e-4, "p2": 1e-4}
CAL = CameraCalibration(K0[0, 0], K0[1, 1], K0[0, 2] + 3, K0[1, 2] - 2, (-0.3, 0.5, 5e-4, -3e-4, 0.0), 2448, 2048,
                        math.inf, dt.datetime(2026, 12, 1, tzinfo=dt.timezone.utc), sd=SD)
A, B = np.array([20.0, 30.0, 150.0]), np.array([170.0, 60.0, 150.0])
T = cam_T_world_look_at(np.array([60.0, 20.0, 700.0]), np.array([90.0, 60.0, 150.0]), up=(0.0, 1.0, 0.0))
NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")


def _mc_length_sd(d: float, n: int = 3000, seed: int = 0) -> float:
    s = d / CAM.focal_length_mm
    th0 = np.array([CAL.fx_px * s, CAL.fy_px * s, CAL.cx_px, CAL.cy_px, *CAL.distortion[:4]])
    sd = np.array([SD[k] for k in NAMES]) * np.array([s, s, 1, 1, 1, 1, 1, 1])

    def K_of(th):
        return np.array([[th[0], 0, th[2]], [0, th[1], th[3]], [0, 0, 1.0]])

    rvec, _ = cv2.Rodrigues(T[:3, :3])
    uv, _ = cv2.projectPoints(np.array([A, B]), rvec, T[:3, 3], K_of(th0), np.r_[th0[4:], 0.0])
    rng = np.random.default_rng(seed)
    L = []
    for th in th0 + rng.normal(size=(n, 8)) * sd:
        K = K_of(th)
        und = cv2.undistortPoints(uv, K, np.r_[th[4:], 0.0], P=K,
                                  criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12)).reshape(2, 2)
        Xa, _ = back_project_to_line(und[0], K, T, A, B)
        Xb, _ = back_project_to_line(und[1], K, T, A, B)
        L.append(np.linalg.norm(Xb - Xa))
    assert abs(np.mean(L) - np.linalg.norm(B - A)) < 0.05 * np.std(L) + 1e-9 * 150   # unbiased at the truth
    return float(np.std(L))


@pytest.mark.parametrize("d", [16.0, 16.4])
def test_the_calibration_term_matches_a_monte_carlo_of_the_measurement(d):
    got = calibration_length_sd(T, A, B, CAL, d, CAM.focal_length_mm)
    mc = _mc_length_sd(d)
    assert got == pytest.approx(mc, rel=0.08), (got, mc)
    assert 1e-3 < got < 1.0                                   # these sd move a 150 mm edge by ~0.01-0.1 mm


def test_each_parameter_counts_and_none_means_nothing():
    full = calibration_length_sd(T, A, B, CAL, 16.0, 16.0)
    parts = []
    for k in SD:
        one = CameraCalibration(**{**CAL.__dict__, "sd": {k: SD[k]}})
        parts.append(calibration_length_sd(T, A, B, one, 16.0, 16.0))
    assert all(p > 0 for p in parts) and math.sqrt(sum(p * p for p in parts)) == pytest.approx(full, rel=1e-6)
    assert calibration_length_sd(T, A, B, CameraCalibration(**{**CAL.__dict__, "sd": {}}), 16.0, 16.0) == 0.0
    behind = np.diag([1.0, 1.0, 1.0, 1.0])                  # the part at z <= 0: behind the camera
    assert math.isnan(calibration_length_sd(behind, A - [0, 0, 300], B - [0, 0, 300], CAL, 16.0, 16.0))


def test_the_budget_carries_the_term():
    from planner.capability import error_budget, split
    from controller.recipe import load_recipe

    r = load_recipe("config/recipes/stepped_block.yaml")
    Tp = cam_T_world_look_at(np.array([75.0, 100.0, 800.0]), np.array([75.0, 100.0, 150.0]), up=(0.0, 1.0, 0.0))
    nominal = error_budget(Tp, r, 0)
    cal = error_budget(Tp, r, 0, calibration=CAL, image_distance_mm=16.4)
    Aj, Bj = r.endpoints[0][0], r.endpoints[1][0]
    assert nominal["calibration"] == 0.0
    assert cal["calibration"] == pytest.approx(calibration_length_sd(Tp, Aj, Bj, CAL, 16.4, 16.0))
    assert cal["calibration"] > 0 and split(cal)[1] > split(nominal)[1]       # a shared term: the same on a re-look
    assert {**cal, "calibration": 0.0} == nominal
