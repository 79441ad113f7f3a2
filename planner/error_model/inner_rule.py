"""The default model's inner (dtheta) integrand and its Gauss-Legendre rule with an error
estimate, compiled for planner.error_model.default_kernel's nested quadrature: the exact
displaced length at an inner angle (:func:`_eps`), the kernel's P(|eps + kernel| <= dL)
(:func:`_h`), and the piece rule (:func:`_gl_piece`).

numba caches a compiled function keyed on its own file only, and _h embeds normal_kernel.py's
functions: ``NORMAL_KERNEL_DIGEST`` is the sha256 of that file, so changing it changes this one
too (tests/unit/test_default_kernel.py checks it); default_kernel.py's digest covers this file.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from planner.error_model.normal_kernel import kernel_cdf, ndtr, ndtri

NORMAL_KERNEL_DIGEST = "b357b1df582f56a7e1aac8a4dba6e6fec1ba56fc4d2b40c332d8804e635337f0"


@njit(cache=True)
def _eps(V, ay, d, L):
    """Length error at inner angle ay for the two endpoints V (after Rx); nan if behind."""
    cy = math.cos(ay)
    sny = math.sin(ay)
    den0 = -sny * V[0, 0] + cy * V[0, 2] - d
    den1 = -sny * V[1, 0] + cy * V[1, 2] - d
    if den0 <= 0.0 or den1 <= 0.0:
        return np.nan
    x0 = d * (cy * V[0, 0] + sny * V[0, 2]) / den0
    x1 = d * (cy * V[1, 0] + sny * V[1, 2]) / den1
    y0 = d * V[0, 1] / den0
    y1 = d * V[1, 1] / den1
    dx = x0 - x1
    dy = y0 - y1
    return math.sqrt(dx * dx + dy * dy) - L     # not math.hypot: a libm call, 1.6x the time of _eps


@njit(cache=True)
def _h(eps, dL, sigK, w1, w2, reach, tab):
    """P(|eps + kernel| <= dL); with a table (``tab``, one pixel grid: the law of the
    measured length given the displaced one, planner.error_model.shared_grid.shared_grid_table)
    its linear interpolation on eps in [-(dL + reach), dL + reach], 0 outside."""
    ae = abs(eps)
    if ae + reach < dL:
        return 1.0
    if ae - reach > dL:
        return 0.0
    n = tab.shape[0]
    if n > 0:
        R = dL + reach
        u = (eps + R) / (2.0 * R) * (n - 1)
        if u <= 0.0 or u >= n - 1:
            return 0.0
        i = int(u)
        f = u - i
        return tab[i] * (1.0 - f) + tab[i + 1] * f
    return kernel_cdf(dL - eps, sigK, w1, w2) - kernel_cdf(-dL - eps, sigK, w1, w2)


@njit(cache=True)
def _gl_rule(V, ua, ub, sy, gly, glwy, d, L, dL, sigK, w1, w2, reach, tab):
    """The Gauss-Legendre rule (gly, glwy) for int phi(ay/sy)/sy h(eps(ay)) d ay on the
    probability scale u = Phi(ay/sy), over u in [ua, ub]."""
    acc = 0.0
    for iy in range(gly.shape[0]):
        u = ua + (gly[iy] + 1.0) * 0.5 * (ub - ua)
        e = _eps(V, sy * ndtri(u), d, L)
        if e == e:
            acc += glwy[iy] * _h(e, dL, sigK, w1, w2, reach, tab)
    return acc * 0.5 * (ub - ua)


PIECE_MAX_DEPTH = 6   # halvings of a crossing window at most (1/64 of it)


@njit(cache=True)
def _gl_piece(V, a, b, sy, gly, glwy, d, L, dL, sigK, w1, w2, reach, tab, tol, stk, ghx, ghw):
    """int_a^b phi(ay/sy)/sy h(eps(ay)) d ay by Gauss-Legendre on the probability scale, the
    rule's error estimated and the piece halved where it exceeds ``tol``.

    Error estimate: the rule (gly, glwy) on the piece against a rule of half as many nodes
    (ghx, ghw) on each of its two halves (half the extra evaluations of the same rule on both
    halves; the estimate is the coarser rule's error, so it errs on the safe side). A piece
    whose estimate is within its tolerance contributes its own rule's value (so a piece the
    rule already resolves gives what the fixed rule gave); one that is not is halved, each half
    with half the tolerance, up to PIECE_MAX_DEPTH times (the last halves are taken as they
    are). What needs it: h with kinks a pixel apart (the one-grid table of an axis-aligned
    image), where the fixed 6-node rule was off by 0.009 in P against Monte Carlo. A piece
    whose probability mass is within its tolerance needs no estimate (h is in [0, 1] and the
    rule's weights are positive: its error is at most its mass). tol > 1 (or inf) turns the
    estimate off. stk: (2 PIECE_MAX_DEPTH + 2, 4) scratch."""
    ua = ndtr(a / sy)
    ub = ndtr(b / sy)
    if ub <= ua:
        return 0.0
    whole = _gl_rule(V, ua, ub, sy, gly, glwy, d, L, dL, sigK, w1, w2, reach, tab)
    if not tol <= 1.0 or ub - ua <= tol:
        return whole            # no estimate asked, or the piece's mass bounds its error (0 <= h <= 1)
    total = 0.0
    n = 1
    stk[0, 0], stk[0, 1], stk[0, 2], stk[0, 3] = ua, ub, whole, tol
    depth0 = ub - ua
    while n > 0:
        n -= 1
        u0, u1, val, t = stk[n, 0], stk[n, 1], stk[n, 2], stk[n, 3]
        m = 0.5 * (u0 + u1)
        if u1 - u0 <= t:
            total += val
            continue
        est = (_gl_rule(V, u0, m, sy, ghx, ghw, d, L, dL, sigK, w1, w2, reach, tab)
               + _gl_rule(V, m, u1, sy, ghx, ghw, d, L, dL, sigK, w1, w2, reach, tab))
        if abs(est - val) <= t:
            total += val
            continue
        left = _gl_rule(V, u0, m, sy, gly, glwy, d, L, dL, sigK, w1, w2, reach, tab)
        right = _gl_rule(V, m, u1, sy, gly, glwy, d, L, dL, sigK, w1, w2, reach, tab)
        if (u1 - u0) * (1 << PIECE_MAX_DEPTH) <= depth0 * 1.000001 or n + 2 > stk.shape[0]:
            total += left + right
        else:
            stk[n, 0], stk[n, 1], stk[n, 2], stk[n, 3] = u0, m, left, 0.5 * t
            stk[n + 1, 0], stk[n + 1, 1], stk[n + 1, 2], stk[n + 1, 3] = m, u1, right, 0.5 * t
            n += 2
    return total
