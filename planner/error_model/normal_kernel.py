"""Scalar normal CDF and quantile and the exact quantization + Gaussian kernel CDF, compiled
for the default error model's inner loop (planner.error_model.default_kernel).

numba caches a compiled function keyed on its own file only: the kernel's compiled loops
embed these functions, so a change here must change default_kernel.py too
(``KERNEL_SOURCES_DIGEST`` there; tests/unit/test_default_kernel.py checks it).
"""
from __future__ import annotations

import math

from numba import njit

_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_INV_SQRT2PI = 1.0 / math.sqrt(2.0 * math.pi)


@njit(cache=True, fastmath=False)
def ndtr(z):
    """The standard normal CDF Phi(z)."""
    return 0.5 * math.erfc(-z * _INV_SQRT2)


@njit(cache=True)
def ndtri(p):
    """The standard normal quantile Phi^-1(p) (+-40 outside (0, 1)): Acklam's rational
    approximation refined by one Halley step (|rel err| < 1e-15)."""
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
    e = ndtr(x) - p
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
    P = ndtr(z)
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

