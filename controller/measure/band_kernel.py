"""Compiled pixel selection of the edge fit (numba, cached on disk): fit._fit_pixels' band
walk, corner exclusion, station filter and thinning in one pass over the candidates.

The same comparisons on the same floating-point expressions as the NumPy form it replaces
(fit.band_pixels and the filters of fit._fit_pixels_reference; the trigonometric values
come in from the caller), so the selection is identical, pixel for pixel and in order
(tests/unit/test_measure_edge_kernel.py). A 5-entity image selects some 150,000 candidate
pixels in 14 fits; in NumPy each filter pass allocated and copied them again.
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
