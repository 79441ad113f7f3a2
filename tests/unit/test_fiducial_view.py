"""Issue 17 item 5, the planner's side (planner/fiducial_view.py, fiducial_assess.py, the budget in
planner/capability.py): the predicted PnP pose uncertainty against the measurement's own (cv2's
Jacobian, controller/measure/fiducial_pose.py, itself checked by Monte Carlo), which markers a pose
can use against what cv2.aruco finds in the rendered image, the geometry checks (a marker behind
the part, seen edge-on, off the sensor, a marker plate in front of an entity), and the budget of an
image-referenced setting (no robot terms, the PnP term, U95 from the error model without the arm)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controller.measure.fiducial_pose import (FiducialPose, Fiducials, detect_markers, length_sd_from_pose,
                                              solve_pose)
from controller.recipe import load_recipe
from planner.calibration_term import CalibrationSd
from planner.capability import entity_record, error_budget
from planner.fiducial_view import (corner_margin, hidden_by_markers, near_markers, pnp_covariance, pnp_length_sd,
                                   setting_pnp_sd, usable_markers)
from planner.geometry import cam_T_world_look_at
from planner.mesh import mesh_from_recipe

RECIPE = load_recipe("config/recipes/stepped_block.yaml")
H = 1.5707963
SECTION = {"dictionary": "DICT_4X4_50", "min_corners": 8, "corner_sd_px": 0.05, "markers": [
    {"id": 0, "size_mm": 25, "pose": [-55, -55, 0, 0, 0, 0]},
    {"id": 1, "size_mm": 25, "pose": [150, -55, 0, 0, 0, 0]},
    {"id": 2, "size_mm": 25, "pose": [355, -55, 0, 0, 0, 0]},
    {"id": 3, "size_mm": 25, "pose": [150, 255, 0, 0, 0, 0]},
    {"id": 4, "size_mm": 25, "pose": [-25, 100, 0, 0, 0, 0]},         # beside the tall end (x 0..150, z 150)
    {"id": 5, "size_mm": 25, "pose": [355, 100, 0, 0, 0, 0]},
    {"id": 6, "size_mm": 25, "pose": [310, 100, 40, 0, H, 0]},         # upright, in front of the x = 300 face
]}
FID = Fiducials.from_section(SECTION)
LAYOUT = FID.layout()
TOP = cam_T_world_look_at(np.array([150.0, 100.0, 900.0]), np.array([150.0, 100.0, 0.0]), up=(0.0, 1.0, 0.0))


def test_the_predicted_pnp_length_sd_is_the_measurements_covariance():
    """At the true pose, sigma given: the planner's sigma^2 (J^T J)^-1 in a camera-frame motion and
    g C g^T give the same length sd as cv2's Jacobian over (rvec, tvec) (fiducial_pose.py), each
    entity; and 3x the corner noise gives 3x the sd."""
    K = RECIPE.camera.intrinsics()
    C = LAYOUT.corners[:6].reshape(-1, 3)
    uv = (C @ TOP[:3, :3].T + TOP[:3, 3])
    uv = np.c_[K[0, 0] * uv[:, 0] / uv[:, 2] + K[0, 2], K[1, 1] * uv[:, 1] / uv[:, 2] + K[1, 2]]
    _, cov_cv, _, _ = solve_pose(C, uv, K, guess=TOP, sigma_px=0.05)
    pose = FiducialPose(TOP, cov_cv, len(C), (0, 1, 2, 3, 4, 5), 0.0, 0.05)
    cov = pnp_covariance(TOP, C, K, 0.05)
    A, B = RECIPE.endpoints
    for j in (0, 1, 4):
        a, b = A[j], B[j]
        Xa, Xb = (TOP[:3, :3] @ X + TOP[:3, 3] for X in (a, b))
        uva, uvb = ([K[0, 0] * X[0] / X[2] + K[0, 2], K[1, 1] * X[1] / X[2] + K[1, 2]] for X in (Xa, Xb))
        want = length_sd_from_pose(pose, uva, uvb, K, a, b)
        got = pnp_length_sd(TOP, a, b, K, cov)
        assert got == pytest.approx(want, rel=0.02)
        assert 1e-4 < got < 0.05
    assert pnp_length_sd(TOP, A[0], B[0], K, pnp_covariance(TOP, C, K, 0.15)) == pytest.approx(
        3 * pnp_length_sd(TOP, A[0], B[0], K, cov), rel=1e-6)


def test_usable_markers_are_the_ones_cv2_aruco_finds_in_the_rendered_image():
    """The top view: the flat markers in the image are usable, the one the tall end hides (4, the
    part's top edge images over it) is not, nor the upright one seen edge-on from above (6); a view
    over the x = 300 face from low down sees the upright one and not the flat ones (grazing).
    The rendered frame (sim/render.py with the markers) shows cv2.aruco exactly the usable ones."""
    from sim.render import Scene, render

    pm = mesh_from_recipe(RECIPE)
    u = usable_markers(TOP, LAYOUT, RECIPE.camera, part=pm)[0]
    assert list(np.flatnonzero(u)) == [0, 1, 2, 3, 5]
    side = cam_T_world_look_at(np.array([700.0, 100.0, 60.0]), np.array([300.0, 100.0, 40.0]), up=(0.0, 0.0, 1.0))
    assert list(np.flatnonzero(usable_markers(side, LAYOUT, RECIPE.camera, part=pm)[0])) == [6]
    assert corner_margin(np.array([u]), LAYOUT)[0] == pytest.approx((8 - 20) / 8)
    scene = Scene(np.asarray(pm.mesh.vertices), np.asarray(pm.mesh.faces))
    res = render(scene, RECIPE.camera, TOP, focus_distance_mm=820.0, f_number=8.0, exposure_us=2000,
                 rng=np.random.default_rng(0), fiducials=FID)
    assert sorted(detect_markers(res.image, FID)) == [0, 1, 2, 3, 5]


def test_markers_that_hide_or_crowd_an_entity_are_caught():
    """An upright marker standing in front of the x = 300 face hides e7 (x = 300, y = 0) from a
    camera behind it in line, not from above; a flat marker next to an edge in the image crowds it."""
    A, B = RECIPE.endpoints
    j7 = [e.name for e in RECIPE.entities].index("e7")
    sec = dict(SECTION, markers=[{"id": 0, "size_mm": 25, "pose": [340, 0, 40, 0, H, 0]}])
    lay = Fiducials.from_section(sec).layout()
    front = cam_T_world_look_at(np.array([700.0, 0.0, 40.0]), np.array([300.0, 0.0, 40.0]), up=(0.0, 0.0, 1.0))
    assert hidden_by_markers(front, lay, A, B)[0, j7]
    assert not hidden_by_markers(TOP, lay, A, B)[0, j7]
    close = dict(SECTION, markers=[{"id": 0, "size_mm": 25, "pose": [320, 100, 0, 0, 0, 0]}])
    crowd = near_markers(TOP, Fiducials.from_section(close).layout(), A, B, RECIPE.camera, 20.0)[0]
    j5 = [e.name for e in RECIPE.entities].index("e5")         # e5: the edge x = 300, z = 75
    assert crowd[j5] and not crowd[[e.name for e in RECIPE.entities].index("e1")]


def test_an_image_referenced_budget_has_the_pnp_term_in_place_of_the_arms():
    """With the cell's fiducials in the budget's calibration object: robot terms 0, fiducial_pose
    the PnP length sd (setting_pnp_sd), independent (a new image each look); U95 from the error model
    without the arm combined with it, so a recipe with a 10x arm error gets the same U95."""
    j = 0
    cal = CalibrationSd(fiducials=LAYOUT)
    bud = error_budget(TOP, RECIPE, j, calibration=cal)
    plain = error_budget(TOP, RECIPE, j)
    assert plain["robot_systematic"] > 0 and bud["robot_systematic"] == 0 and bud["robot_repeatability"] == 0
    _, sd = setting_pnp_sd(TOP, RECIPE.endpoints[0][j], RECIPE.endpoints[1][j], LAYOUT, RECIPE.camera,
                           part=mesh_from_recipe(RECIPE))
    assert bud["fiducial_pose"] == pytest.approx(float(sd[0])) and bud["fiducial_pose"] > 0
    assert "fiducial_pose" not in plain
    rec = entity_record(TOP, RECIPE, j, 0.99, 0.0, setting=0, calibration=cal)
    pe = RECIPE.pose_error
    arm10 = dataclasses.replace(RECIPE, pose_error=type(pe)(tuple(100 * v for v in pe.translation_var_mm2),
                                                            tuple(100 * v for v in pe.rotation_var_rad2)))
    rec10 = entity_record(TOP, arm10, j, 0.99, 0.0, setting=0, calibration=cal)
    assert rec10["u95_mm"] == pytest.approx(rec["u95_mm"], rel=1e-9)
    assert entity_record(TOP, arm10, j, 0.99, 0.0, setting=0)["u95_mm"] > 1.5 * rec["u95_mm"]
    assert rec["independent_sd_mm"] >= bud["fiducial_pose"]
