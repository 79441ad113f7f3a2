"""The image of a straight edge: a Gaussian-blurred step, area-averaged over square pixels.

A straight edge with unit normal n = (cos th, sin th) at signed distance rho from the
image origin; pixel centres (x, y) have signed distance s = x cos th + y sin th - rho.
The scene is a step (level ``b`` where s < 0, ``b + c`` where s > 0), blurred by an
isotropic Gaussian of sd ``sigma`` px, and each pixel reports its area average. Across
the edge the unit square projects to a trapezoid, the convolution of two boxes of
widths a = |cos th| and b = |sin th|, so the pixel value is exactly

    I(s) = b + c E(s),  E = box_a * box_b * Phi(./sigma)

    E(s) = sigma^2/(a b) [H(s+(a+b)/2) - H(s+(a-b)/2) - H(s-(a-b)/2) + H(s-(a+b)/2)]

with H(u) = K2(u/sigma), K2(x) = ((x^2 + 1) Phi(x) + x phi(x)) / 2 the second
antiderivative of the normal cdf Phi (K1(x) = x Phi(x) + phi(x) the first). For
b -> 0 the single-box form sigma/a [K1((s + a/2)/sigma) - K1((s - a/2)/sigma)] is used.
Model functions are vectorised; shapes follow ``s``.
"""
from __future__ import annotations

import numpy as np
from scipy.special import ndtr

_INV_SQRT_2PI = 1.0 / np.sqrt(2.0 * np.pi)


def _phi(x):
    return _INV_SQRT_2PI * np.exp(-0.5 * x * x)


def _k1(x):
    return x * ndtr(x) + _phi(x)


def _k2(x):
    return 0.5 * ((x * x + 1.0) * ndtr(x) + x * _phi(x))


def step_response(s, theta, sigma, *, derivatives: bool = False):
    """E(s) of the module docstring for edge angle ``theta`` and blur ``sigma`` (px).

    Returns E, or with ``derivatives`` (E, dE/ds, dE/dsigma). s (...) -> (...).
    """
    s = np.asarray(s, float)
    sigma = float(max(sigma, 1e-3))
    a, b = abs(np.cos(theta)), abs(np.sin(theta))
    a, b = max(a, b), min(a, b)
    if b < 1e-3:
        u1, u2 = (s + a / 2) / sigma, (s - a / 2) / sigma
        E = sigma / a * (_k1(u1) - _k1(u2))
        if not derivatives:
            return E
        dE = (ndtr(u1) - ndtr(u2)) / a
        # d/dsigma [sigma K1(u/sigma)] = K1 - u/sigma Phi(u/sigma) = phi(u/sigma)
        dS = (_phi(u1) - _phi(u2)) / a
        return E, dE, dS
    offs = np.array([(a + b) / 2, (a - b) / 2, -(a - b) / 2, -(a + b) / 2])
    w = np.array([1.0, -1.0, -1.0, 1.0])
    u = (s[..., None] + offs) / sigma
    k2 = _k2(u)
    E = sigma * sigma / (a * b) * np.sum(w * k2, -1)
    if not derivatives:
        return E
    k1 = _k1(u)
    dE = sigma / (a * b) * np.sum(w * k1, -1)
    # d/dsigma [sigma^2 K2(u0/sigma)] = 2 sigma K2 - u0 K1 = sigma (2 K2 - u K1)
    dS = sigma / (a * b) * np.sum(w * (2.0 * k2 - u * k1), -1)
    return E, dE, dS


def edge_model(params, x, y, *, jacobian: bool = False):
    """Pixel values of the blurred step edge at pixel centres (x, y).

    params = (theta, rho, b, c, sigma). Returns I (n,), or (I, J (n, 5)) with
    J = dI/dparams. dI/dtheta omits the (small, symmetric) change of the pixel
    footprint with theta.
    """
    th, rho, lo, c, sg = params
    ct, st = np.cos(th), np.sin(th)
    s = x * ct + y * st - rho
    if not jacobian:
        return lo + c * step_response(s, th, sg)
    E, dE, dS = step_response(s, th, sg, derivatives=True)
    ds_dth = -x * st + y * ct
    J = np.empty((s.size, 5))
    J[:, 0] = c * dE * ds_dth
    J[:, 1] = -c * dE
    J[:, 2] = 1.0
    J[:, 3] = E
    J[:, 4] = c * dS
    return lo + c * E, J
