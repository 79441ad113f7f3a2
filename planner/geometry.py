"""Frames, rotations, the two pose conventions, and projection.

Conventions:

- ``a_T_b`` is a 4x4 homogeneous transform mapping coordinates in frame b to
  frame a. Millimetres and radians.
- OpenCV camera frame ("cam"): origin at the front nodal point (pinhole), x right,
  y down, z along the optical axis. A point is in front of the camera when z > 0.
  Image coordinates in mm on the sensor, relative to the principal point, are the
  non-inverted virtual image ``x_mm = d X/Z``, ``y_mm = d Y/Z`` (d: image distance).
- Seed convention (seeds 000/001), used to reproduce their numbers: pose
  ``(tx, ty, tz, phi, theta, psi)``, t the camera position (the image-plane
  centre), world->camera rotation ``R = (Rz(phi) Ry(theta) Rx(psi))^T``,
  ``d = -R t``, ``C = R X + d``, ``u = f C1/(f - C3)``, ``v = f C2/(f - C3)``.
  The pinhole sits at C3 = f, a visible point has C3 > f, and (u, v) is the
  physical, inverted image. Hence the OpenCV frame has the same rotation, its
  origin at C3 = f, and ``x_mm = -u``, ``y_mm = -v``.

All functions are vectorised: leading dimensions broadcast.
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

# Rotations and rigid transforms are common/transforms.py's (scipy Rotation underneath);
# they are re-exported here because most of the planner and its callers use them by
# these names.
from common.transforms import (apply, invert, matrix_from_pose6, matrix_from_rotvec,  # noqa: F401
                               matrix_from_seed_angles, pose6_from_matrix, rotvec_from_matrix, rx, ry, rz,
                               seed_angles_from_matrix, transform)

__all__ = [  # the re-exported names (for type checkers) and this module's own
    "apply", "invert", "matrix_from_pose6", "matrix_from_rotvec", "matrix_from_seed_angles", "pose6_from_matrix",
    "rotvec_from_matrix", "rx", "ry", "rz", "seed_angles_from_matrix", "transform",
    "viewing_direction_from_seed_angles", "cam_T_world_from_seed_pose", "seed_pose_from_cam_T_world",
    "cam_T_world_look_at", "image_distance_thin_lens", "focus_distance_thin_lens", "project_cam",
    "segment_image", "fibonacci_sphere",
]

# ---------------------------------------------------------------- rotations


def viewing_direction_from_seed_angles(phi: npt.ArrayLike, theta: npt.ArrayLike, psi: npt.ArrayLike) -> np.ndarray:
    """Viewing vector (r31, r32, r33) of seed 000 eq. (24): the third row of R. (...) -> (..., 3)."""
    v: np.ndarray = matrix_from_seed_angles(phi, theta, psi)[..., 2, :]
    return v


# ------------------------------------------------------ the two conventions


def cam_T_world_from_seed_pose(pose: npt.ArrayLike, f: npt.ArrayLike) -> np.ndarray:
    """OpenCV ``cam_T_world`` from a seed pose (tx, ty, tz, phi, theta, psi).

    ``f`` is the distance from the seed camera origin (the image-plane centre)
    to the pinhole: the lens focal length in seed 000's model (u = f C1/(f - C3)).
    The OpenCV frame shares the seed rotation R and sits at C3 = f:
    ``X_cam = R X + d - f e3`` with ``d = -R t``. pose (..., 6) -> (..., 4, 4).
    """
    p = np.asarray(pose, float)
    R = matrix_from_seed_angles(p[..., 3], p[..., 4], p[..., 5])
    d = -np.einsum("...ij,...j->...i", R, p[..., :3])
    d = d - np.asarray([0.0, 0.0, 1.0]) * np.asarray(f, float)[..., None]
    return transform(R, d)


def seed_pose_from_cam_T_world(cam_T_world: npt.ArrayLike, f: npt.ArrayLike) -> np.ndarray:
    """Inverse of :func:`cam_T_world_from_seed_pose`. (..., 4, 4) -> (..., 6)."""
    T = np.asarray(cam_T_world, float)
    R = T[..., :3, :3]
    d = T[..., :3, 3] + np.asarray([0.0, 0.0, 1.0]) * np.asarray(f, float)[..., None]
    t = -np.einsum("...ji,...j->...i", R, d)  # t = -R^T d
    phi, theta, psi = seed_angles_from_matrix(R)
    return np.concatenate([t, np.stack([phi, theta, psi], -1)], axis=-1)


def cam_T_world_look_at(eye: npt.ArrayLike, target: npt.ArrayLike,
                        up: npt.ArrayLike = (0.0, 0.0, 1.0)) -> np.ndarray:
    """OpenCV ``cam_T_world`` of a camera at ``eye`` looking at ``target``.

    The image y axis (down) is chosen opposite to ``up`` projected on the image
    plane; when the view is parallel to ``up``, world x is used instead.
    eye, target (..., 3) -> (..., 4, 4).
    """
    e = np.asarray(eye, float)
    z = np.asarray(target, float) - e
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    u = np.broadcast_to(np.asarray(up, float), z.shape)
    alt = np.broadcast_to(np.asarray([1.0, 0.0, 0.0]), z.shape)
    par = np.abs(np.sum(u * z, -1, keepdims=True)) > 1 - 1e-9
    u = np.where(par, alt, u)
    x = np.cross(z, u)             # image x right: y = z cross x then points against `up`
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=-2)  # rows: camera axes in world coordinates
    return transform(R, -np.einsum("...ij,...j->...i", R, e))


# ------------------------------------------------------------------- optics


def image_distance_thin_lens(f: npt.ArrayLike, D: npt.ArrayLike) -> np.ndarray:
    """Thin lens 1/f = 1/D + 1/d solved for the image distance d = f D / (D - f).

    ``D`` is the object (focus) distance from the front nodal point, D > f.
    """
    fa = np.asarray(f, float)
    Da = np.asarray(D, float)
    if np.any(Da <= fa):
        raise ValueError(f"object distance must exceed the focal length {fa} mm; got {Da} mm")
    d: np.ndarray = fa * Da / (Da - fa)
    return d


def focus_distance_thin_lens(f: npt.ArrayLike, d: npt.ArrayLike) -> np.ndarray:
    """Thin lens solved for the object distance D = f d / (d - f), d > f."""
    fa = np.asarray(f, float)
    da = np.asarray(d, float)
    if np.any(da <= fa):
        raise ValueError(f"image distance must exceed the focal length {fa} mm; got {da} mm")
    D: np.ndarray = fa * da / (da - fa)
    return D


# --------------------------------------------------------------- projection


def project_cam(X_cam: npt.ArrayLike, image_distance: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection of camera-frame points to sensor mm (OpenCV orientation).

    X_cam (..., 3) -> (xy_mm (..., 2), z (...)). Points with z <= 0 are behind the
    camera: their xy is NaN.
    """
    X = np.asarray(X_cam, float)
    z = X[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(z > 0, np.asarray(image_distance, float) / z, np.nan)
    return X[..., :2] * scale[..., None], z


def segment_image(cam_T_world: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike, image_distance: npt.ArrayLike,
                  pixel_pitch: npt.ArrayLike) -> dict[str, np.ndarray]:
    """Image of the 3-D segment AB: endpoints, length and angle.

    seed 000 eq. (13): tan(gamma) = (v1 - v2)/(u1 - u2), here gamma =
    atan2(y1 - y2, x1 - x2) so that cos(gamma) = (x1 - x2)/L exactly.

    cam_T_world (..., 4, 4); A, B (..., 3) world mm; image_distance mm;
    pixel_pitch (rx, ry) mm. Returns a dict of arrays:
    ``xy1_mm, xy2_mm`` (..., 2) relative to the principal point; ``length_mm``;
    ``length_px`` (the same segment measured in pixels, rx != ry honoured);
    ``gamma`` (rad); ``z1, z2`` depths (mm); ``in_front`` (both z > 0).
    """
    pitch = np.asarray(pixel_pitch, float)
    xy1, z1 = project_cam(apply(cam_T_world, A), image_distance)
    xy2, z2 = project_cam(apply(cam_T_world, B), image_distance)
    dxy = xy1 - xy2
    length = np.hypot(dxy[..., 0], dxy[..., 1])
    dpx = dxy / pitch
    return {
        "xy1_mm": xy1,
        "xy2_mm": xy2,
        "length_mm": length,
        "length_px": np.hypot(dpx[..., 0], dpx[..., 1]),
        "gamma": np.arctan2(dxy[..., 1], dxy[..., 0]),
        "z1": z1,
        "z2": z2,
        "in_front": (z1 > 0) & (z2 > 0),
    }


def fibonacci_sphere(n: int) -> np.ndarray:
    """n nearly uniform unit vectors (n, 3) (golden-angle spiral)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(np.maximum(0.0, 1 - z * z))
    phi = np.pi * (3 - np.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)
