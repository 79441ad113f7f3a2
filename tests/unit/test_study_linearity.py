"""The gauge study's linearity (controller/measure/study.py linearity): an error that depends on
the part's true deviation (the pocket block's top_front, e = a - 0.031 x + r) is fitted from the
virtual study's varying parts, the reading corrected before the decision, and the certificate
is then the distribution the rule meets at the tolerance limit. Checked against a Monte Carlo
of the physical reading (not of the certified model) for parts just outside the tolerance."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from controller.decision import QuantileTable, decide, linearity_corrected, linearity_terms
from controller.measure import study as st
from controller.measure.records import EntityMeasurement
from controller.plan_model import Plan
from controller.sequencer.cycle import run_parts
from controller.store import ResultsStore
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts
from test_plan_certification import CFG, certified_dict

NOM, TOL, T = 400.0, 0.8, 0.95            # top_front of the pocket block, a 0.95 threshold
A, B, R_SD, X_SD = -0.015, -0.031, 0.005, 0.4    # the run's fit: bias, slope, residual sd; process sd


def _reading(x, rng):
    """The gauge: measured - nominal for true deviations x (the shrink of the pocket run)."""
    return (1 + B) * x + A + R_SD * rng.standard_normal(np.shape(x))


def _study(n=30, seed=3):
    rng = np.random.default_rng(seed)
    c = st.Cell(4, "top_front")
    for x in rng.permutation(X_SD * stats.norm.ppf((np.arange(n) + 0.5) / n)):   # the parts' spread, sd ~X_SD
        for look in st.LOOKS:
            c.add(look, float(_reading(x, rng)) - x, x)
    return st.fit_cell(c, TOL, 0.0, 0.03)


def _accept_rate_mc(f, x_true, rng, n=4000):
    """Physical Monte Carlo: the gauge's reading of parts of true deviation x_true, corrected
    as the inspection corrects it, decided with the certified distribution."""
    cert = f["certified"]
    dist = QuantileTable([q[0] for q in cert["quantiles"]], [q[1] for q in cert["quantiles"]])
    m = NOM + _reading(np.full(n, x_true), rng)
    b = cert.get("linearity_slope")
    if b is not None:
        m = linearity_corrected(m, NOM, b)
    return float(np.mean([decide(v, NOM, TOL, T, dist).verdict == "accept" for v in m]))


def _accept_rate_model(f, x_true):
    """What the certificate predicts: reading = true + e, e its Student t (quadrature)."""
    cert = f["certified"]
    dof = cert["n"] - (2 if cert.get("linearity_slope") is not None else 1)
    dist = QuantileTable([q[0] for q in cert["quantiles"]], [q[1] for q in cert["quantiles"]])
    u = (np.arange(20000) + 0.5) / 20000
    e = cert["mean_mm"] + cert["sd_mm"] * stats.t.ppf(u, dof)
    pc = np.asarray([decide(NOM + x_true + v, NOM, TOL, T, dist).p_conform for v in e[::20]])
    return float(np.mean(pc >= T))


def test_the_slope_is_recovered_and_the_certificate_is_of_the_corrected_reading():
    f = _study()
    b = f["linearity_slope"]
    se = R_SD / (X_SD * np.sqrt(29))
    assert b == pytest.approx(B, abs=3 * se)
    cert = f["certified"]
    # without the slope the sd would be sqrt((0.031 x 0.4)^2 + 0.005^2) = 0.0134: it holds the residual
    assert 0.6 * R_SD < cert["sd_mm"] < 1.6 * R_SD
    assert cert["mean_mm"] == pytest.approx(A / (1 + B), abs=4 * R_SD / np.sqrt(30))
    # the slope's uncertainty at the tolerance limit is part of the scale, and the t has n - 2 dof
    assert 0 < cert["linearity_sd_mm"] < cert["sd_mm"]
    q975 = dict((round(p, 4), v) for p, v in cert["quantiles"])[0.975]
    assert q975 - cert["mean_mm"] == pytest.approx(cert["sd_mm"] * stats.t.ppf(0.975, 28), rel=1e-9)


@pytest.mark.parametrize("x_true", [TOL * 1.005, TOL * 1.02, -TOL * 1.0005, -TOL * 1.01, TOL * 0.97])
def test_the_rule_at_the_limit_meets_what_the_certificate_predicts(x_true):
    # the part 1035 case: 0.4 um outside, read inside by a gauge that shrinks deviations by 3 %.
    # Before the study fitted the slope, P(accept) was 0.9-1 for +tol parts where the certificate
    # promised under 0.1 (a false accept the certificate did not see).
    f = _study()
    rng = np.random.default_rng(11)
    got, want = _accept_rate_mc(f, x_true, rng), _accept_rate_model(f, x_true)
    band = 3 * np.sqrt(max(want * (1 - want), 1e-3) / 4000) + 0.03   # binomial band + the t vs normal tails
    assert abs(got - want) <= band, (got, want)


def test_no_slope_from_one_master_or_where_the_slope_is_not_significant():
    rng = np.random.default_rng(2)
    master = st.Cell(0, "e")
    for _ in range(30):
        master.add("tour", 0.002 + 0.001 * rng.standard_normal(), 0.05)     # one master: one deviation
    assert st.fit_cell(master, 0.5, 0.0, 0.01)["linearity_slope"] is None
    flat = st.Cell(0, "e")
    for x in 0.2 * rng.standard_normal(30):
        flat.add("tour", 0.001 * rng.standard_normal(), x)                  # no dependence on x
    f = st.fit_cell(flat, 0.5, 0.0, 0.01)
    assert f["linearity_slope"] is None and "linearity_slope" not in f["certified"]
    assert f["certified"]["sd_mm"] == pytest.approx(f["observed_sd_mm"] * np.sqrt(1 + 1 / 30))


def test_the_inspection_decides_on_the_corrected_reading(tmp_path):
    # width 25 +- 0.01 (the fakes' plan); the study found a gain of 1 - 0.2: the reading 25.009
    # is a true 25.01125 (outside), which the certified N(0, 0.0003) rejects; uncorrected it is
    # 0.001 inside and accepted
    d = certified_dict(linearity_slope=-0.2)
    plan = Plan.from_dict(d)
    assert linearity_terms(plan) == {(0, "width"): -0.2}
    assert linearity_corrected(25.009, 25.0, -0.2) == pytest.approx(25.01125)
    verdicts = {}
    for name, p in (("slope", plan), ("none", Plan.from_dict(certified_dict()))):
        rng = np.random.default_rng(0)
        cell = FakeCell(make_parts(1, lambda k: {"width": 25.009, "height": 12.0}), rng)
        meas = FakeMeasure(cell, rng)
        meas.hook = lambda e, s: EntityMeasurement(True, 0.0, 25.009 if e == "width" else 12.0, {})
        store = ResultsStore(tmp_path / f"{name}.db", image_dir=tmp_path / name, image_policy="none")
        s = run_parts(cell, p, "sha256:recipe-a", store, meas, 1, config=CFG)
        rows = [m for m in store.measurements() if m["entity"] == "width"]
        verdicts[name] = (s.outcomes[0].verdict, rows[0])
        store.close()
    assert verdicts["none"][0] == "pass" and verdicts["slope"][0] == "reject"
    row = verdicts["slope"][1]
    assert row["length_mm"] == pytest.approx(25.01125)
    assert row["quality"]["linearity"] == {"slope": -0.2, "uncorrected_mm": 25.009}


def test_a_slope_outside_the_schema_range_is_named():
    from drivers.errors import ConfigError
    with pytest.raises(ConfigError) as ei:
        Plan.from_dict(certified_dict(linearity_slope=0.7), "p.yaml")
    assert ei.value.field == "certification.settings[0].entities.width.linearity_slope"
