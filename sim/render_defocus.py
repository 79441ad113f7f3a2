"""The renderer's defocus: a depth-dependent Gaussian blur applied only around the edge pixels
(whole pixels, or the 2x sub-cell grid for blurs of 0.4-1 px)."""
from __future__ import annotations

import numpy as np
from scipy import ndimage


def _dilate(mask, r):
    if r <= 0:
        return mask
    m = ndimage.maximum_filter1d(mask.view(np.uint8), 2 * r + 1, axis=1)
    return ndimage.maximum_filter1d(m, 2 * r + 1, axis=0).view(bool)


def defocus_sparse(img, edge, invz_filled, k_sigma, pitch):
    """Depth-dependent Gaussian blur, evaluated only where the image is not locally uniform.

    The scene image is flat away from ``edge`` pixels, and blurring leaves flat regions
    unchanged, so only pixels within 4 sd of an edge pixel are recomputed, by a separable
    gather with each output pixel's own sd (sd_x, sd_y in px from its depth). Returns a new
    image. k_sigma(invz) -> blur sd in mm on the sensor (array)."""
    H, W = img.shape
    sig_mm = k_sigma(invz_filled[edge])
    if sig_mm.size == 0:
        return img
    smax = float(sig_mm.max()) / min(pitch)
    if smax < 0.05:
        return img
    R = int(np.ceil(4 * smax))
    band = _dilate(edge, R)
    hband = _dilate(band, 0) | ndimage.maximum_filter1d(band.view(np.uint8), 2 * R + 1, axis=0).view(bool)
    ks = np.arange(-R, R + 1, dtype=np.float64)
    # horizontal pass at hband pixels with the sd of the pixel itself
    hy, hx = np.nonzero(hband)
    sx = np.maximum(k_sigma(invz_filled[hy, hx]) / pitch[0], 1e-3)
    wts = np.exp(-0.5 * (ks[None, :] / sx[:, None]) ** 2)
    wts /= wts.sum(1, keepdims=True)
    cols = np.clip(hx[:, None] + ks.astype(np.int64)[None, :], 0, W - 1)
    hb = img.copy()
    hb[hy, hx] = np.einsum("ij,ij->i", wts, img[hy[:, None], cols])
    # vertical pass at band pixels
    by, bx = np.nonzero(band)
    sy = np.maximum(k_sigma(invz_filled[by, bx]) / pitch[1], 1e-3)
    wts = np.exp(-0.5 * (ks[None, :] / sy[:, None]) ** 2)
    wts /= wts.sum(1, keepdims=True)
    rows = np.clip(by[:, None] + ks.astype(np.int64)[None, :], 0, H - 1)
    out = img.copy()
    out[by, bx] = np.einsum("ij,ij->i", wts, hb[rows, bx[:, None]])
    return out


def defocus_sparse_fine(img, em, ey, ex, sub_vals, izf, k_sigma, pitch):
    """As :func:`_defocus_sparse`, on a grid twice as fine, without building it.

    The fine grid's value at sub-cell (yf, xf) is the pixel's value, or for edge pixels
    (ey, ex) the mean of its own samples in that quarter (``sub_vals`` (n, 2, 2)). The
    blur (sd in fine cells = 2 x the pixel sd) is gathered separably at the sub-cells of the
    pixels that change; each output pixel is the mean of its four blurred sub-cells."""
    H, W = img.shape
    sig_mm = k_sigma(izf[em])
    smax = 2.0 * float(sig_mm.max()) / min(pitch)          # in fine cells
    Rf = int(np.ceil(3.5 * smax))
    Rc = Rf // 2 + 1
    band = _dilate(em, Rc)
    hband = ndimage.maximum_filter1d(band.view(np.uint8), 2 * Rc + 1, axis=0).view(bool)
    idx = np.full((H, W), -1, np.int64)
    idx[ey, ex] = np.arange(ey.size)
    ks = np.arange(-Rf, Rf + 1)

    def F(yf, xf):
        yf = np.clip(yf, 0, 2 * H - 1)
        xf = np.clip(xf, 0, 2 * W - 1)
        cy, cx = yf >> 1, xf >> 1
        out = img[cy, cx].astype(np.float64)
        k = idx[cy, cx]
        e = k >= 0
        out[e] = sub_vals[k[e], yf[e] & 1, xf[e] & 1]
        return out

    def cells(mask):
        y, x = np.nonzero(mask)
        yf = (2 * y[:, None] + np.array([0, 0, 1, 1])[None, :]).ravel()
        xf = (2 * x[:, None] + np.array([0, 1, 0, 1])[None, :]).ravel()
        return y, x, yf, xf

    # horizontal pass at the sub-cells of hband, stored by (fine row, fine col) in a
    # row-indexed table: position of every hband sub-cell
    hy, hx, hyf, hxf = cells(hband)
    sx = np.maximum(2.0 * k_sigma(izf[hy, hx]) / pitch[0], 1e-3)
    sx = np.repeat(sx, 4)
    wts = np.exp(-0.5 * (ks[None, :] / sx[:, None]) ** 2)
    wts /= wts.sum(1, keepdims=True)
    vals = F(np.repeat(hyf[:, None], ks.size, 1), hxf[:, None] + ks[None, :])
    hb_vals = np.einsum("ij,ij->i", wts, vals)
    pos = np.full((H, W), -1, np.int64)
    pos[hy, hx] = np.arange(hy.size)
    # vertical pass at the sub-cells of band
    by, bx, byf, bxf = cells(band)
    sy = np.maximum(2.0 * k_sigma(izf[by, bx]) / pitch[1], 1e-3)
    sy = np.repeat(sy, 4)
    wts = np.exp(-0.5 * (ks[None, :] / sy[:, None]) ** 2)
    wts /= wts.sum(1, keepdims=True)
    ry = np.clip(byf[:, None] + ks[None, :], 0, 2 * H - 1)
    rx = np.repeat(bxf[:, None], ks.size, 1)
    p = pos[ry >> 1, rx >> 1]
    src = hb_vals[4 * p + 2 * (ry & 1) + (rx & 1)]
    outf = np.einsum("ij,ij->i", wts, src)
    out = img.astype(np.float64, copy=True)
    out[by, bx] = outf.reshape(-1, 4).mean(1)
    return out


# ------------------------------------------------------------------------------ render
