"""The edge model's vectorised sd (planner/error_model/measurement_noise.py edge_sigma_px)
against the scalar Cramer-Rao functions it restates, element by element."""
import math

import numpy as np
import pytest

from planner.error_model.measurement_noise import _noise_dn, edge_sigma_px, subpixel_sigma_px
from planner.model import MeasurementNoise


@pytest.mark.parametrize("floor_px", [0.0, 0.2])
def test_edge_sigma_px_is_the_scalar_bound_element_by_element(rng, floor_px):
    noise = MeasurementNoise(model="edge", floor_px=floor_px)
    n = 500
    L = rng.uniform(0.5, 3000.0, n)
    c = rng.uniform(-0.6, 1.0, n)
    b = rng.uniform(0.0, 3.0, n)
    N = rng.choice([2.8, 4.0, 5.6, 8.0, 11.3], n)
    L[:5], c[5:10], b[10:15], L[15:20] = np.nan, 0.0, -1.0, 0.0
    got = edge_sigma_px(L.reshape(20, 25), c.reshape(20, 25), b.reshape(20, 25), N.reshape(20, 25), noise).ravel()
    for i in range(n):
        cdn = abs(c[i]) * noise.dn_per_radiance_f8 * (8.0 / N[i]) ** 2
        if not (L[i] > 0 and cdn > 0 and b[i] >= 0):
            assert got[i] == math.inf
            continue
        want = subpixel_sigma_px(L[i], cdn, b[i], _noise_dn(noise, N[i]), floor_px=floor_px)
        assert got[i] == pytest.approx(want, rel=4e-16 * 8)
