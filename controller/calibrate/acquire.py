"""Views of the calibration target taken through the cell's drivers (``viper calibrate hand-eye``
and ``robot``): move the arm (drivers.protocols.Robot), read the pose it reports, capture a frame
(Camera), find the ChArUco corners and solve the target's pose in the camera by PnP.

The same code drives a real cell and the simulated one (whose camera renders the target from the
arm's true pose: sim/charuco_views.py wire_calibration); nothing here knows which.

The camera for PnP is the cell's: ``camera.calibration`` when the cell has one (K scaled to the
lens's focus as the measurement does: controller/measure/calibrated.py), else the nominal pinhole
of ``camera.intrinsics`` at the thin-lens image distance of the focus. A frame whose size is not
the camera's refuses the whole calibration (:class:`AcquisitionRefused`); a pose the arm refuses
(out of reach) or a view with too few corners is dropped with the reason.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import cv2
import numpy as np

from common.charuco import Target
from common.pinhole import pinhole_matrix
from controller.calibrate.intrinsics import detect
from controller.measure.calibrated import CalibratedCamera, thin_lens_image_distance
from drivers.errors import SetpointOutOfRange


class AcquisitionRefused(ValueError):
    """The cell's views cannot be used at all; the message says why."""


@dataclass
class View:
    name: str
    commanded: np.ndarray           # base_T_tcp asked (4, 4) mm
    reported: np.ndarray            # base_T_tcp the arm reports after the move
    cam_T_target: np.ndarray        # PnP (4, 4) mm
    corners: int
    rms_px: float                   # PnP reprojection RMS


@dataclass
class Acquisition:
    views: list[View]
    dropped: list[tuple[str, str]] = field(default_factory=list)
    K: np.ndarray = field(default_factory=lambda: np.eye(3))
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))
    focus_distance_mm: float = math.inf


def camera_for_pnp(cam_cfg, focus_distance_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """(K, distortion) of the cell's camera at a lens focus (module doc)."""
    i = cam_cfg.intrinsics
    d = thin_lens_image_distance(float(i.focal_length_mm), float(focus_distance_mm))
    if cam_cfg.calibration is not None:
        cal = CalibratedCamera(cam_cfg.calibration, float(i.focal_length_mm), (i.width_px, i.height_px))
        return cal.intrinsics(d), np.asarray(cal.dist, float)
    return pinhole_matrix(d, i.pixel_pitch_mm, i.width_px, i.height_px), np.zeros(5)


def pnp(obj: np.ndarray, img: np.ndarray, K: np.ndarray, dist: np.ndarray,
        guess: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """cam_T_target (4, 4) and the reprojection RMS (px) of one view's corners. ``guess``: the
    expected cam_T_target, the start of the iteration: a planar target seen nearly square on by a
    long lens has two PnP minima close in reprojection error (the tilt's sign), and the expected pose
    picks the right one (without it the robot check's visits jumped between them by 4 mm)."""
    if guess is None:
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    else:
        r0 = cv2.Rodrigues(np.asarray(guess, float)[:3, :3])[0]
        t0 = np.asarray(guess, float)[:3, 3].reshape(3, 1).copy()
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, r0, t0, useExtrinsicGuess=True,
                                      flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise ValueError("PnP failed")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = np.asarray(tvec, float).ravel()
    return T, rms


def focus_lens(cell, focus_distance_mm: float) -> float:
    """Initialise the lens and focus it at ``focus_distance_mm`` (clipped to its table); returns the
    focus distance the lens table gives for the counts set."""
    table = cell.config.lens.calibration
    lo, hi = table.focus_distance_range_mm
    counts = int(round(float(table.counts_from_distance(min(max(focus_distance_mm, lo), hi)))))
    cell.lens.initialize()
    cell.lens.set_focus(counts)
    return float(table.distance_from_counts(counts))


def acquire(cell, poses: Sequence[np.ndarray], target: Target, *, focus_distance_mm: float,
            speed_mm_s: float = 100.0, acceleration_mm_s2: float = 500.0, min_corners: int = 8,
            names: Sequence[str] | None = None) -> Acquisition:
    """Visit ``poses`` (base_T_tcp) with the cell's robot and camera (module doc); the caller has
    connected the devices and focused the lens."""
    K, dist = camera_for_pnp(cell.config.camera, focus_distance_mm)
    i = cell.config.camera.intrinsics
    det: Any = cv2.aruco.CharucoDetector(target.board())
    out = Acquisition([], [], K, dist, focus_distance_mm)
    timeout = float(cell.config.robot.move_timeout_s)
    for k, pose in enumerate(poses):
        name = names[k] if names else f"pose_{k:03d}"
        try:
            cell.robot.move_to(np.asarray(pose, float), speed_mm_s, acceleration_mm_s2, timeout)
        except SetpointOutOfRange as exc:
            out.dropped.append((name, f"the arm refuses the pose: {exc}"))
            continue
        reported = np.asarray(cell.robot.pose(), float)
        frame = cell.camera.capture(timeout=float(cell.config.camera.capture_timeout_s))
        h, w = frame.image.shape[:2]
        if (w, h) != (i.width_px, i.height_px):
            raise AcquisitionRefused(f"{name}: the camera's frame is {w} x {h} px, the cell's camera "
                                     f"(camera.intrinsics) {i.width_px} x {i.height_px} px: wrong camera or ROI")
        img = frame.image if frame.image.dtype == np.uint8 else cv2.convertScaleAbs(frame.image, alpha=255 / 65535)
        found = detect(img, target, det)
        n = 0 if found is None else len(found[0])
        if found is None or n < min_corners:
            out.dropped.append((name, f"{n} target corners found (need >= {min_corners})"))
            continue
        try:
            T, rms = pnp(found[0], found[1], K, dist)
        except (ValueError, cv2.error) as exc:
            out.dropped.append((name, f"target pose not solved: {exc}"))
            continue
        out.views.append(View(name, np.asarray(pose, float), reported, T, n, rms))
    return out
