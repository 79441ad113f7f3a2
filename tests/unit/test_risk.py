"""Plan-time false-reject / false-accept rates (planner/risk.py) against a Monte Carlo of the
decision rule with a shared error part per part and an independent part per look."""
import numpy as np
import pytest
from scipy.special import ndtr

from planner.risk import entity_risks, guard_bands, part_risks


def _mc(tol, t, psd, sh, ind, R, n, rng):
    sd = np.hypot(sh, ind)
    T = rng.normal(0.0, psd, n)
    S = rng.normal(0.0, sh, n)
    accepted = np.zeros(n, bool)
    open_ = np.ones(n, bool)
    for look in range(R + 1):
        m = T + S + rng.normal(0.0, ind, n)
        pc = ndtr((tol - m) / sd) - ndtr((-tol - m) / sd)        # the rule's P(conform | m)
        acc = open_ & (pc >= t)
        rej = open_ & (1 - pc >= t)
        accepted |= acc
        open_ &= ~(acc | rej)
    conf = np.abs(T) <= tol
    return np.mean(~accepted[conf]), np.mean(accepted & ~conf), np.mean(conf)


@pytest.mark.parametrize("tol,psd,sh,ind", [(0.3, 0.15, 0.02, 0.03), (0.5, 0.3, 0.06, 0.01), (0.1, 0.04, 0.0, 0.02)])
def test_entity_risks_match_a_monte_carlo_of_the_rule(tol, psd, sh, ind):
    rng = np.random.default_rng(5)
    n = 2_000_000
    fr_mc, fa_mc, pc_mc = _mc(tol, 0.95, psd, sh, ind, 2, n, rng)
    r = entity_risks(tol, 0.95, psd, sh, ind)
    assert r["p_conforming"] == pytest.approx(pc_mc, abs=4 * np.sqrt(pc_mc * (1 - pc_mc) / n) + 1e-4)
    se_fr = np.sqrt(fr_mc * (1 - fr_mc) / (n * pc_mc))
    assert r["false_reject_rate"] == pytest.approx(fr_mc, abs=4 * se_fr + 2e-4)
    se_fa = np.sqrt(max(fa_mc, 1e-7) / n)
    assert r["false_accept_rate"] == pytest.approx(fa_mc, abs=4 * se_fa + 2e-5)


def test_a_shared_error_part_makes_re_measures_repeat_themselves():
    """Same total sd, all of it shared (a re-measure repeats the error) against all independent:
    with re-measures the independent assumption predicts more accepts on a second look (fewer
    false rejects, more false accepts: 'measuring until it passes'); with none they agree."""
    ind = entity_risks(0.3, 0.95, 0.15, 0.0, 0.05)
    sh = entity_risks(0.3, 0.95, 0.15, 0.05, 0.0)
    assert sh["false_reject_rate"] > 1.2 * ind["false_reject_rate"]
    assert sh["false_accept_rate"] < ind["false_accept_rate"] / 1.5
    ind0 = entity_risks(0.3, 0.95, 0.15, 0.0, 0.05, max_remeasure=0)
    sh0 = entity_risks(0.3, 0.95, 0.15, 0.05, 0.0, max_remeasure=0)
    assert sh0["false_reject_rate"] == pytest.approx(ind0["false_reject_rate"], rel=1e-3)
    assert sh0["false_accept_rate"] == pytest.approx(ind0["false_accept_rate"], rel=1e-2)


def test_guard_bands_and_part_rates():
    g_a, g_r = guard_bands(0.3, 0.03, 0.95)
    # accept where P_c >= 0.95: about tol - 1.645 sd; reject beyond about tol + 1.645 sd
    assert g_a == pytest.approx(0.3 - 1.6449 * 0.03, abs=1e-4) and g_r == pytest.approx(0.3 + 1.6449 * 0.03, abs=1e-4)
    e = [{"false_reject_rate": 0.01, "p_conforming": 0.99, "p_accept": 0.985},
         {"false_reject_rate": 0.02, "p_conforming": 0.98, "p_accept": 0.965}]
    p = part_risks(e)
    assert p["false_reject_rate"] == pytest.approx(1 - 0.99 * 0.98)
    assert p["false_accept_rate"] == pytest.approx(0.985 * 0.965 - 0.99 * 0.99 * 0.98 * 0.98)
