"""Frames, rotations, the seed and OpenCV conventions, projection."""
import numpy as np
import pytest

from planner import geometry as g

# seed 000 Tables 1-2: printed poses and viewing vectors (r31, r32, r33)
TABLE_POSES = [
    ((-550, 375, -900, 0, 0, 0), (0, 0, 1)),
    ((-535.33, 397.53, -870.66, 0.11197, 0.41397, 0.2050), (0.414106, -0.158307, 0.896357)),
    ((-1500, 750, -1700, -1.5708, 0, -0.78540), (0.707107, 0, 0.707107)),
    ((-724.74, 206.43, -481.53, -0.0060154, -2.3948, -3.1436), (0.679287, -0.00607215, 0.733847)),
]


@pytest.mark.parametrize("pose,view", TABLE_POSES)
def test_seed_tables_viewing_vectors(pose, view):
    # the angles are printed to 5 significant digits: agreement to ~3e-5 is all they carry
    v = g.viewing_direction_from_seed_angles(*pose[3:])
    np.testing.assert_allclose(v, view, atol=5e-5)


def test_seed_angles_round_trip(rng):
    ang = rng.uniform([-np.pi, -np.pi / 2 + 0.01, -np.pi], [np.pi, np.pi / 2 - 0.01, np.pi], (200, 3))
    R = g.matrix_from_seed_angles(ang[:, 0], ang[:, 1], ang[:, 2])
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    back = np.stack(g.seed_angles_from_matrix(R), -1)
    np.testing.assert_allclose(g.matrix_from_seed_angles(*back.T), R, atol=1e-12)
    np.testing.assert_allclose(back, ang, atol=1e-9)


def test_seed_rotation_is_the_transpose_of_rz_ry_rx():
    phi, theta, psi = 0.3, -0.2, 0.7
    M = g.rz(phi) @ g.ry(theta) @ g.rx(psi)
    np.testing.assert_allclose(g.matrix_from_seed_angles(phi, theta, psi), M.T)


def test_rotvec_round_trip(rng):
    rv = rng.normal(size=(100, 3))
    rv *= (rng.uniform(0, 3.0, (100, 1)) / np.linalg.norm(rv, axis=1, keepdims=True))
    np.testing.assert_allclose(g.rotvec_from_matrix(g.matrix_from_rotvec(rv)), rv, atol=1e-10)


def test_transform_invert_apply(rng):
    T = g.transform(g.matrix_from_rotvec(rng.normal(size=3)), rng.normal(size=3) * 100)
    X = rng.normal(size=(10, 3)) * 50
    np.testing.assert_allclose(g.apply(g.invert(T), g.apply(T, X)), X, atol=1e-10)
    np.testing.assert_allclose(T @ g.invert(T), np.eye(4), atol=1e-12)


def test_seed_pose_and_opencv_agree_on_the_image(rng):
    """u = f C1/(f - C3) of the seed is the inverted OpenCV image: x_cv = -u, y_cv = -v."""
    f = 25.0
    pose = np.array([-550.0, 375.0, -900.0, 0.11, 0.41, 0.2])
    T = g.cam_T_world_from_seed_pose(pose, f)
    R = g.matrix_from_seed_angles(*pose[3:])
    X = np.array([[-300.0, 200.0, 100.0], [-500.0, 450.0, 50.0]])
    C = (R @ (X - pose[:3]).T).T                      # C = R X + d with d = -R t
    u = f * C[:, 0] / (f - C[:, 2])
    v = f * C[:, 1] / (f - C[:, 2])
    xy, z = g.project_cam(g.apply(T, X), f)
    np.testing.assert_allclose(xy[:, 0], -u, rtol=1e-12)
    np.testing.assert_allclose(xy[:, 1], -v, rtol=1e-12)
    np.testing.assert_allclose(z, C[:, 2] - f)
    np.testing.assert_allclose(g.seed_pose_from_cam_T_world(T, f), pose, atol=1e-10)


def test_look_at_points_the_optical_axis():
    T = g.cam_T_world_look_at([100.0, -200.0, 900.0], [0.0, 0.0, 0.0])
    Xc = g.apply(T, np.array([0.0, 0.0, 0.0]))
    np.testing.assert_allclose(Xc[:2], 0.0, atol=1e-9)
    assert Xc[2] == pytest.approx(np.linalg.norm([100, -200, 900]))
    # straight down the z axis (up parallel to the view) still gives a proper rotation
    T2 = g.cam_T_world_look_at([0.0, 0.0, 500.0], [0.0, 0.0, 0.0])
    assert np.linalg.det(T2[:3, :3]) == pytest.approx(1.0)


def test_segment_image_head_on_known_length():
    d = 25.0
    T = g.cam_T_world_look_at([0.0, 0.0, -1000.0], [0.0, 0.0, 0.0], up=(0, -1, 0))
    seg = g.segment_image(T, np.array([-50.0, 0, 0]), np.array([50.0, 0, 0]), d, (0.01, 0.013))
    assert seg["length_mm"] == pytest.approx(100.0 * d / 1000.0)
    assert seg["length_px"] == pytest.approx(250.0)
    assert abs(np.cos(seg["gamma"])) == pytest.approx(1.0)
    assert seg["in_front"]


def test_segment_behind_camera_is_flagged():
    T = g.cam_T_world_look_at([0.0, 0.0, -1000.0], [0.0, 0.0, 0.0])
    seg = g.segment_image(T, np.array([0.0, 0, -2000.0]), np.array([10.0, 0, -2000.0]), 25.0, (0.01, 0.01))
    assert not seg["in_front"]
    assert np.isnan(seg["length_mm"])


def test_thin_lens():
    d = g.image_distance_thin_lens(25.0, 1000.0)
    assert 1 / 25.0 == pytest.approx(1 / 1000.0 + 1 / d)
    assert g.focus_distance_thin_lens(25.0, d) == pytest.approx(1000.0)
    with pytest.raises(ValueError, match="exceed the focal length"):
        g.image_distance_thin_lens(25.0, 20.0)


def test_look_at_image_y_points_against_up():
    """Looking along +y with up = +z: image x is world +x, image y (down) is world -z."""
    T = g.cam_T_world_look_at([0.0, -1000.0, 0.0], [0.0, 0.0, 0.0], up=(0.0, 0.0, 1.0))
    R = T[:3, :3]
    np.testing.assert_allclose(R[0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(R[1], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(R[2], [0, 1, 0], atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
