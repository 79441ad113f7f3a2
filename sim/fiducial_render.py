"""Draw the fixture's ArUco markers (the cell's ``fiducials``, controller/measure/fiducial_pose.py
Fiducials) into a simulated image from the true camera pose (issue 17 item 5).

Each marker is its cv2.aruco image (black border included) with a white quiet zone of one cell
around it, printed ``size_mm`` across the black square, lying on its plane in the part frame. A
pinhole camera without distortion maps that plane to the image by a homography, so each marker
is drawn by cv2.warpPerspective at ``supersample`` x the image resolution and averaged down to
the pixel (cv2.INTER_AREA: the sensor's pixel area), composited over the background with its
coverage (a warped mask). Black 30 DN, white 230 DN as sim/charuco_views.py; the caller adds the
lens blur and the sensor noise.
"""
from __future__ import annotations

import cv2
import numpy as np

BLACK_DN, WHITE_DN = 30.0, 230.0


def _texture(dictionary, marker_id: int, bits: int, px_per_cell: int) -> np.ndarray:
    side = (bits + 2) * px_per_cell
    m = cv2.aruco.generateImageMarker(dictionary, marker_id, side, borderBits=1).astype(np.float32) / 255.0
    return np.pad(m, px_per_cell, constant_values=1.0)


def draw_markers(background: np.ndarray, fiducials, cam_T_part: np.ndarray, K: np.ndarray, *,
                 supersample: int = 3, px_per_cell: int = 24) -> np.ndarray:
    """``background`` (h, w) float DN with every marker drawn at ``cam_T_part`` (module doc)."""
    h, w = background.shape
    ss = int(supersample)
    S = np.array([[ss, 0.0, (ss - 1) / 2.0], [0.0, ss, (ss - 1) / 2.0], [0.0, 0.0, 1.0]])
    d = fiducials.aruco_dictionary()
    bits = int(d.markerSize)
    acc = np.zeros((h, w), np.float32)
    cover = np.zeros_like(acc)
    for m in fiducials.markers:
        cam_T_marker = np.asarray(cam_T_part, float) @ m.part_T_marker
        if np.any((cam_T_part @ np.c_[m.corners_part(), np.ones(4)].T)[2] <= 0):
            continue                                            # behind the camera
        tex = _texture(d, m.id, bits, px_per_cell)
        n = tex.shape[0]
        half = m.size_mm / 2.0 * (bits + 4) / (bits + 2)       # quiet zone included
        mm_per_px = 2 * half / n
        # texture pixel (u, v) -> marker plane (x, y): x = (u + 0.5) mm_per_px - half, y = half - (v + 0.5) mm_per_px
        M = np.array([[mm_per_px, 0.0, 0.5 * mm_per_px - half], [0.0, -mm_per_px, half - 0.5 * mm_per_px],
                      [0.0, 0.0, 1.0]])
        H = S @ K @ cam_T_marker[:3][:, [0, 1, 3]] @ M
        # only the marker's bounding box (in whole output pixels) is warped, the homography shifted to it
        q = H @ np.array([[-0.5, -0.5, 1], [n - 0.5, -0.5, 1], [n - 0.5, n - 0.5, 1], [-0.5, n - 0.5, 1]], float).T
        q = q[:2] / q[2] / ss
        x0, y0 = max(int(np.floor(q[0].min())) - 1, 0), max(int(np.floor(q[1].min())) - 1, 0)
        x1, y1 = min(int(np.ceil(q[0].max())) + 1, w), min(int(np.ceil(q[1].max())) + 1, h)
        if x1 <= x0 or y1 <= y0:
            continue                                            # outside the image
        Hr = np.array([[1.0, 0.0, -x0 * ss], [0.0, 1.0, -y0 * ss], [0.0, 0.0, 1.0]]) @ H
        size = ((x1 - x0) * ss, (y1 - y0) * ss)
        for src, dst in ((tex, acc), (np.ones_like(tex), cover)):
            roi = cv2.warpPerspective(src, Hr, size, flags=cv2.INTER_LINEAR, borderValue=0.0)
            dst[y0:y1, x0:x1] += cv2.resize(roi, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    cover = np.clip(cover, 0.0, 1.0)
    marker_dn = cover * BLACK_DN + acc * (WHITE_DN - BLACK_DN)       # premultiplied by the coverage
    out: np.ndarray = background * (1.0 - cover) + marker_dn
    return out
