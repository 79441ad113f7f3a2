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
