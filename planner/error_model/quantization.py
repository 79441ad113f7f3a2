"""Distributions of the endpoint-localisation (quantization) error of a line's length.

seed 000 eqs. (18)-(20), (37)-(38): with whole-pixel localisation and a uniformly
random sub-pixel phase at each endpoint, the length error along each image axis is
the difference of two independent uniform rounding errors: triangular on [-r, r],
variance r^2/6. Along the line it is eps_q ~= eps_qx cos(gamma) + eps_qy sin(gamma)
(eq. 19), i.e. a sum of four scaled uniforms.

Exact CDF of (Gaussian + sum of uniforms) in closed form, used both by the default
error model and as the independent check of the paper's characteristic-function
integral (eq. 34).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.special import ndtr

_SQRT2PI = math.sqrt(2.0 * math.pi)


def quantization_variance_pixel(gamma, rx, ry):
    """seed 000 eq. (20): E[eps_q^2] = (rx^2 cos^2 gamma + ry^2 sin^2 gamma) / 6 (mm^2)."""
    c, s = np.cos(gamma), np.sin(gamma)
    return (rx * rx * c * c + ry * ry * s * s) / 6.0


def quantization_variance_subpixel(gamma, rx, ry, sigma_px):
    """Gaussian endpoint noise sigma_px per coordinate and endpoint: the length error along
    the line has variance 2 sigma^2 (rx^2 cos^2 gamma + ry^2 sin^2 gamma) (mm^2)."""
    c, s = np.cos(gamma), np.sin(gamma)
    return 2.0 * sigma_px * sigma_px * (rx * rx * c * c + ry * ry * s * s)


def cf_triangular(omega, r):
    """seed 000 eq. (37): characteristic function of the triangular error on [-r, r],
    2 (1 - cos(omega r)) / (omega r)^2, written as sinc^2 so it is exact at omega -> 0."""
    x = np.asarray(omega, float) * np.asarray(r, float)
    return np.sinc(x / (2.0 * np.pi)) ** 2


def cf_quantization(omega, gamma, rx, ry):
    """seed 000 eq. (38): Phi_q(omega) = Phi_qx(omega cos gamma) Phi_qy(omega sin gamma)."""
    return cf_triangular(omega * np.cos(gamma), rx) * cf_triangular(omega * np.sin(gamma), ry)


# ------------------------------------------------------------------ exact CDF

_FACT = (1.0, 1.0, 2.0, 6.0, 24.0)


def _iterated_normal_cdf(y, sigma, n):
    """sigma^n I_n(y / sigma): the n-fold integral of the N(0, sigma^2) CDF, i.e.
    E[(y - X)_+^n] / n! for X ~ N(0, sigma^2). Exact; sigma = 0 gives y_+^n / n!."""
    y = np.asarray(y, float)
    sigma = np.asarray(sigma, float)
    if n == 0:
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(sigma > 0, y / np.where(sigma > 0, sigma, 1.0), np.sign(y) * np.inf)
        return np.where(sigma > 0, ndtr(z), (y >= 0).astype(float))
    safe = np.where(sigma > 0, sigma, 1.0)
    z = y / safe
    P = ndtr(z)
    p = np.exp(-0.5 * z * z) / _SQRT2PI
    if n == 1:
        val = z * P + p
    elif n == 2:
        val = ((z * z + 1.0) * P + z * p) / 2.0
    elif n == 3:
        val = ((z ** 3 + 3.0 * z) * P + (z * z + 2.0) * p) / 6.0
    else:
        val = ((z ** 4 + 6.0 * z * z + 3.0) * P + (z ** 3 + 5.0 * z) * p) / 24.0
    out = val * safe ** n
    return np.where(sigma > 0, out, np.maximum(y, 0.0) ** n / _FACT[n])


def cdf_gauss_plus_uniforms(x, sigma, widths):
    """Exact CDF at ``x`` of G + sum_k w_k U_k, G ~ N(0, sigma^2), U_k ~ U(-1/2, 1/2) iid.

    Each uniform applies a difference operator to the iterated normal CDF:
    F(x) = (1 / prod w) sum over sign vectors e of prod(e) sigma^n I_n((x + sum e_k w_k / 2) / sigma).
    Widths below 1e-4 of the largest (or of sigma) are folded into the Gaussian
    (variance w^2 / 12) to keep the differences well conditioned.

    x: (...); sigma: (...) >= 0; widths: (..., m) with m <= 4. Returns (...).
    """
    x = np.asarray(x, float)
    sigma = np.asarray(sigma, float)
    widths = np.abs(np.asarray(widths, float))
    shape = np.broadcast_shapes(x.shape, sigma.shape, widths.shape[:-1])
    x = np.broadcast_to(x, shape)
    sigma = np.broadcast_to(sigma, shape)
    widths = np.broadcast_to(widths, shape + widths.shape[-1:])
    scale = np.maximum(widths.max(axis=-1), sigma)
    small = widths < 1e-4 * np.maximum(scale, 1e-300)[..., None]
    var = sigma ** 2 + np.sum(np.where(small, widths ** 2 / 12.0, 0.0), axis=-1)
    sig = np.sqrt(var)
    w_eff = np.where(small, 0.0, widths)
    n_active = np.sum(~small, axis=-1)
    out = np.empty(shape)
    for n in np.unique(n_active):
        sel = n_active == n
        xs, ss, ws = x[sel], sig[sel], w_eff[sel]
        if n == 0:
            out[sel] = _iterated_normal_cdf(xs, ss, 0)
            continue
        order = np.argsort(ws == 0, axis=-1, kind="stable")
        ws = np.take_along_axis(ws, order, axis=-1)[:, :n]
        total = _sum_sign_terms(xs, ss, ws, n)
        res = total / np.prod(ws, axis=-1)
        half = ws.sum(-1) / 2.0
        lo = xs < -half - 12.0 * ss
        hi = xs > half + 12.0 * ss
        out[sel] = np.clip(np.where(lo, 0.0, np.where(hi, 1.0, res)), 0.0, 1.0)
    return out


def _sum_sign_terms(xs, ss, ws, n):
    """sum over sign vectors e of prod(e) sigma^n I_n((x + sum e w / 2)/sigma).

    When the widths come in equal pairs (w0 = w1, w2 = w3: the two uniforms of each
    triangle of eq. 19) the offsets of the pair are {+w, 0, 0, -w} with coefficients
    {1, -2, 1}: 9 terms instead of 16 (4 -> 3 for a single triangle)."""
    if n in (2, 4) and np.allclose(ws[:, 0], ws[:, 1]) and (n == 2 or np.allclose(ws[:, 2], ws[:, 3])):
        pairs = [ws[:, 0]] if n == 2 else [ws[:, 0], ws[:, 2]]
        combos = [(1.0, 1.0), (0.0, -2.0), (-1.0, 1.0)]
        total = np.zeros(xs.shape)
        if n == 2:
            for o, c in combos:
                total += c * _iterated_normal_cdf(xs + o * pairs[0], ss, 2)
            return total
        for o1, c1 in combos:
            for o2, c2 in combos:
                total += c1 * c2 * _iterated_normal_cdf(xs + o1 * pairs[0] + o2 * pairs[1], ss, 4)
        return total
    total = np.zeros(xs.shape)
    for signs in np.ndindex(*(2,) * n):
        e = np.array([1.0 if b == 0 else -1.0 for b in signs])
        total += np.prod(e) * _iterated_normal_cdf(xs + (ws * e).sum(-1) / 2.0, ss, n)
    return total


def quantization_widths(gamma, rx, ry):
    """Widths (..., 4) of the four uniforms that make up eq. (19)'s eps_q for the pixel
    model: two of r_x |cos gamma| and two of r_y |sin gamma|."""
    c = np.abs(np.cos(gamma)) * rx
    s = np.abs(np.sin(gamma)) * ry
    return np.stack([c, c, s, s], axis=-1)
