"""Correlated re-measurement: the rule's risks against a Monte Carlo of the rule.

The Monte Carlo is written here from the rule's definition (scipy's normal CDF, explicit
loops over looks), not from controller.decision's grids."""
import math

import numpy as np
import pytest
from scipy import stats

from controller import decision as dc


def _mc_rule(rng, n, nominal, tol, t, prior_sd, mean, shared_sd, per_look_sd, max_remeasure):
    """Simulate the rule: T ~ N(nominal, prior_sd); every look e = mean + S + J_k (S shared,
    J per look); look k decides on the mean of the k looks with N(mean, sqrt(S^2 + J^2/k))."""
    T = rng.normal(nominal, prior_sd, n)
    S = rng.normal(0.0, shared_sd, n)
    total = np.zeros(n)
    accepted = np.zeros(n, bool)
    open_ = np.ones(n, bool)
    first_undecided = None
    for k in range(1, max_remeasure + 2):
        total += rng.normal(0.0, per_look_sd, n) if per_look_sd > 0 else 0.0
        xbar = T + mean + S + total / k
        sd_k = math.sqrt(shared_sd ** 2 + per_look_sd ** 2 / k)
        pc = stats.norm.cdf(xbar - nominal + tol, mean, sd_k) - stats.norm.cdf(xbar - nominal - tol, mean, sd_k)
        acc = open_ & (pc >= t)
        rej = open_ & (1 - pc >= t)
        accepted |= acc
        open_ &= ~(acc | rej)
        if k == 1:
            first_undecided = open_.mean()
    conf = np.abs(T - nominal) <= tol
    fa = np.mean(accepted & ~conf)
    fr = np.mean(~accepted & conf)
    return fa, fr, first_undecided


@pytest.mark.parametrize("shared,per_look,mode_sd", [
    (0.004, 0.003, None),        # strongly correlated looks (rho = 0.64)
    (0.001, 0.005, None),        # nearly independent looks
    (0.005, 0.0, None),          # everything shared: a repeated look changes nothing
])
@pytest.mark.parametrize("max_remeasure", [0, 2])
def test_correlated_rule_risks_against_monte_carlo(shared, per_look, mode_sd, max_remeasure):
    nominal, tol, t, prior_sd, mean = 50.0, 0.012, 0.95, 0.01, 0.0008
    split = dc.ErrorSplit(mean, shared, 0.0, per_look)
    got = dc.correlated_rule_risks(nominal, tol, t, dc.Gaussian(nominal, prior_sd), split,
                                   max_remeasure=max_remeasure, mode=dc.IN_PLACE)
    rng = np.random.default_rng(12)
    n = 400_000
    fa, fr, und = _mc_rule(rng, n, nominal, tol, t, prior_sd, mean, shared, per_look, max_remeasure)
    for name, mc, want in (("false_accept", fa, got.false_accept), ("false_reject", fr, got.false_reject),
                           ("p_undecided_first", und, got.p_undecided_first)):
        se = math.sqrt(max(want * (1 - want), 1e-12) / n)
        assert abs(mc - want) <= 4 * se + 2e-4, (name, mc, want)


def test_move_away_mode_draws_the_repeatability_anew():
    # a large repeatability part: moving away and back decorrelates, the rule says so
    split = dc.ErrorSplit(0.0, 0.001, 0.004, 0.001)
    assert split.remeasure_mode() == dc.MOVE_AWAY
    assert split.looks_sd(2, dc.MOVE_AWAY) < split.looks_sd(2, dc.IN_PLACE) < split.sd_mm
    nominal, tol, t, prior_sd = 50.0, 0.012, 0.95, 0.01
    got = dc.correlated_rule_risks(nominal, tol, t, dc.Gaussian(nominal, prior_sd), split, max_remeasure=2)
    rng = np.random.default_rng(3)
    n = 400_000
    fa, fr, _ = _mc_rule(rng, n, nominal, tol, t, prior_sd, 0.0, 0.001, math.hypot(0.004, 0.001), 2)
    assert abs(fr - got.false_reject) <= 4 * math.sqrt(got.false_reject / n) + 2e-4
    assert abs(fa - got.false_accept) <= 4 * math.sqrt(max(got.false_accept, 1e-9) / n) + 2e-4
    stay = dc.correlated_rule_risks(nominal, tol, t, dc.Gaussian(nominal, prior_sd), split, max_remeasure=2,
                                    mode=dc.IN_PLACE)
    assert got.false_reject < stay.false_reject


def test_independence_assumption_overstates_the_remeasure_gain():
    # the old rule's risk (looks independent) predicts more accepted re-measures than the
    # correlated truth gives
    nominal, tol, t, prior_sd = 50.0, 0.012, 0.95, 0.01
    split = dc.ErrorSplit(0.0, 0.0045, 0.0, 0.002)
    marginal = dc.Gaussian(0.0, split.sd_mm)
    old = dc.rule_risks(nominal, tol, t, dc.Gaussian(nominal, prior_sd), marginal, max_remeasure=2)
    new = dc.correlated_rule_risks(nominal, tol, t, dc.Gaussian(nominal, prior_sd), split, max_remeasure=2)
    assert new.false_reject > old.false_reject + 0.01


def test_modes_and_fallback():
    assert dc.ErrorSplit.all_shared(0.0, 0.01).remeasure_mode() == dc.NEXT_SETTING
    assert dc.ErrorSplit(0.0, 0.001, 0.0, 0.01).remeasure_mode() == dc.IN_PLACE
    s = dc.split_from_fields(0.001, 0.01)
    assert s.source == "all-shared fallback" and s.shared_sd_mm == pytest.approx(0.01)
    # the planner's terms: shared = common also after moving away and back; independent =
    # new after moving away and back, of which robot_repeatability stays with a look in place
    s = dc.split_from_fields(0.0, 0.01, shared_sd_mm=0.008, independent_sd_mm=0.006,
                             budget={"robot_repeatability": 0.005, "robot_systematic": 0.006})
    assert s.fixed_sd_mm == pytest.approx(0.008) and s.move_sd_mm == pytest.approx(0.005)
    assert s.independent_sd_mm == pytest.approx(math.sqrt(0.006**2 - 0.005**2))
    assert s.sd_mm == pytest.approx(0.01) and s.source == "planned"
    q = dc.QuantileTable([0.01, 0.5, 0.99], [-0.02, 0.0, 0.03], mean=0.001)
    d2 = s.distribution_of_mean(2, dc.IN_PLACE, q)
    assert isinstance(d2, dc.QuantileTable) and d2.mean == pytest.approx(0.001)
    with pytest.raises(ValueError, match="independent_sd_mm"):
        dc.ErrorSplit(0.0, 0.0, 0.0, -1.0)


def test_accept_given_true_matches_the_risks_and_a_monte_carlo():
    nominal, tol, t, prior_sd = 50.0, 0.012, 0.95, 0.01
    split = dc.ErrorSplit(0.0005, 0.003, 0.0, 0.003)
    # at three true lengths: against a Monte Carlo of the rule (prior_sd 0 pins T)
    rng = np.random.default_rng(8)
    for T in (49.990, 50.004, 50.011):
        got = float(dc.accept_given_true(np.array([T]), nominal, tol, t, split, 2, mode=dc.IN_PLACE)[0])
        n = 200_000
        S = rng.normal(0, 0.003, n)
        tot = np.zeros(n)
        acc = np.zeros(n, bool)
        open_ = np.ones(n, bool)
        for k in range(1, 4):
            tot += rng.normal(0, 0.003, n)
            xbar = T + 0.0005 + S + tot / k
            sdk = math.sqrt(0.003 ** 2 + 0.003 ** 2 / k)
            pc = stats.norm.cdf(xbar - nominal + tol, 0.0005, sdk) - stats.norm.cdf(xbar - nominal - tol, 0.0005, sdk)
            a, r = open_ & (pc >= t), open_ & (1 - pc >= t)
            acc |= a
            open_ &= ~(a | r)
        mc = acc.mean()
        assert abs(got - mc) <= 4 * math.sqrt(max(mc * (1 - mc), 1e-6) / n) + 1e-3, (T, got, mc)
    # integrated over the prior it gives correlated_rule_risks' P(accept)
    z = np.linspace(-8, 8, 4001)
    Tg = nominal + prior_sd * z
    w = stats.norm.pdf(z) * (z[1] - z[0])
    pa = float(np.sum(w * dc.accept_given_true(Tg, nominal, tol, t, split, 2)))
    r = dc.correlated_rule_risks(nominal, tol, t, dc.Gaussian(nominal, prior_sd), split, 2)
    assert pa == pytest.approx(r.p_accept, rel=5e-3)


def test_a_nearly_vanishing_shared_part_does_not_blow_up_the_grid():
    # a certified split where moving away and back draws nearly all of the error anew
    nominal, tol, t, prior = 200.0, 0.5, 0.95, dc.Gaussian(200.0, 0.3)
    tiny = dc.ErrorSplit(-0.02, 1e-7, 0.0415, 0.002)
    zero = dc.ErrorSplit(-0.02, 0.0, 0.0415, 0.002)
    a = dc.correlated_rule_risks(nominal, tol, t, prior, tiny, 2, mode=dc.MOVE_AWAY)
    b = dc.correlated_rule_risks(nominal, tol, t, prior, zero, 2, mode=dc.MOVE_AWAY)
    assert a.false_reject == pytest.approx(b.false_reject, rel=1e-3, abs=1e-6)
