"""Compiled inner loop of the default error model (planner.error_model.models.default_model).

One scalar loop per pose-entity pair: the nested quadrature over the three rotation
errors with closed-form sensor boundaries, the exact displaced length at every node,
and the exact quantization + Gaussian kernel where a node straddles a tolerance bound.
numba compiles it (cached on disk); numpy's array temporaries made the same algorithm
about 10x slower.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_INV_SQRT2PI = 1.0 / math.sqrt(2.0 * math.pi)


@njit(cache=True, fastmath=False)
def _ndtr(z):
    return 0.5 * math.erfc(-z * _INV_SQRT2)


@njit(cache=True)
def _ndtri(p):
    # Acklam's rational approximation refined by one Halley step (|rel err| < 1e-15).
    if p <= 0.0:
        return -40.0
    if p >= 1.0:
        return 40.0
    a = (-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
         1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00)
    b = (-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
         6.680131188771972e+01, -1.328068155288572e+01)
    c = (-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
         -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00)
    d = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00, 3.754408661907416e+00)
    plow = 0.02425
    if p < plow:
        q = math.sqrt(-2.0 * math.log(p))
        x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / \
            ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    elif p > 1.0 - plow:
        q = math.sqrt(-2.0 * math.log(1.0 - p))
        x = -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / \
            ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    else:
        q = p - 0.5
        r = q * q
        x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q / \
            (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
    e = _ndtr(x) - p
    u = e * math.sqrt(2.0 * math.pi) * math.exp(0.5 * x * x)
    return x - u / (1.0 + 0.5 * x * u)


@njit(cache=True)
def _jn(y, sig, n):
    """sig^n I_n(y/sig): n-fold integral of the N(0, sig^2) CDF (n = 0, 2, 4)."""
    if sig <= 0.0:
        if y <= 0.0:
            return 0.0
        if n == 0:
            return 1.0
        if n == 2:
            return y * y / 2.0
        return y * y * y * y / 24.0
    z = y / sig
    P = _ndtr(z)
    if n == 0:
        return P
    p = math.exp(-0.5 * z * z) * _INV_SQRT2PI
    if n == 2:
        return ((z * z + 1.0) * P + z * p) * 0.5 * sig * sig
    z2 = z * z
    return ((z2 * z2 + 6.0 * z2 + 3.0) * P + (z2 * z + 5.0 * z) * p) / 24.0 * sig ** 4


@njit(cache=True)
def kernel_cdf(x, sig, w1, w2):
    """CDF at x of N(0, sig^2) + T(w1) + T(w2), T(w) triangular on [-w, w] (the difference
    of two uniforms of width w): exact closed form (see planner.error_model.quantization)."""
    scale = max(w1, w2, sig)
    var = sig * sig
    if w1 < 1e-4 * scale:
        var += w1 * w1 / 6.0
        w1 = 0.0
    if w2 < 1e-4 * scale:
        var += w2 * w2 / 6.0
        w2 = 0.0
    s = math.sqrt(var)
    if w1 == 0.0 and w2 != 0.0:
        w1, w2 = w2, 0.0
    reach = w1 + w2 + 12.0 * s
    if x <= -reach:
        return 0.0
    if x >= reach:
        return 1.0
    if w1 == 0.0:
        return _jn(x, s, 0)
    if w2 == 0.0:
        t = _jn(x + w1, s, 2) - 2.0 * _jn(x, s, 2) + _jn(x - w1, s, 2)
        v = t / (w1 * w1)
    else:
        t = 0.0
        for i in range(3):
            o1 = 1.0 - i
            c1 = -2.0 if i == 1 else 1.0
            for j in range(3):
                o2 = 1.0 - j
                c2 = -2.0 if j == 1 else 1.0
                t += c1 * c2 * _jn(x + o1 * w1 + o2 * w2, s, 4)
        v = t / (w1 * w1 * w2 * w2)
    return min(1.0, max(0.0, v))


FOLD_RATIO = 0.15


@njit(cache=True)
def fold_narrow_uniform(sig, w1, w2):
    """(sig, w1, w2) with a triangular part at most FOLD_RATIO as wide as the other folded
    into the Gaussian (variance w^2 / 6): kernel_cdf then needs 3 terms instead of 9.
    The CDF moves by at most 5.3e-5 at the ratio 0.15 (2.4e-5 at 0.1), measured over
    sig / w in [0, 0.5] (tests/unit/test_quantization.py pins it)."""
    if w1 > 0.0 and w2 > 0.0:
        if w1 <= FOLD_RATIO * w2:
            return math.sqrt(sig * sig + w1 * w1 / 6.0), 0.0, w2
        if w2 <= FOLD_RATIO * w1:
            return math.sqrt(sig * sig + w2 * w2 / 6.0), w1, 0.0
    return sig, w1, w2


@njit(cache=True)
def _interval(A, B, K, W):
    """{a in [-W, W] : A cos a + B sin a <= K} as (lo, hi), lo > hi when empty (see
    planner.error_model.models.feasible_interval)."""
    m = abs(A) + abs(B)                 # >= hypot(A, B): cheap bounds first
    if m <= K:
        return -W, W
    if m < -K:                          # hypot <= m < -K: empty
        return 1.0, -1.0
    R = math.hypot(A, B)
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
    return math.hypot(x0 - x1, y0 - y1) - L


@njit(cache=True)
def _h(eps, dL, sigK, w1, w2, reach):
    """P(|eps + kernel| <= dL)."""
    ae = abs(eps)
    if ae + reach < dL:
        return 1.0
    if ae - reach > dL:
        return 0.0
    return kernel_cdf(dL - eps, sigK, w1, w2) - kernel_cdf(-dL - eps, sigK, w1, w2)


@njit(cache=True)
def _gl_piece(V, a, b, sy, gly, glwy, d, L, dL, sigK, w1, w2, reach):
    """int_a^b phi(ay/sy)/sy h(eps(ay)) d ay by Gauss-Legendre on the probability scale."""
    ua = _ndtr(a / sy)
    ub = _ndtr(b / sy)
    if ub <= ua:
        return 0.0
    acc = 0.0
    for iy in range(gly.shape[0]):
        u = ua + (gly[iy] + 1.0) * 0.5 * (ub - ua)
        e = _eps(V, sy * _ndtri(u), d, L)
        if e == e:
            acc += glwy[iy] * _h(e, dL, sigK, w1, w2, reach)
    return acc * 0.5 * (ub - ua)


@njit(cache=True)
def _inner(V, loy, hiy, sy, gly, glwy, d, L, dL, sigK, w1, w2, n_scan, work):
    """Integral over the inner angle of phi * P(|eps + kernel| <= dL) on [loy, hiy].

    When the displaced length varies much more than the kernel is wide, h is a near-step
    in the angle: the crossings |eps| = dL are located (scan + regula falsi), the pieces
    between them contribute their exact Gaussian mass (h = 1 or 0), and only a
    neighbourhood of each crossing as wide as the kernel is integrated by Gauss-Legendre.
    """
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
        return _gl_piece(V, loy, hiy, sy, gly, glwy, d, L, dL, sigK, w1, w2, reach)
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
                    total += _ndtr(t0 / sy) - _ndtr(left / sy)
                elif ae - reach <= dL:
                    total += _gl_piece(V, left, t0, sy, gly, glwy, d, L, dL, sigK, w1, w2, reach)
        if j < nr and t1 > t0:
            total += _gl_piece(V, t0, t1, sy, gly, glwy, d, L, dL, sigK, w1, w2, reach)
        left = max(left, t1)
    return total


@njit(cache=True)
def _rotate_x(pts, ax, V):
    """V = Rx(ax) pts for the two endpoints (2, 3)."""
    cx = math.cos(ax)
    snx = math.sin(ax)
    for e in range(2):
        V[e, 0] = pts[e, 0]
        V[e, 1] = cx * pts[e, 1] - snx * pts[e, 2]
        V[e, 2] = snx * pts[e, 1] + cx * pts[e, 2]


@njit(cache=True)
def _inner_interval(pts, ax, q1s, q2s, hs, Wy, d, V):
    """Fill V = Rx(ax) pts and return the exact dtheta interval keeping both on the sensor."""
    _rotate_x(pts, ax, V)
    loy = -Wy
    hiy = Wy
    for e in range(2):
        V1, V2, V3 = V[e, 0], V[e, 1], V[e, 2]
        for s in range(4):
            q1, q2, h = q1s[s], q2s[s], hs[s]
            l_, h_ = _interval(q1 * V1 - h * V3, q1 * V3 + h * V1, -(q2 * V2 + h * d), Wy)
            loy = max(loy, l_)
            hiy = min(hiy, h_)
    return loy, hiy


@njit(cache=True)
def _support_edge(pts, inside, outside, q1s, q2s, hs, Wy, d, V, iters):
    """Bisect between an angle whose inner interval is non-empty and one whose is empty."""
    for _ in range(iters):
        mid = 0.5 * (inside + outside)
        lo, hi = _inner_interval(pts, mid, q1s, q2s, hs, Wy, d, V)
        if hi > lo:
            inside = mid
        else:
            outside = mid
    return inside


@njit(cache=True)
def _node(pts, ax, sensor, q1s, q2s, hs, Wy, d, V):
    """Outer node at angle ax: fill V = Rx(ax) pts; -> (loy, hiy), the inner interval
    (exact sensor sides when ``sensor``, else the whole window)."""
    if sensor:
        return _inner_interval(pts, ax, q1s, q2s, hs, Wy, d, V)
    _rotate_x(pts, ax, V)
    return -Wy, Wy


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


@njit(cache=True)
def _outer(pts, lo, hi, sx, sy, sensor, q1s, q2s, hs, Wy, d, L, dL, sigK, w1, w2, n_x, n_xp, tab_x, tab_w,
           gly, glwy, n_scan, n_xs, kappa, V, work, brk, n_bisect):
    """int_lo^hi phi(ax/sx)/sx F(ax) d ax, F the inner integral -> (P, Pin) before the dphi
    weight.

    Variable: v = Phi(ax / (kappa sx)), a tempered probability scale (weight
    kappa exp(-(ax/sx)^2 (1 - 1/kappa^2) / 2) per unit v). On the plain probability scale
    (kappa = 1) the tails are compressed into a sliver of u, and at optimised poses F
    falls from 1 to 0 exactly there (the failure region sits 2-3 sigma out): one Gauss
    rule then overstated P by up to 0.01 against Monte Carlo. F also has square-root
    kinks where a crossing |eps| = dL appears or meets a sensor side: a scan of ``n_xs``
    nodes locates where the inner structure (:func:`_signature`) changes, each change is
    bisected (``n_bisect`` halvings), and the pieces between breakpoints get Gauss-Legendre
    rules (``tab_x``/``tab_w`` row n: the n-node rule) with nodes in proportion to their
    share of the range, ``n_x`` in all, at least ``n_xp`` per piece."""
    ks = kappa * sx
    c = 0.5 * (1.0 - 1.0 / (kappa * kappa)) / (sx * sx)
    va = _ndtr(lo / ks)
    vb = _ndtr(hi / ks)
    if vb <= va:
        return 0.0, 0.0
    nb = 0
    brk[0] = va
    if n_xs > 1:
        v_prev = va
        lo_, hi_ = _node(pts, lo, sensor, q1s, q2s, hs, Wy, d, V)
        s_prev = _signature(V, lo_, hi_, d, L, dL, n_scan)
        for j in range(1, n_xs):
            v = va + (vb - va) * j / (n_xs - 1)
            lo_, hi_ = _node(pts, ks * _ndtri(v), sensor, q1s, q2s, hs, Wy, d, V)
            s_cur = _signature(V, lo_, hi_, d, L, dL, n_scan)
            if s_cur != s_prev and nb + 2 < brk.shape[0]:
                a, b = v_prev, v
                for _ in range(n_bisect):
                    m = 0.5 * (a + b)
                    lo_, hi_ = _node(pts, ks * _ndtri(m), sensor, q1s, q2s, hs, Wy, d, V)
                    if _signature(V, lo_, hi_, d, L, dL, n_scan) == s_prev:
                        a = m
                    else:
                        b = m
                nb += 1
                brk[nb] = 0.5 * (a + b)
            v_prev, s_prev = v, s_cur
    nb += 1
    brk[nb] = vb
    P = 0.0
    Pin = 0.0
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
            ax = ks * _ndtri(v)
            wx = wv * kappa * math.exp(-c * ax * ax)
            loy, hiy = _node(pts, ax, sensor, q1s, q2s, hs, Wy, d, V)
            if hiy <= loy:
                continue
            Pin += wx * (_ndtr(hiy / sy) - _ndtr(loy / sy))
            P += wx * _inner(V, loy, hiy, sy, gly, glwy, d, L, dL, sigK, w1, w2, n_scan, work)
    return P, Pin


@njit(cache=True)
def pair_probability(Ca, Cb, L, dL, d, hx, hy, sx, sy, sz, tz, wz, n_x, gly, glwy,
                     window, sigK, w1, w2, n_scan, n_xp, tab_x, tab_w, n_xs, kappa, n_bisect):
    """P(|eps| <= dL and both endpoints on the sensor), P(on the sensor) for one pair.

    Ca, Cb: seed-frame endpoints (3,). tz, wz: Gauss-Hermite nodes/weights for dphi
    (weights sum to 1); n_x: the outer (dpsi) node count, over the rules of tab_x/tab_w;
    gly/glwy: the inner Gauss-Legendre nodes/weights on [-1, 1].
    The outer dpsi range comes from the horizontal sensor sides only (dtheta, the inner
    angle, is what moves a point across the vertical sides); the inner dtheta interval
    is exact for all four sides.
    """
    P = 0.0
    Pin = 0.0
    sigK, w1, w2 = fold_narrow_uniform(sigK, w1, w2)
    Wx = window * sx
    Wy = window * sy
    pts = np.empty((2, 3))
    pts[0] = Ca
    pts[1] = Cb
    V = np.empty((2, 3))
    work = np.empty((4, n_scan))        # _inner's scan and crossing buffers
    brk = np.empty(n_xs + 2)            # _outer's breakpoints
    # Fast path: if no endpoint can reach a sensor side within the integration window
    # (a bound on the image motion under rotations of up to `window` sigmas), nothing is
    # lost: the sensor sides are dropped and dphi (which leaves the length unchanged)
    # needs a single node.
    clear = True
    for e in range(2):
        den = pts[e, 2] - d
        x = d * pts[e, 0] / den
        y = d * pts[e, 1] / den
        rho2 = x * x + y * y
        move = window * ((sx + sy) * d * (1.0 + rho2 / (d * d)) * 1.5 + sz * math.sqrt(rho2) * 1.5)
        if hx - abs(x) <= move or hy - abs(y) <= move:
            clear = False
    if clear:
        # Second fast path: when the rotations move the length by much less than the
        # kernel is wide (a shop-floor arm), fold the length error's mean and variance
        # over a 3 x 3 Gauss-Hermite stencil into the kernel's Gaussian part.
        g3 = (-1.7320508075688772, 0.0, 1.7320508075688772)
        w3 = (1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0)
        m1 = 0.0
        m2 = 0.0
        for i in range(3):
            _rotate_x(pts, sx * g3[i], V)
            for j in range(3):
                ev = _eps(V, sy * g3[j], d, L)
                m1 += w3[i] * w3[j] * ev
                m2 += w3[i] * w3[j] * ev * ev
        var_e = max(m2 - m1 * m1, 0.0)
        k_sd = math.sqrt(sigK * sigK + (w1 * w1 + w2 * w2) / 6.0)
        if m1 == m1 and var_e < (0.1 * k_sd) ** 2:
            s2 = math.sqrt(sigK * sigK + var_e)
            return kernel_cdf(dL - m1, s2, w1, w2) - kernel_cdf(-dL - m1, s2, w1, w2), 1.0
        return _outer(pts, -Wx, Wx, sx, sy, False, (0.0,) * 4, (0.0,) * 4,
                      (0.0,) * 4, Wy, d, L, dL, sigK, w1, w2, n_x, n_xp, tab_x, tab_w, gly, glwy, n_scan, n_xs,
                      kappa, V, work, brk, n_bisect)
    for iz in range(tz.shape[0]):
        az = sz * tz[iz]
        cz = math.cos(az)
        snz = math.sin(az)
        q1s = (d * cz, -d * cz, d * snz, -d * snz)
        q2s = (-d * snz, d * snz, d * cz, -d * cz)
        hs = (hx, hx, hy, hy)
        lo = -Wx
        hi = Wx
        for e in range(2):
            C1, C2, C3 = pts[e, 0], pts[e, 1], pts[e, 2]
            for s in range(2, 4):
                q1, q2, h = q1s[s], q2s[s], hs[s]
                l_, h_ = _interval(q2 * C2 - h * C3, -q2 * C3 - h * C2, -(q1 * C1 + h * d), Wx)
                lo = max(lo, l_)
                hi = min(hi, h_)
        # The horizontal sides at dtheta = 0 estimate the dpsi support; with dphi != 0 a
        # side also depends on the x position (hence on dtheta), so check the estimate's
        # edges with the exact inner interval and bisect outward where it extends.
        if hi <= lo:
            found = False
            for i in range(17):
                a = -Wx + 2.0 * Wx * i / 16.0
                l2, h2 = _inner_interval(pts, a, q1s, q2s, hs, Wy, d, V)
                if h2 > l2:
                    lo = a
                    hi = a
                    found = True
                    break
            if not found:
                continue
        l2, h2 = _inner_interval(pts, -Wx, q1s, q2s, hs, Wy, d, V)
        if h2 > l2:
            lo = -Wx
        else:
            eps_a = lo - 1e-3 * sx
            l2, h2 = _inner_interval(pts, eps_a, q1s, q2s, hs, Wy, d, V)
            if h2 > l2:
                lo = _support_edge(pts, eps_a, -Wx, q1s, q2s, hs, Wy, d, V, 8)
        l2, h2 = _inner_interval(pts, Wx, q1s, q2s, hs, Wy, d, V)
        if h2 > l2:
            hi = Wx
        else:
            eps_b = hi + 1e-3 * sx
            l2, h2 = _inner_interval(pts, eps_b, q1s, q2s, hs, Wy, d, V)
            if h2 > l2:
                hi = _support_edge(pts, eps_b, Wx, q1s, q2s, hs, Wy, d, V, 8)
        if hi <= lo:
            continue
        p_, pin_ = _outer(pts, lo, hi, sx, sy, True, q1s, q2s, hs, Wy, d, L, dL,
                          sigK, w1, w2, n_x, n_xp, tab_x, tab_w, gly, glwy, n_scan, n_xs, kappa, V, work, brk, n_bisect)
        P += wz[iz] * p_
        Pin += wz[iz] * pin_
    return P, Pin


@njit(cache=True)
def batch_probability(Ca, Cb, L, dL, ok, d, hx, hy, sx, sy, sz, tz, wz, n_x, gly, glwy,
                      window, sigK, w1, w2, n_scan, n_xp, tab_x, tab_w, n_xs, kappa, n_bisect):
    """pair_probability over flattened pairs: Ca, Cb (M, 3); the rest (M,)."""
    M = Ca.shape[0]
    P = np.zeros(M)
    Pin = np.zeros(M)
    for m in range(M):
        if not ok[m]:
            continue
        P[m], Pin[m] = pair_probability(Ca[m], Cb[m], L[m], dL[m], d, hx, hy, sx, sy, sz, tz, wz,
                                        n_x, gly, glwy, window, sigK[m], w1[m], w2[m], n_scan,
                                        n_xp, tab_x, tab_w, n_xs, kappa, n_bisect)
    return P, Pin
