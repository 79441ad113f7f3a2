"""Quantization error: closed forms of seed 000 eqs. (18)-(20), (37) and the exact kernel CDF."""
import numpy as np
import pytest
from scipy import integrate

from planner.error_model import quantization as q
from planner.error_model.default_kernel import kernel_cdf


def _triangle_pdf(x, r):
    return np.clip(1 - np.abs(x) / r, 0, None) / r


def test_triangular_variance_is_r2_over_6():
    r = 0.013
    var, _ = integrate.quad(lambda x: x * x * _triangle_pdf(x, r), -r, r)
    assert var == pytest.approx(r * r / 6, rel=1e-10)
    assert q.quantization_variance_pixel(0.0, r, 1.0) == pytest.approx(r * r / 6)
    assert q.quantization_variance_pixel(np.pi / 2, 1.0, r) == pytest.approx(r * r / 6)


def test_eq37_is_the_fourier_transform_of_the_triangle():
    r = 0.01
    for w in (0.0, 10.0, 123.0, 777.0):
        re, _ = integrate.quad(lambda x: np.cos(w * x) * _triangle_pdf(x, r), -r, r, limit=200)
        assert q.cf_triangular(w, r) == pytest.approx(re, abs=1e-12)


def test_difference_of_two_uniform_roundings_is_triangular(rng):
    r = 0.01
    e = (rng.uniform(-0.5, 0.5, 400_000) - rng.uniform(-0.5, 0.5, 400_000)) * r
    assert e.var() == pytest.approx(r * r / 6, rel=0.01)


@pytest.mark.parametrize("sigma,widths", [
    (0.0, [1, 1, 0, 0]), (0.0, [1, 1, 1.3, 1.3]), (0.3, [1, 1, 0, 0]), (0.1, [1, 1, 0.5, 0.5]),
    (0.5, [0, 0, 0, 0]), (0.0, [1, 1, 1e-9, 1e-9]), (0.02, [0.7, 0.7, 0.2, 0.2])])
def test_exact_cdf_against_monte_carlo(rng, sigma, widths):
    w = np.array(widths, float)
    n = 1_000_000
    s = rng.normal(0, sigma, n) + (rng.uniform(-0.5, 0.5, (n, 4)) * w).sum(1)
    xs = np.linspace(-2.5, 2.5, 21)
    emp = np.array([(s <= x).mean() for x in xs])
    th = q.cdf_gauss_plus_uniforms(xs, np.full(21, sigma), np.tile(w, (21, 1)))
    assert np.abs(emp - th).max() < 5 * np.sqrt(0.25 / n) + 1e-4


def test_compiled_kernel_matches_numpy_form():
    for sig, w1, w2 in [(0.0, 1.0, 0.0), (0.0, 1.0, 0.6), (0.2, 1.0, 0.3), (0.4, 0.0, 0.0), (0.05, 1e-7, 1.0)]:
        xs = np.linspace(-3, 3, 61)
        ref = q.cdf_gauss_plus_uniforms(xs, np.full(61, sig), np.tile([w1, w1, w2, w2], (61, 1)))
        got = np.array([kernel_cdf(x, sig, w1, w2) for x in xs])
        np.testing.assert_allclose(got, ref, atol=1e-9)


def test_folding_a_narrow_uniform_moves_the_kernel_cdf_by_at_most_6e_5():
    from planner.error_model.default_kernel import FOLD_RATIO, fold_narrow_uniform
    xs = np.linspace(-1.6, 1.6, 1601)
    worst = 0.0
    for r in (0.05, 0.1, FOLD_RATIO):
        for s in (0.0, 0.02, 0.05, 0.1, 0.2, 0.5):
            for w1, w2 in ((r, 1.0), (1.0, r)):
                sf, f1, f2 = fold_narrow_uniform(s, w1, w2)
                assert min(f1, f2) == 0.0 and sf == pytest.approx(np.sqrt(s * s + r * r / 6))
                exact = np.array([kernel_cdf(x, s, w1, w2) for x in xs])
                folded = np.array([kernel_cdf(x, sf, f1, f2) for x in xs])
                worst = max(worst, np.abs(exact - folded).max())
    assert 1e-6 < worst < 6e-5
    # wider than the ratio: left alone
    assert fold_narrow_uniform(0.1, 0.2, 1.0) == (0.1, 0.2, 1.0)
