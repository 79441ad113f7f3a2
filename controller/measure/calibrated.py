"""Measuring with the camera's calibration (``camera.calibration`` of the cell,
docs/commissioning.md "The measurement path").

The nominal model (planner.camera.CameraModel.intrinsics) is an ideal pinhole: focal length
d / pixel pitch at the image distance d of the lens focus, principal point at the image centre,
no distortion. With a calibration, :class:`CalibratedCamera` gives instead, at image distance d:

- fx, fy: the calibrated ones scaled by d / d_cal, where d_cal is the thin-lens image distance
  (nominal focal length) at the focus the calibration images were taken at (the calibrated
  focal length carries the lens's true focal length; the focus changes it as the thin lens says);
- cx, cy: the calibrated principal point;
- the frame undistorted before it is measured (cv2.initUndistortRectifyMap + cv2.remap, the
  new camera matrix the same K): the edge model (controller/measure/fit.py) fits straight lines
  to the pixels, and under distortion a straight edge is curved, so correcting only the fitted
  endpoints (cv2.undistortPoints) would leave the line fits bent and the predicted segments and
  corner candidates (projected by a pinhole) off; an undistorted frame makes every step after it,
  prediction, fit, corners and back-projection, the pinhole it assumes. The resampling is Lanczos
  (cv2.INTER_LANCZOS4): bilinear shifts a sharp edge with its sub-pixel phase (simulated pocket
  block, k1 = -0.3: 0.038 mm rms length error against 0.0057 mm for an ideal lens; Lanczos 0.0088 mm).
  The maps are kept per K.

The planner keeps its nominal model: the calibration corrects the measurement, not the plan
(its effect on visibility and focus is a fraction of a pixel and of the depth of field).
"""
from __future__ import annotations

import math

import cv2
import numpy as np


def thin_lens_image_distance(f: float, D: float) -> float:
    return f * D / (D - f) if math.isfinite(D) else f


class CalibratedCamera:
    def __init__(self, calibration, focal_length_mm: float, size: tuple[int, int] | None = None):
        c = calibration
        if size is not None and tuple(size) != (c.width_px, c.height_px):
            raise ValueError(f"camera.calibration: calibrated at {c.width_px} x {c.height_px} px, the camera "
                             f"measures {size[0]} x {size[1]} px")
        self.fx, self.fy, self.cx, self.cy = c.fx_px, c.fy_px, c.cx_px, c.cy_px
        self.dist = np.asarray(c.distortion, float)
        self.size = (int(c.width_px), int(c.height_px))
        self.d_cal = thin_lens_image_distance(float(focal_length_mm), float(c.focus_distance_mm))
        self._maps: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def intrinsics(self, image_distance_mm: float) -> np.ndarray:
        s = float(image_distance_mm) / self.d_cal
        return np.array([[self.fx * s, 0.0, self.cx], [0.0, self.fy * s, self.cy], [0.0, 0.0, 1.0]])

    def undistort(self, image: np.ndarray, K: np.ndarray) -> np.ndarray:
        """The frame as the pinhole ``K`` would see it (a frame of another size is returned as
        it is: the measurement refuses it)."""
        if not self.dist.any() or (image.shape[1], image.shape[0]) != self.size:
            return image
        key = np.asarray(K, float).tobytes()
        if key not in self._maps:
            if len(self._maps) > 32:
                self._maps.clear()
            self._maps[key] = cv2.initUndistortRectifyMap(K, self.dist, None, K, self.size, cv2.CV_32FC1)
        mx, my = self._maps[key]
        out: np.ndarray = cv2.remap(image, mx, my, cv2.INTER_LANCZOS4, borderMode=cv2.BORDER_REPLICATE)
        return out
