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

Every function broadcasts over leading dimensions ``...``.

Rotation vector <-> matrix and the rotation angle are written out in numpy (Rodrigues'
formula and its inverse, with series near 0 and the symmetric part near pi), checked
against scipy's Rotation in tests/unit/test_transforms.py. They run in the RTDE driver's
host process and in the UR emulator's streaming and IK loops on one pose at a time, where
scipy costs too much: importing scipy.spatial takes about 1 s (3-4 s on a loaded machine)
in a process that otherwise needs only numpy, and one ``Rotation.from_matrix`` call about
0.4 ms against 0.03 ms here. The seeds' angles, used by the planner only, go through
scipy's Rotation (intrinsic "ZYX"), imported on first use.
"""
from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import numpy.typing as npt


def _rotation() -> Any:
    """scipy's Rotation class, imported on first use (see the module docstring)."""
    from scipy.spatial.transform import Rotation
    return Rotation


# ---------------------------------------------------------------- rotations


def rx(a: npt.ArrayLike) -> np.ndarray:
    """Rotation about x by ``a`` (rad): (...) -> (..., 3, 3)."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def ry(a: npt.ArrayLike) -> np.ndarray:
    """Rotation about y by ``a`` (rad): (...) -> (..., 3, 3)."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rz(a: npt.ArrayLike) -> np.ndarray:
    """Rotation about z by ``a`` (rad): (...) -> (..., 3, 3)."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def _skew(w: np.ndarray) -> np.ndarray:
    """Cross-product matrix [w]x: (..., 3) -> (..., 3, 3)."""
    k = np.zeros(w.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2] = -w[..., 2], w[..., 1]
    k[..., 1, 0], k[..., 1, 2] = w[..., 2], -w[..., 0]
    k[..., 2, 0], k[..., 2, 1] = -w[..., 1], w[..., 0]
    return k


def matrix_from_rotvec(rotvec: npt.ArrayLike) -> np.ndarray:
    """Rotation matrix from a rotation vector (axis * angle, rad): (..., 3) -> (..., 3, 3).

    Rodrigues: R = I + sin(a)/a [w]x + (1 - cos(a))/a^2 [w]x^2, a = |w| (series below 1e-8).
    """
    w = np.asarray(rotvec, float)
    theta = np.linalg.norm(w, axis=-1)[..., None, None]
    k = _skew(w)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta ** 2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta ** 2 / 24.0, (1.0 - np.cos(safe)) / safe ** 2)
    R: np.ndarray = np.eye(3) + a * k + b * (k @ k)
    return R


def _angle_and_axis_part(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(angle in [0, pi], v = 2 sin(angle) axis) of rotations R (..., 3, 3)."""
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    s = np.linalg.norm(v, axis=-1) / 2.0                     # sin(angle)
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0        # cos(angle)
    return np.arctan2(s, c), v                               # atan2: accurate over [0, pi]


def rotvec_from_matrix(R: npt.ArrayLike) -> np.ndarray:
    """Rotation vector (angle in [0, pi]) from a rotation matrix: (..., 3, 3) -> (..., 3).

    R must be a rotation (orthonormal, det +1, to rounding). Away from pi the axis is the
    antisymmetric part of R; near pi (cos < -1/2) it is the largest column of the symmetric
    part R + R^T - (tr R - 1) I = 2 (1 - cos) axis axis^T, signed like the antisymmetric part.
    """
    R = np.asarray(R, float)
    angle, v = _angle_and_axis_part(R)
    s = np.linalg.norm(v, axis=-1) / 2.0
    c = np.cos(angle)
    small = angle < 1e-6
    safe_s = np.where(small | (s == 0), 1.0, s)
    regular: np.ndarray = np.where(small[..., None], v / 2.0 * (1.0 + angle[..., None] ** 2 / 6.0),
                       v / (2.0 * safe_s[..., None]) * angle[..., None])
    near_pi = c <= -0.5
    if not np.any(near_pi):
        return regular
    m = R + np.swapaxes(R, -1, -2) - (np.trace(R, axis1=-2, axis2=-1) - 1.0)[..., None, None] * np.eye(3)
    i = np.argmax(np.diagonal(m, axis1=-2, axis2=-1), axis=-1)
    col = np.take_along_axis(m, i[..., None, None], axis=-1)[..., 0]
    n = np.linalg.norm(col, axis=-1, keepdims=True)
    axis = col / np.where(n > 0, n, 1.0)                     # n = 0 only where not near pi
    axis = np.where((np.sum(axis * v, axis=-1) < 0)[..., None], -axis, axis)
    rotvec: np.ndarray = np.where(near_pi[..., None], axis * angle[..., None], regular)
    return rotvec


def rotation_about(axis: npt.ArrayLike, angle: npt.ArrayLike) -> np.ndarray:
    """Rotation by ``angle`` (rad, (...)) about ``axis`` ((..., 3), any length > 0): (..., 3, 3)."""
    u = np.asarray(axis, float)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return matrix_from_rotvec(u * np.asarray(angle, float)[..., None])


def rotation_angle(a_R: npt.ArrayLike, b_R: npt.ArrayLike) -> np.ndarray:
    """Angle (rad, in [0, pi]) of the rotation taking a_R to b_R: (..., 3, 3) x2 -> (...).
    Both must be rotations (see :func:`rotvec_from_matrix`)."""
    aR, bR = np.asarray(a_R, float), np.asarray(b_R, float)
    return _angle_and_axis_part(np.swapaxes(aR, -1, -2) @ bR)[0]


def matrix_from_seed_angles(phi: npt.ArrayLike, theta: npt.ArrayLike, psi: npt.ArrayLike) -> np.ndarray:
    """World->camera rotation of the seeds: ``R = (Rz(phi) Ry(theta) Rx(psi))^T``.

    seed 000 sec. 6: "phi about z, then theta about y, then psi about x, with respect to
    the current coordinate axes" (intrinsic z-y-x). Shapes (...) -> (..., 3, 3).
    """
    ang = np.stack(np.broadcast_arrays(*(np.asarray(v, float) for v in (phi, theta, psi))), -1)
    M = _rotation().from_euler("ZYX", ang.reshape(-1, 3)).as_matrix().reshape(ang.shape[:-1] + (3, 3))
    return np.swapaxes(M, -1, -2)


def seed_angles_from_matrix(R: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


def transform(R: npt.ArrayLike, t: npt.ArrayLike) -> np.ndarray:
    """4x4 rigid transform from rotation (..., 3, 3) and translation (..., 3): (..., 4, 4)."""
    R = np.asarray(R, float)
    t = np.asarray(t, float)
    shape = np.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    T = np.zeros(shape + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def invert(a_T_b: npt.ArrayLike) -> np.ndarray:
    """b_T_a from a_T_b (rigid: R^T, -R^T t): (..., 4, 4) -> (..., 4, 4)."""
    T = np.asarray(a_T_b, float)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    return transform(Rt, -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3]))


def apply(a_T_b: npt.ArrayLike, X_b: npt.ArrayLike) -> np.ndarray:
    """Map points, X_a = a_T_b X_b: a_T_b (..., 4, 4), X_b (..., 3) -> (..., 3)."""
    T = np.asarray(a_T_b, float)
    X = np.asarray(X_b, float)
    X_a: np.ndarray = np.einsum("...ij,...j->...i", T[..., :3, :3], X) + T[..., :3, 3]
    return X_a


def matrix_from_pose6(pose: npt.ArrayLike) -> np.ndarray:
    """4x4 transform from pose6 (x, y, z, rx, ry, rz): (..., 6) -> (..., 4, 4)."""
    p = np.asarray(pose, float)
    return transform(matrix_from_rotvec(p[..., 3:6]), p[..., :3])


def pose6_from_matrix(T: npt.ArrayLike) -> np.ndarray:
    """pose6 (x, y, z, rx, ry, rz) from a 4x4 transform: (..., 4, 4) -> (..., 6)."""
    T = np.asarray(T, float)
    return np.concatenate([T[..., :3, 3], rotvec_from_matrix(T[..., :3, :3])], axis=-1)


def pose_distance(a_T: npt.ArrayLike, b_T: npt.ArrayLike) -> tuple[Any, Any]:
    """(translation distance, rotation angle rad) between two 4x4 poses: (..., 4, 4) x2 ->
    two arrays (...), floats for single poses. The angle is that of a_R^T b_R, in [0, pi]."""
    aT, bT = np.asarray(a_T, float), np.asarray(b_T, float)
    t = np.linalg.norm(bT[..., :3, 3] - aT[..., :3, 3], axis=-1)
    r = rotation_angle(aT[..., :3, :3], bT[..., :3, :3])
    if np.ndim(t) == 0:
        return float(t), float(r)
    return t, r
