"""Decision rule and its risks, checked against an independent Monte Carlo."""
import math

import numpy as np
import pytest
from scipy import stats

from controller import decision as dc


def test_p_conform_gaussian_matches_scipy():
    err = dc.Gaussian(0.002, 0.004)
    m = np.array([9.99, 10.0, 10.006, 10.02])
    got = dc.p_conform(m, 10.0, 0.01, err)
    # P(10 - .01 <= m - e <= 10 + .01) = P(m - 10.01 <= e <= m - 9.99)
    want = stats.norm(0.002, 0.004).cdf(m - 9.99) - stats.norm(0.002, 0.004).cdf(m - 10.01)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
    assert got.shape == m.shape


def test_bias_shifts_conformance():
    # the planner's mean is a bias: a measurement reading 0.008 high with bias 0.008 is central
    assert dc.p_conform(10.008, 10.0, 0.01, dc.Gaussian(0.008, 0.003)) > \
           dc.p_conform(10.008, 10.0, 0.01, dc.Gaussian(0.0, 0.003))


def test_decide_three_outcomes_and_failed():
    err = dc.Gaussian(0.0, 0.002)
    assert dc.decide(10.0, 10.0, 0.01, 0.95, err).verdict == dc.ACCEPT
    assert dc.decide(10.03, 10.0, 0.01, 0.95, err).verdict == dc.REJECT
    d = dc.decide(10.01, 10.0, 0.01, 0.95, err)        # on the limit: P_c ~ 0.5
    assert d.verdict == dc.UNDECIDED and abs(d.p_conform - 0.5) < 0.01
    for bad in (dict(measured_mm=None), dict(measured_mm=math.nan), dict(measured_mm=10.0, ok=False)):
        kw = dict(nominal_mm=10.0, tolerance_mm=0.01, threshold=0.95, error=err) | bad
        out = dc.decide(**kw)
        assert out.verdict == dc.FAILED and not out.decisive


def test_threshold_and_tolerance_checked():
    for t in (1.5, 0.5, 1.0, 0.2, math.nan):
        with pytest.raises(ValueError, match="threshold"):
            dc.check_threshold(t)
    with pytest.raises(ValueError, match="tolerance"):
        dc.check_tolerance(0.0)
    with pytest.raises(ValueError, match="threshold"):
        dc.rule_risks(10, 0.01, 1.5, dc.Gaussian(10, 0.01), dc.Gaussian(0, 0.002))


def test_quantile_table_cdf_ppf_roundtrip_and_mean():
    q = dc.QuantileTable([0.01, 0.5, 0.99], [-0.01, 0.0, 0.03])
    assert q.cdf(-1.0) == 0.0 and q.cdf(1.0) == 1.0
    assert abs(q.cdf(0.0) - 0.5) < 1e-12
    np.testing.assert_allclose(q.cdf(q.ppf(np.array([0.1, 0.3, 0.7]))), [0.1, 0.3, 0.7])
    rng = np.random.default_rng(1)
    assert abs(q.sample(rng, 400_000).mean() - q.mean) < 2e-4
    with pytest.raises(ValueError, match="increase"):
        dc.QuantileTable([0.5, 0.1], [0, 1])


def test_cdf_distribution_scalar_callable():
    base = stats.norm(0.001, 0.003)
    d = dc.CdfDistribution(lambda v: float(base.cdf(v)), mean=0.001)   # scalar-only callable
    np.testing.assert_allclose(d.cdf(np.array([0.0, 0.004])), base.cdf([0.0, 0.004]))
    assert abs(d.ppf(0.9) - base.ppf(0.9)) < 1e-9


def _monte_carlo(nominal, tol, thr, prior, error, rng, n, max_remeasure):
    true = prior.sample(rng, n)
    accepted = np.zeros(n, bool)
    pending = np.ones(n, bool)
    for _ in range(max_remeasure + 1):
        m = true + error.sample(rng, n)
        verdict = dc.classify(dc.p_conform(m, nominal, tol, error), thr)
        accepted |= pending & (verdict == dc.ACCEPT)
        pending &= verdict == dc.UNDECIDED
    conf = np.abs(true - nominal) <= tol
    return dict(false_accept=np.mean(accepted & ~conf), false_reject=np.mean(~accepted & conf),
                p_accept=np.mean(accepted))


@pytest.mark.parametrize("max_remeasure", [0, 2])
@pytest.mark.parametrize("error", [dc.Gaussian(0.001, 0.003),
                                   dc.QuantileTable([0.001, 0.1, 0.5, 0.9, 0.999],
                                                    [-0.006, -0.003, 0.0, 0.005, 0.014])],
                         ids=["gauss", "skewed-table"])
def test_rule_risks_against_monte_carlo(error, max_remeasure, rng):
    nominal, tol, thr = 25.0, 0.01, 0.9
    prior = dc.Gaussian(25.001, 0.006)          # a process with ~10 % out of tolerance
    r = dc.rule_risks(nominal, tol, thr, prior, error, max_remeasure=max_remeasure)
    n = 400_000
    mc = _monte_carlo(nominal, tol, thr, prior, error, rng, n, max_remeasure)
    for key in ("false_accept", "false_reject", "p_accept"):
        p = mc[key]
        se = math.sqrt(max(p * (1 - p), 1e-6) / n)
        assert abs(getattr(r, key) - p) < 5 * se + 2e-4, (key, getattr(r, key), p)
    assert 0 < r.false_accept < 0.05 and r.false_reject > 0
    assert abs(r.p_conforming - (prior.cdf(25.01) - prior.cdf(24.99))) < 1e-9
    lo, hi = r.acceptance_zone_mm
    assert 24.99 < lo < hi < 25.01                 # guard band sits inside the tolerance


def test_remeasure_lowers_false_reject_only_a_little_raises_false_accept():
    prior, err = dc.Gaussian(10.0, 0.006), dc.Gaussian(0.0, 0.003)
    r0 = dc.rule_risks(10.0, 0.01, 0.95, prior, err, max_remeasure=0)
    r2 = dc.rule_risks(10.0, 0.01, 0.95, prior, err, max_remeasure=2)
    assert r2.false_reject < r0.false_reject
    assert r2.false_accept >= r0.false_accept
    assert r0.p_undecided_first == pytest.approx(r2.p_undecided_first)


def test_perfect_gauge_has_no_risk_and_zone_is_the_tolerance():
    r = dc.rule_risks(25.0, 0.01, 0.95, dc.Gaussian(25.0, 0.005), dc.Gaussian(0.0, 0.0))
    assert r.false_accept < 1e-9 and r.false_reject < 1e-9
    assert r.acceptance_zone_mm == pytest.approx((24.99, 25.01), abs=1e-9)
    assert r.p_conforming == pytest.approx(stats.norm.cdf(2) - stats.norm.cdf(-2), abs=1e-9)
