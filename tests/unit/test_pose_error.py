"""sim.pose_error: seed 000 eqs. (2)-(3) positioning error, checked independently."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from sim.pose_error import (PoseErrorModel, apply_differential, differential_from_poses,
                            differential_matrix, matrix_from_rotvec, perturb_pose,
                            rigid_from_differential, rotvec_from_matrix)


def _random_pose(rng) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    t[:3, 3] = rng.uniform(-500, 500, 3)
    return t


def test_differential_matrix_is_seed_000_eq_2():
    dx, dy, dz, dpsi, dth, dphi = 1.0, 2.0, 3.0, 0.1, 0.2, 0.3
    expected = np.array([[0, -dphi, dth, dx], [dphi, 0, -dpsi, dy], [-dth, dpsi, 0, dz], [0, 0, 0, 0]])
    np.testing.assert_array_equal(differential_matrix([dx, dy, dz, dpsi, dth, dphi]), expected)


def test_rigid_motion_equals_i_plus_delta_to_first_order(rng):
    d = rng.standard_normal(6)
    res = []
    for eps in (1e-2, 1e-3, 1e-4):
        r = rigid_from_differential(eps * d) - np.eye(4) - differential_matrix(eps * d)
        res.append(np.abs(r).max())
        # exactly rigid
        rot = rigid_from_differential(eps * d)[:3, :3]
        np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-14)
    # the residual is second order: /100 when eps /10
    assert res[1] / res[0] == pytest.approx(0.01, rel=0.05)
    assert res[2] / res[1] == pytest.approx(0.01, rel=0.05)


def test_rotvec_conversions_match_scipy(rng):
    for angle in (0.0, 1e-9, 1e-4, 0.5, 2.5, np.pi - 1e-7, np.pi):
        for _ in range(50):
            axis = rng.standard_normal(3)
            w = axis / np.linalg.norm(axis) * angle
            m = Rotation.from_rotvec(w).as_matrix()
            np.testing.assert_allclose(matrix_from_rotvec(w), m, atol=1e-14)
            back = Rotation.from_rotvec(rotvec_from_matrix(m)).as_matrix()
            np.testing.assert_allclose(back, m, atol=1e-12)
    # vectorised
    ws = rng.standard_normal((10, 3))
    np.testing.assert_allclose(matrix_from_rotvec(ws), Rotation.from_rotvec(ws).as_matrix(), atol=1e-14)


def test_apply_and_recover_differential_round_trip(rng):
    tcp_T_cam = _random_pose(rng)
    tcp_T_cam[:3, 3] = [30.0, -10.0, 80.0]
    for frame in (None, tcp_T_cam):
        for _ in range(20):
            pose = _random_pose(rng)
            d = rng.standard_normal(6) * [0.5, 0.5, 0.5, 0.01, 0.01, 0.01]
            reached = apply_differential(pose, d, frame)
            np.testing.assert_allclose(differential_from_poses(pose, reached, frame), d, atol=1e-10)


def test_perturbed_camera_projects_as_seed_000_eq_6(rng):
    """Independent check: the image of a world point seen from the perturbed camera equals
    seed 000 eq. (6) (first order in the differential), with a second-order residual."""
    f = 25.0
    # seed convention: camera looks along +C3, visible points have C3 > f
    world_T_cam = np.eye(4)
    world_T_cam[:3, :3] = Rotation.from_euler("zyx", [0.3, -0.2, 0.1]).as_matrix()
    world_T_cam[:3, 3] = [10.0, -20.0, 5.0]
    cam_T_world = np.linalg.inv(world_T_cam)
    x_world = world_T_cam @ np.array([3.0, -2.0, 400.0, 1.0])      # a point 400 mm in front
    d_unit = rng.standard_normal(6) * [1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3]
    residual = []
    for eps in (1e-1, 1e-2):
        d = eps * d_unit
        dx, dy, dz, dpsi, dth, dphi = d
        c1, c2, c3 = (cam_T_world @ x_world)[:3]
        u_eq6 = f * (c1 + c3 * dth - c2 * dphi + dx) / (f - (c3 + c2 * dpsi - c1 * dth + dz))
        v_eq6 = f * (c2 + c1 * dphi - c3 * dpsi + dy) / (f - (c3 + c2 * dpsi - c1 * dth + dz))
        reached = apply_differential(world_T_cam, d)         # base_T_cam'
        cp = np.linalg.inv(reached) @ x_world
        u, v = f * cp[0] / (f - cp[2]), f * cp[1] / (f - cp[2])
        u0 = f * c1 / (f - c3)
        assert abs(u_eq6 - u0) > 1e3 * abs(u - u_eq6)         # eq. (6) captures the effect
        residual.append(max(abs(u - u_eq6), abs(v - v_eq6)))
    assert residual[1] / residual[0] == pytest.approx(0.01, rel=0.2)


def test_sampled_statistics_match_the_variances():
    model = PoseErrorModel(translation_var=(0.03, 0.01, 0.05), rotation_var=(3e-4, 1e-4, 2e-4))
    n = 20000
    d = model.sample(np.random.default_rng(5), n)
    assert d.shape == (n, 6)
    var = np.r_[model.translation_var, model.rotation_var]
    chi = (n - 1) * d.var(axis=0, ddof=1) / var
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], n - 1)
    assert np.all((chi > lo) & (chi < hi))
    assert np.all(np.abs(d.mean(axis=0)) < 4 * np.sqrt(var / n))
    corr = np.corrcoef(d.T) - np.eye(6)
    assert np.abs(corr).max() < 4 / np.sqrt(n)


def test_perturb_pose_is_reproducible_and_zero_model_is_exact():
    pose = np.eye(4)
    pose[:3, 3] = [100.0, 200.0, 300.0]
    m = PoseErrorModel.from_sd(0.2, 0.001)
    a, da = perturb_pose(pose, m, np.random.default_rng(3))
    b, db = perturb_pose(pose, m, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(da, db)
    assert not np.allclose(a, pose)
    z, dz = perturb_pose(pose, PoseErrorModel(), np.random.default_rng(3))
    np.testing.assert_array_equal(z, pose)
    assert not dz.any()


@pytest.mark.parametrize("kw, match", [
    (dict(translation_var=(-1, 0, 0)), "translation_var must be finite and >= 0"),
    (dict(rotation_var=(0, float("nan"), 0)), "rotation_var must be finite and >= 0"),
    (dict(translation_var=(1, 2)), "translation_var must be a scalar or 3"),
])
def test_bad_model_parameters_name_the_field(kw, match):
    with pytest.raises(ValueError, match=match):
        PoseErrorModel(**kw)


def test_sample_requires_a_generator():
    with pytest.raises(TypeError):
        PoseErrorModel.from_sd(1.0, 0.0).sample(42)
