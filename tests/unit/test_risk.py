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


def test_ndtr_is_exactly_one_and_zero_beyond_the_shortcuts_bounds():
    """The block form's shortcut rests on ndtr(z) == 1.0 for z >= 9 and == 0.0 for z <= -40."""
    from planner.risk import _NDTR_ONE, _NDTR_ZERO
    assert np.all(ndtr(np.linspace(_NDTR_ONE, 60.0, 400_001)) == 1.0)
    assert np.all(ndtr(np.linspace(-1e4, _NDTR_ZERO, 400_001)) == 0.0)
    assert ndtr(8.0) < 1.0 and ndtr(-37.0) > 0.0          # the bounds are not vacuous


def test_the_block_ndtr_equals_plain_ndtr_bit_for_bit():
    from planner.risk import _ndtr_exact_ends
    rng = np.random.default_rng(3)
    t = np.linspace(-1.5, 1.5, 801)
    for g, s in ((0.3, 0.03), (0.05, 0.2), (1.2, 0.001)):
        z = (g - (t[None, :] + rng.normal(0.0, 0.05, (4, 1)))) / s          # rows falling, shifted
        out = _ndtr_exact_ends(z)
        assert out.tobytes() == ndtr(z).tobytes()
    z = rng.normal(0.0, 30.0, (3, 50))                     # unsorted, with values past both bounds
    z[1, 7] = np.nan
    assert np.array_equal(_ndtr_exact_ends(z), ndtr(z), equal_nan=True)
    for z in (np.full((2, 5), 12.0), np.full((2, 5), -50.0), np.linspace(3, -3, 9)):
        assert np.array_equal(_ndtr_exact_ends(z), ndtr(z))


def _entity_risks_node_by_node(tol, thr, psd, sh, ind, pm=0.0, R=2, n_shared=321, n_true=4001):
    """The loop entity_risks had before the block form (one shared-grid node at a time)."""
    g_a, g_r = guard_bands(tol, np.hypot(sh, ind), thr)
    span = 8.0 * max(psd, 1e-9) + abs(pm)
    sd = np.hypot(sh, ind)
    t = np.linspace(min(-span, -tol - 8 * sd), max(span, tol + 8 * sd), n_true)
    xs = np.linspace(-8.0, 8.0, n_shared) if sh > 0 else np.zeros(1)
    ws = np.exp(-0.5 * xs * xs)
    ws = ws / ws.sum()

    def p_le(y, s, g):
        if g < 0:
            return np.zeros_like(y)
        if s <= 0:
            return (np.abs(y) <= g).astype(float)
        return ndtr((g - y) / s) - ndtr((-g - y) / s)
    p_acc = np.zeros_like(t)
    for x, w in zip(xs, ws):
        y = t + sh * x
        a = p_le(y, ind, g_a)
        r = 1.0 - p_le(y, ind, g_r) if g_r > 0 else np.ones_like(y)
        u = np.clip(1.0 - a - r, 0.0, 1.0)
        p_acc += w * np.clip(a * sum(u ** i for i in range(R + 1)), 0.0, 1.0)
    return t, p_acc


@pytest.mark.parametrize("tol,thr,psd,sh,ind,pm,R", [
    (0.4, 0.95, 0.15, 0.0417, 0.0340, 0.0, 2), (0.3, 0.95, 0.075, 0.0128, 0.0327, 0.02, 4),
    (0.3, 0.99, 0.1, 0.05, 0.0, 0.0, 2), (0.05, 0.95, 0.1, 0.2, 0.01, 0.0, 2), (0.3, 0.95, 0.1, 0.0, 0.02, 0.0, 2),
    (0.5, 0.9, 0.2, 0.08, 0.005, 0.0, 1)])
def test_entity_risks_block_form_equals_the_node_by_node_loop(tol, thr, psd, sh, ind, pm, R):
    """Same rates to the last bit as the node-at-a-time loop it replaced (planning speed)."""
    from planner.risk import _accept_probability
    t, ref = _entity_risks_node_by_node(tol, thr, psd, sh, ind, pm, R)
    g_a, g_r = guard_bands(tol, np.hypot(sh, ind), thr)
    xs = np.linspace(-8.0, 8.0, 321) if sh > 0 else np.zeros(1)
    ws = np.exp(-0.5 * xs * xs)
    got = _accept_probability(t, xs, ws / ws.sum(), sh, ind, g_a, g_r, R)
    assert got.tobytes() == ref.tobytes()
    assert ref.min() < 1e-6 and (ref.max() > 0.5 or g_a < 0)    # the grid spans accept and reject


def test_the_geometric_sum_equals_the_power_sum_bit_for_bit():
    from planner.risk import _geometric
    u = np.concatenate([np.random.default_rng(0).random(2000), [0.0, 1.0, 1e-300, 0.5]])
    for n in range(5):
        assert _geometric(u, n).tobytes() == sum(u ** i for i in range(n + 1)).tobytes()
