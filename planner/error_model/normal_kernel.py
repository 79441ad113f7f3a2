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
    """The standard normal quantile Phi^-1(p) (+-40 outside (0, 1)): Wichura's algorithm AS 241
    (PPND16, Applied Statistics 37 (1988) 477-484), rational approximations of degree 7 in three
    regions, |rel err| about 1e-16 with no refinement step. It is called at every node of the
    nested quadrature; until 2026-12-25 it was Acklam's approximation refined by a Halley step
    (an erfc and an exp more), 3-4x the time for the same accuracy (tests/unit/test_default_kernel.py
    checks it against scipy.special.ndtri)."""
    if p <= 0.0:
        return -40.0
    if p >= 1.0:
        return 40.0
    q = p - 0.5
    if abs(q) <= 0.425:
        r = 0.180625 - q * q
        return q * (((((((2.5090809287301226727e+3 * r + 3.3430575583588128105e+4) * r
                         + 6.7265770927008700853e+4) * r + 4.5921953931549871457e+4) * r
                       + 1.3731693765509461125e+4) * r + 1.9715909503065514427e+3) * r
                     + 1.3314166789178437745e+2) * r + 3.3871328727963666080e+0) / \
            (((((((5.2264952788528545610e+3 * r + 2.8729085735721942674e+4) * r + 3.9307895800092710610e+4) * r
                 + 2.1213794301586595867e+4) * r + 5.3941960214247511077e+3) * r + 6.8718700749205790830e+2) * r
              + 4.2313330701600911252e+1) * r + 1.0)
    r = math.sqrt(-math.log(p if q < 0.0 else 1.0 - p))
    if r <= 5.0:
        r -= 1.6
        x = (((((((7.74545014278341407640e-4 * r + 2.27238449892691845833e-2) * r + 2.41780725177450611770e-1) * r
                 + 1.27045825245236838258e+0) * r + 3.64784832476320460504e+0) * r + 5.76949722146069140550e+0) * r
              + 4.63033784615654529590e+0) * r + 1.42343711074968357734e+0) / \
            (((((((1.05075007164441684324e-9 * r + 5.47593808499534494600e-4) * r + 1.51986665636164571966e-2) * r
                 + 1.48103976427480074590e-1) * r + 6.89767334985100004550e-1) * r + 1.67638483018380384940e+0) * r
              + 2.05319162663775882187e+0) * r + 1.0)
    else:
        r -= 5.0
        x = (((((((2.01033439929228813265e-7 * r + 2.71155556874348757815e-5) * r + 1.24266094738807843860e-3) * r
                 + 2.65321895265761230930e-2) * r + 2.96560571828504891230e-1) * r + 1.78482653991729133580e+0) * r
              + 5.46378491116411436990e+0) * r + 6.65790464350110377720e+0) / \
            (((((((2.04426310338993978564e-15 * r + 1.42151175831644588870e-7) * r + 1.84631831751005468180e-5) * r
                 + 7.86869131145613259100e-4) * r + 1.48753612908506148525e-2) * r + 1.36929880922735805310e-1) * r
              + 5.99832206555887937690e-1) * r + 1.0)
    return -x if q < 0.0 else x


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

