"""common/transforms.py against independent computations: Rodrigues' formula written out,
scipy's Rotation, the elementary rotations from their action on the axes, np.linalg.inv,
round trips, and rotation vectors near pi."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from common import transforms as tf


def rodrigues(w):
    """R = I + sin(a) K + (1 - cos(a)) K^2 for one rotation vector w = a k (independent)."""
    w = np.asarray(w, float)
    a = float(np.linalg.norm(w))
    if a == 0.0:
        return np.eye(3)
    k = w / a
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


def _rotvecs(rng, n=200):
    """Random rotation vectors with angles over [0, pi], plus tiny and near-pi ones."""
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = np.concatenate([rng.uniform(0, np.pi, n - 8), [0.0, 1e-12, 1e-7, 1e-4,
                                                          np.pi - 1e-4, np.pi - 1e-7, np.pi - 1e-10, np.pi]])
    return axis * ang[:, None]


def test_matrix_from_rotvec_is_rodrigues(rng):
    w = _rotvecs(rng)
    R = tf.matrix_from_rotvec(w)
    assert R.shape == (len(w), 3, 3)
    np.testing.assert_allclose(R, np.stack([rodrigues(v) for v in w]), atol=1e-14)
    # a proper rotation
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)


def test_rotvec_round_trip_including_near_pi(rng):
    w = _rotvecs(rng)
    back = tf.rotvec_from_matrix(np.stack([rodrigues(v) for v in w]))
    ang = np.linalg.norm(back, axis=1)
    assert np.all(ang <= np.pi + 1e-12)
    # same rotation (near pi the vector may flip sign: w and -w are both rotations by pi)
    np.testing.assert_allclose(np.stack([rodrigues(v) for v in back]), tf.matrix_from_rotvec(w), atol=1e-12)
    away = np.linalg.norm(w, axis=1) < np.pi - 1e-6
    np.testing.assert_allclose(back[away], w[away], atol=1e-10)
    near = ~away
    np.testing.assert_allclose(np.abs(np.sum(back[near] * w[near], axis=1)),
                               np.linalg.norm(w[near], axis=1) ** 2, rtol=1e-6)


def test_shapes_broadcast(rng):
    w = rng.normal(size=(2, 5, 3))
    R = tf.matrix_from_rotvec(w)
    assert R.shape == (2, 5, 3, 3)
    assert tf.rotvec_from_matrix(R).shape == (2, 5, 3)
    assert tf.matrix_from_rotvec(w[0, 0]).shape == (3, 3)
    assert tf.rotvec_from_matrix(R[0, 0]).shape == (3,)
    T = tf.transform(R, rng.normal(size=(2, 5, 3)))
    assert tf.invert(T).shape == (2, 5, 4, 4) and tf.pose6_from_matrix(T).shape == (2, 5, 6)
    t, r = tf.pose_distance(T, T[:, ::-1])
    assert t.shape == r.shape == (2, 5)


def test_elementary_rotations_turn_the_axes():
    ex, ey, ez = np.eye(3)
    np.testing.assert_allclose(tf.rx(np.pi / 2) @ ey, ez, atol=1e-15)
    np.testing.assert_allclose(tf.ry(np.pi / 2) @ ez, ex, atol=1e-15)
    np.testing.assert_allclose(tf.rz(np.pi / 2) @ ex, ey, atol=1e-15)
    for f, axis in ((tf.rx, ex), (tf.ry, ey), (tf.rz, ez)):
        for a in (-2.0, 0.3, 3.0):
            np.testing.assert_allclose(f(a), rodrigues(a * axis), atol=1e-15)
    assert tf.rz(np.zeros((4, 2))).shape == (4, 2, 3, 3)


def test_rotation_about_any_axis_length(rng):
    axis = rng.normal(size=3) * 7.0
    np.testing.assert_allclose(tf.rotation_about(axis, 0.8), rodrigues(0.8 * axis / np.linalg.norm(axis)),
                               atol=1e-15)


def test_seed_angles_are_rz_ry_rx_transposed(rng):
    """R = (Rz(phi) Ry(theta) Rx(psi))^T, the elementary matrices written out here."""
    def Rz(a):
        return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    def Ry(a):
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    def Rx(a):
        return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

    ang = rng.uniform([-np.pi, -np.pi / 2, -np.pi], [np.pi, np.pi / 2, np.pi], (100, 3))
    R = tf.matrix_from_seed_angles(ang[:, 0], ang[:, 1], ang[:, 2])
    want = np.stack([(Rz(p) @ Ry(t) @ Rx(s)).T for p, t, s in ang])
    np.testing.assert_allclose(R, want, atol=1e-14)
    # seed 000 Table 1: pose (0.11197, 0.41397, 0.2050) views along (0.414106, -0.158307, 0.896357)
    np.testing.assert_allclose(tf.matrix_from_seed_angles(0.11197, 0.41397, 0.2050)[2],
                               [0.414106, -0.158307, 0.896357], atol=5e-5)
    back = np.stack(tf.seed_angles_from_matrix(R), -1)
    np.testing.assert_allclose(back, ang, atol=1e-9)
    assert tf.matrix_from_seed_angles(0.1, np.zeros((3, 4)), 0.2).shape == (3, 4, 3, 3)


@pytest.mark.parametrize("theta", [np.pi / 2, -np.pi / 2])
def test_seed_angles_at_gimbal_lock(theta):
    R = tf.matrix_from_seed_angles(0.3, theta, 0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                     # scipy's gimbal-lock warning is handled
        phi, th, psi = tf.seed_angles_from_matrix(R)
    assert psi == 0.0 and th == pytest.approx(theta, abs=1e-7)
    np.testing.assert_allclose(tf.matrix_from_seed_angles(phi, th, psi), R, atol=1e-12)


def test_rigid_inverse_and_apply(rng):
    R = tf.matrix_from_rotvec(_rotvecs(rng, 50))
    T = tf.transform(R, rng.normal(size=(50, 3)) * 300)
    np.testing.assert_allclose(tf.invert(T), np.linalg.inv(T), atol=1e-12)
    X = rng.normal(size=(50, 3)) * 100
    np.testing.assert_allclose(tf.apply(T, X), np.einsum("nij,nj->ni", R, X) + T[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(tf.apply(tf.invert(T), tf.apply(T, X)), X, atol=1e-10)


def test_pose6_round_trip(rng):
    w = _rotvecs(rng, 60)
    away = np.linalg.norm(w, axis=1) < np.pi - 1e-6
    p = np.concatenate([rng.normal(size=(60, 3)) * 500, w], axis=1)
    T = tf.matrix_from_pose6(p)
    np.testing.assert_allclose(T[:, :3, :3], np.stack([rodrigues(v) for v in w]), atol=1e-14)
    np.testing.assert_allclose(T[:, :3, 3], p[:, :3])
    np.testing.assert_allclose(T[:, 3], np.broadcast_to([0, 0, 0, 1.0], (60, 4)))
    back = tf.pose6_from_matrix(T)
    np.testing.assert_allclose(back[away], p[away], atol=1e-10)
    np.testing.assert_allclose(tf.matrix_from_pose6(back), T, atol=1e-12)


def test_pose_distance(rng):
    a = tf.matrix_from_pose6([10.0, 20.0, 30.0, 0.2, -0.1, 0.3])
    for ang in (0.0, 1e-9, 1e-4, 0.01, 2.0, np.pi - 1e-6, np.pi):
        axis = rng.normal(size=3)
        d = tf.transform(rodrigues(ang * axis / np.linalg.norm(axis)), [0.3, 0.4, 0.0])
        t, r = tf.pose_distance(a, a @ d)
        assert isinstance(t, float) and isinstance(r, float)
        assert t == pytest.approx(float(np.linalg.norm(a[:3, :3] @ [0.3, 0.4, 0.0])))
        assert r == pytest.approx(ang, abs=1e-12)
        t2, r2 = tf.pose_distance(a @ d, a)                  # symmetric
        assert t2 == pytest.approx(t) and r2 == pytest.approx(r, abs=1e-12)


def test_the_driver_and_emulator_side_never_load_scipy_spatial():
    """scipy.spatial takes ~1 s to import (3-4 s on a loaded machine): the RTDE driver's host
    process and the UR emulator convert poses with common.transforms without loading it."""
    import subprocess
    import sys
    code = ("import sys, numpy as np, common.transforms as tf, drivers.ur_rtde_session as s, sim.pose_error; "
            "T = tf.matrix_from_pose6([1.0, 2.0, 3.0, 0.1, 3.1, 0.2]); "
            "s.matrix_from_pose_vector(s.pose_vector_from_matrix(T)); tf.pose_distance(T, T); "
            "assert 'scipy.spatial' not in sys.modules, 'loaded'")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_against_scipy_rotation(rng):
    """The numpy conversions agree with scipy's Rotation (an independent implementation),
    batched, including angles near 0 and pi and products of many rotations."""
    from scipy.spatial.transform import Rotation
    w = _rotvecs(rng, 400)
    np.testing.assert_allclose(tf.matrix_from_rotvec(w), Rotation.from_rotvec(w).as_matrix(), atol=1e-15)
    R = tf.matrix_from_rotvec(w) @ tf.matrix_from_rotvec(rng.normal(size=(400, 3)))
    mine, ref = tf.rotvec_from_matrix(R), Rotation.from_matrix(R).as_rotvec()
    # equal up to the sign ambiguity at exactly pi
    same = np.all(np.isclose(mine, ref, rtol=0, atol=1e-12), axis=1)
    flip = np.all(np.isclose(mine, -ref, rtol=0, atol=1e-12), axis=1) & (np.linalg.norm(ref, axis=1) > np.pi - 1e-9)
    assert np.all(same | flip)
    A = tf.matrix_from_rotvec(rng.normal(size=(400, 3)))
    np.testing.assert_allclose(tf.rotation_angle(A, R), (Rotation.from_matrix(A).inv() * Rotation.from_matrix(R))
                               .magnitude(), atol=1e-12)
