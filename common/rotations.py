"""Rotation vectors <-> rotation matrices (UR's pose form), numpy only.

Shared by the UR driver's unit conversion at its boundary and by the simulators
(sim may import drivers; drivers never import the planner, which has its own
scipy-based conversions in planner/geometry.py).
"""
from __future__ import annotations

import numpy as np


def matrix_from_rotvec(w: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation vector (..., 3) (rad) -> rotation matrix (..., 3, 3)."""
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w, axis=-1)[..., None, None]
    k = np.zeros(w.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2] = -w[..., 2], w[..., 1]
    k[..., 1, 0], k[..., 1, 2] = w[..., 2], -w[..., 0]
    k[..., 2, 0], k[..., 2, 1] = -w[..., 1], w[..., 0]
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta ** 2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta ** 2 / 24.0, (1.0 - np.cos(safe)) / safe ** 2)
    return np.eye(3) + a * k + b * (k @ k)


def rotvec_from_matrix(r: np.ndarray) -> np.ndarray:
    """Inverse of ``matrix_from_rotvec`` for one (3, 3) rotation; angle in [0, pi]."""
    r = np.asarray(r, dtype=float)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    s = np.linalg.norm(v) / 2.0                 # sin(angle)
    c = (np.trace(r) - 1.0) / 2.0               # cos(angle)
    angle = float(np.arctan2(s, c))             # accurate over [0, pi]
    if angle < 1e-6:
        return v / 2.0 * (1.0 + angle ** 2 / 6.0)
    if c > -0.5:
        return v / (2.0 * s) * angle
    # near pi: R + R^T - (trace - 1) I = 2 (1 - cos) a a^T; take its largest column
    m = r + r.T - (np.trace(r) - 1.0) * np.eye(3)
    i = int(np.argmax(np.diag(m)))
    axis = m[:, i] / np.linalg.norm(m[:, i])
    if np.dot(axis, v) < 0:
        axis = -axis
    return axis * angle
