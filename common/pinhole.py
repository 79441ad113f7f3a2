"""The pinhole camera matrix every layer builds the same way (OpenCV K): focal length in pixels
from the image distance and the pixel pitch, principal point at the sensor's centre (pixel
centres at integer coordinates 0..W-1)."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def pinhole_matrix(image_distance_mm: float, pixel_pitch_mm: Sequence[float], width_px: int,
                   height_px: int) -> np.ndarray:
    """K (3, 3) in pixels for image distance d: [[d/rx, 0, (W-1)/2], [0, d/ry, (H-1)/2], [0, 0, 1]]."""
    d = float(image_distance_mm)
    rx, ry = (float(v) for v in pixel_pitch_mm)
    return np.array([[d / rx, 0.0, (width_px - 1) / 2.0],
                     [0.0, d / ry, (height_px - 1) / 2.0],
                     [0.0, 0.0, 1.0]])
