"""Compiled passes of the renderer's defocus (numba, cached on disk): sim/render_defocus.py.

One pass along rows (axis 1) or columns (axis 0) at a list of output pixels: each output
pixel p is the weighted mean of the pixels q = p + k e_axis, |k| <= R, with the weight

    w(p, q) = exp(-k^2 / (2 s^2)) / Z(s),   s = sd(q), or min(sd(q), sd(p)) when q is behind p

(sd the blur sd of the surface seen at the pixel, px; behind: inverse depth of q below p's by
more than ``behind_rel``; Z(s) = sum_k exp(-k^2 / (2 s^2)) over |k| <= R, so every source
spreads unit weight), normalised over q. ``table`` holds Z on s = 0, step, 2 step, ...
(linear interpolation; s beyond the table takes its last value: the kernel is flat there).
The same arithmetic as sim/render_defocus.py's NumPy reference (``reference_pass``), checked
in tests/unit/test_render_defocus_occlusion.py.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _z(table, step, s):  # pragma: no cover - compiled
    u = s / step
    i = int(u)
    if i >= table.size - 1:
        return table[table.size - 1]
    f = u - i
    return table[i] * (1.0 - f) + table[i + 1] * f


@njit(cache=True)
def blur_pass(src, ys, xs, axis, R, sig, iz, table, step, behind_rel):  # pragma: no cover - compiled
    """(n,) the pass at output pixels (ys[i], xs[i]) of the image ``src`` (H, W); ``sig`` (H, W)
    the blur sd (px, along this axis), ``iz`` (H, W) the inverse depth per pixel. Sources
    beyond the image border are the border pixel (as NumPy's clipped indices)."""
    H, W = src.shape
    n = ys.size
    out = np.empty(n)
    for i in range(n):
        y, x = ys[i], xs[i]
        sd, izd = sig[y, x], iz[y, x]
        lim = izd * (1.0 - behind_rel)
        acc = 0.0
        wsum = 0.0
        for k in range(-R, R + 1):
            if axis == 1:
                yy, xx = y, min(max(x + k, 0), W - 1)
            else:
                yy, xx = min(max(y + k, 0), H - 1), x
            s = sig[yy, xx]
            if iz[yy, xx] < lim and sd < s:
                s = sd
            w = math.exp(-0.5 * (k / s) ** 2) / _z(table, step, s)
            acc += w * src[yy, xx]
            wsum += w
        out[i] = acc / wsum
    return out


@njit(cache=True)
def fine_row_pass(img, idx, sub_vals, yfs, xfs, R, sig, iz, table, step, behind_rel):  # pragma: no cover
    """The row pass on the 2x sub-cell grid (render_defocus.defocus_sparse_fine): sub-cell
    (yf, xf) is pixel (yf >> 1, xf >> 1)'s value, or an edge pixel's (``idx`` >= 0) own samples
    in that quarter, ``sub_vals[idx, yf & 1, xf & 1]``; ``sig`` in sub-cells, per pixel."""
    H, W = img.shape
    n = yfs.size
    out = np.empty(n)
    for i in range(n):
        yf = min(max(yfs[i], 0), 2 * H - 1)
        xf0 = xfs[i]
        cy, cx0 = yf >> 1, min(max(xf0, 0), 2 * W - 1) >> 1
        sd, izd = sig[cy, cx0], iz[cy, cx0]
        lim = izd * (1.0 - behind_rel)
        acc = 0.0
        wsum = 0.0
        for k in range(-R, R + 1):
            xf = min(max(xf0 + k, 0), 2 * W - 1)
            cx = xf >> 1
            s = sig[cy, cx]
            if iz[cy, cx] < lim and sd < s:
                s = sd
            j = idx[cy, cx]
            v = sub_vals[j, yf & 1, xf & 1] if j >= 0 else img[cy, cx]
            w = math.exp(-0.5 * (k / s) ** 2) / _z(table, step, s)
            acc += w * v
            wsum += w
        out[i] = acc / wsum
    return out


@njit(cache=True)
def fine_col_pass(hb_vals, pos, yfs, xfs, R, H, sig, iz, table, step, behind_rel):  # pragma: no cover
    """The column pass on the sub-cell grid over the row pass's values ``hb_vals`` (4 per
    pixel of the row pass, ``pos`` (H, W) its index per pixel)."""
    n = yfs.size
    out = np.empty(n)
    for i in range(n):
        yf0, xf = yfs[i], xfs[i]
        cx = xf >> 1
        cy0 = min(max(yf0, 0), 2 * H - 1) >> 1
        sd, izd = sig[cy0, cx], iz[cy0, cx]
        lim = izd * (1.0 - behind_rel)
        acc = 0.0
        wsum = 0.0
        for k in range(-R, R + 1):
            yf = min(max(yf0 + k, 0), 2 * H - 1)
            cy = yf >> 1
            s = sig[cy, cx]
            if iz[cy, cx] < lim and sd < s:
                s = sd
            v = hb_vals[4 * pos[cy, cx] + 2 * (yf & 1) + (xf & 1)]
            w = math.exp(-0.5 * (k / s) ** 2) / _z(table, step, s)
            acc += w * v
            wsum += w
        out[i] = acc / wsum
    return out


def z_table(R: int, top: float, size: int = 4096) -> tuple[np.ndarray, float]:
    """(Z on 0, step, ..., top; step): Z(s) = sum_{|k| <= R} exp(-k^2 / (2 s^2)), Z(0) = 1."""
    top = max(float(top), 1e-3)
    s = np.linspace(0.0, top, size)
    k = np.arange(-R, R + 1, dtype=np.float64)
    z = np.ones(size)
    z[1:] = np.exp(-0.5 * (k[None, :] / s[1:, None]) ** 2).sum(1)
    return z, float(s[1] - s[0])
