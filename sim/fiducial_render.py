"""Draw the fixture's ArUco markers (the cell's ``fiducials``, controller/measure/fiducial_pose.py
Fiducials) into a simulated image from the true camera pose (issue 17 item 5).

Each marker is its cv2.aruco image (black border included) with a white quiet zone of one cell
around it (seen from behind: a uniform grey plate, which hides what is behind it), printed ``size_mm`` across the black square, lying on its plane in the part frame. A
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


def _marker_rois(shape, fiducials, cam_T_part: np.ndarray, K: np.ndarray, supersample: int, px_per_cell: int):
    """Per marker in view: (marker, (x0, y0, x1, y1), premultiplied DN layer, coverage) of its
    bounding box in whole output pixels (module doc)."""
    h, w = shape
    ss = int(supersample)
    S = np.array([[ss, 0.0, (ss - 1) / 2.0], [0.0, ss, (ss - 1) / 2.0], [0.0, 0.0, 1.0]])
    d = fiducials.aruco_dictionary()
    bits = int(d.markerSize)
    far_first = sorted(fiducials.markers, key=lambda m: -float((np.asarray(cam_T_part, float) @ m.part_T_marker)[2, 3]))
    for m in far_first:                                         # painted far to near: a nearer plate hides
        cam_T_marker = np.asarray(cam_T_part, float) @ m.part_T_marker
        if np.any((cam_T_part @ np.c_[m.corners_part(), np.ones(4)].T)[2] <= 0):
            continue                                            # behind the camera
        tex = _texture(d, m.id, bits, px_per_cell)
        if cam_T_marker[:3, 2] @ cam_T_marker[:3, 3] >= 0:
            tex = np.full_like(tex, 0.5)                        # seen from behind: the plate's grey back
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
        acc, cover = (cv2.resize(cv2.warpPerspective(src, Hr, size, flags=cv2.INTER_LINEAR, borderValue=0.0),
                                 (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
                      for src in (tex, np.ones_like(tex)))
        yield m, (x0, y0, x1, y1), cover * BLACK_DN + acc * (WHITE_DN - BLACK_DN), np.clip(cover, 0.0, 1.0)


def draw_markers(background: np.ndarray, fiducials, cam_T_part: np.ndarray, K: np.ndarray, *,
                 supersample: int = 3, px_per_cell: int = 24) -> np.ndarray:
    """``background`` (h, w) float DN with every marker drawn at ``cam_T_part`` (module doc)."""
    out = np.array(background, float)
    for _m, (x0, y0, x1, y1), dn, cover in _marker_rois(out.shape, fiducials, cam_T_part, K, supersample, px_per_cell):
        out[y0:y1, x0:x1] = out[y0:y1, x0:x1] * (1.0 - cover) + dn
    return out


def marker_depth(m, cam_T_part: np.ndarray, K: np.ndarray, box) -> np.ndarray:
    """(y1 - y0, x1 - x0) the depth z (mm) of the marker's plane along each pixel's ray."""
    x0, y0, x1, y1 = box
    T = np.asarray(cam_T_part, float) @ m.part_T_marker
    n, c = T[:3, 2], float(T[:3, 2] @ T[:3, 3])
    u, v = np.meshgrid(np.arange(x0, x1, dtype=float), np.arange(y0, y1, dtype=float))
    rx, ry = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        z: np.ndarray = c / (n[0] * rx + n[1] * ry + n[2])
    return z


def draw_in_scene(radiance: np.ndarray, invz: np.ndarray, fiducials, cam_T_part: np.ndarray, K: np.ndarray, *,
                  dn_per_radiance: float, blur_sd_px=None, supersample: int = 3,
                  px_per_cell: int = 24) -> np.ndarray:
    """The rendered scene's radiance (h, w) with the markers drawn where the part (its 1/z per
    pixel ``invz``, 0 where no part) does not hide them: a marker pixel shows where its plane is
    nearer than the part's surface. Marker grey levels BLACK_DN / WHITE_DN at the render's
    ``dn_per_radiance`` (the print is exposed as the charuco views are); ``blur_sd_px(z)``: the
    lens's defocus sd (px) at depth z mm, applied to each marker at its centre's depth."""
    out = np.array(radiance, np.float32)
    for m, box, dn, cover in _marker_rois(out.shape, fiducials, cam_T_part, K, supersample, px_per_cell):
        x0, y0, x1, y1 = box
        if blur_sd_px is not None:
            zc = float((np.asarray(cam_T_part, float) @ m.part_T_marker)[2, 3])
            s = float(blur_sd_px(zc))
            if s >= 0.2:
                dn, cover = (cv2.GaussianBlur(a.astype(np.float32), (0, 0), s) for a in (dn, cover))
        z = marker_depth(m, cam_T_part, K, box)
        iz = invz[y0:y1, x0:x1]
        shown = (iz <= 0) | (np.nan_to_num(1.0 / np.where(iz > 0, iz, 1.0), nan=np.inf) > z + 0.5)
        cov = np.where(shown, cover, 0.0)
        dnv = np.where(shown, dn, 0.0) / float(dn_per_radiance)
        out[y0:y1, x0:x1] = out[y0:y1, x0:x1] * (1.0 - cov) + dnv
    return out
