"""The ``calibration`` term of the error budget (planner/capability.py): the sd of an entity's
measured object length from the uncertainty of the camera calibration (the cell's
``camera.calibration``: fx, fy, cx, cy, k1, k2, p1, p2, k3 and the sd of each).

The measurement (controller/measure/calibrated.py) undistorts the image with the calibrated
parameters and back-projects each endpoint onto the entity's CAD line at the pose. A parameter
that is off by dtheta moves both back-projected endpoints along the line, so the length by
dL = J dtheta. ``J`` is taken by central finite differences of exactly that computation: the
endpoints are projected with the calibrated camera (what the sensor records), then undistorted
and back-projected with the perturbed one. The parameters are taken as independent (the
calibration reports each one's sd, not their covariance), so
sd_L^2 = sum_i (J_i sd_i)^2; k1 and k2 (and fx and fy) are correlated in practice, so
this typically overstates the term. fx, fy and their sd scale with the setting's image
distance as the measurement scales them (d / d_cal). numpy only: the distortion is OpenCV's
model, undistorted by OpenCV's fixed-point iteration.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")


def _distort(x, y, k):
    k1, k2, p1, p2, k3 = k
    r2 = x * x + y * y
    rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    return x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y


def _undistort(xd, yd, k, iterations: int = 40):
    k1, k2, p1, p2, k3 = k
    x, y = xd, yd
    for _ in range(iterations):
        r2 = x * x + y * y
        rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        x = (xd - 2 * p1 * x * y - p2 * (r2 + 2 * x * x)) / rad
        y = (yd - p1 * (r2 + 2 * y * y) - 2 * p2 * x * y) / rad
    return x, y


def _project(theta, T, X):
    Xc = T[:3, :3] @ X + T[:3, 3]
    xd, yd = _distort(Xc[0] / Xc[2], Xc[1] / Xc[2], theta[4:])
    return np.array([theta[0] * xd + theta[2], theta[1] * yd + theta[3]])


def _back_projected_length(theta, T, uv_a, uv_b, A, B) -> float:
    """The length between the back-projections of pixels uv_a, uv_b onto the line AB (part mm)."""
    R, t = T[:3, :3], T[:3, 3]
    o = -R.T @ t
    u = B - A
    pts = []
    for uv in (uv_a, uv_b):
        x, y = _undistort((uv[0] - theta[2]) / theta[0], (uv[1] - theta[3]) / theta[1], theta[4:])
        r = R.T @ np.array([x, y, 1.0])
        w0 = A - o
        a, b, c, d, e = u @ u, u @ r, r @ r, u @ w0, r @ w0
        den = a * c - b * b
        if abs(den) < 1e-12 * a * c:
            return math.nan
        pts.append(A + (b * e - c * d) / den * u)
    return float(np.linalg.norm(pts[1] - pts[0]))


def calibration_length_sd(cam_T_part, A, B, calibration, image_distance_mm: float, focal_length_mm: float) -> float:
    """sd (object mm) of the length of entity AB (part frame) seen from ``cam_T_part`` at
    ``image_distance_mm``, from the sd of ``calibration`` (drivers CameraCalibration, duck-typed:
    fx_px, fy_px, cx_px, cy_px, distortion, focus_distance_mm, sd); nan when an endpoint is
    behind the camera."""
    T = np.asarray(cam_T_part, float)
    A, B = np.asarray(A, float), np.asarray(B, float)
    c = calibration
    D = float(c.focus_distance_mm)
    f = float(focal_length_mm)
    s = float(image_distance_mm) / (f * D / (D - f) if math.isfinite(D) else f)
    theta0 = np.array([c.fx_px * s, c.fy_px * s, c.cx_px, c.cy_px, *list(c.distortion)[:5]], float)
    sd = np.array([float(c.sd.get(n, 0.0) or 0.0) for n in NAMES]) * np.array([s, s] + [1.0] * 7)
    if min((T[:3, :3] @ X + T[:3, 3])[2] for X in (A, B)) <= 0:
        return math.nan
    uv_a, uv_b = _project(theta0, T, A), _project(theta0, T, B)
    var = 0.0
    for i in np.flatnonzero(sd > 0):
        h = 1e-3 * sd[i]
        up, dn = theta0.copy(), theta0.copy()
        up[i] += h
        dn[i] -= h
        J = (_back_projected_length(up, T, uv_a, uv_b, A, B) - _back_projected_length(dn, T, uv_a, uv_b, A, B)) / (2 * h)
        var += (J * sd[i]) ** 2
    return math.sqrt(var)


def _rigid6(d) -> np.ndarray:
    """4 x 4 of a pose6 (x, y, z mm, rotation vector rad): Rodrigues' formula."""
    w = np.asarray(d[3:], float)
    th = float(np.linalg.norm(w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    R = np.eye(3) + (K if th < 1e-12 else math.sin(th) / th * K + (1 - math.cos(th)) / th ** 2 * K @ K)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.asarray(d[:3], float)
    return T


def perturbed_pose(cam_T_part, dx, dy) -> np.ndarray:
    """cam_T_part with the hand-eye off by ``dx`` and the fixture by ``dy`` (pose6 each, in the
    transform's own frame: X' = X E(dx), Y' = Y E(dy), as ``viper calibrate hand-eye`` reports
    their sd): cam_T_part = X^-1 base_T_tcp^-1 Y, so E(dx)^-1 cam_T_part E(dy)."""
    Ex = _rigid6(dx)
    Exi = np.eye(4)
    Exi[:3, :3], Exi[:3, 3] = Ex[:3, :3].T, -Ex[:3, :3].T @ Ex[:3, 3]
    out: np.ndarray = Exi @ np.asarray(cam_T_part, float) @ _rigid6(dy)
    return out


def frames_length_sd(cam_T_part, A, B, K, tcp_T_cam_sd, base_T_part_sd) -> float:
    """sd (object mm) of the length of entity AB (part frame) from the sd of the calibrated
    hand-eye and fixture (pose6 components each, ``hand_eye_calibration`` of the cell): the
    measurement back-projects the endpoints' pixels with the pose the calibrated frames give, so a
    frame off by d moves the back-projections along the CAD line; J by central differences of that
    computation (the pixels fixed where the true pose puts them), components independent:
    sd_L^2 = sum_i (J_i sd_i)^2. ``K``: the camera matrix at the setting (pinhole; the distortion is
    undone before back-projection). nan when an endpoint is behind the camera."""
    T = np.asarray(cam_T_part, float)
    A, B = np.asarray(A, float), np.asarray(B, float)
    if min((T[:3, :3] @ X + T[:3, 3])[2] for X in (A, B)) <= 0:
        return math.nan
    Kf = np.asarray(K, float)
    theta = np.array([Kf[0, 0], Kf[1, 1], Kf[0, 2], Kf[1, 2], 0.0, 0.0, 0.0, 0.0, 0.0])
    uv_a, uv_b = _project(theta, T, A), _project(theta, T, B)
    sd = np.r_[np.asarray(tcp_T_cam_sd, float), np.asarray(base_T_part_sd, float)]
    var = 0.0
    for i in np.flatnonzero(sd > 0):
        h = 1e-3 * sd[i]
        L = []
        for sgn in (1.0, -1.0):
            d = np.zeros(12)
            d[i] = sgn * h
            L.append(_back_projected_length(theta, perturbed_pose(T, d[:6], d[6:]), uv_a, uv_b, A, B))
        var += ((L[0] - L[1]) / (2 * h) * sd[i]) ** 2
    return math.sqrt(var)


@dataclass(frozen=True)
class CalibrationSd:
    """The cell's calibration uncertainty the budget's ``calibration`` term takes (built from the
    cell config by controller/calibrate/budget.py): ``camera`` the camera calibration (drivers
    CameraCalibration, duck-typed; None: the nominal pinhole, no intrinsics term), the hand-eye
    and fixture sd (pose6 each, mm and rad, in each transform's own frame; None: no frames term)."""
    camera: Any = None
    tcp_T_cam_sd: tuple[float, ...] | None = None
    base_T_part_sd: tuple[float, ...] | None = None
    fiducials: Any = None      # planner.fiducial_view.FiducialLayout: image-referenced settings (capability.py)


def calibration_sd(cam_T_part, A, B, calibration, image_distance_mm: float, camera) -> float:
    """The budget's ``calibration`` term (object mm) of entity AB (part frame) at ``cam_T_part``:
    the intrinsics' share (:func:`calibration_length_sd`) and the hand-eye and fixture's
    (:func:`frames_length_sd`, with ``camera``'s pinhole K at ``image_distance_mm``) in quadrature,
    the three calibrations being independent experiments. ``calibration``: a
    :class:`CalibrationSd`, a bare camera calibration (intrinsics only) or None (0)."""
    if calibration is None:
        return 0.0
    if not isinstance(calibration, CalibrationSd):
        calibration = CalibrationSd(camera=calibration)
    var = 0.0
    if calibration.camera is not None:
        var += calibration_length_sd(cam_T_part, A, B, calibration.camera, image_distance_mm,
                                     camera.focal_length_mm) ** 2
    if calibration.tcp_T_cam_sd is not None or calibration.base_T_part_sd is not None:
        sx = np.zeros(6) if calibration.tcp_T_cam_sd is None else np.asarray(calibration.tcp_T_cam_sd, float)
        sy = np.zeros(6) if calibration.base_T_part_sd is None else np.asarray(calibration.base_T_part_sd, float)
        var += frames_length_sd(cam_T_part, A, B, camera.intrinsics(image_distance_mm), sx, sy) ** 2
    return math.sqrt(var)
