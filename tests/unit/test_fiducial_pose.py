"""Issue 17 item 5: the camera pose of an image from the fixture's ArUco fiducials
(controller/measure/fiducial_pose.py), its covariance from the reprojection Jacobian checked
against a Monte Carlo of the PnP with new corner noise, the markers drawn by the sim renderer
(sim/fiducial_render.py) and found again, and the cell config's ``fiducials`` section refused
with the field named (drivers/fiducial_schema.py)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import yaml

from controller.measure.fiducial_pose import (Fiducials, back_projected_length, fiducial_pose, length_sd_from_pose,
                                              solve_pose, FiducialPose)
from drivers.cell_config import check_cell_config_dict
from planner.geometry import cam_T_world_look_at
from sim.fiducial_render import draw_markers

SECTION = {"dictionary": "DICT_4X4_50", "markers": [
    {"id": i, "size_mm": 18.0, "pose": [x, y, 0.0, 0.0, 0.0, 0.0]}
    for i, (x, y) in enumerate([(-45.0, -30.0), (45.0, -30.0), (45.0, 30.0), (-45.0, 30.0)])]}
FID = Fiducials.from_section(SECTION)
SIZE = (1024, 768)
K = np.array([[16 / 0.00345, 0.0, 511.5], [0.0, 16 / 0.00345, 383.5], [0.0, 0.0, 1.0]])
T = cam_T_world_look_at(np.array([30.0, -60.0, 560.0]), np.array([0.0, 0.0, 20.0]), up=(0.0, 1.0, 0.0))
A, B = np.array([-30.0, -10.0, 40.0]), np.array([35.0, 15.0, 40.0])     # an entity on a part 40 mm high


def _params(M):
    return np.r_[cv2.Rodrigues(M[:3, :3])[0].ravel(), M[:3, 3]]


def test_the_pnp_covariance_matches_a_monte_carlo_of_new_corner_noise():
    obj = np.concatenate([m.corners_part() for m in FID.markers])
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    uv0 = cv2.projectPoints(obj, rvec, T[:3, 3], K, None)[0].reshape(-1, 2)
    uva, uvb = (cv2.projectPoints(X[None], rvec, T[:3, 3], K, None)[0].ravel() for X in (A, B))
    rng = np.random.default_rng(3)
    sigma = 0.15
    P, L, covs = [], [], []
    for _ in range(400):
        Tm, cov, _, s = solve_pose(obj, uv0 + rng.normal(0, sigma, uv0.shape), K, guess=T)
        P.append(_params(Tm))
        L.append(back_projected_length(uva, uvb, K, Tm, A, B))
        covs.append(cov)
    P = np.array(P)
    mc = np.cov(P.T)
    pred_known = solve_pose(obj, uv0, K, guess=T, sigma_px=sigma)[1]      # the Jacobian at the truth, s = sigma
    ratio = np.sqrt(np.diag(mc) / np.diag(pred_known))
    assert np.all((ratio > 0.85) & (ratio < 1.15)), ratio
    # the residual's own s (sigma unknown) is unbiased on average
    est = np.mean([np.sqrt(np.diag(c)) for c in covs], axis=0)
    assert np.all(np.abs(est / np.sqrt(np.diag(pred_known)) - 1) < 0.1)
    assert np.all(np.abs(P.mean(0) - _params(T)) < 4 * np.sqrt(np.diag(mc) / 400))     # no bias
    # the length's sd from the covariance, against the spread of the lengths back-projected
    pose = FiducialPose(T, pred_known, len(obj), (0, 1, 2, 3), 0.0, sigma)
    sd = length_sd_from_pose(pose, uva, uvb, K, A, B)
    assert sd > 0 and sd == pytest.approx(float(np.std(L, ddof=1)), rel=0.15)
    with pytest.raises(ValueError, match="at least 4"):
        solve_pose(obj[:3], uv0[:3], K)


def test_drawn_markers_are_found_and_give_the_pose_within_its_uncertainty():
    rng = np.random.default_rng(0)
    img = draw_markers(np.full(SIZE[::-1], 110.0), FID, T, K)
    img = np.clip(np.rint(cv2.GaussianBlur(img, (0, 0), 0.6) + rng.normal(0, 1.0, img.shape)), 0, 255).astype(np.uint8)
    guess = T.copy()
    guess[:3, 3] += [0.3, -0.3, 0.5]                                   # the planned pose, off by the arm's error
    p = fiducial_pose(img, FID, K, guess=guess)
    assert p.corners == 16 and p.markers == (0, 1, 2, 3) and p.rms_px < 0.5
    z = (_params(p.cam_T_part) - _params(T)) / np.sqrt(np.diag(p.cov))
    assert np.all(np.abs(z) < 4), z
    # a view with one marker left in it: too few corners, said with the count
    one = Fiducials(FID.dictionary, FID.markers[:1])
    img1 = np.clip(draw_markers(np.full(SIZE[::-1], 110.0), one, T, K), 0, 255).astype(np.uint8)
    with pytest.raises(ValueError, match="4 fiducial corners found"):
        fiducial_pose(img1, FID, K, guess=T)


def test_the_fiducials_section_is_validated_with_the_field_named():
    raw = yaml.safe_load(open("config/cells/sim.yaml"))
    raw["fiducials"] = SECTION
    cfg, errors = check_cell_config_dict(raw, "cell.yaml")
    assert errors == [] and Fiducials.from_section(cfg.raw["fiducials"]).markers[2].corners_part()[0][0] == 36.0
    bad = {"dictionary": "DICT_4X4_50", "markers": [{"id": 3, "size_mm": 18, "pose": [0] * 6},
                                                    {"id": 3, "size_mm": 18, "pose": [0] * 6},
                                                    {"id": 50, "size_mm": 18, "pose": [0] * 6}]}
    for section, field, reason in [
            (bad, "fiducials.markers[1].id", "used by another marker"),
            (bad, "fiducials.markers[2].id", "not in DICT_4X4_50"),
            ({**SECTION, "dictionary": "DICT_9X9_1"}, "fiducials.dictionary", "unknown ArUco dictionary"),
            ({"markers": [{"id": 0, "size_mm": 0, "pose": [0] * 6}]}, "fiducials.markers[0].size_mm", "> 0"),
            ({"markers": []}, "fiducials.markers", "")]:
        raw["fiducials"] = section
        _, errors = check_cell_config_dict(raw, "cell.yaml")
        assert any(e.field == field and reason in e.reason for e in errors), (field, [str(e) for e in errors])
