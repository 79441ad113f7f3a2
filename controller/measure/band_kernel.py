"""Compiled pixel selection and sampling of the edge search (numba, cached on disk):
fit._fit_pixels' band walk, corner exclusion, station filter and thinning in one pass over
the candidates; the caliper's bilinear profiles (fit.caliper_points); the median.

The same comparisons on the same floating-point expressions as the NumPy form it replaces
(fit.band_pixels and the filters of fit._fit_pixels_reference; the trigonometric values
come in from the caller), so the selection is identical, pixel for pixel and in order
(tests/unit/test_measure_edge_kernel.py). A 5-entity image selects some 150,000 candidate
pixels in 14 fits; in NumPy each filter pass allocated and copied them again. The caliper's
samples are scipy.ndimage.map_coordinates' (order 1, mode "nearest") operation for
operation, without the (k, width, n, 2) coordinate array.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def fit_pixels_kernel(walk_x, walk, centre, offs, n0, n1, d0, d1, rho, half_width, t0, t1, W, H,
                      ex_c, ex_s, ex_rho, ex_dist, tk, t_tol, max_pixels, core_half_width):  # pragma: no cover
    """Pixels (X, Y) (intp) of the band |s| <= half_width, t0 <= t <= t1 in the W x H image,
    walking columns (``walk_x``: X = walk[i], Y = centre[i] + offs[j]) or rows; each clear of
    the excluded lines (|ex_c x + ex_s y - ex_rho| >= ex_dist), within t_tol of a kept
    station tk (sorted; none: no station filter), then thinned to ``max_pixels`` (< 0: no cap):
    tails (|s| > core_half_width) every k-th walking column/row first, all of it if that is
    not enough."""
    cap = walk.size * offs.size
    X = np.empty(cap, np.intp)
    Y = np.empty(cap, np.intp)
    S = np.empty(cap)
    m = 0
    nk = tk.size
    for i in range(walk.size):
        for j in range(offs.size):
            if walk_x:
                xf = walk[i]
                yf = centre[i] + offs[j]
            else:
                yf = walk[i]
                xf = centre[i] + offs[j]
            s = xf * n0 + yf * n1 - rho
            t = xf * d0 + yf * d1
            if not ((abs(s) <= half_width) and (t >= t0) and (t <= t1) and (xf >= 0) and (xf < W)
                    and (yf >= 0) and (yf < H)):
                continue
            clear = True
            for e in range(ex_c.size):
                if not (abs(xf * ex_c[e] + yf * ex_s[e] - ex_rho[e]) >= ex_dist[e]):
                    clear = False
                    break
            if not clear:
                continue
            if nk > 0:
                if nk > 1:
                    k = min(max(np.searchsorted(tk, t), 1), nk - 1)
                    near = min(abs(t - tk[k - 1]), abs(t - tk[k]))
                else:
                    near = abs(t - tk[0])
                if not (near <= t_tol):
                    continue
            X[m] = int(xf)
            Y[m] = int(yf)
            S[m] = s
            m += 1
    if max_pixels < 0 or m <= max_pixels:
        return X[:m].copy(), Y[:m].copy()
    n_core = 0
    for i in range(m):
        if abs(S[i]) <= core_half_width:
            n_core += 1
    tail_keep = (max_pixels - n_core) / max(m - n_core, 1)
    use_core = tail_keep >= 0.25
    stride = math.ceil(1.0 / tail_keep) if use_core else math.ceil(m / max_pixels)
    q = 0
    for i in range(m):
        key = X[i] if walk_x else Y[i]
        if (use_core and abs(S[i]) <= core_half_width) or key % stride == 0:
            X[q] = X[i]
            Y[q] = Y[i]
            q += 1
    return X[:q].copy(), Y[:q].copy()


@njit(cache=True)
def _bilinear_nearest(img, yy, xx):  # pragma: no cover - compiled
    """scipy.ndimage.map_coordinates(img, [[yy], [xx]], order=1, mode="nearest") at one point:
    the coordinate clamped to the image, weights (1 - f, 1 - (1 - f)), the four products summed
    row-major as scipy does."""
    H, W = img.shape
    cy = 0.0 if yy < 0 else (H - 1.0 if yy > H - 1 else yy)
    cx = 0.0 if xx < 0 else (W - 1.0 if xx > W - 1 else xx)
    r0, c0 = int(math.floor(cy)), int(math.floor(cx))
    fy, fx = cy - math.floor(cy), cx - math.floor(cx)
    wy0, wx0 = 1.0 - fy, 1.0 - fx
    wy1, wx1 = 1.0 - wy0, 1.0 - wx0
    r1 = r0 + 1 if r0 + 1 < H else max(H - 2, 0)       # scipy's mirrored edge index (weight 0)
    c1 = c0 + 1 if c0 + 1 < W else max(W - 2, 0)
    t = 0.0
    t += float(img[r0, c0]) * wy0 * wx0
    t += float(img[r0, c1]) * wy0 * wx1
    t += float(img[r1, c0]) * wy1 * wx0
    t += float(img[r1, c1]) * wy1 * wx1
    return t


@njit(cache=True)
def caliper_profiles(img, base, d, n, ts, ws, us):  # pragma: no cover - compiled
    """prof (k, nu): the mean over the caliper's width (ws, along d) of the bilinear samples at
    base + ts[i] d + ws[j] d + us[l] n (x, y), as fit.caliper_points formed them."""
    k, w, nu = ts.size, ws.size, us.size
    prof = np.empty((k, nu))
    for i in range(k):
        for l in range(nu):
            acc = 0.0
            for j in range(w):
                px = base[0] + ts[i] * d[0] + ws[j] * d[0] + us[l] * n[0]
                py = base[1] + ts[i] * d[1] + ws[j] * d[1] + us[l] * n[1]
                v = _bilinear_nearest(img, py, px)
                acc = v if j == 0 else acc + v
            prof[i, l] = acc / w
    return prof


@njit(cache=True)
def median(a):  # pragma: no cover - compiled
    """np.median of a 1-D array (numba's selection: the same value)."""
    return np.median(a)


@njit(cache=True)
def median_abs_deviation(a):  # pragma: no cover - compiled
    """median(|a - median(a)|) of a 1-D array (unscaled)."""
    return np.median(np.abs(a - np.median(a)))
