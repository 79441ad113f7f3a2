"""planner/error_model/shared_grid_kernel.py lattice_law_core against the numpy form of the lattice
law it replaced (the tent convolved with the translations' Gaussian per axis, summed over the joint
lattice; independent code: broadcasting and scipy's ndtr where the kernel loops and uses erfc)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.special import ndtr

from planner.error_model.shared_grid_kernel import lattice_law_core


def _ramp(y, s):
    z = y / np.where(s > 0, s, 1.0)
    v = s * (z * ndtr(z) + np.exp(-0.5 * z * z) / np.sqrt(2 * np.pi))
    return np.where(s > 0, v, np.maximum(y, 0.0))


def _numpy_law(q, sf, L, dL, wmm, pitch, K):
    base = np.floor(q)
    ext = base[..., None] + np.arange(-K - 1, K + 3)
    y = q[..., None] - ext
    Jy = _ramp(y, np.broadcast_to(sf[:, None, None, :, None], y.shape))
    tent = Jy[..., :-2] - 2.0 * Jy[..., 1:-1] + Jy[..., 2:]
    nn = ext[..., 1:-1] * pitch[:, None]
    Lat = np.hypot(nn[..., 0, :, None], nn[..., 1, None, :])
    err = Lat - L[:, None, None, None, None]
    joint = tent[..., 0, :, None] * tent[..., 1, None, :] * wmm[..., None, None]
    inside = np.abs(err) <= dL[:, None, None, None, None]
    return (np.sum(joint * inside, axis=(1, 2, 3, 4)), np.sum(joint * err, axis=(1, 2, 3, 4)),
            np.sum(joint * err * err, axis=(1, 2, 3, 4)))


@pytest.mark.parametrize("K", [1, 3, 6])
def test_the_compiled_lattice_law_equals_the_numpy_form(K):
    rng = np.random.default_rng(K)
    S, n, m = 7, 5, 15
    pitch = np.array([0.01, 0.013])
    q = np.abs(rng.normal(0, 1, (S, 1, 1, 2)) * 40 + 30) + rng.normal(0, 0.3, (S, n, m, 2))
    sf = np.abs(rng.normal(0, 0.4, (S, 2)))
    sf[0] = 0.0                                            # no translation blur: the bare tent
    L = np.hypot(q[:, 2, 7, 0] * pitch[0], q[:, 2, 7, 1] * pitch[1])
    dL = np.abs(rng.normal(0, 0.01, S)) + 0.002
    w = rng.random((n, m))
    w /= w.sum()
    got = lattice_law_core(q, sf, L, dL, w, float(pitch[0]), float(pitch[1]), K)
    want = _numpy_law(q, sf, L, dL, w, pitch, K)
    for g, x in zip(got, want):
        assert np.allclose(g, x, rtol=1e-11, atol=1e-15)
    assert np.all((got[0] >= 0) & (got[0] <= 1 + 1e-12))


def _numpy_table(L, dL, R, beta, sb, t, tb, wb, pitch):
    """The one-grid table at every point and direction node, in numpy: the four lattice lengths of
    floor(q) and floor(q) + 1 per axis, tent weights, hypot against the tolerance (no bands)."""
    ln = (L[:, None] + R[:, None] * t)[:, :, None]                        # (S, T, 1)
    ang = (beta[:, None] + sb[:, None] * tb)[:, None, :]                  # (S, 1, M)
    q = [np.abs(ln * np.cos(ang)) / pitch[0], np.abs(ln * np.sin(ang)) / pitch[1]]
    want = np.zeros(ln.shape[:2] + (tb.size,))
    for ex in (0, 1):
        for ey in (0, 1):
            n = [np.floor(q[0]) + ex, np.floor(q[1]) + ey]
            w = [(q[i] - np.floor(q[i])) if e else 1.0 - (q[i] - np.floor(q[i])) for i, e in enumerate((ex, ey))]
            inside = np.abs(np.hypot(n[0] * pitch[0], n[1] * pitch[1]) - L[:, None, None]) <= dL[:, None, None]
            want += w[0] * w[1] * inside
    return want @ wb


@pytest.mark.parametrize("px_tol, px_reach", [(0.4, 1.5), (6.0, 3.0), (25.0, 8.0)])
def test_the_compiled_table_equals_the_per_point_form(px_tol, px_reach):
    """table_core (lattice flags once a cell, and the points farther than a pixel diagonal from
    |eps| = dL set to 1 or 0 without the direction nodes) against the table at every point and node:
    a tolerance under a pixel (every point in the bands), and of 6 and 25 pixels (most points
    outside them), over a reach of 1.5-8 px, as the benchmark's 0.0003 and 0.003 rad^2 build."""
    from planner.error_model.shared_grid import phi_rule
    from planner.error_model.shared_grid_kernel import table_core
    rng = np.random.default_rng(int(px_tol * 10))
    S, T = 9, 129
    pitch = np.array([0.01, 0.013])
    L = rng.uniform(0.3, 5.0, S)
    dL = np.full(S, px_tol * 0.01)
    R = dL + px_reach * 0.01
    beta, sb = rng.uniform(0, 2 * np.pi, S), rng.uniform(0.0, 0.06, S)
    beta[0], sb[0] = 0.0, 0.0                               # along an axis, no spread: one column of the lattice
    t = np.linspace(-1.0, 1.0, T)
    tb, wb = phi_rule(48)
    got = table_core(L, dL, R, beta, sb, t, tb, wb, float(pitch[0]), float(pitch[1]))
    want = _numpy_table(L, dL, R, beta, sb, t, tb, wb, pitch)
    assert np.allclose(got, want, rtol=0.0, atol=1e-12)
    inner = np.abs(R[:, None] * t) + np.hypot(*pitch) < dL[:, None]
    assert inner.any() == (px_tol > 2.0)                    # the shortcut is exercised where it applies
    assert np.all(np.abs(got[inner] - 1.0) < 1e-12)
