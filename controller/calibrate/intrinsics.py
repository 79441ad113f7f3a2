"""Camera intrinsics from images of a ChArUco target (``viper calibrate intrinsics``).

Per image the ChArUco corners are detected (cv2.aruco.CharucoDetector) and matched to the
board's corner positions; cv2.calibrateCameraExtended solves the camera matrix and the
distortion (k1, k2, p1, p2; k3 only with ``fix_k3=False``: a long, narrow lens cannot
separate it from k1/k2) and gives each parameter's sd from the Jacobian at the solution
(residual variance times the inverse normal matrix).

A calibration is refused (:class:`CalibrationRefused`, nothing written) when:

- an image cannot be read or its size differs from the first image's;
- fewer than ``limits.min_views`` images show at least ``limits.min_corners`` corners
  (images below that are dropped and listed with the reason);
- the detected corners of all views together touch less than ``limits.min_coverage`` of
  a ``limits.grid`` grid of image cells (the distortion is extrapolated where no corner was);
- the reprojection RMS exceeds ``limits.max_rms_px`` (a wrong target file, a bent target,
  motion blur).
"""
from __future__ import annotations

import datetime as _dt
import hashlib
from dataclasses import dataclass, field
from typing import Any, Sequence

import cv2
import numpy as np

from common.charuco import Target

INTRINSIC_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")


@dataclass(frozen=True)
class Limits:
    min_views: int = 8
    min_corners: int = 8
    max_rms_px: float = 0.5
    min_coverage: float = 0.6
    grid: tuple[int, int] = (6, 6)          # columns x rows of image cells for the coverage


class CalibrationRefused(ValueError):
    """The images do not give a calibration within the limits; ``reason`` says why."""

    def __init__(self, reason: str, dropped: Sequence[tuple[str, str]] = ()):
        super().__init__(reason)
        self.reason = reason
        self.dropped = list(dropped)


@dataclass
class IntrinsicsResult:
    camera_matrix: np.ndarray                    # (3, 3)
    distortion: np.ndarray                       # (5,) k1 k2 p1 p2 k3
    sd: dict[str, float]                         # one sd per INTRINSIC_NAMES entry (0 for fixed)
    rms_px: float
    coverage: float
    image_size: tuple[int, int]                  # (width, height) px
    views: list[dict[str, Any]]                  # name, corners, rms_px (used views)
    dropped: list[tuple[str, str]] = field(default_factory=list)   # (name, why)
    target: dict[str, Any] = field(default_factory=dict)
    fix_k3: bool = True

    def record(self, images: Sequence[tuple[str, np.ndarray]] = (), when: str | None = None) -> dict[str, Any]:
        """The calibration as a YAML-ready record with its provenance (date, target, every
        image's name and sha256, RMS, coverage)."""
        K, d = self.camera_matrix, self.distortion
        digests = {n: hashlib.sha256(np.ascontiguousarray(img).tobytes()).hexdigest()[:16] for n, img in images}
        return {
            "intrinsics": {"fx_px": float(K[0, 0]), "fy_px": float(K[1, 1]), "cx_px": float(K[0, 2]),
                           "cy_px": float(K[1, 2]), "distortion": [float(v) for v in d[:5]],
                           "width_px": int(self.image_size[0]), "height_px": int(self.image_size[1])},
            "sd": {k: float(v) for k, v in self.sd.items()},
            "provenance": {"date": when or _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                           "method": "ChArUco, cv2.calibrateCameraExtended" + (" (k3 fixed at 0)" if self.fix_k3
                                                                                 else ""),
                           "target": self.target, "rms_px": float(self.rms_px), "coverage": float(self.coverage),
                           "views": [dict(v, sha256_16=digests.get(v["name"])) for v in self.views],
                           "dropped": [{"name": n, "why": w} for n, w in self.dropped]},
        }


def detect(image: np.ndarray, target: Target, detector: Any = None) -> tuple[np.ndarray, np.ndarray] | None:
    """ChArUco corners of one 8-bit image -> (object points (n, 3) mm, image points (n, 2) px),
    or None when no corner is found. ``detector``: a CharucoDetector of ``target`` to reuse
    over many images (its board matches the corners)."""
    det = detector or cv2.aruco.CharucoDetector(target.board())
    board: Any = det.getBoard()
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    corners, ids, _, _ = det.detectBoard(gray)
    if corners is None or ids is None or len(corners) == 0:
        return None
    obj, img = board.matchImagePoints(corners, ids)
    return np.asarray(obj, np.float32).reshape(-1, 3), np.asarray(img, np.float32).reshape(-1, 2)


def coverage(points: Sequence[np.ndarray], size: tuple[int, int], grid: tuple[int, int]) -> float:
    """The fraction of a ``grid`` (columns x rows) of image cells holding a detected corner."""
    w, h = size
    gx, gy = grid
    hit = np.zeros((gy, gx), bool)
    for p in points:
        ix = np.clip((p[:, 0] / w * gx).astype(int), 0, gx - 1)
        iy = np.clip((p[:, 1] / h * gy).astype(int), 0, gy - 1)
        hit[iy, ix] = True
    return float(hit.mean())


def calibrate_intrinsics(images: Sequence[tuple[str, np.ndarray]], target: Target, *, limits: Limits = Limits(),
                         fix_k3: bool = True) -> IntrinsicsResult:
    """Calibrate from (name, image) pairs -> IntrinsicsResult, or CalibrationRefused (module doc)."""
    if not images:
        raise CalibrationRefused("no images given")
    h, w = images[0][1].shape[:2]
    det = cv2.aruco.CharucoDetector(target.board())
    used, obj_pts, img_pts, dropped = [], [], [], []
    for name, img in images:
        if img.shape[:2] != (h, w):
            raise CalibrationRefused(f"{name}: image size {img.shape[1]} x {img.shape[0]} px differs from the first "
                                     f"image's {w} x {h} px (one camera, one resolution)")
        found = detect(img, target, det)
        n = 0 if found is None else len(found[0])
        if n < limits.min_corners:
            dropped.append((name, f"{n} target corners found (need >= {limits.min_corners})"
                                  + ("; is the target file the printed target?" if n == 0 else "")))
            continue
        assert found is not None
        used.append(name)
        obj_pts.append(found[0])
        img_pts.append(found[1])
    if len(used) < limits.min_views:
        raise CalibrationRefused(f"{len(used)} usable views of the target (need >= {limits.min_views}); "
                                 f"{len(dropped)} dropped", dropped)
    cov = coverage(img_pts, (w, h), limits.grid)
    if cov < limits.min_coverage:
        raise CalibrationRefused(f"the target covers {100 * cov:.0f} % of the image's {limits.grid[0]} x "
                                 f"{limits.grid[1]} cells (need >= {100 * limits.min_coverage:.0f} %): add views "
                                 f"with the target near the image's edges and corners", dropped)
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    solve: Any = cv2.calibrateCameraExtended          # its stubs want output arrays we let it allocate
    rms, K, dist, rvecs, tvecs, sd_int, _, per_view = solve(obj_pts, img_pts, (w, h), None, None, flags=flags)
    if not np.isfinite(rms) or rms > limits.max_rms_px:
        raise CalibrationRefused(f"reprojection RMS {rms:.3f} px is above the limit {limits.max_rms_px:g} px "
                                 f"(wrong target file, a bent target or blurred images?)", dropped)
    sd = dict(zip(INTRINSIC_NAMES, (float(v) for v in np.asarray(sd_int).ravel()[:9])))
    views = [{"name": n, "corners": int(len(p)), "rms_px": float(e)}
             for n, p, e in zip(used, img_pts, np.asarray(per_view).ravel())]
    return IntrinsicsResult(np.asarray(K, float), np.asarray(dist, float).ravel()[:5], sd, float(rms), cov,
                            (w, h), views, dropped, target.record(), fix_k3)
