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

from controller.measure.edge_kernel import SATURATED_AT_PX as _SATURATED_AT_PX
from controller.measure.edge_kernel import SATURATED_AT_SIGMA as _SATURATED_AT_SIGMA
from controller.measure.edge_kernel import TABLE_ABOVE as _TABLE_ABOVE
from controller.measure.edge_kernel import TABLE_STEP as _TABLE_STEP
from controller.measure.edge_kernel import edge_model_kernel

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
        P1, P2, p1, p2 = ndtr(u1), ndtr(u2), _phi(u1), _phi(u2)
        E = sigma / a * ((u1 * P1 + p1) - (u2 * P2 + p2))
        if not derivatives:
            return E
        # d/dsigma [sigma K1(u/sigma)] = K1 - u/sigma Phi(u/sigma) = phi(u/sigma)
        return E, (P1 - P2) / a, (p1 - p2) / a
    E = np.zeros_like(s)
    dE = np.zeros_like(s) if derivatives else None
    dS = np.zeros_like(s) if derivatives else None
    for off, wk in (((a + b) / 2, 1.0), ((a - b) / 2, -1.0), (-(a - b) / 2, -1.0), (-(a + b) / 2, 1.0)):
        u = (s + off) / sigma
        P, p = ndtr(u), _phi(u)
        k1 = u * P + p
        k2 = 0.5 * ((u * u + 1.0) * P + u * p)
        E += wk * k2
        if derivatives:
            dE += wk * k1
            # d/dsigma [sigma^2 K2(u0/sigma)] = 2 sigma K2 - u0 K1 = sigma (2 K2 - u K1)
            dS += wk * (2.0 * k2 - u * k1)
    k = sigma / (a * b)
    E *= sigma * k
    if not derivatives:
        return E
    return E, dE * k, dS * k



def step_table(theta, sigma, s_max):
    """E, dE/ds, dE/dsigma tabulated on s = -s_max .. s_max every 0.04 px. E is
    interpolated as a cubic Hermite spline from E and dE/ds (error ~ h^4/384 times the
    fourth derivative: < 1e-6 of the contrast for blur >= 0.3 px); the derivatives, used only in the
    Jacobian, linearly."""
    grid = np.arange(-s_max - 2 * _TABLE_STEP, s_max + 3 * _TABLE_STEP, _TABLE_STEP)
    return (grid,) + step_response(grid, theta, sigma, derivatives=True)


def edge_model(params, x, y, *, jacobian: bool = False):
    """Pixel values of the blurred step edge at pixel centres (x, y).

    params = (theta, rho, b, c, sigma). Returns I (n,), or (I, J (n, 5)) with
    J = dI/dparams. dI/dtheta omits the (small, symmetric) change of the pixel
    footprint with theta. Evaluated by the compiled kernel (edge_kernel.edge_model_kernel);
    ``edge_model_reference`` is the same computation in NumPy.
    """
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    shape = x.shape
    th, rho, lo, c, sg = (float(u) for u in params)
    I, J = edge_model_kernel(th, rho, lo, c, sg, np.ascontiguousarray(x).ravel(),
                             np.ascontiguousarray(y).ravel(), bool(jacobian))
    return (I.reshape(shape), J) if jacobian else I.reshape(shape)


def edge_model_reference(params, x, y, *, jacobian: bool = False):
    """edge_model in NumPy (the kernel's reference: tests/unit/test_measure_edge_kernel.py)."""
    th, rho, lo, c, sg = params
    ct, st = np.cos(th), np.sin(th)
    s = x * ct + y * st - rho
    if s.size > _TABLE_ABOVE:                      # tabulate E(s) once, interpolate per pixel
        # E is 0 or 1 (to 1e-30) beyond a few sigma of the footprint: a table out to every
        # pixel of a line the fit has thrown far away (an LM trial step) would be huge (a
        # study died allocating 739 MiB); beyond _SATURATED_AT the table's end value is exact
        cap = _SATURATED_AT_SIGMA * max(float(sg), 1e-3) + _SATURATED_AT_PX
        smax = float(np.max(np.abs(s)))
        if smax > cap:
            smax = cap
            s_tab = np.clip(s, -cap, cap)
        else:
            s_tab = s
        grid, tE, tdE, tdS = step_table(th, sg, smax)
        pos = (s_tab - grid[0]) * (1.0 / _TABLE_STEP)
        i = np.minimum(pos.astype(np.intp), grid.size - 2)
        fr = pos - i

        def lerp(tab):
            t0 = tab[i]
            return t0 + fr * (tab[i + 1] - t0)
        h = _TABLE_STEP
        f0, f1 = tE[i], tE[i + 1]
        m0, m1 = tdE[i] * h, tdE[i + 1] * h
        fr2 = fr * fr
        fr3 = fr2 * fr
        E = ((2 * fr3 - 3 * fr2 + 1) * f0 + (fr3 - 2 * fr2 + fr) * m0
             + (-2 * fr3 + 3 * fr2) * f1 + (fr3 - fr2) * m1)
        if not jacobian:
            return lo + c * E
        dE, dS = lerp(tdE), lerp(tdS)
    elif not jacobian:
        return lo + c * step_response(s, th, sg)
    else:
        E, dE, dS = step_response(s, th, sg, derivatives=True)
    ds_dth = -x * st + y * ct
    J = np.empty((s.size, 5))
    J[:, 0] = c * dE * ds_dth
    J[:, 1] = -c * dE
    J[:, 2] = 1.0
    J[:, 3] = E
    J[:, 4] = c * dS
    return lo + c * E, J
