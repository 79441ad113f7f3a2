"""The renderer's defocus: a depth-dependent Gaussian blur applied only around the edge pixels
(whole pixels, or the 2x sub-cell grid for blurs of 0.4-1 px).

Each pass (along rows, then columns) forms an output pixel p from the pixels q around it, each
spread by **its own** blur (the circle of confusion of the surface seen at q: a point's light
leaves it with the blur of its depth), with one occlusion rule: a source behind the surface
seen at p (farther by more than ``BEHIND_REL``) reaches p with at most p's blur (an in-focus
surface at p blocks the farther light that would arrive there; a defocused one passes it in
proportion). The weights are normalised at p, so a flat region stays flat and, at one depth,
this is the ordinary Gaussian blur of that depth.

Until issue 13 every output pixel gathered its neighbours with its own blur: a surface far
behind an in-focus edge gathered the edge's light over its own, wider blur. On the stepped
block's setting 1 (the riser head-on, the camera level with the top face) the top face,
lowered at one corner by the part's form and seen at grazing incidence as a sub-pixel sliver
150 mm deep beside the in-focus riser edge, gathered the riser's light with a ~1 px blur:
the riser's edge rendered 0.2-0.3 px too wide there, and e6 read +0.0316 mm (7 robust sd) in
the certified truth run (part 1029; tests/unit/test_render_defocus_occlusion.py).
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from sim.render_defocus_kernel import blur_pass, fine_col_pass, fine_row_pass, z_table

BEHIND_REL = 0.005      # a source more than 0.5 % deeper than the surface at p is behind it


def reference_pass(src, ys, xs, axis, R, sig, iz, behind_rel=BEHIND_REL):
    """NumPy form of the compiled pass (sim/render_defocus_kernel.blur_pass), with Z summed
    exactly: the weights of the sources at offsets -R..R of every output pixel (ys, xs) along
    ``axis``, each source's own sd (at most the output pixel's for a source behind it), each
    source's Gaussian normalised over the kernel, then the weights normalised per pixel."""
    H, W = src.shape
    ks = np.arange(-R, R + 1)
    if axis == 1:
        q = (ys[:, None], np.clip(xs[:, None] + ks[None, :], 0, W - 1))
    else:
        q = (np.clip(ys[:, None] + ks[None, :], 0, H - 1), xs[:, None])
    s_src, s_dst = sig[q], sig[ys, xs]
    behind = iz[q] < iz[ys, xs][:, None] * (1.0 - behind_rel)
    s = np.where(behind, np.minimum(s_src, s_dst[:, None]), s_src)
    z = np.exp(-0.5 * (ks[None, None, :] / s[:, :, None]) ** 2).sum(2)
    w = np.exp(-0.5 * (ks[None, :] / s) ** 2) / z
    return (w * src[q]).sum(1) / w.sum(1)


def _dilate(mask, r):
    if r <= 0:
        return mask
    m = ndimage.maximum_filter1d(mask.view(np.uint8), 2 * r + 1, axis=1)
    return ndimage.maximum_filter1d(m, 2 * r + 1, axis=0).view(bool)


def defocus_sparse(img, edge, invz_filled, k_sigma, pitch, invz=None):
    """Depth-dependent Gaussian blur, evaluated only where the image is not locally uniform.

    The scene image is flat away from ``edge`` pixels, and blurring leaves flat regions
    unchanged, so only pixels within 4 sd of an edge pixel are recomputed, by a separable
    pass with each source pixel's own sd (sd_x, sd_y in px from its depth) and the occlusion
    rule above (compiled: sim/render_defocus_kernel.py). Returns a new image.
    k_sigma(invz) -> blur sd in mm on the sensor (array). ``invz_filled`` gives the blur (the
    background next to the part at the depth of the nearest surface), ``invz`` (0 on the
    background; None: invz_filled) the occlusion test: the background is behind every
    surface, so the part's light spreads over it with the part's own blur."""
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
    izb = np.ascontiguousarray(invz_filled, np.float64)
    iz = izb if invz is None else np.ascontiguousarray(invz, np.float64)
    sig_x = np.maximum(k_sigma(izb) / pitch[0], 1e-3)
    table, step = z_table(R, 4.0 * R)
    src = np.ascontiguousarray(img, np.float64)
    # the row pass at hband pixels, then the column pass at band pixels
    hy, hx = np.nonzero(hband)
    hb = src.copy()
    hb[hy, hx] = blur_pass(src, hy, hx, 1, R, sig_x, iz, table, step, BEHIND_REL)
    by, bx = np.nonzero(band)
    sig_y = sig_x if pitch[0] == pitch[1] else np.maximum(k_sigma(izb) / pitch[1], 1e-3)
    out = img.copy()
    out[by, bx] = blur_pass(hb, by, bx, 0, R, sig_y, iz, table, step, BEHIND_REL)
    return out


def defocus_sparse_fine(img, em, ey, ex, sub_vals, izf, k_sigma, pitch, invz=None):
    """As :func:`defocus_sparse`, on a grid twice as fine, without building it.

    The fine grid's value at sub-cell (yf, xf) is the pixel's value, or for edge pixels
    (ey, ex) the mean of its own samples in that quarter (``sub_vals`` (n, 2, 2)). The
    blur (sd in fine cells = 2 x the pixel sd, each sub-cell a source with its pixel's depth
    and sd) is applied separably at the sub-cells of the pixels that change; each output
    pixel is the mean of its four blurred sub-cells. ``invz``: as in :func:`defocus_sparse`."""
    H, W = img.shape
    sig_mm = k_sigma(izf[em])
    smax = 2.0 * float(sig_mm.max()) / min(pitch)          # in fine cells
    Rf = int(np.ceil(3.5 * smax))
    Rc = Rf // 2 + 1
    band = _dilate(em, Rc)
    hband = ndimage.maximum_filter1d(band.view(np.uint8), 2 * Rc + 1, axis=0).view(bool)
    idx = np.full((H, W), -1, np.int64)
    idx[ey, ex] = np.arange(ey.size)
    izb = np.ascontiguousarray(izf, np.float64)
    iz = izb if invz is None else np.ascontiguousarray(invz, np.float64)
    sig_x = np.maximum(2.0 * k_sigma(izb) / pitch[0], 1e-3)
    sig_y = sig_x if pitch[0] == pitch[1] else np.maximum(2.0 * k_sigma(izb) / pitch[1], 1e-3)
    table, step = z_table(Rf, 4.0 * Rf)
    src = np.ascontiguousarray(img, np.float64)
    sv = np.ascontiguousarray(sub_vals, np.float64)

    def cells(mask):
        y, x = np.nonzero(mask)
        yf = (2 * y[:, None] + np.array([0, 0, 1, 1])[None, :]).ravel()
        xf = (2 * x[:, None] + np.array([0, 1, 0, 1])[None, :]).ravel()
        return y, x, yf, xf

    # the row pass at the sub-cells of hband (4 per pixel, in pixel order), then the column
    # pass at the sub-cells of band over them
    hy, hx, hyf, hxf = cells(hband)
    hb_vals = fine_row_pass(src, idx, sv, hyf, hxf, Rf, sig_x, iz, table, step, BEHIND_REL)
    pos = np.full((H, W), -1, np.int64)
    pos[hy, hx] = np.arange(hy.size)
    by, bx, byf, bxf = cells(band)
    outf = fine_col_pass(hb_vals, pos, byf, bxf, Rf, H, sig_y, iz, table, step, BEHIND_REL)
    out = img.astype(np.float64, copy=True)
    out[by, bx] = outf.reshape(-1, 4).mean(1)
    return out
