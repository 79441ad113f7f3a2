"""Exposure per setting from the predicted image levels (``planner.measurement_noise.exposure``).

With ``exposure: fixed`` every setting is imaged at the cell's ``camera.exposure_us``: the
edge model (planner/error_model/measurement_noise.py) takes a radiance r to

    DN = r x dn_per_radiance_f8 x (8 / N)^2

at f-number N, so a setting stopped down for depth of field loses contrast with N^2, and one
at f/8 uses about half of an 8-bit range (a head-lit face seen square on, radiance 0.8, at
133 DN in the sim cell).

With ``exposure: peak`` each setting's exposure comes from the planner's prediction of that
setting's image under the camera's head-light (the shading planner/contrast.py predicts the
edges' contrast with): the brightest part surface the camera faces is put at ``peak_level`` x
``full_scale_dn``, so nothing on the part clips and every edge's contrast in DN (the edge
model's c x gain, shot noise included) is as large as the sensor allows:

    scale = peak_level x full_scale_dn / (r_peak x dn_per_radiance_f8 x (8 / N)^2)

clipped to [exposure_scale_min, exposure_scale_max]. r_peak = albedo (ambient + diffuse
cos_max), cos_max the largest cosine between a front face's normal and the direction to the
camera over the face (at the face point nearest the foot of the perpendicular from the camera
centre: exact for flat faces; each face clipped to the camera's frame first, so only what the image
holds counts; occlusion ignored, so a hidden bright face lowers the scale: conservative). The camera is set to ``camera.exposure_us x scale`` (the cell's exposure_us is the
exposure the recipe's dn_per_radiance_f8 was measured at), corrected by (N_read / N)^2 for the
f-number the lens reads back (controller/sequencer/device_steps.py).

Candidates are assessed before their setting's exposure is known: they get the scale of a face
seen square on (r_peak = albedo (ambient + diffuse)), the smallest any setting can get, so a
candidate's predicted localisation is never better than its setting's.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from planner.camera import CameraModel
    from planner.mesh import PartMesh
    from planner.model import MeasurementNoise


def peak_exposure_scale(peak_radiance: npt.ArrayLike, f_number: npt.ArrayLike,
                        noise: MeasurementNoise) -> np.ndarray:
    """The exposure scale (x the cell's exposure_us) that puts ``peak_radiance`` at
    ``noise.peak_level`` x ``noise.full_scale_dn`` at ``f_number`` (module docstring), within
    [exposure_scale_min, exposure_scale_max]."""
    r = np.asarray(peak_radiance, float)
    N = np.asarray(f_number, float)
    if not (np.all(np.isfinite(r)) and np.all(r > 0) and np.all(np.isfinite(N)) and np.all(N > 0)):
        raise ValueError("peak_radiance and f_number: must be finite and > 0")
    k = noise.peak_level * noise.full_scale_dn / (r * noise.dn_per_radiance_f8 * (8.0 / N) ** 2)
    out: np.ndarray = np.clip(k, noise.exposure_scale_min, noise.exposure_scale_max)
    return out


def _shading() -> dict:
    from planner.contrast import DEFAULT_SHADING
    return dict(DEFAULT_SHADING)


def part_peak_radiance(cam_T_part: npt.ArrayLike, part: PartMesh, camera: CameraModel | None = None) -> float:
    """The brightest radiance of the part's front faces seen from the camera of ``cam_T_part``
    (4, 4) under the head-light (module docstring), or the background's if brighter. With
    ``camera`` only what lies in its frame counts: each face is clipped to the view frustum
    (the sensor at the camera's image distance d, which at d <= the setting's d_optimal frames
    a little more: conservative), so a bright face outside the image does not lower the
    exposure (the stepped block's f/21 setting: the brightest face point 2400 px below the
    frame, cos 0.91 against 0.76 in it)."""
    import trimesh.triangles as tt

    sh = _shading()
    T = np.asarray(cam_T_part, float)
    tri = np.einsum("ij,fkj->fki", T[:3, :3], part.triangles) + T[:3, 3]     # camera frame: C at 0
    n = part.face_normals @ T[:3, :3].T
    h = -np.einsum("ij,ij->i", n, tri[:, 0])                   # the camera's height over each face
    front = h > 0
    if camera is not None:
        front &= ~_outside_frame(tri, camera)
    if not front.any():
        return float(sh["background"])
    tri, n, h = tri[front], n[front], h[front]
    foot = -h[:, None] * n
    if camera is None:
        d = np.linalg.norm(tt.closest_point(tri, foot) - foot, axis=1)     # nearest face point to the foot
    else:
        d = np.array([_nearest_in_frame(t, f, camera) for t, f in zip(tri, foot)])
    cos = h / np.hypot(h, d)
    r = sh["albedo"] * (sh["ambient"] + sh["diffuse"] * float(np.max(cos, initial=0.0)))
    return max(float(r), float(sh["background"]))


def _frame_planes(camera: CameraModel) -> np.ndarray:
    """The view frustum's half-spaces n . X + o <= 0 in the camera frame (rows n_x, n_y, n_z, o):
    the four sides of the sensor at image distance d, and a near plane at z = f / 100."""
    w, hh = camera.sensor_mm
    tx, ty = w / 2.0 / camera.d, hh / 2.0 / camera.d
    return np.array([[1.0, 0, -tx, 0], [-1.0, 0, -tx, 0], [0, 1.0, -ty, 0], [0, -1.0, -ty, 0],
                     [0, 0, -1.0, camera.focal_length_mm / 100.0]])


def _outside_frame(tri: np.ndarray, camera: CameraModel) -> np.ndarray:
    """(m,) True where a triangle (m, 3, 3) lies wholly outside one side of the frustum."""
    P = _frame_planes(camera)
    s = np.einsum("fkj,pj->fpk", tri, P[:, :3]) + P[None, :, 3, None]      # (m, planes, vertices)
    out: np.ndarray = np.any(np.all(s > 0, axis=2), axis=1)
    return out


def _nearest_in_frame(tri: np.ndarray, foot: np.ndarray, camera: CameraModel) -> float:
    """Distance from ``foot`` to the part of triangle ``tri`` (3, 3) inside the frustum
    (Sutherland-Hodgman clipping, then the nearest point of the clipped convex polygon); inf
    where nothing of it is inside."""
    import trimesh.triangles as tt

    poly = [p for p in tri]
    for pl in _frame_planes(camera):
        if not poly:
            break
        s = [float(pl[:3] @ p + pl[3]) for p in poly]
        out = []
        for i, p in enumerate(poly):
            q, sp, sq = poly[(i + 1) % len(poly)], s[i], s[(i + 1) % len(poly)]
            if sp <= 0:
                out.append(p)
            if (sp <= 0) != (sq <= 0):
                out.append(p + (q - p) * (sp / (sp - sq)))
        poly = out
    if len(poly) < 3:
        return float("inf")
    fan = np.array([[poly[0], poly[i], poly[i + 1]] for i in range(1, len(poly) - 1)])
    near = tt.closest_point(fan, np.repeat(foot[None], len(fan), axis=0))
    return float(np.min(np.linalg.norm(near - foot, axis=1)))


def candidate_exposure_scale(f_number: float, noise: MeasurementNoise) -> float:
    """The scale candidates are assessed at (module docstring): a face seen square on at the
    peak; 1.0 (the cell's exposure) under ``exposure: fixed``."""
    if noise.exposure == "fixed":
        return 1.0
    sh = _shading()
    return float(peak_exposure_scale(sh["albedo"] * (sh["ambient"] + sh["diffuse"]), f_number, noise))


def setting_exposure_scale(cam_T_part: npt.ArrayLike, recipe, part: PartMesh | None,
                           f_number: float) -> float | None:
    """The exposure scale of a setting at ``cam_T_part`` and ``f_number`` under the recipe's
    policy: None for ``fixed`` (the cell's exposure); for ``peak`` from the brightest part
    surface in front of the camera (:func:`part_peak_radiance`); without a part mesh the
    candidates' scale."""
    noise = recipe.planner.measurement_noise
    if noise.exposure == "fixed":
        return None
    if part is None:
        return candidate_exposure_scale(f_number, noise)
    return float(peak_exposure_scale(part_peak_radiance(cam_T_part, part, recipe.camera), f_number, noise))
