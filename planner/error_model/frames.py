"""The seed camera frame, projection and positioning error shared by the error models, and
the nominal image of a batch of poses x entities (see planner.error_model.models for the
frames and the pose-error vector order)."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from planner.geometry import apply, rx as _rx, ry as _ry, rz as _rz

_MIN_LENGTH_PX = 1.0   # an image shorter than a pixel cannot be measured: P = 0


def seed_frame(cam_T_world, X, d):
    """Seed-frame coordinates C = X_cam + (0, 0, d). cam_T_world (N,4,4), X (k,3) -> (N,k,3)."""
    Xc = apply(np.asarray(cam_T_world, float)[:, None], np.asarray(X, float)[None])
    return Xc + np.array([0.0, 0.0, d])


def image_xy(C, d):
    """Image mm (OpenCV orientation) of seed-frame points; NaN behind the pinhole. (...,3) -> (...,2)."""
    den = C[..., 2] - d
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(den > 0, d / den, np.nan)
    return C[..., :2] * s[..., None]


def displacement_rotation(xi, motion="exact"):
    """The rotation part of a positioning error in the camera frame. xi (..., 6) -> (..., 3, 3).

    ``differential``: I + [omega]x with omega = (dpsi, dtheta, dphi): seed 000 eq. (2), the
    form the paper propagates (not orthonormal). ``exact``: Rz(dphi) Ry(dtheta) Rx(dpsi),
    the seeds' rotation order, equal to the differential form to first order.
    """
    xi = np.asarray(xi, float)
    if motion == "differential":
        w = xi[..., :3]
        o = np.zeros(w.shape[:-1])
        I = np.eye(3)
        skew = np.stack([np.stack([o, -w[..., 2], w[..., 1]], -1),
                         np.stack([w[..., 2], o, -w[..., 0]], -1),
                         np.stack([-w[..., 1], w[..., 0], o], -1)], -2)
        return I + skew
    if motion == "exact":
        return _rz(xi[..., 2]) @ _ry(xi[..., 1]) @ _rx(xi[..., 0])
    raise ValueError(f"motion must be 'exact' or 'differential', got {motion!r}")


def displaced(C, xi, motion="exact"):
    """seed 000 eq. (3): C' = (I + Delta) C, i.e. dR C + dt, in the camera frame.
    C (..., 3), xi (..., 6) broadcastable -> (..., 3)."""
    R = displacement_rotation(xi, motion)
    return np.einsum("...ij,...j->...i", R, C) + np.asarray(xi, float)[..., 3:6]



class Projection(NamedTuple):
    """The nominal image of N poses x k entities (:func:`nominal_image`): poses T (N, 4, 4), seed-frame
    endpoints Ca, Cb (N, k, 3), image endpoints xa, xb (N, k, 2) mm, length L (mm) and Lpx (px),
    direction gamma (rad), tolerance dL (mm, eq. 40), ``front`` (both endpoints in front of the
    camera) and ``measurable`` (in front and at least a pixel long), (N, k) each."""

    T: np.ndarray
    Ca: np.ndarray
    Cb: np.ndarray
    xa: np.ndarray
    xb: np.ndarray
    L: np.ndarray
    Lpx: np.ndarray
    gamma: np.ndarray
    dL: np.ndarray
    front: np.ndarray
    measurable: np.ndarray


def nominal_image(cam_T_world, A, B, camera, accuracy) -> Projection:
    T = np.asarray(cam_T_world, float)
    if T.shape == (4, 4):
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ValueError(f"cam_T_world must be (4,4) or (N,4,4), got {T.shape}")
    A = np.asarray(A, float).reshape(-1, 3)
    B = np.asarray(B, float).reshape(-1, 3)
    if A.shape != B.shape:
        raise ValueError(f"A and B must have the same shape, got {A.shape} and {B.shape}")
    acc = np.asarray(accuracy, float)
    if not np.all((0.0 < acc) & (acc < 1.0)):
        raise ValueError(f"accuracy must be in (0, 1), got {accuracy}")
    d = camera.d
    Ca, Cb = seed_frame(T, A, d), seed_frame(T, B, d)
    xa, xb = image_xy(Ca, d), image_xy(Cb, d)
    diff = xa - xb
    L = np.hypot(diff[..., 0], diff[..., 1])
    pitch = np.asarray(camera.pixel_pitch_mm)
    Lpx = np.hypot(diff[..., 0] / pitch[0], diff[..., 1] / pitch[1])
    front = (Ca[..., 2] > d) & (Cb[..., 2] > d)
    measurable = front & (np.nan_to_num(Lpx) >= _MIN_LENGTH_PX)
    L = np.where(front, L, 0.0)
    Lpx = np.where(front, Lpx, 0.0)
    gamma = np.arctan2(np.nan_to_num(diff[..., 1]), np.nan_to_num(diff[..., 0]))
    dL = np.broadcast_to((1.0 - acc) * L, L.shape).copy()   # seed 000 eq. (40); acc scalar or per entity
    return Projection(T, Ca, Cb, xa, xb, L, Lpx, gamma, dL, front, measurable)


def subpixel_sigma(noise, sigma_px):
    """The sub-pixel sd per endpoint coordinate: the caller's per (N, k) values (the ``edge``
    model's Cramer-Rao sd, planner.error_model.measurement_noise) or the model's own."""
    return noise.sigma_px if sigma_px is None else np.asarray(sigma_px, float)


def image_lengths_px(cam_T_world, A, B, camera) -> np.ndarray:
    """Nominal image length (px) of k entities from N poses (0 behind the camera). -> (N, k)."""
    return nominal_image(cam_T_world, A, B, camera, 0.5).Lpx
