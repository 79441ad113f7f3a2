"""Compiled edge model (numba, cached on disk like planner/collision/kernels.py): the
blurred, pixel-integrated step of controller/measure/model.py and the graded step of
controller/measure/fit.py, with their Jacobians, in one pass over the pixels.

The arithmetic is model.py's NumPy reference operation for operation (the same closed form
E(s), the same 0.04-px table with its cubic Hermite interpolation above 1500 pixels, the
same saturation cap): only the normal cdf comes from libm's erf/erfc instead of scipy's
ndtr, so the two agree to rounding (tests/unit/test_measure_edge_kernel.py: 1e-12). What it
saves is NumPy's array set-up and temporaries: a Levenberg-Marquardt fit evaluates the model
and its Jacobian some 90 times per 5-entity image (benchmarks/measure_speed.py).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

_SQRTH = 0.7071067811865476            # 1 / sqrt(2)
_INV_SQRT_2PI = 0.3989422804014327      # 1 / sqrt(2 pi)
TABLE_STEP = 0.04                       # px: model.py's _TABLE_STEP
TABLE_ABOVE = 1500                      # tabulate E(s) for more pixels than this
# the table never reaches beyond this (sigma, px): there the step response is saturated to
# 1e-30, and every pixel of a real fit's band (|s| <= its half width) is inside
SATURATED_AT_SIGMA, SATURATED_AT_PX = 64.0, 64.0


@njit(cache=True)
def _ndtr(u):  # pragma: no cover - compiled
    """The standard normal cdf (cephes' ndtr, as scipy.special.ndtr, on libm's erf/erfc)."""
    x = u * _SQRTH
    z = abs(x)
    if z < _SQRTH:
        return 0.5 + 0.5 * math.erf(x)
    y = 0.5 * math.erfc(z)
    return 1.0 - y if x > 0 else y


@njit(cache=True)
def _cdf_pdf(u):  # pragma: no cover - compiled
    """(Phi(u), phi(u)). Beyond |u| = 40 both erfc(|u| / sqrt 2) and exp(-u^2 / 2) underflow
    to exactly 0, so (1, 0) or (0, 0) are the very values, without the two libm calls (most
    of a sharp edge's band)."""
    if u > 40.0:
        return 1.0, 0.0
    if u < -40.0:
        return 0.0, 0.0
    return _ndtr(u), _INV_SQRT_2PI * math.exp(-0.5 * u * u)


@njit(cache=True)
def _step_point(s, a, b, sigma):  # pragma: no cover - compiled
    """(E, dE/ds, dE/dsigma) at one s: model.step_response with a >= b the footprint's box
    widths and sigma >= 1e-3."""
    if b < 1e-3:
        u1, u2 = (s + a / 2) / sigma, (s - a / 2) / sigma
        P1, p1 = _cdf_pdf(u1)
        P2, p2 = _cdf_pdf(u2)
        E = sigma / a * ((u1 * P1 + p1) - (u2 * P2 + p2))
        return E, (P1 - P2) / a, (p1 - p2) / a
    E = 0.0
    dE = 0.0
    dS = 0.0
    for j in range(4):
        if j == 0:
            off, wk = (a + b) / 2, 1.0
        elif j == 1:
            off, wk = (a - b) / 2, -1.0
        elif j == 2:
            off, wk = -(a - b) / 2, -1.0
        else:
            off, wk = -(a + b) / 2, 1.0
        u = (s + off) / sigma
        P, p = _cdf_pdf(u)
        k1 = u * P + p
        k2 = 0.5 * ((u * u + 1.0) * P + u * p)
        E += wk * k2
        dE += wk * k1
        dS += wk * (2.0 * k2 - u * k1)
    k = sigma / (a * b)
    return E * (sigma * k), dE * k, dS * k


@njit(cache=True)
def unit_step(theta, rho, sigma, x, y, derivatives):  # pragma: no cover - compiled
    """E (n,), dE/ds (n,), dE/dsigma (n,) of the unit step (level 0, contrast 1) at pixel
    centres x, y (n,): model.edge_model's evaluation (derivatives empty unless asked for)."""
    n = x.size
    ct, st = np.cos(theta), np.sin(theta)
    sg = max(sigma, 1e-3)
    a, b = abs(np.cos(theta)), abs(np.sin(theta))
    a, b = max(a, b), min(a, b)
    E = np.empty(n)
    m = n if derivatives else 0
    dE = np.empty(m)
    dS = np.empty(m)
    if n <= TABLE_ABOVE:
        for i in range(n):
            e, de, ds = _step_point(x[i] * ct + y[i] * st - rho, a, b, sg)
            E[i] = e
            if derivatives:
                dE[i] = de
                dS[i] = ds
        return E, dE, dS
    s = np.empty(n)
    smax = 0.0
    for i in range(n):
        s[i] = x[i] * ct + y[i] * st - rho
        smax = max(smax, abs(s[i]))
    cap = SATURATED_AT_SIGMA * max(sigma, 1e-3) + SATURATED_AT_PX
    if smax > cap:
        smax = cap
        for i in range(n):
            s[i] = min(max(s[i], -cap), cap)
    h = TABLE_STEP
    grid = np.arange(-smax - 2 * h, smax + 3 * h, h)
    ng = grid.size
    tE, tdE, tdS = np.empty(ng), np.empty(ng), np.empty(ng)
    for j in range(ng):
        tE[j], tdE[j], tdS[j] = _step_point(grid[j], a, b, sg)
    g0, inv_h = grid[0], 1.0 / h
    for i in range(n):
        pos = (s[i] - g0) * inv_h
        k = min(int(pos), ng - 2)
        fr = pos - k
        f0, f1 = tE[k], tE[k + 1]
        m0, m1 = tdE[k] * h, tdE[k + 1] * h
        fr2 = fr * fr
        fr3 = fr2 * fr
        E[i] = ((2 * fr3 - 3 * fr2 + 1) * f0 + (fr3 - 2 * fr2 + fr) * m0
                + (-2 * fr3 + 3 * fr2) * f1 + (fr3 - fr2) * m1)
        if derivatives:
            dE[i] = tdE[k] + fr * (tdE[k + 1] - tdE[k])
            dS[i] = tdS[k] + fr * (tdS[k + 1] - tdS[k])
    return E, dE, dS


@njit(cache=True)
def edge_model_kernel(theta, rho, lo, c, sigma, x, y, jacobian):  # pragma: no cover - compiled
    """model.edge_model: I (n,) and J (n, 5) (empty rows unless ``jacobian``)."""
    n = x.size
    E, dE, dS = unit_step(theta, rho, sigma, x, y, jacobian)
    ct, st = np.cos(theta), np.sin(theta)
    I = np.empty(n)
    J = np.empty((n if jacobian else 0, 5))
    for i in range(n):
        I[i] = lo + c * E[i]
        if jacobian:
            J[i, 0] = c * dE[i] * (-x[i] * st + y[i] * ct)
            J[i, 1] = -c * dE[i]
            J[i, 2] = 1.0
            J[i, 3] = E[i]
            J[i, 4] = c * dS[i]
    return I, J


@njit(cache=True)
def graded_model_kernel(p, x, y, tau, jacobian):  # pragma: no cover - compiled
    """fit.graded_edge_model, p = (theta, rho, b, c, sigma, b1, c1): I (n,) and J (n, 7)
    (empty rows unless ``jacobian``)."""
    th, rho, b, c, sg, b1, c1 = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    n = x.size
    E, dE, dS = unit_step(th, rho, sg, x, y, jacobian)
    ct, st = np.cos(th), np.sin(th)
    I = np.empty(n)
    J = np.empty((n if jacobian else 0, 7))
    for i in range(n):
        cti = c + c1 * tau[i]
        I[i] = b + b1 * tau[i] + cti * E[i]
        if jacobian:
            J[i, 0] = cti * (dE[i] * (-x[i] * st + y[i] * ct))
            J[i, 1] = cti * -dE[i]
            J[i, 2] = 1.0
            J[i, 3] = E[i]
            J[i, 4] = cti * dS[i]
            J[i, 5] = tau[i]
            J[i, 6] = tau[i] * E[i]
    return I, J


@njit(cache=True, fastmath={"reassoc"})
def graded_normal_kernel(p, x, y, tau, v, subtract_model):  # pragma: no cover - compiled
    """The Gauss-Newton normal equations of fit.graded_edge_model at p without forming the
    Jacobian: (G = J'J (7, 7), g = J'r (7,), r'r) with r = v - I(p) (``subtract_model``)
    or r = v (a residual vector given). The sums are written out per entry (scalars the
    compiler keeps in registers; J's column 2 is 1), and may be reassociated (vectorised:
    rounding of 1e-15 relative; NaN and infinities keep their meaning)."""
    th, rho, b, c, sg, b1, c1 = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    n = x.size
    E, dE, dS = unit_step(th, rho, sg, x, y, True)
    ct, st = np.cos(th), np.sin(th)
    s00 = s10 = s11 = s20 = s21 = s22 = s30 = s31 = s32 = s33 = 0.0
    s40 = s41 = s42 = s43 = s44 = s50 = s51 = s52 = s53 = s54 = s55 = 0.0
    s60 = s61 = s62 = s63 = s64 = s65 = s66 = 0.0
    g0 = g1 = g2 = g3 = g4 = g5 = g6 = 0.0
    cost = 0.0
    for i in range(n):
        t = tau[i]
        e = E[i]
        cti = c + c1 * t
        r = v[i] - (b + b1 * t + cti * e) if subtract_model else v[i]
        j0 = cti * (dE[i] * (-x[i] * st + y[i] * ct))
        j1 = cti * -dE[i]
        j3 = e
        j4 = cti * dS[i]
        j5 = t
        j6 = t * e
        cost += r * r
        g0 += j0 * r
        g1 += j1 * r
        g2 += r
        g3 += j3 * r
        g4 += j4 * r
        g5 += j5 * r
        g6 += j6 * r
        s00 += j0 * j0
        s10 += j1 * j0
        s11 += j1 * j1
        s20 += j0
        s21 += j1
        s22 += 1.0
        s30 += j3 * j0
        s31 += j3 * j1
        s32 += j3
        s33 += j3 * j3
        s40 += j4 * j0
        s41 += j4 * j1
        s42 += j4
        s43 += j4 * j3
        s44 += j4 * j4
        s50 += j5 * j0
        s51 += j5 * j1
        s52 += j5
        s53 += j5 * j3
        s54 += j5 * j4
        s55 += j5 * j5
        s60 += j6 * j0
        s61 += j6 * j1
        s62 += j6
        s63 += j6 * j3
        s64 += j6 * j4
        s65 += j6 * j5
        s66 += j6 * j6
    lower = np.array([s00, s10, s11, s20, s21, s22, s30, s31, s32, s33, s40, s41, s42, s43, s44,
                      s50, s51, s52, s53, s54, s55, s60, s61, s62, s63, s64, s65, s66])
    G = np.empty((7, 7))
    q = 0
    for j in range(7):
        for k in range(j + 1):
            G[j, k] = lower[q]
            G[k, j] = lower[q]
            q += 1
    return G, np.array([g0, g1, g2, g3, g4, g5, g6]), cost
