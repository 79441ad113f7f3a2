"""Quantization on one pixel grid: both endpoints of an image rounded on the same sensor (a
uniformly random grid phase per axis, shared), as a real sensor does, instead of the
independent phases of seed 000 eqs. 18-20 (docs/references.md)."""
from __future__ import annotations

import numpy as np

from planner.error_model.default_moments import Moments, Nominal
from planner.error_model.frames import Projection

LATTICE_MAX_JITTER_PX = 2.0   # beyond this sd of the length the lattice is sampled at every phase: eq. 19
LATTICE_MAX_OFFSETS = 32      # lattice points per axis side the law is summed over (else eq. 19)

def shared_grid_lattice(im: Projection, nom: Nominal, mo: Moments, tv, sd_phi, camera):
    """P, mean and MSE of the length measured on ONE pixel grid (both endpoints rounded on the
    same sensor, a uniformly random grid phase per axis), under the pose error.

    Measured axis lengths are whole pixels: with the image vector's axis length q (px) the
    measurement is n with probability tent(q - n) = max(0, 1 - |q - n|) (seed-notes: a still
    segment gives two values, variance alpha (1 - alpha) r^2). The pose error moves q: the
    rotations about x and y by the moments' Gauss-Hermite nodes (``mo.xym``, exact projection),
    the translations (exact gradient) and the rotation about the optical axis (which turns the
    vector) as a Gaussian of sd s per axis, so each axis' lattice law is the tent convolved with
    N(0, s^2): J(y + 1) - 2 J(y) + J(y - 1), J(y) = E[(y + G)_+]. P sums the joint lattice
    probabilities of the lattice lengths hypot(n_x r_x, n_y r_y) within L +- dL.

    Used where the sd of the length and the spread of the Gauss-Hermite nodes (rotations about
    x and y) are at most LATTICE_MAX_JITTER_PX and the per-axis law fits
    in LATTICE_MAX_OFFSETS lattice points (``use``); beyond it every phase is sampled and the
    independent-phase law of eq. 19 is the limit.
    -> (use (N, k) bool, P, mean, mse) with mean and MSE of the length error (mm)."""
    from planner.error_model.quantization import _iterated_normal_cdf

    xym, wmm = mo.xym, mo.wmm
    diff, L, dL = im.xa - im.xb, im.L, im.dL
    pitch = np.asarray(camera.pixel_pitch_mm, float)
    dv = xym[..., 0, :] - xym[..., 1, :]                              # (N, k, n, n, 2) node image vectors
    q = np.abs(np.nan_to_num(dv)) / pitch                             # px per axis
    Jv = nom.jac_t                                                    # (N, k, 2, 3)
    var_ax = np.einsum("...ij,j,...ij->...i", Jv, tv, Jv) / pitch ** 2
    d0 = np.nan_to_num(diff)
    var_ax = var_ax + (sd_phi ** 2) * (d0[..., ::-1] / pitch) ** 2     # the image turned by dphi
    s_ax = np.sqrt(var_ax)                                            # (N, k, 2)
    spread = np.max(np.abs(q - np.abs(d0[..., None, None, :]) / pitch), axis=(-2, -3))   # node spread (px)
    need = np.ceil(spread + 8.5 * s_ax + 2.0)                         # lattice offsets to cover, per axis
    L_img = np.maximum(L, 1e-300)
    radial = np.sqrt(np.sum(wmm * (np.hypot(np.nan_to_num(dv[..., 0]), np.nan_to_num(dv[..., 1]))
                                   - L[..., None, None]) ** 2, axis=(-1, -2))
                     + np.sum((d0 / L_img[..., None]) ** 2 * var_ax * pitch ** 2, -1)) / min(pitch)
    use = ((radial <= LATTICE_MAX_JITTER_PX) & np.all(spread <= LATTICE_MAX_JITTER_PX, axis=-1)
           & np.all(need <= LATTICE_MAX_OFFSETS, axis=-1))
    P = np.zeros(L.shape)
    mean = np.zeros(L.shape)
    mse = np.zeros(L.shape)
    if not np.any(use):
        return use, P, mean, mse
    # pairs in buckets of the lattice reach they need (the cost goes with its square)
    flat_use = use.ravel()
    reach = np.max(need, axis=-1).ravel()
    qf = q.reshape((-1,) + q.shape[2:])                               # (F, n, n, 2)
    sf = s_ax.reshape(-1, 2)
    cf = np.floor(np.abs(d0) / pitch).reshape(-1, 2)
    Lf, dLf = L.ravel(), dL.ravel()
    Pf, mf, m2f = np.zeros(L.size), np.zeros(L.size), np.zeros(L.size)
    lo = 0
    for W in (4, 8, 16, LATTICE_MAX_OFFSETS):
        sel = np.flatnonzero(flat_use & (reach > lo) & (reach <= W))
        lo = W
        if sel.size == 0:
            continue
        off = np.arange(-W, W + 1)                                    # lattice offsets around the nominal
        n_ax = cf[sel][..., None] + off                               # (S, 2, M)
        # J at q - n for n = c - W - 1 .. c + W + 1 once: J(y + 1), J(y), J(y - 1) are its shifts
        ext = cf[sel][..., None] + np.arange(-W - 1, W + 2)           # (S, 2, M + 2)
        y = qf[sel][..., None] - ext[:, None, None, :, :]             # (S, n, n, 2, M + 2)
        Jy = _iterated_normal_cdf(y, np.broadcast_to(sf[sel][:, None, None, :, None], y.shape), 1)
        tent = Jy[..., :-2] - 2.0 * Jy[..., 1:-1] + Jy[..., 2:]       # y + 1, y, y - 1 for n = c + off
        # the two axes move together at a node: sum the joint law node by node
        joint = np.einsum("ab,sabi,sabj->sij", wmm, tent[..., 0, :], tent[..., 1, :], optimize=True)
        Lat = np.hypot(n_ax[:, 0, :, None] * pitch[0], n_ax[:, 1, None, :] * pitch[1])   # (S, M, M)
        err = Lat - Lf[sel, None, None]
        inside = np.abs(err) <= dLf[sel, None, None]
        Pf[sel] = np.sum(joint * inside, axis=(-1, -2))
        mf[sel] = np.sum(joint * err, axis=(-1, -2))
        m2f[sel] = np.sum(joint * err * err, axis=(-1, -2))
    P, mean, mse = Pf.reshape(L.shape), mf.reshape(L.shape), m2f.reshape(L.shape)
    return use, np.clip(P, 0.0, 1.0), mean, mse


def shared_grid_atoms(diff_mm, camera):
    """The length error of whole-pixel localisation on ONE pixel grid (both endpoints rounded
    on the same sensor), for a fixed segment: its four values and their probabilities.

    diff_mm (..., 2): image vector a - b (mm). Per axis the projected length is n + alpha px;
    with a uniformly random grid phase shared by both endpoints the measured length is n px
    with probability 1 - alpha and n + 1 px with probability alpha (seed-notes: two-valued,
    variance alpha (1 - alpha) r^2, against the independent-phase r^2 / 6 of seed 000 eq. 20).
    The two axes have independent phases. -> (atoms (..., 4) mm: measured length - true
    length, exact (hypot of the measured axis lengths); weights (..., 4))."""
    pitch = np.asarray(camera.pixel_pitch_mm, float)
    q = np.abs(np.asarray(diff_mm, float)) / pitch                 # (..., 2) px per axis
    n = np.floor(q)
    alpha = q - n
    L = np.hypot(diff_mm[..., 0], diff_mm[..., 1])
    atoms, weights = [], []
    for ex in (0, 1):
        for ey in (0, 1):
            wx = alpha[..., 0] if ex else 1.0 - alpha[..., 0]
            wy = alpha[..., 1] if ey else 1.0 - alpha[..., 1]
            atoms.append(np.hypot((n[..., 0] + ex) * pitch[0], (n[..., 1] + ey) * pitch[1]) - L)
            weights.append(wx * wy)
    return np.stack(atoms, -1), np.stack(weights, -1)
