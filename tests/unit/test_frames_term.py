"""The hand-eye and fixture sd's share of an entity's length sd (planner/calibration_term.py
frames_length_sd) against a Monte Carlo of the same back-projection with drawn frame errors."""
from __future__ import annotations

import math

import numpy as np
import pytest

from common.transforms import invert, matrix_from_pose6
from planner.calibration_term import _back_projected_length, _project, frames_length_sd, perturbed_pose

K = np.array([[2600.0, 0.0, 255.5], [0.0, 2000.0, 239.5], [0.0, 0.0, 1.0]])
THETA = np.array([2600.0, 2000.0, 255.5, 239.5, 0, 0, 0, 0, 0])
SD_X = np.array([0.09, 0.09, 0.12, 1.4e-4, 1.3e-4, 1.9e-4])     # the sim cell's hand-eye sd (mm, rad)
SD_Y = np.array([0.04, 0.05, 0.08, 1.4e-4, 1.2e-4, 1.8e-4])


@pytest.mark.parametrize("tilt", [0.0, 0.5])
def test_the_linearised_sd_matches_a_monte_carlo(tilt):
    cam_T_part = invert(matrix_from_pose6([40.0, 0.0, 600.0, math.pi + tilt, 0.0, 0.0]))
    A, B = np.array([0.0, 0.0, 0.0]), np.array([80.0, 0.0, 0.0])
    sd = frames_length_sd(cam_T_part, A, B, K, SD_X, SD_Y)
    rng = np.random.default_rng(0)
    uv_a, uv_b = _project(THETA, cam_T_part, A), _project(THETA, cam_T_part, B)
    L = [_back_projected_length(THETA, perturbed_pose(cam_T_part, rng.normal(0, SD_X), rng.normal(0, SD_Y)),
                                uv_a, uv_b, A, B) for _ in range(3000)]
    mc = float(np.std(L, ddof=1))
    assert 0 < sd and mc == pytest.approx(sd, rel=0.1)
    assert abs(np.mean(L) - 80.0) < 4 * mc / math.sqrt(3000) + 1e-4     # no first-order bias
    # no frame sd, no term; a frame sd ten times larger, a term ten times larger
    assert frames_length_sd(cam_T_part, A, B, K, np.zeros(6), np.zeros(6)) == 0.0
    assert frames_length_sd(cam_T_part, A, B, K, 10 * SD_X, 10 * SD_Y) == pytest.approx(10 * sd, rel=1e-3)


def test_an_endpoint_behind_the_camera_gives_nan():
    cam_T_part = matrix_from_pose6([0, 0, -10.0, 0, 0, 0])
    assert math.isnan(frames_length_sd(cam_T_part, np.zeros(3), np.array([50.0, 0, 0]), K, SD_X, SD_Y))
