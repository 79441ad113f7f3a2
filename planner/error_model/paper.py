"""seed 000's error model (``paper``): eqs. (1)-(23) for the moments of the length error,
eq. (34) with (36)-(39) for P, with the slips listed in docs/references.md corrected
(and flagged where they are). First order, Gaussian displacement; ignores lost endpoints."""
from __future__ import annotations

import numpy as np

from planner.error_model.entity_errors import EntityErrors
from planner.error_model.frames import nominal_image, subpixel_sigma
from planner.error_model.quantization import (cf_quantization, quantization_variance_pixel,
                                              quantization_variance_subpixel)


def paper_lambdas(C, f):
    """seed 000 eq. (8): coefficients of zeta, xi, chi (eq. 9) on (dpsi, dtheta, dphi, dx, dy, dz, 1).

    Corrected: lambda20 = -(f - C3) (the paper prints f - C3; only the negative makes
    zeta/chi equal u' - u of eq. 6 exactly, docs/references.md).
    C (..., 3) seed frame; f the projection distance. Returns (..., 3, 7) for (zeta, xi, chi).
    Signs follow the paper's inverted image u = f C1/(f - C3).
    """
    C1, C2, C3 = C[..., 0], C[..., 1], C[..., 2]
    g = f - C3
    z = np.zeros_like(C1)
    zeta = np.stack([f * C1 * C2, f * (g * C3 - C1 ** 2), f * C2 * (C3 - f), f * g, z, f * C1, z], -1)
    xi = np.stack([f * (C2 ** 2 - g * C3), -f * C1 * C2, f * C1 * g, z, f * g, f * C2, z], -1)
    chi = np.stack([-C2 * g, C1 * g, z, z, z, -g, g ** 2], -1)   # lambda20 corrected to -(f - C3)
    return np.stack([zeta, xi, chi], -2)


def paper_point_moments(C, f, cov6):
    """seed 000 eqs. (7)-(10) for one endpoint: the linear map and mean of (eps_du, eps_dv).

    The ratio x/y (eq. 9) about (0, eta_y) to second order (eq. 10): mean
    -Cov(x, y)/eta_y^2, and the Jacobian J_div = (1/eta_y, -eta_x/eta_y^2 = 0).
    Note: eq. (10)'s variance sigma_x^2/eta_y^2 is first order; the paper's sentence that
    the chain "is equivalent to a second order Taylor series" is not right
    (docs/references.md).
    Returns (a (..., 2, 6): d(eps_du, eps_dv)/d xi, mean (..., 2)), in the paper's u, v.
    """
    lam = paper_lambdas(C, f)
    J6 = lam[..., :6]                   # (..., 3, 6): d(zeta, xi, chi)/d xi  (J_6)
    eta_y = lam[..., 2, 6]              # lambda21 = (f - C3)^2, the mean of chi
    cov = np.einsum("...ia,ab,...jb->...ij", J6, cov6, J6)       # C_div = J6 C6 J6^T
    mean = -cov[..., :2, 2] / eta_y[..., None] ** 2               # eq. (10)
    a = J6[..., :2, :] / eta_y[..., None, None]                  # J_div J6
    return a, mean


def paper_entity_moments(Ca, Cb, f, cov6):
    """seed 000 eqs. (11)-(15) per entity: eps_d ~= eps_dx cos(gamma) + eps_dy sin(gamma).

    Corrected eq. (11): eps_dx = eps_du1 - eps_du2 (the paper prints eps_dv1 - eps_dv2 on
    both lines). gamma from eq. (13) on the nominal image. Returns (a (..., 6) the linear
    coefficients of eps_d on xi, M_d (...), gamma (...)), keeping the dependence on the
    shared pose error so eq. (17) can sum over entities with their covariances.
    """
    aa, ma = paper_point_moments(Ca, f, cov6)
    ab, mb = paper_point_moments(Cb, f, cov6)
    ua = f * Ca[..., :2] / (f - Ca[..., 2:3])
    ub = f * Cb[..., :2] / (f - Cb[..., 2:3])
    gamma = np.arctan2(ua[..., 1] - ub[..., 1], ua[..., 0] - ub[..., 0])   # eq. (13)
    cg, sg = np.cos(gamma), np.sin(gamma)
    a = cg[..., None] * (aa[..., 0, :] - ab[..., 0, :]) + sg[..., None] * (aa[..., 1, :] - ab[..., 1, :])
    M = cg * (ma[..., 0] - mb[..., 0]) + sg * (ma[..., 1] - mb[..., 1])    # eqs. (12), (15)
    return a, M, gamma


def paper_total_mse(a, M, var_q, cov6):
    """seed 000 eqs. (16)-(17), (21)-(23): MSE of the summed error of the k entities.

    a (N, k, 6), M (N, k), var_q (N, k). sigma^2 = sum_ij C_d_ij + sum_j var_q_j,
    eta = sum_j M_j; E[eps^2] = sigma^2 + eta^2.
    """
    s = a.sum(axis=-2)                                       # sum of linear maps
    var_d = np.einsum("...a,ab,...b->...", s, cov6, s)       # sum over all i, j of C_d
    return var_d + np.sum(var_q, -1) + np.sum(M, -1) ** 2


def cf_displacement(omega, eta, var):
    """seed 000 eq. (36): Gaussian characteristic function exp(j w eta - w^2 sigma^2 / 2)."""
    return np.exp(1j * omega * eta - 0.5 * omega * omega * var)


def probability_within_cf(dL, eta, var_d, gamma, rx, ry, var_g=0.0, pixel=True, tol=1e-9):
    """seed 000 eq. (34): P(|eps| <= dL) = (1/pi) int Phi(w) sin(w dL)/w dw, with
    Phi = eq. (36) x eq. (38) (eq. 39), integrated numerically.

    Folded to (2/pi) int_0^inf Re Phi(w) sin(w dL)/w dw and summed by the trapezoid rule,
    which is spectrally accurate here: the step h makes the aliasing period 2 pi / h
    twice the error's support plus dL (so aliased mass is below ~1e-20), and the upper
    limit is where the integrand's envelope (Gaussian, or the 1/w^2 decay of each
    triangular factor) leaves less than ``tol`` of tail; sin(w dL)/w -> dL and the
    triangular CF are evaluated in sinc form so w -> 0 and tiny widths are exact.
    ``var_g`` is extra Gaussian variance (the sub-pixel noise model, pixel=False).
    All arguments broadcast; returns P with their shape.
    """
    dL, eta, var_d, gamma, var_g = np.broadcast_arrays(*(np.asarray(v, float) for v in
                                                          (dL, eta, var_d, gamma, var_g)))
    shape = dL.shape
    dL, eta, var, gamma = dL.ravel(), eta.ravel(), (var_d + var_g).ravel(), gamma.ravel()
    sig = np.sqrt(np.maximum(var, 0.0))
    w1 = rx * np.abs(np.cos(gamma)) if pixel else np.zeros_like(gamma)
    w2 = ry * np.abs(np.sin(gamma)) if pixel else np.zeros_like(gamma)
    support = np.abs(eta) + 12.0 * sig + w1 + w2
    h = np.pi / (dL + support + 1e-300)
    om_g = np.where(sig > 0, np.sqrt(2.0 * np.log(1.0 / tol)) / np.maximum(sig, 1e-300), np.inf)
    big = np.maximum(w1, w2)
    small = np.minimum(w1, w2)
    with np.errstate(divide="ignore"):
        om_q2 = np.where(small > 1e-3 * big, (4.0 / (tol * small ** 2 * big ** 2)) ** 0.25, np.inf)
        om_q1 = np.where(big > 0, np.sqrt(2.0 / (tol * 1e2)) / big, np.inf)
    om_max = np.minimum(om_g, np.minimum(om_q2, om_q1))
    n = np.where(np.isfinite(om_max), np.ceil(om_max / h), 1).astype(np.int64)
    n = np.clip(n, 16, 400_000)
    out = np.empty_like(dL)
    order = np.argsort(n)
    budget = 4_000_000
    i = 0
    while i < len(order):
        nmax = n[order[i]]
        j = i
        while j < len(order) and (j - i + 1) * max(nmax, n[order[j]]) <= budget:
            nmax = max(nmax, n[order[j]])
            j += 1
        j = max(j, i + 1)
        idx = order[i:j]
        k = np.arange(nmax + 1)[None, :]
        hw = h[idx, None]
        om = k * hw
        valid = k <= n[idx, None]
        phi = (np.cos(om * eta[idx, None]) * np.exp(-0.5 * om * om * var[idx, None])
               * cf_quantization(om, gamma[idx, None], rx, ry) if pixel else
               np.cos(om * eta[idx, None]) * np.exp(-0.5 * om * om * var[idx, None]))
        g = phi * dL[idx, None] * np.sinc(om * dL[idx, None] / np.pi)   # sin(w dL)/w, exact at 0
        g = np.where(valid, g, 0.0)
        g[:, 0] *= 0.5
        out[idx] = (2.0 / np.pi) * hw[:, 0] * g.sum(axis=1)
        i = j
    return np.clip(out, 0.0, 1.0).reshape(shape)


def paper_model(cam_T_world, A, B, camera, pose_error, noise, accuracy, sigma_px=None):
    """seed 000's model: eqs. (1)-(23) for the moments, eq. (34) with (36)-(39) for P.

    The pixel model here is the paper's: an independent random sub-pixel phase per endpoint
    (eqs. 18-20, 37-38), as printed; the default and Monte Carlo models put both endpoints on
    one pixel grid (:func:`shared_grid_atoms`)."""
    T, Ca, Cb, xa, xb, L, Lpx, gamma, dL, front, measurable = nominal_image(cam_T_world, A, B, camera, accuracy)
    cov6 = pose_error.covariance6
    f = camera.d
    a, M, gamma_p = paper_entity_moments(Ca, Cb, f, cov6)
    var_d = np.einsum("...a,ab,...b->...", a, cov6, a)
    rx_, ry_ = camera.pixel_pitch_mm
    if noise.model == "pixel":
        var_q = quantization_variance_pixel(gamma_p, rx_, ry_)           # eq. (20)
        var_g = 0.0
    else:
        var_q = quantization_variance_subpixel(gamma_p, rx_, ry_, subpixel_sigma(noise, sigma_px))
        var_g = var_q
    P = probability_within_cf(dL, M, var_d, gamma_p, rx_, ry_, var_g=var_g, pixel=noise.model == "pixel")
    mse = var_d + M ** 2 + var_q                                         # eq. (23) per entity
    m = measurable
    total = paper_total_mse(np.where(m[..., None], a, 0.0), np.where(m, M, 0.0), np.where(m, var_q, 0.0), cov6)
    total = np.where(m.all(axis=-1), total, np.inf)       # see EntityErrors.total_mse_mm2
    return EntityErrors("paper", L, Lpx, dL, np.where(m, M, np.nan), np.where(m, mse, np.nan),
                        np.where(m, P, 0.0), np.full(L.shape, np.nan), total, m,
                        extra={"sd_displacement_mm": np.sqrt(var_d), "var_quantization_mm2": var_q})
