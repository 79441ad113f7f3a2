"""Hand-eye and fixture calibration (controller/calibrate/hand_eye.py): the solver against a known
truth with synthetic views, its bootstrap sd against a Monte Carlo of the calibration itself
(repeat with new noise), and the refusals (too few views, a degenerate pose set)."""
from __future__ import annotations

import numpy as np
import pytest

from common.transforms import invert, matrix_from_pose6
from controller.calibrate.hand_eye import (HAND_EYE_METHODS, HandEyeLimits, HandEyeRefused, calibrate_hand_eye,
                                           check_pose_set, local_deviation, orientation_spread_deg)
from controller.calibrate.hand_eye_poses import plan_hand_eye_poses

X_TRUE = matrix_from_pose6([1.5, -2.0, 63.0, 0.02, -0.015, 0.03])              # tcp_T_cam
Y_TRUE = matrix_from_pose6([-132.0, -488.0, 1.0, np.pi + 0.01, 0.012, -0.02])  # base_T_target
CORNERS = np.array([[0, 0, 0], [90, 0, 0], [90, 70, 0], [0, 70, 0]], float)
CENTRE = np.array([45.0, 35.0, 0.0])


def _views(rng, n=15, sd_mm=0.05, sd_rad=1e-4, poses=None):
    """Reported flange poses (planned from the nominal frames) and the target poses a camera at the
    true hand-eye sees, the arm displaced by a random error the robot does not report."""
    poses = poses or plan_hand_eye_poses(matrix_from_pose6([-130, -490, 0, np.pi, 0, 0]),
                                         matrix_from_pose6([0, 0, 60, 0, 0, 0]), CENTRE, 580.0, n)
    cams = []
    for B in poses:
        d = np.r_[rng.normal(0, sd_mm, 3), rng.normal(0, sd_rad, 3)]
        cams.append(invert(B @ matrix_from_pose6(d) @ X_TRUE) @ Y_TRUE)
    return poses, cams


def test_every_method_recovers_the_truth_and_the_most_consistent_is_used():
    poses, cams = _views(np.random.default_rng(1))
    res = calibrate_hand_eye(poses, cams, CORNERS, limits=HandEyeLimits(bootstrap=50))
    assert set(res.consistency_mm) == set(HAND_EYE_METHODS) | {"SHAH", "LI"}
    assert res.consistency_mm[res.hand_eye_method] == min(res.consistency_mm[m] for m in HAND_EYE_METHODS)
    ex, ey = local_deviation(res.tcp_T_cam, X_TRUE), local_deviation(res.base_T_target, Y_TRUE)
    assert np.all(np.abs(ex[:3]) < 0.5) and np.all(np.abs(ex[3:]) < 1e-3), ex
    assert np.all(np.abs(ey[:3]) < 0.3) and np.all(np.abs(ey[3:]) < 1e-3), ey
    # the robot-world solver's own hand-eye agrees with calibrateHandEye's
    assert np.all(np.abs(local_deviation(res.tcp_T_cam, res.robot_world_tcp_T_cam)[:3]) < 0.5)
    assert res.residual_mm.shape == (15,) and 0.02 < np.sqrt(np.mean(res.residual_mm ** 2)) < 0.3


def test_bootstrap_sd_matches_a_monte_carlo_of_the_calibration():
    """The same poses, 25 new noise draws: the spread of the estimates against the mean reported
    (bootstrap) sd, per component of tcp_T_cam and base_T_target; and each estimate within 3 of its own
    sd in at least 95 % of the cases (the Monte Carlo is the independent check)."""
    rng = np.random.default_rng(5)
    ex, ey, sx, sy = [], [], [], []
    for _ in range(25):
        poses, cams = _views(rng)
        r = calibrate_hand_eye(poses, cams, CORNERS, limits=HandEyeLimits(bootstrap=40), seed=int(rng.integers(1e6)))
        ex.append(local_deviation(r.tcp_T_cam, X_TRUE))
        ey.append(local_deviation(r.base_T_target, Y_TRUE))
        sx.append(r.tcp_T_cam_sd)
        sy.append(r.base_T_target_sd)
    for e, s in ((np.array(ex), np.array(sx)), (np.array(ey), np.array(sy))):
        ratio = e.std(axis=0, ddof=1) / s.mean(axis=0)
        print("MC sd / bootstrap sd", np.round(ratio, 2))
        assert np.all((ratio > 0.6) & (ratio < 1.6)), ratio
        assert np.mean(np.abs(e / s) < 3.0) >= 0.95


def test_a_degenerate_pose_set_is_refused_with_the_reason():
    """All rotations about the flange's z axis (the camera only turned about its optical axis)."""
    base = matrix_from_pose6([-85, -525, 640, np.pi, 0, 0])
    poses = [base @ matrix_from_pose6([0, 0, 0, 0, 0, a]) for a in np.linspace(-1.0, 1.0, 12)]
    assert orientation_spread_deg(poses)[1] < 0.01
    with pytest.raises(HandEyeRefused, match="degenerate pose set.*two axes"):
        check_pose_set(poses)
    _, cams = _views(np.random.default_rng(2), poses=poses)
    with pytest.raises(HandEyeRefused, match="degenerate"):
        calibrate_hand_eye(poses, cams, CORNERS)


def test_too_few_views_are_refused():
    poses, cams = _views(np.random.default_rng(3), n=5)
    with pytest.raises(HandEyeRefused, match="5 views with the target found \\(need >= 8\\)"):
        calibrate_hand_eye(poses, cams, CORNERS)


def test_the_planned_poses_look_at_the_target_and_spread_about_three_axes():
    Y = matrix_from_pose6([-130, -490, 0, np.pi, 0, 0])
    X = matrix_from_pose6([0, 0, 60, 0, 0, 0])
    poses = plan_hand_eye_poses(Y, X, CENTRE, 580.0, 15)
    spread = orientation_spread_deg(poses)
    assert spread[1] > 10 and spread[2] > 5
    centre_base = (Y @ np.r_[CENTRE, 1.0])[:3]
    for B in poses:
        C = B @ X
        to_centre = centre_base - C[:3, 3]
        dist = np.linalg.norm(to_centre)
        assert 0.85 * 580 < dist < 1.15 * 580
        assert np.linalg.norm(np.cross(C[:3, 2], to_centre / dist)) < 1e-9 and C[:3, 2] @ to_centre > 0   # on axis


def test_planned_poses_out_of_reach_come_nearer_or_are_replaced():
    """The sim cell's arm (its inverse kinematics, as the planner checks settings) refused 3 of the 15
    planned views; they are moved nearer the target, else replaced by the next of the sequence, before
    anything moves: every pose reachable, as many as asked, still spread about three axes."""
    from common.charuco import load_target
    from controller.calibrate.hand_eye_run import DEFAULT_FIXTURE_T_TARGET, PoseSpec, arm_reaches, planned_poses
    from drivers.cell_config import load_cell_config

    cfg = load_cell_config("config/cells/sim.yaml")
    reach = arm_reaches(cfg)
    target = load_target("config/targets/charuco_9x7_10mm.yaml")
    F = matrix_from_pose6(DEFAULT_FIXTURE_T_TARGET)
    Y, X = matrix_from_pose6(cfg.base_T_part) @ F, matrix_from_pose6(cfg.tcp_T_cam)
    centre = np.r_[np.asarray(target.size_mm) / 2.0, 0.0]
    poses, d = planned_poses(cfg, target, F, PoseSpec(15))
    unchecked = plan_hand_eye_poses(Y, X, centre, d, 15)
    assert sum(not reach(p) for p in unchecked) >= 2                 # what the check is for
    assert len(poses) == 15 and all(reach(p) for p in poses)
    spread = orientation_spread_deg(poses)
    assert spread[1] > 10 and spread[2] > 5
    # a reach that takes nothing farther than the plain standoff: the far views come nearer
    centre_base = (Y @ np.r_[centre, 1.0])[:3]

    def dist(B):
        return float(np.linalg.norm((B @ X)[:3, 3] - centre_base))

    near = plan_hand_eye_poses(Y, X, centre, d, 15, reachable=lambda B: dist(B) < 1.01 * d)
    assert len(near) == 15 and max(dist(B) for B in near) < 1.01 * d
    assert plan_hand_eye_poses(Y, X, centre, d, 15, reachable=lambda B: False) == []
