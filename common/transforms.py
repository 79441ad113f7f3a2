"""Rotations and rigid transforms, the one implementation every layer uses.

Conventions:

- ``a_T_b`` is a 4x4 homogeneous rigid transform mapping coordinates in frame b to
  frame a; ``a_R_b`` its (3, 3) rotation. Units are whatever the caller uses
  (the planner and the cell config: mm; UR's wire form: m -- see drivers/ur_rtde_session.py).
- A rotation vector (UR's and OpenCV's ``rvec``) is axis * angle (rad), angle in [0, pi].
- pose6 is ``(x, y, z, rx, ry, rz)``: translation and rotation vector (UR's pose form).
- The seeds' angles (seeds 000/001, "phi about z, then theta about y, then psi about x,
  with respect to the current coordinate axes"): world->camera rotation
  ``R = (Rz(phi) Ry(theta) Rx(psi))^T``, i.e. the transpose of scipy's intrinsic "ZYX".

Every function broadcasts over leading dimensions ``...``. Rotation vectors and Euler
angles go through :class:`scipy.spatial.transform.Rotation`; ``rx``/``ry``/``rz`` are the
elementary matrices written out (the error model evaluates them on large grids).

Two costs shape the scipy calls. Importing scipy.spatial takes about 1 s (3-4 s on a loaded
machine), so it is imported on first use, not with this module: the RTDE driver's host
process and the emulators start within deadlines. And a matrix given to scipy is taken as
a rotation (``assume_valid``), because scipy's own check costs about 10x the conversion
(0.4 ms against 0.04 ms for one matrix, which the emulator's inverse kinematics calls in
its loop). Inputs are products of rotations (orthonormal to rounding) or set-points the
driver checked (orthonormal to 1e-6); for those scipy's check would leave them unchanged
(its tolerance is 1e-12) or change the result by the same order as the deviation.
"""
from __future__ import annotations

import warnings

import numpy as np


def _rotation():
    """scipy's Rotation class, imported on first use (see the module docstring)."""
    from scipy.spatial.transform import Rotation
    return Rotation

# ---------------------------------------------------------------- rotations


def rx(a):
    """Rotation about x by ``a`` (rad): (...) -> (..., 3, 3)."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def ry(a):
    """Rotation about y by ``a`` (rad): (...) -> (..., 3, 3)."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rz(a):
    """Rotation about z by ``a`` (rad): (...) -> (..., 3, 3)."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def matrix_from_rotvec(rotvec):
    """Rotation matrix from a rotation vector (axis * angle, rad): (..., 3) -> (..., 3, 3)."""
    rv = np.asarray(rotvec, float)
    flat = _rotation().from_rotvec(rv.reshape(-1, 3)).as_matrix()
    return flat.reshape(rv.shape[:-1] + (3, 3))


def rotvec_from_matrix(R):
    """Rotation vector (angle in [0, pi]) from a rotation matrix: (..., 3, 3) -> (..., 3).

    R must be a rotation (orthonormal, det +1, to rounding); it is not re-orthonormalized."""
    R = np.asarray(R, float)
    flat = _rotation().from_matrix(R.reshape(-1, 3, 3), assume_valid=True).as_rotvec()
    return flat.reshape(R.shape[:-2] + (3,))


def rotation_about(axis, angle):
    """Rotation by ``angle`` (rad, (...)) about ``axis`` ((..., 3), any length > 0): (..., 3, 3)."""
    u = np.asarray(axis, float)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return matrix_from_rotvec(u * np.asarray(angle, float)[..., None])


def rotation_angle(a_R, b_R):
    """Angle (rad, in [0, pi]) of the rotation taking a_R to b_R: (..., 3, 3) x2 -> (...).
    Both must be rotations (see :func:`rotvec_from_matrix`)."""
    a_R, b_R = np.asarray(a_R, float), np.asarray(b_R, float)
    rel = np.swapaxes(a_R, -1, -2) @ b_R
    flat = _rotation().from_matrix(rel.reshape(-1, 3, 3), assume_valid=True).magnitude()
    return flat.reshape(rel.shape[:-2])


def matrix_from_seed_angles(phi, theta, psi):
    """World->camera rotation of the seeds: ``R = (Rz(phi) Ry(theta) Rx(psi))^T``.

    seed 000 sec. 6: "phi about z, then theta about y, then psi about x, with respect to
    the current coordinate axes" (intrinsic z-y-x). Shapes (...) -> (..., 3, 3).
    """
    ang = np.stack(np.broadcast_arrays(*(np.asarray(v, float) for v in (phi, theta, psi))), -1)
    M = _rotation().from_euler("ZYX", ang.reshape(-1, 3)).as_matrix().reshape(ang.shape[:-1] + (3, 3))
    return np.swapaxes(M, -1, -2)


def seed_angles_from_matrix(R):
    """Inverse of :func:`matrix_from_seed_angles`: (..., 3, 3) -> (phi, theta, psi), each (...).

    phi, psi in [-pi, pi], theta in [-pi/2, pi/2]; at gimbal lock (|theta| = pi/2) psi = 0.
    """
    M = np.swapaxes(np.asarray(R, float), -1, -2)  # Rz Ry Rx
    with warnings.catch_warnings():                  # at gimbal lock scipy warns and sets psi = 0
        warnings.filterwarnings("ignore", "Gimbal lock detected", UserWarning)
        ang = _rotation().from_matrix(M.reshape(-1, 3, 3), assume_valid=True).as_euler("ZYX")
    ang = ang.reshape(M.shape[:-2] + (3,))
    return ang[..., 0], ang[..., 1], ang[..., 2]


# --------------------------------------------------------------- transforms


def transform(R, t):
    """4x4 rigid transform from rotation (..., 3, 3) and translation (..., 3): (..., 4, 4)."""
    R = np.asarray(R, float)
    t = np.asarray(t, float)
    shape = np.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    T = np.zeros(shape + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def invert(a_T_b):
    """b_T_a from a_T_b (rigid: R^T, -R^T t): (..., 4, 4) -> (..., 4, 4)."""
    T = np.asarray(a_T_b, float)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    return transform(Rt, -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3]))


def apply(a_T_b, X_b):
    """Map points, X_a = a_T_b X_b: a_T_b (..., 4, 4), X_b (..., 3) -> (..., 3)."""
    T = np.asarray(a_T_b, float)
    X = np.asarray(X_b, float)
    return np.einsum("...ij,...j->...i", T[..., :3, :3], X) + T[..., :3, 3]


def matrix_from_pose6(pose):
    """4x4 transform from pose6 (x, y, z, rx, ry, rz): (..., 6) -> (..., 4, 4)."""
    p = np.asarray(pose, float)
    return transform(matrix_from_rotvec(p[..., 3:6]), p[..., :3])


def pose6_from_matrix(T):
    """pose6 (x, y, z, rx, ry, rz) from a 4x4 transform: (..., 4, 4) -> (..., 6)."""
    T = np.asarray(T, float)
    return np.concatenate([T[..., :3, 3], rotvec_from_matrix(T[..., :3, :3])], axis=-1)


def pose_distance(a_T, b_T):
    """(translation distance, rotation angle rad) between two 4x4 poses: (..., 4, 4) x2 ->
    two arrays (...), floats for single poses. The angle is that of a_R^T b_R, in [0, pi]."""
    a_T, b_T = np.asarray(a_T, float), np.asarray(b_T, float)
    t = np.linalg.norm(b_T[..., :3, 3] - a_T[..., :3, 3], axis=-1)
    r = rotation_angle(a_T[..., :3, :3], b_T[..., :3, :3])
    if np.ndim(t) == 0:
        return float(t), float(r)
    return t, r
