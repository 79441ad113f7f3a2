"""The simulated lens's imperfections: a principal point off the image centre and OpenCV
distortion (k1, k2, p1, p2, k3), from the cell's ``camera.sim.principal_offset_px`` and
``camera.sim.distortion`` (docs/commissioning.md).

sim/render.py renders an ideal pinhole. :class:`LensError` makes it a real lens: ``camera()``
wraps the camera model so the renderer projects with the offset principal point, and
``apply(image, K)`` turns the rendered (undistorted) image into the distorted one the sensor
sees: for every sensor pixel its undistorted position (cv2.undistortPoints, the inverse of the
distortion model, to 1e-12) is sampled from the rendered image (cv2.remap, Lanczos: bilinear
resampling shifts a sharp edge by up to ~0.05 px with its sub-pixel phase, Lanczos by a fifth of
that), the same undistort-map technique as sim/charuco_views.py. The maps depend only on K, so they are kept per K.
"""
from __future__ import annotations

from typing import Any

import cv2
import numpy as np


class _OffsetCamera:
    """A camera model (planner.camera.CameraModel, duck-typed) whose principal point is offset."""

    def __init__(self, camera: Any, offset_px: tuple[float, float]):
        self._camera, self._offset = camera, offset_px

    def __getattr__(self, name: str) -> Any:
        return getattr(self._camera, name)

    def intrinsics(self, image_distance_mm: float | None = None) -> np.ndarray:
        K = np.array(self._camera.intrinsics(image_distance_mm), float)
        K[0, 2] += self._offset[0]
        K[1, 2] += self._offset[1]
        return K


class LensError:
    def __init__(self, distortion=None, principal_offset_px=None):
        self.dist = np.zeros(5) if distortion is None else np.asarray(distortion, float).ravel()
        off = [0.0, 0.0] if principal_offset_px is None else [float(v) for v in principal_offset_px]
        if self.dist.shape != (5,) or len(off) != 2:
            raise ValueError("camera.sim: distortion takes 5 numbers (k1 k2 p1 p2 k3), principal_offset_px 2")
        self.offset = (off[0], off[1])
        self._maps: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    @classmethod
    def from_sim_config(cls, sim: dict) -> LensError | None:
        """From ``camera.sim`` (None when it gives neither key)."""
        if sim.get("distortion") is None and sim.get("principal_offset_px") is None:
            return None
        return cls(sim.get("distortion"), sim.get("principal_offset_px"))

    def camera(self, camera: Any) -> Any:
        return _OffsetCamera(camera, self.offset) if any(self.offset) else camera

    def maps(self, K: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        K = np.asarray(K, float)
        key = K.tobytes() + np.asarray(size).tobytes()
        if key not in self._maps:
            w, h = size
            uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
            pts = np.stack([uu.ravel(), vv.ravel()], -1)[:, None, :]
            und = cv2.undistortPoints(pts, K, self.dist, P=K,
                                      criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12))
            m = und.reshape(h, w, 2).astype(np.float32)
            if len(self._maps) > 32:
                self._maps.clear()
            self._maps[key] = (np.ascontiguousarray(m[..., 0]), np.ascontiguousarray(m[..., 1]))
        return self._maps[key]

    def apply(self, image: np.ndarray, K: np.ndarray) -> np.ndarray:
        """The distorted image the sensor sees, from the ideal-pinhole ``image`` rendered with ``K``."""
        if not self.dist.any():
            return image
        mx, my = self.maps(K, (image.shape[1], image.shape[0]))
        out: np.ndarray = cv2.remap(image, mx, my, cv2.INTER_LANCZOS4, borderMode=cv2.BORDER_REPLICATE)
        return out
