"""Compiled inner loop of the default error model (planner.error_model.default.default_model).

One scalar loop per pose-entity pair: the nested quadrature over the three rotation
errors with closed-form sensor boundaries (planner.error_model.sensor_sides), the exact
displaced length at every node, and the exact quantization + Gaussian kernel where a node
straddles a tolerance bound (planner.error_model.normal_kernel). numba compiles it (cached
on disk); numpy's array temporaries made the same algorithm about 10x slower.

The camera and the quadrature rules travel as records (:class:`Sensor`, :class:`Rules`,
sensor_sides.Sides: numba NamedTuples); the per-node functions called thousands of times a
pair (_eps, _h, _gl_piece: planner.error_model.inner_rule) keep scalar arguments. numba inlines (``inline="always"``)
pair_probability and _outer into batch_probability, and the pieces split out of them for
length: as separate calls taking the records they cost 1-2 % of the kernel's time on the
full quadrature and 10 % on the fast path; inlined, the kernel is as fast as the one long
function was (faster on the fast path), for about 1 s more of first compilation.

numba's on-disk cache is keyed on the defining file only (numba does not track a compiled
function's callees in other files), and the compiled pair_probability embeds the functions
of normal_kernel.py, sensor_sides.py and inner_rule.py: ``KERNEL_SOURCES_DIGEST`` is the sha256
of those three files, so changing any changes this file too and invalidates its cache
(tests/unit/test_default_kernel.py fails until the digest is updated).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from planner.error_model.inner_rule import PIECE_MAX_DEPTH, _eps, _gl_piece
from planner.error_model.normal_kernel import FOLD_RATIO, fold_narrow_uniform, kernel_cdf, ndtr, ndtri
from planner.error_model.sensor_sides import Sides, inner_interval, outer_node, rotate_x, support_edge, angle_interval

# the names this module has always offered (kernel_cdf, FOLD_RATIO, fold_narrow_uniform live in normal_kernel)
__all__ = ["FOLD_RATIO", "KERNEL_SOURCES_DIGEST", "Rules", "Sensor", "batch_probability", "fold_narrow_uniform",
           "kernel_cdf", "pair_probability"]

# sha256 of normal_kernel.py + sensor_sides.py + inner_rule.py (see the module docstring)
KERNEL_SOURCES_DIGEST = "73db7b3a317adbc2398d8f1ea5a80a8a4aa50f2d23864e52e6f0801ff986fad7"


class Sensor(NamedTuple):
    """The camera as the kernel sees it: projection distance d and the sensor's half
    extents hx, hy (mm)."""

    d: float
    hx: float
    hy: float


class Rules(NamedTuple):
    """The nested quadrature (planner.error_model.default.default_model's options): rotation
    sds sx, sy, sz (rad, > 0) about the camera x, y, z axes; dphi's Gauss-Hermite nodes tz and
    weights wz (summing to 1); the outer (dpsi) node count n_x over the Gauss-Legendre rules
    tab_x / tab_w (row n: the n-node rule), at least n_xp a piece, n_xs scan nodes, n_bisect
    halvings and the tempering kappa; the inner (dtheta) rule gly / glwy on [-1, 1] and its
    n_scan crossing-scan nodes; the integration window (sds)."""

    sx: float
    sy: float
    sz: float
    tz: np.ndarray
    wz: np.ndarray
    n_x: int
    gly: np.ndarray
    glwy: np.ndarray
    window: float
    n_scan: int
    n_xp: int
    tab_x: np.ndarray
    tab_w: np.ndarray
    n_xs: int
    kappa: float
    n_bisect: int
    tol_y: float = 2e-4


@njit(cache=True)
def _inner(V, loy, hiy, d, L, dL, sigK, w1, w2, rules, work, stk, tab, tol_y):
    """Integral over the inner angle of phi * P(|eps + kernel| <= dL) on [loy, hiy].

    When the displaced length varies much more than the kernel is wide, h is a near-step
    in the angle: the crossings |eps| = dL are located (scan + regula falsi), the pieces
    between them contribute their exact Gaussian mass (h = 1 or 0), and only a
    neighbourhood of each crossing as wide as the kernel is integrated by Gauss-Legendre.
    """
    sy, gly, glwy, n_scan = rules.sy, rules.gly, rules.glwy, rules.n_scan
    nh = max(1, gly.shape[0] // 2)
    ghx, ghw = rules.tab_x[nh, :nh], rules.tab_w[nh, :nh]   # _gl_piece's estimate: half the nodes
    reach = w1 + w2 + 12.0 * sigK
    xs = work[0]
    gs = work[1]
    roots = work[2]
    halfw = work[3]
    for i in range(n_scan):
        xs[i] = loy + (hiy - loy) * i / (n_scan - 1)
        e = _eps(V, xs[i], d, L)
        gs[i] = (abs(e) - dL) if e == e else 1e300
    # crossings
    nr = 0
    for i in range(n_scan - 1):
        g0, g1 = gs[i], gs[i + 1]
        if (g0 < 0.0) != (g1 < 0.0) and g0 < 1e299 and g1 < 1e299:
            a, b, fa, fb = xs[i], xs[i + 1], g0, g1
            slope = abs((g1 - g0) / (xs[i + 1] - xs[i]))
            hw = 1.5 * reach / max(slope, 1e-300)
            # the root only places a window of half-width hw: 2 % of that is plenty
            tol = min(0.02 * hw, 1e-3 * sy)
            side = 0
            r = a
            for _ in range(30):
                r = (a * fb - b * fa) / (fb - fa)
                e = _eps(V, r, d, L)
                fr = (abs(e) - dL) if e == e else 1e300
                if (fr < 0.0) == (fa < 0.0):
                    a, fa = r, fr
                    if side == -1:
                        fb *= 0.5
                    side = -1
                else:
                    b, fb = r, fr
                    if side == 1:
                        fa *= 0.5
                    side = 1
                if abs(b - a) < tol:
                    break
            roots[nr] = r
            halfw[nr] = hw
            nr += 1
    if nr == 0:
        return _gl_piece(V, loy, hiy, sy, gly, glwy, d, L, dL, sigK, w1, w2, reach, tab, tol_y, stk, ghx, ghw)
    # pieces: constant stretches between transition windows
    total = 0.0
    left = loy
    for j in range(nr + 1):
        if j < nr:
            t0 = max(roots[j] - halfw[j], left)
            t1 = min(roots[j] + halfw[j], hiy)
        else:
            t0 = hiy
            t1 = hiy
        if t0 > left:
            mid = 0.5 * (left + t0)
            e = _eps(V, mid, d, L)
            if e == e:
                ae = abs(e)
                if ae + reach < dL:
                    total += ndtr(t0 / sy) - ndtr(left / sy)
                elif ae - reach <= dL:
                    total += _gl_piece(V, left, t0, sy, gly, glwy, d, L, dL, sigK, w1, w2, reach, tab, tol_y, stk, ghx, ghw)
        if j < nr and t1 > t0:
            total += _gl_piece(V, t0, t1, sy, gly, glwy, d, L, dL, sigK, w1, w2, reach, tab, tol_y, stk, ghx, ghw)
        left = max(left, t1)
    return total


@njit(cache=True)
def _signature(V, loy, hiy, d, L, dL, n_scan):
    """The inner integrand's structure at one outer node, on _inner's own scan: 2 x the
    number of |eps| = dL crossings + (inside at loy); -1 for an empty interval."""
    if hiy <= loy:
        return -1
    nr = 0
    gprev = 0.0
    first = 0
    for i in range(n_scan):
        e = _eps(V, loy + (hiy - loy) * i / (n_scan - 1), d, L)
        g = (abs(e) - dL) if e == e else 1e300
        if i == 0:
            first = 1 if g < 0.0 else 0
        elif (g < 0.0) != (gprev < 0.0) and g < 1e299 and gprev < 1e299:
            nr += 1
        gprev = g
    return 2 * nr + first

@njit(cache=True, inline="always")
def _breakpoints(pts, lo, va, vb, ks, sides, L, dL, rules, V, brk):
    """Where the inner integrand's structure (:func:`_signature`) changes along the outer
    variable v in [va, vb]: a scan of ``rules.n_xs`` nodes, each change bisected
    ``rules.n_bisect`` times. Fills brk[0..nb] (brk[0] = va, brk[nb] = vb) -> nb."""
    d = sides.d
    n_scan = rules.n_scan
    n_xs = rules.n_xs
    nb = 0
    brk[0] = va
    if n_xs > 1:
        v_prev = va
        lo_, hi_ = outer_node(pts, lo, sides, V)
        s_prev = _signature(V, lo_, hi_, d, L, dL, n_scan)
        for j in range(1, n_xs):
            v = va + (vb - va) * j / (n_xs - 1)
            lo_, hi_ = outer_node(pts, ks * ndtri(v), sides, V)
            s_cur = _signature(V, lo_, hi_, d, L, dL, n_scan)
            if s_cur != s_prev and nb + 2 < brk.shape[0]:
                a, b = v_prev, v
                for _ in range(rules.n_bisect):
                    m = 0.5 * (a + b)
                    lo_, hi_ = outer_node(pts, ks * ndtri(m), sides, V)
                    if _signature(V, lo_, hi_, d, L, dL, n_scan) == s_prev:
                        a = m
                    else:
                        b = m
                nb += 1
                brk[nb] = 0.5 * (a + b)
            v_prev, s_prev = v, s_cur
    nb += 1
    brk[nb] = vb
    return nb


@njit(cache=True, inline="always")
def _outer(pts, lo, hi, sides, L, dL, sigK, w1, w2, rules, V, work, stk, brk, tab, want_p=True):
    """int_lo^hi phi(ax/sx)/sx F(ax) d ax, F the inner integral -> (P, Pin) before the dphi
    weight (``want_p`` False: Pin alone, on the same nodes; P is 0).

    Variable: v = Phi(ax / (kappa sx)), a tempered probability scale (weight
    kappa exp(-(ax/sx)^2 (1 - 1/kappa^2) / 2) per unit v). On the plain probability scale
    (kappa = 1) the tails are compressed into a sliver of u, and at optimised poses F
    falls from 1 to 0 exactly there (the failure region sits 2-3 sigma out): one Gauss
    rule then overstated P by up to 0.01 against Monte Carlo. F also has square-root
    kinks where a crossing |eps| = dL appears or meets a sensor side: a scan of ``n_xs``
    nodes locates where the inner structure (:func:`_signature`) changes, each change is
    bisected (``n_bisect`` halvings; :func:`_breakpoints`), and the pieces between
    breakpoints get Gauss-Legendre rules (``tab_x``/``tab_w`` row n: the n-node rule) with
    nodes in proportion to their share of the range, ``n_x`` in all, at least ``n_xp`` per
    piece (all of them fields of ``rules``). Each of the n_all outer nodes may add tol_y / n_all
    to P: its inner pieces' tolerance is that over its weight (inner_rule._gl_piece), so the
    tails' nodes, whose weight is small, need no estimate."""
    sx, sy, kappa = rules.sx, rules.sy, rules.kappa
    tab_x, tab_w = rules.tab_x, rules.tab_w
    n_x, n_xp = rules.n_x, rules.n_xp
    d = sides.d
    ks = kappa * sx
    c = 0.5 * (1.0 - 1.0 / (kappa * kappa)) / (sx * sx)
    va = ndtr(lo / ks)
    vb = ndtr(hi / ks)
    if vb <= va:
        return 0.0, 0.0
    nb = _breakpoints(pts, lo, va, vb, ks, sides, L, dL, rules, V, brk)
    P = 0.0
    Pin = 0.0
    n_all = 0                           # outer nodes in all: each takes an equal share of tol_y
    for k in range(nb):
        if brk[k + 1] > brk[k]:
            n_all += max(n_xp, min(tab_x.shape[0] - 1, int(round(n_x * (brk[k + 1] - brk[k]) / (vb - va)))))
    for k in range(nb):
        a = brk[k]
        b = brk[k + 1]
        if b <= a:
            continue
        # nodes in proportion to the piece's share of the range, at least n_xp
        nn = max(n_xp, min(tab_x.shape[0] - 1, int(round(n_x * (b - a) / (vb - va)))))
        for ix in range(nn):
            v = a + (tab_x[nn, ix] + 1.0) * 0.5 * (b - a)
            wv = (b - a) * tab_w[nn, ix] * 0.5
            ax = ks * ndtri(v)
            wx = wv * kappa * math.exp(-c * ax * ax)
            loy, hiy = outer_node(pts, ax, sides, V)
            if hiy <= loy:
                continue
            Pin += wx * (ndtr(hiy / sy) - ndtr(loy / sy))
            if want_p:
                # the node's error share of P, tol_y / n_all, as a tolerance on its inner integral
                tol_node = rules.tol_y / max(wx * n_all, 1e-300)
                P += wx * _inner(V, loy, hiy, d, L, dL, sigK, w1, w2, rules, work, stk, tab, tol_node)
    return P, Pin


@njit(cache=True, inline="always")
def _clear_of_sides(pts, sensor, rules):
    """True when no endpoint can reach a sensor side within the integration window (a bound
    on the image motion under rotations of up to ``rules.window`` sigmas)."""
    d, hx, hy = sensor.d, sensor.hx, sensor.hy
    sx, sy, sz, window = rules.sx, rules.sy, rules.sz, rules.window
    clear = True
    for e in range(2):
        den = pts[e, 2] - d
        x = d * pts[e, 0] / den
        y = d * pts[e, 1] / den
        rho2 = x * x + y * y
        move = window * ((sx + sy) * d * (1.0 + rho2 / (d * d)) * 1.5 + sz * math.sqrt(rho2) * 1.5)
        if hx - abs(x) <= move or hy - abs(y) <= move:
            clear = False
    return clear


@njit(cache=True, inline="always")
def _folded_probability(pts, d, L, dL, sigK, w1, w2, sx, sy, V):
    """When the rotations move the length by much less than the kernel is wide (a shop-floor
    arm): the length error's mean and variance over a 3 x 3 Gauss-Hermite stencil folded into
    the kernel's Gaussian part -> (it holds, P)."""
    g3 = (-1.7320508075688772, 0.0, 1.7320508075688772)
    w3 = (1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0)
    m1 = 0.0
    m2 = 0.0
    for i in range(3):
        rotate_x(pts, sx * g3[i], V)
        for j in range(3):
            ev = _eps(V, sy * g3[j], d, L)
            m1 += w3[i] * w3[j] * ev
            m2 += w3[i] * w3[j] * ev * ev
    var_e = max(m2 - m1 * m1, 0.0)
    k_sd = math.sqrt(sigK * sigK + (w1 * w1 + w2 * w2) / 6.0)
    if m1 == m1 and var_e < (0.1 * k_sd) ** 2:
        s2 = math.sqrt(sigK * sigK + var_e)
        return True, kernel_cdf(dL - m1, s2, w1, w2) - kernel_cdf(-dL - m1, s2, w1, w2)
    return False, 0.0


@njit(cache=True, inline="always")
def _outer_support(pts, sides, Wx, sx, V):
    """The dpsi range in which both endpoints can stay on the sensor at one dphi node -> (lo,
    hi), hi <= lo when empty. The horizontal sides at dtheta = 0 estimate it; with dphi != 0
    a side also depends on the x position (hence on dtheta), so the estimate's edges are
    checked with the exact inner interval and bisected outward where it extends."""
    d = sides.d
    lo = -Wx
    hi = Wx
    for e in range(2):
        C1, C2, C3 = pts[e, 0], pts[e, 1], pts[e, 2]
        for s in range(2, 4):
            q1, q2, h = sides.q1[s], sides.q2[s], sides.h[s]
            l_, h_ = angle_interval(q2 * C2 - h * C3, -q2 * C3 - h * C2, -(q1 * C1 + h * d), Wx)
            lo = max(lo, l_)
            hi = min(hi, h_)
    if hi <= lo:
        found = False
        for i in range(17):
            a = -Wx + 2.0 * Wx * i / 16.0
            l2, h2 = inner_interval(pts, a, sides, V)
            if h2 > l2:
                lo = a
                hi = a
                found = True
                break
        if not found:
            return 1.0, -1.0
    l2, h2 = inner_interval(pts, -Wx, sides, V)
    if h2 > l2:
        lo = -Wx
    else:
        eps_a = lo - 1e-3 * sx
        l2, h2 = inner_interval(pts, eps_a, sides, V)
        if h2 > l2:
            lo = support_edge(pts, eps_a, -Wx, sides, V, 8)
    l2, h2 = inner_interval(pts, Wx, sides, V)
    if h2 > l2:
        hi = Wx
    else:
        eps_b = hi + 1e-3 * sx
        l2, h2 = inner_interval(pts, eps_b, sides, V)
        if h2 > l2:
            hi = support_edge(pts, eps_b, Wx, sides, V, 8)
    return lo, hi


@njit(cache=True, inline="always")
def pair_probability(Ca, Cb, L, dL, sigK, w1, w2, sensor, rules, tab, want_p=True):
    """P(|eps| <= dL and both endpoints on the sensor), P(on the sensor) for one pair
    (``want_p`` False: P(on the sensor) alone, on the same nodes, the inner integral left out;
    P is 0 then).

    Ca, Cb: seed-frame endpoints (3,); L, dL its image length and tolerance (mm); sigK, w1,
    w2 its kernel (Gaussian sd, triangular widths); sensor: :class:`Sensor`; rules:
    :class:`Rules`. The outer dpsi range comes from the horizontal sensor sides only
    (dtheta, the inner angle, is what moves a point across the vertical sides); the inner
    dtheta interval is exact for all four sides.
    """
    P = 0.0
    Pin = 0.0
    d, hx, hy = sensor.d, sensor.hx, sensor.hy
    sx, sy, sz = rules.sx, rules.sy, rules.sz
    tz, wz = rules.tz, rules.wz
    if want_p and tab.shape[0] == 0:
        sigK, w1, w2 = fold_narrow_uniform(sigK, w1, w2)
    Wx = rules.window * sx
    Wy = rules.window * sy
    pts = np.empty((2, 3))
    pts[0] = Ca
    pts[1] = Cb
    V = np.empty((2, 3))
    work = np.empty((4, rules.n_scan))  # _inner's scan and crossing buffers
    stk = np.empty((2 * PIECE_MAX_DEPTH + 2, 4))   # _gl_piece's halvings
    brk = np.empty(rules.n_xs + 2)      # _outer's breakpoints
    # Fast path: nothing can be lost: the sensor sides are dropped and dphi (which leaves
    # the length unchanged) needs a single node.
    if _clear_of_sides(pts, sensor, rules):
        if not want_p:
            return 0.0, 1.0
        if tab.shape[0] == 0:
            folded, p = _folded_probability(pts, d, L, dL, sigK, w1, w2, sx, sy, V)
            if folded:
                return p, 1.0
        free = Sides(False, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4, Wy, d)
        return _outer(pts, -Wx, Wx, free, L, dL, sigK, w1, w2, rules, V, work, stk, brk, tab)
    for iz in range(tz.shape[0]):
        az = sz * tz[iz]
        cz = math.cos(az)
        snz = math.sin(az)
        sides = Sides(True, (d * cz, -d * cz, d * snz, -d * snz), (-d * snz, d * snz, d * cz, -d * cz),
                      (hx, hx, hy, hy), Wy, d)
        lo, hi = _outer_support(pts, sides, Wx, sx, V)
        if hi <= lo:
            continue
        p_, pin_ = _outer(pts, lo, hi, sides, L, dL, sigK, w1, w2, rules, V, work, stk, brk, tab, want_p)
        P += wz[iz] * p_
        Pin += wz[iz] * pin_
    return P, Pin


ON_SENSOR_ONLY = 2   # batch_probability's ok code: the pair's P(on the sensor) alone


@njit(cache=True, inline="always")
def pair_on_sensor(Ca, Cb, L, dL, sensor, rules):
    """P(both endpoints on the sensor) of one pair, as :func:`pair_probability` gives it, without
    its P (pair_probability with ``want_p`` False): where the lattice decides P
    (planner.error_model.shared_grid.shared_grid_lattice) the nested quadrature is only needed for
    its lost endpoints. A pair clear of the sensor sides -> 1 (pair_probability's fast path gives
    1, or 1 less the window's tail mass, 2e-9 at 6 sd)."""
    return pair_probability(Ca, Cb, L, dL, 0.0, 0.0, 0.0, sensor, rules, np.empty(0), False)[1]


@njit(cache=True)
def batch_probability(Ca, Cb, L, dL, ok, sigK, w1, w2, sensor, rules, tabs, tab_row):
    """pair_probability over flattened pairs: Ca, Cb (M, 3); L, dL, ok, sigK, w1, w2 (M,);
    sensor: :class:`Sensor`, rules: :class:`Rules` (shared by all pairs); ok 0 skips a pair,
    ON_SENSOR_ONLY (2) gives its Pin alone (:func:`pair_on_sensor`, P 0); tabs (T, n) the
    one-grid tables (:func:`_h`) and tab_row (M,) each pair's row (-1: none, the kernel
    sigK, w1, w2; with a table w1 + w2 + 12 sigK is its reach)."""
    M = Ca.shape[0]
    P = np.zeros(M)
    Pin = np.zeros(M)
    none = np.empty(0)
    for m in range(M):
        if not ok[m]:
            continue
        if ok[m] == ON_SENSOR_ONLY:
            Pin[m] = pair_on_sensor(Ca[m], Cb[m], L[m], dL[m], sensor, rules)
            continue
        tab = tabs[tab_row[m]] if tab_row[m] >= 0 else none
        P[m], Pin[m] = pair_probability(Ca[m], Cb[m], L[m], dL[m], sigK[m], w1[m], w2[m], sensor, rules, tab)
    return P, Pin


def compiled_cache_cold() -> bool:
    """Whether the first call of :func:`batch_probability` will compile it (about 20 s): no
    compiled version in numba's on-disk cache for this source (after an install, an edit, or
    with an empty ``NUMBA_CACHE_DIR``). A query only (the front end says so to the user);
    False when the cache cannot be inspected or the kernel is already compiled in this process."""
    if batch_probability.overloads:
        return False
    try:
        return not batch_probability._cache._cache_file._load_index()  # type: ignore[attr-defined]
    except Exception:               # numba's cache layout changed: say nothing rather than something wrong
        return False
