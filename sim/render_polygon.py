"""Exact pixel-area coverage of 2-D polygons, and blurred polygon images with known truth.

Pixel convention (OpenCV): the centre of pixel (row i, column j) is at (x, y) = (j, i);
the pixel covers x in [j - 1/2, j + 1/2], y in [i - 1/2, i + 1/2].

``polygon_coverage`` computes, for every pixel, the exact fraction of its area inside
a polygon (any simple polygon, either orientation; several rings combine by signed
area, so a hole is a ring of the opposite orientation). It uses the signed-area
accumulation of scan-converting font rasterisers: by Green's theorem the area of
polygon ∩ cell is  sum over directed edges of  ∫ clamp(y_bottom(cell) - y_edge(x), 0, 1) dx
over the part of the edge inside the cell's column; each edge is split at integer x,
its partial rows are integrated analytically (the integrand is a clamped linear
function) and its full rows go into a difference array summed down each column.
Vectorised over edge pieces; cost ~ total edge length in pixels.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage


def _clamp_integral_avg(t0, t1):
    """Mean of clamp(t, 0, 1) for t linear between t0 and t1 (arrays)."""
    def F(t):
        return np.where(t <= 0.0, 0.0, np.where(t >= 1.0, t - 0.5, 0.5 * t * t))
    dt = t1 - t0
    small = np.abs(dt) < 1e-12
    safe = np.where(small, 1.0, dt)
    avg = (F(t1) - F(t0)) / safe
    mid = np.clip(0.5 * (t0 + t1), 0.0, 1.0)
    return np.where(small, mid, avg)


def polygon_coverage(rings, width: int, height: int) -> np.ndarray:
    """Exact area fraction of each pixel inside the polygon.

    rings: one ring (n, 2) of (x, y) pixel coordinates, or a list of rings (holes in the
    opposite orientation). Returns (height, width) float64 in [0, 1].
    """
    if isinstance(rings, np.ndarray) and rings.ndim == 2:
        rings = [rings]
    P0, P1 = [], []
    for r in rings:
        r = np.asarray(r, float)
        if r.ndim != 2 or r.shape[1] != 2 or len(r) < 3:
            raise ValueError(f"polygon ring must be (n>=3, 2), got shape {r.shape}")
        if not np.all(np.isfinite(r)):
            raise ValueError("polygon ring has non-finite coordinates")
        P0.append(r)
        P1.append(np.roll(r, -1, axis=0))
    p0 = np.concatenate(P0) + 0.5       # shift: pixel j spans [j, j+1]
    p1 = np.concatenate(P1) + 0.5
    acc = np.zeros((height + 1) * width)
    full = np.zeros((height + 1) * width)
    # --- split edges at integer x
    x0, y0, x1, y1 = p0[:, 0], p0[:, 1], p1[:, 0], p1[:, 1]
    sign = np.where(x1 > x0, 1.0, -1.0)
    xa, xb = np.minimum(x0, x1), np.maximum(x0, x1)
    keep = xb > xa
    xa, xb, sign = xa[keep], xb[keep], sign[keep]
    ya = np.where(x1 > x0, y0, y1)[keep]
    yb = np.where(x1 > x0, y1, y0)[keep]
    slope = (yb - ya) / (xb - xa)
    c0 = np.floor(xa).astype(np.int64)
    c1 = np.ceil(xb).astype(np.int64) - 1
    n = c1 - c0 + 1
    e = np.repeat(np.arange(len(xa)), n)
    col = c0[e] + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n))
    px0 = np.maximum(xa[e], col)
    px1 = np.minimum(xb[e], col + 1.0)
    ok = (px1 > px0) & (col >= 0) & (col < width)
    e, col, px0, px1 = e[ok], col[ok], px0[ok], px1[ok]
    py0 = ya[e] + slope[e] * (px0 - xa[e])
    py1 = ya[e] + slope[e] * (px1 - xa[e])
    dx = (px1 - px0) * sign[e]
    ymin, ymax = np.minimum(py0, py1), np.maximum(py0, py1)
    r0 = np.floor(ymin).astype(np.int64)
    r1 = np.floor(ymax).astype(np.int64)
    # full rows below the piece: row r1 + 1 onwards gets dx
    rs = np.clip(r1 + 1, 0, height)
    full += np.bincount(rs * width + col, weights=dx, minlength=(height + 1) * width)
    # partial rows r0..r1
    m = r1 - r0 + 1
    q = np.repeat(np.arange(len(r0)), m)
    row = r0[q] + (np.arange(m.sum()) - np.repeat(np.cumsum(m) - m, m))
    okr = (row >= 0) & (row < height)
    q, row = q[okr], row[okr]
    t0 = row + 1.0 - py0[q]
    t1 = row + 1.0 - py1[q]
    contrib = dx[q] * _clamp_integral_avg(t0, t1)
    acc += np.bincount(row * width + col[q], weights=contrib, minlength=(height + 1) * width)
    cov = acc.reshape(height + 1, width) + np.cumsum(full.reshape(height + 1, width), axis=0)
    cov = np.abs(cov[:height])
    return np.clip(cov, 0.0, 1.0)


def blurred_polygon_image(rings, width: int, height: int, *, low: float, high: float,
                          blur_px: float = 0.0, oversample: int = 4) -> np.ndarray:
    """Noise-free image of a polygon of level ``high`` on ``low``: the scene blurred by
    a Gaussian of sd ``blur_px`` (continuous, applied on a grid ``oversample`` times
    finer than the pixels, whose sub-cells are exact coverages) and area-averaged over
    each pixel. Returns (height, width) float64."""
    if blur_px <= 0:
        cov = polygon_coverage(rings, width, height)
    else:
        s = int(oversample)
        if isinstance(rings, np.ndarray) and rings.ndim == 2:
            rings = [rings]
        fine = [(np.asarray(r, float) + 0.5) * s - 0.5 for r in rings]
        cf = polygon_coverage(fine, width * s, height * s)
        cf = ndimage.gaussian_filter(cf, blur_px * s, mode="nearest", truncate=5.0)
        cov = cf.reshape(height, s, width, s).mean(axis=(1, 3))
    return low + (high - low) * cov


def quantize(image: np.ndarray, bits: int = 8) -> np.ndarray:
    """Round to integers and clip to the sensor range (uint8 for 8 bits, else uint16)."""
    top = (1 << bits) - 1
    out = np.clip(np.rint(image), 0, top)
    return out.astype(np.uint8 if bits <= 8 else np.uint16)
