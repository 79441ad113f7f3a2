"""The sensor's sides in closed form, compiled for the default error model's nested quadrature
(planner.error_model.default_kernel): each side gives A cos a + B sin a <= K in the innermost
rotation angle, solved exactly (:func:`angle_interval`); the dtheta interval keeping both
endpoints on the sensor at a dpsi node (:func:`inner_interval`).

numba caches a compiled function keyed on its own file only: the kernel's compiled loops
embed these functions, so a change here must change default_kernel.py too
(``KERNEL_SOURCES_DIGEST`` there; tests/unit/test_default_kernel.py checks it).
"""
from __future__ import annotations

import math
from typing import NamedTuple

from numba import njit


class Sides(NamedTuple):
    """The four sensor sides at one dphi node, as the inner angle's constraints
    q1 V1 - h V3 ... (see :func:`inner_interval`): their coefficients q1, q2 and half extents
    h (4-tuples: +x, -x, +y, -y sides), ``on`` (False: the sides are ignored, the whole
    window is kept), the inner window half-width Wy (rad) and the projection distance d (mm)."""

    on: bool
    q1: tuple[float, float, float, float]
    q2: tuple[float, float, float, float]
    h: tuple[float, float, float, float]
    Wy: float
    d: float


@njit(cache=True)
def angle_interval(A, B, K, W):
    """{a in [-W, W] : A cos a + B sin a <= K} as (lo, hi), lo > hi when empty: with
    A cos a + B sin a = R cos(a - c) the feasible set is an arc; the longest part of it in
    the window is kept (:func:`angle_interval_w` with the window's cosine and sine)."""
    return angle_interval_w(A, B, K, W, math.cos(W), math.sin(W))


@njit(cache=True)
def window_extremes(A, B, cW, sW):
    """The largest and smallest value of A cos a + B sin a on [-W, W], 0 < W < pi/2 (cW, sW:
    cos W, sin W): R = hypot(A, B) where the stationary point atan(B / A) lies inside (A > 0 for
    the largest, A < 0 for the smallest), else at the window's end on B's side (largest) or the
    other (smallest), A cos W +- |B| sin W."""
    aB = abs(B)
    hi = A * cW + aB * sW
    lo = A * cW - aB * sW
    if aB * cW <= abs(A) * sW:
        R = math.sqrt(A * A + B * B)
        if A > 0.0:
            hi = R
        elif A < 0.0:
            lo = -R
    return lo, hi


@njit(cache=True)
def angle_interval_w(A, B, K, W, cW, sW):
    """:func:`angle_interval` with cW, sW = cos W, sin W given. Before the arc's trigonometry
    (an acos and an atan2, the larger part of this function's time) the bounds of A cos a +
    B sin a on the window (:func:`window_extremes`) settle the sides that cannot reach the
    window (the whole window, as the arc clipped to it gives) and those that exclude all of it
    (empty); a margin of 1e-12 of the scale leaves the borderline ones to the arc. Only for
    W < pi/2; the arc answers the others."""
    m = abs(A) + abs(B)                 # >= hypot(A, B): cheap bounds first
    if m <= K:
        return -W, W
    if m < -K:                          # hypot <= m < -K: empty
        return 1.0, -1.0
    if cW > 0.0:                        # W < pi/2 (window_extremes' premise)
        fmin, fmax = window_extremes(A, B, cW, sW)
        tiny = 1e-12 * (m + abs(K))
        if fmax <= K - tiny:
            return -W, W
        if fmin > K + tiny:
            return 1.0, -1.0
    R = math.sqrt(A * A + B * B)       # not math.hypot (a libm call); no overflow at these scales
    if R <= 0.0:
        return (-W, W) if K >= 0.0 else (1.0, -1.0)
    ratio = K / R
    if ratio >= 1.0:
        return -W, W
    if ratio < -1.0:
        return 1.0, -1.0
    delta = math.acos(ratio)
    c = math.atan2(B, A)
    best_lo, best_hi, best_len = 1.0, -1.0, -1e300
    for k in range(-1, 2):
        sh = 2.0 * math.pi * k
        lo = max(c + delta + sh, -W)
        hi = min(c + 2.0 * math.pi - delta + sh, W)
        if hi - lo > best_len:
            best_lo, best_hi, best_len = lo, hi, hi - lo
    return best_lo, best_hi


@njit(cache=True)
def rotate_x(pts, ax, V):
    """V = Rx(ax) pts for the two endpoints (2, 3)."""
    cx = math.cos(ax)
    snx = math.sin(ax)
    for e in range(2):
        V[e, 0] = pts[e, 0]
        V[e, 1] = cx * pts[e, 1] - snx * pts[e, 2]
        V[e, 2] = snx * pts[e, 1] + cx * pts[e, 2]


@njit(cache=True)
def inner_interval(pts, ax, sides, V):
    """Fill V = Rx(ax) pts and return the exact dtheta interval keeping both on the sensor."""
    rotate_x(pts, ax, V)
    Wy = sides.Wy
    d = sides.d
    loy = -Wy
    hiy = Wy
    cW = math.cos(Wy)
    sW = math.sin(Wy)
    for e in range(2):
        V1, V2, V3 = V[e, 0], V[e, 1], V[e, 2]
        for s in range(4):
            q1, q2, h = sides.q1[s], sides.q2[s], sides.h[s]
            l_, h_ = angle_interval_w(q1 * V1 - h * V3, q1 * V3 + h * V1, -(q2 * V2 + h * d), Wy, cW, sW)
            loy = max(loy, l_)
            hiy = min(hiy, h_)
    return loy, hiy


@njit(cache=True)
def support_edge(pts, inside, outside, sides, V, iters):
    """Bisect between an angle whose inner interval is non-empty and one whose is empty."""
    for _ in range(iters):
        mid = 0.5 * (inside + outside)
        lo, hi = inner_interval(pts, mid, sides, V)
        if hi > lo:
            inside = mid
        else:
            outside = mid
    return inside


@njit(cache=True)
def outer_node(pts, ax, sides, V):
    """Outer node at angle ax: fill V = Rx(ax) pts; -> (loy, hiy), the inner interval
    (exact sensor sides when ``sides.on``, else the whole window)."""
    if sides.on:
        return inner_interval(pts, ax, sides, V)
    rotate_x(pts, ax, V)
    return -sides.Wy, sides.Wy

