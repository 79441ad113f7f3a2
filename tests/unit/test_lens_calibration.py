"""common/lens_table.py (tables, the interpolation rule, refusals) and planner/lens_calibration.py
((d_optimal, a_max) -> lens commands). The planner, the EF-232 driver, the cell config and the
simulated lens share the one LensTable, so the focus count the planner computes for a distance is
the count at which the driver, the simulated lens and the renderer see that distance."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from common.lens_table import LensRangeError, LensTable, LensTableError
from planner.lens_calibration import depth_range_from_optics, lens_command
from planner.optics import depth_of_field, max_aperture, optimal_image_distance

F, C = 16.0, 0.00345
# a 16 mm lens: focus counts 0 (near stop, 150 mm) .. 3000 (infinity)
FOCUS = [[0, 150.0], [500, 200.0], [1200, 300.0], [2000, 600.0], [2600, 1500.0], [3000, math.inf]]
# EF-232 style aperture steps: 0 = wide open f/1.4, 1/8 stop per step up to f/16
APERTURE = [[0, 1.4], [56, 16.0]]


def test_tables_parse_and_interpolate_in_inverse_distance():
    t = LensTable.from_tables(FOCUS, APERTURE)
    assert t.distance_from_counts(500) == pytest.approx(200.0)
    mid = t.distance_from_counts(850)
    assert 1 / mid == pytest.approx((1 / 200 + 1 / 300) / 2)
    assert t.distance_from_counts(3000) == math.inf
    for D in (150.0, 233.3, 777.0, 5000.0):
        assert t.distance_from_counts(t.counts_from_distance(D)) == pytest.approx(D)
    assert t.f_number_from_step(0) == pytest.approx(1.4)
    assert t.f_number_from_step(28) == pytest.approx(np.sqrt(1.4 * 16))      # log-linear
    assert t.step_from_f_number(t.f_number_from_step(17.3)) == pytest.approx(17.3)


@pytest.mark.parametrize("rows,match", [
    ([[0, 150.0], [500, 200.0], [1200, 190.0], [2000, 600.0]], r"focus\[2\]: distance_mm 190 breaks monotonicity"),
    ([[0, 150.0], [500, 200.0], [500, 300.0]], r"focus\[2\]: counts 500 is not greater than"),
    ([[0, 150.0], [500, -2.0]], r"focus\[1\]: distance_mm must be > 0"),
    ([[0, 150.0], [10.5, 200.0]], r"focus\[1\]: counts must be an integer"),
    ([[0, 150.0], "x"], r"focus\[1\]: expected \[counts, distance_mm\]"),
    ([[0, 150.0]], r"focus: needs at least 2 rows"),
])
def test_bad_focus_tables_name_the_row(rows, match):
    with pytest.raises(LensTableError, match=match):
        LensTable.from_tables(rows, APERTURE)


def test_bad_aperture_table_names_the_row():
    with pytest.raises(LensTableError, match=r"aperture\[2\]: f_number 2 breaks monotonicity"):
        LensTable.from_tables(FOCUS, [[0, 1.4], [8, 2.8], [16, 2.0]])


def test_decreasing_distance_tables_work():
    rows = [[0, math.inf], [400, 1500.0], [1000, 600.0], [3000, 150.0]]
    t = LensTable.from_tables(rows, APERTURE)
    assert t.distance_from_counts(t.counts_from_distance(800.0)) == pytest.approx(800.0)


def test_out_of_range_is_refused():
    # 250 .. 1000 mm at 3.45 um blur needs about f/116: refused, not clipped
    with pytest.raises(LensRangeError, match="stops down only to f/16"):
        lens_command(FOCUS, APERTURE, float(optimal_image_distance(250.0, 1000.0, F)),
                     float(max_aperture(250.0, 1000.0, F, C)), F, C)
    t = LensTable.from_tables(FOCUS, APERTURE)
    with pytest.raises(LensRangeError, match="outside the calibrated range"):
        t.counts_from_distance(100.0)
    with pytest.raises(LensRangeError, match="outside the calibrated range"):
        t.distance_from_counts(3001)
    with pytest.raises(LensRangeError, match="f/22"):
        lens_command(FOCUS, APERTURE, 16.4, 16 / 22.0, F, C)


def _check_command(cmd, Dn, Dfar):
    # independent: the depth of field of what is commanded holds [Dn, Dfar] (blur <= c)
    D1, D2 = depth_of_field(F / cmd.f_number, F, cmd.image_distance_mm, C)
    assert D2 <= Dn + 1e-9 and D1 >= Dfar - 1e-9
    assert cmd.near_slack_mm == pytest.approx(Dn - D2) and cmd.far_slack_mm == pytest.approx(D1 - Dfar)
    assert cmd.near_slack_mm >= 0 and cmd.far_slack_mm >= 0 and cmd.f_number_slack >= 0
    assert isinstance(cmd.focus_counts, int) and isinstance(cmd.aperture_setting, int)


@pytest.mark.parametrize("Dn,Dfar", [(600.0, 700.0), (400.0, 420.0), (450.0, 520.0), (700.0, 701.0)])
def test_lens_command_is_never_wider_than_a_max(Dn, Dfar):
    d = float(optimal_image_distance(Dn, Dfar, F))
    a = float(max_aperture(Dn, Dfar, F, C))
    lo, hi = depth_range_from_optics(d, a, F, C)
    assert lo == pytest.approx(Dn) and hi == pytest.approx(Dfar)
    cmd = lens_command(FOCUS, APERTURE, d, a, F, C)
    assert cmd.f_number >= F / a - 1e-12                     # no wider than a_max
    assert cmd.f_number_min == pytest.approx(F / a)
    _check_command(cmd, Dn, Dfar)
    # the aperture step is the widest allowed one (or one more after focus rounding)
    t = LensTable.from_tables(FOCUS, APERTURE)
    widest = math.ceil(t.step_from_f_number(max(F / a, 1.4)) - 1e-9)
    assert cmd.aperture_setting in (widest, widest + 1, widest + 2)


def test_preferred_f_number_is_kept_when_it_is_safe():
    d = float(optimal_image_distance(600.0, 650.0, F))
    a = float(max_aperture(600.0, 650.0, F, C))
    cmd = lens_command(FOCUS, APERTURE, d, a, F, C, f_number=8.0)
    assert F / a < 8.0 and cmd.f_number >= 8.0 - 1e-9 and cmd.f_number < 8.0 * 2 ** (1 / 8) + 1e-9
    _check_command(cmd, 600.0, 650.0)


def test_focus_rounding_that_breaks_the_dof_stops_down_further():
    # a_max exactly on a table step: no slack, so rounding the focus counts must be paid for
    t = LensTable.from_tables(FOCUS, APERTURE)
    n_step = float(t.f_number_from_step(20))
    Dn = 500.0
    # choose Dfar so that f / a_max == f-number at step 20 exactly
    from scipy.optimize import brentq
    Dfar = brentq(lambda x: F / max_aperture(Dn, x, F, C) - n_step, Dn + 1e-3, Dn + 400)
    d = float(optimal_image_distance(Dn, Dfar, F))
    cmd = lens_command(FOCUS, APERTURE, d, float(max_aperture(Dn, Dfar, F, C)), F, C)
    _check_command(cmd, Dn, Dfar)
    assert cmd.aperture_setting >= 20
    cf = t.counts_from_distance(F * d / (d - F))
    if abs(cf - round(cf)) > 1e-6:
        assert cmd.aperture_setting > 20


def test_accepts_a_two_row_table():
    # the cell config's plain rows (counts, mm) / (step, f-number), two of each
    rows = {"focus": [[0, 150.0], [3000, 5000.0]], "aperture": [[0, 1.4], [56, 16.0]]}
    d = float(optimal_image_distance(600.0, 700.0, F))
    cmd = lens_command(rows["focus"], rows["aperture"], d, float(max_aperture(600.0, 700.0, F, C)), F, C)
    _check_command(cmd, 600.0, 700.0)
    assert set(cmd.as_dict()) >= {"focus_counts", "aperture_setting", "focus_distance_mm",
                                  "image_distance_mm", "f_number"}


# ---- the one rule, against the segment formulas written out ------------------------------
# The planner converts the plan's focus distance to counts; the driver (and the simulated
# lens, whose focus the renderer uses) converts counts back to a distance, all through
# common.lens_table. Here that implementation is checked against the rule computed
# independently, row segment by row segment in plain Python (no np.interp), on the shipped
# cells' tables, a table with an .inf row and a decreasing-distance table.

CELLS = Path(__file__).resolve().parents[2] / "config" / "cells"
DECREASING = [[0, math.inf], [400, 1500.0], [1000, 600.0], [1800, 300.0], [3000, 150.0]]
SIM_APERTURE = [[0, 2.8], [8, 3.5], [16, 4.0], [24, 5.6], [32, 8.0], [40, 11.0], [48, 16.0],
                [56, 22.0], [64, 32.0]]


def _cell_tables(name):
    cal = yaml.safe_load((CELLS / name).read_text())["lens"]["calibration"]
    return cal["focus"], cal["aperture"]


TABLES = {
    "sim.yaml": _cell_tables("sim.yaml"),
    "hil.yaml": _cell_tables("hil.yaml"),
    "inf-row": (FOCUS, APERTURE),
    "decreasing": (DECREASING, SIM_APERTURE),
}
RTOL = 1e-9


def _segment(v, lo_hi):
    """Index i and fraction t of v on the segment [a_i, a_(i+1)] of the monotone list lo_hi."""
    for i in range(len(lo_hi) - 1):
        a, b = lo_hi[i], lo_hi[i + 1]
        if min(a, b) <= v <= max(a, b):
            return i, (v - a) / (b - a)
    raise AssertionError(f"{v} outside {lo_hi}")


def _ref_distance(rows, c):          # 1/D linear in counts
    i, t = _segment(c, [r[0] for r in rows])
    inv = (1 - t) / rows[i][1] + t / rows[i + 1][1]        # 1/inf == 0.0
    return math.inf if inv == 0 else 1 / inv


def _ref_counts(rows, D):
    i, t = _segment(1 / D, [1 / r[1] for r in rows])
    return rows[i][0] + t * (rows[i + 1][0] - rows[i][0])


def _ref_f_number(rows, s):          # log N linear in step: N_i^(1-t) N_(i+1)^t
    i, t = _segment(s, [r[0] for r in rows])
    return rows[i][1] ** (1 - t) * rows[i + 1][1] ** t


def _ref_step(rows, n):
    i, t = _segment(math.log(n), [math.log(r[1]) for r in rows])
    return rows[i][0] + t * (rows[i + 1][0] - rows[i][0])


def _assert_rel(a, b, rtol=RTOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    with np.errstate(invalid="ignore"):                  # inf - inf
        same = (a == b) | (np.abs(a - b) <= rtol * np.abs(b))
    assert np.all(same), f"worst: {a[~same][:3]} vs {b[~same][:3]}"


def _samples(rng, t):
    """Random counts, distances, steps, f-numbers inside the table, plus its rows."""
    c_lo, c_hi = t.focus_count_range
    counts = np.concatenate([rng.uniform(c_lo, c_hi, 400), rng.integers(c_lo, c_hi + 1, 100),
                             t.focus_counts])
    inv = 1.0 / t.focus_distance_mm
    d_lo, d_hi = t.focus_distance_range_mm
    with np.errstate(divide="ignore"):
        dist = np.concatenate([1.0 / rng.uniform(inv.min(), inv.max(), 300),     # uniform in 1/D
                               rng.uniform(d_lo, min(d_hi, 20 * d_lo), 200),    # uniform in D
                               t.focus_distance_mm])
    s_lo, s_hi = t.aperture_step_range
    steps = np.concatenate([rng.uniform(s_lo, s_hi, 300), np.arange(s_lo, s_hi + 1)])
    n_lo, n_hi = t.f_number_range
    fnums = np.concatenate([np.exp(rng.uniform(np.log(n_lo), np.log(n_hi), 300)),
                            rng.uniform(n_lo, n_hi, 100), t.aperture_f_numbers])
    return counts, dist, steps, fnums


@pytest.mark.parametrize("name", list(TABLES))
def test_conversions_follow_the_segment_formulas(name, rng):
    focus, aperture = TABLES[name]
    t = LensTable.from_tables(focus, aperture)
    counts, dist, steps, fnums = _samples(rng, t)
    _assert_rel(t.distance_from_counts(counts), [_ref_distance(focus, c) for c in counts])
    _assert_rel(t.counts_from_distance(dist), [_ref_counts(focus, D) for D in dist])
    _assert_rel(t.f_number_from_step(steps), [_ref_f_number(aperture, s) for s in steps])
    _assert_rel(t.step_from_f_number(fnums), [_ref_step(aperture, n) for n in fnums])
    # scalars give the same as arrays, as floats
    k = int(counts[7])
    assert isinstance(t.distance_from_counts(k), float)
    assert t.distance_from_counts(k) == t.distance_from_counts(np.array([k]))[0]
    # round trips
    span_c = float(np.ptp(t.focus_counts))
    np.testing.assert_allclose(t.counts_from_distance(t.distance_from_counts(counts)), counts,
                               rtol=0, atol=1e-9 * span_c)
    _assert_rel(t.distance_from_counts(t.counts_from_distance(dist)), dist)
    np.testing.assert_allclose(t.step_from_f_number(t.f_number_from_step(steps)), steps,
                               rtol=0, atol=1e-9 * float(np.ptp(t.aperture_steps)))
    _assert_rel(t.f_number_from_step(t.step_from_f_number(fnums)), fnums)
    # the table rows come back exactly
    assert np.array_equal(t.distance_from_counts(t.focus_counts), t.focus_distance_mm)
    assert np.array_equal(t.counts_from_distance(t.focus_distance_mm), t.focus_counts)
    assert np.array_equal(t.f_number_from_step(t.aperture_steps), t.aperture_f_numbers)
    assert np.array_equal(t.step_from_f_number(t.aperture_f_numbers), t.aperture_steps)


def test_rule_between_rows_by_hand():
    """The segment formulas evaluated by hand at a few points."""
    drv = LensTable.from_tables(*TABLES["sim.yaml"])
    # counts 1008 between rows (1000, 570 mm) and (1200, 800 mm): 1/D linear in counts
    t = 8 / 200
    D = 1 / ((1 - t) / 570.0 + t / 800.0)
    assert drv.distance_from_counts(1008) == pytest.approx(D, rel=1e-12)
    assert D == pytest.approx(576.63, abs=0.01)              # the old linear-in-D rule gave 579.2
    assert drv.counts_from_distance(D) == pytest.approx(1008, rel=1e-12)
    # step 36 between (32, f/8) and (40, f/11): geometric mean
    assert drv.f_number_from_step(36) == pytest.approx(math.sqrt(8 * 11), rel=1e-12)
    assert drv.step_from_f_number(math.sqrt(8 * 11)) == pytest.approx(36, rel=1e-12)
    # the .inf row: 1/D = 0 at counts 3000, 1/D halfway at 2800 of (2600, 1500 mm) .. (3000, inf)
    inf = LensTable.from_tables(FOCUS, APERTURE)
    assert inf.distance_from_counts(3000) == math.inf and inf.counts_from_distance(math.inf) == 3000
    assert inf.distance_from_counts(2800) == pytest.approx(3000.0, rel=1e-12)
    assert inf.focus_distance_range_mm == (150.0, math.inf)
    dec = LensTable.from_tables(DECREASING, SIM_APERTURE)
    assert dec.distance_from_counts(0) == math.inf and dec.distance_from_counts(200) == pytest.approx(3000.0)
    assert dec.counts_from_distance(1 / (0.5 / 600 + 0.5 / 300)) == pytest.approx(1400.0)


@pytest.mark.parametrize("name", list(TABLES))
def test_values_outside_the_table_are_refused_at_its_limits(name):
    focus, aperture = TABLES[name]
    t = LensTable.from_tables(focus, aperture)
    c_lo, c_hi = t.focus_count_range
    d_lo, d_hi = t.focus_distance_range_mm
    s_lo, s_hi = t.aperture_step_range
    n_lo, n_hi = t.f_number_range
    assert (c_lo, c_hi) == (focus[0][0], focus[-1][0]) and (s_lo, s_hi) == (aperture[0][0], aperture[-1][0])
    assert (d_lo, d_hi) == (min(r[1] for r in focus), max(r[1] for r in focus))
    cases = [(t.distance_from_counts, c_lo, [c_lo - 1, c_hi + 0.5, math.nan],
              rf"focus counts .* outside the calibrated range \[{c_lo}, {c_hi}\]"),
             (t.counts_from_distance, d_lo, [d_lo * 0.999, math.nan] + ([d_hi * 1.001] if math.isfinite(d_hi) else []),
              r"focus distance .* mm outside the calibrated range \["),
             (t.f_number_from_step, s_hi, [s_lo - 1, s_hi + 1, math.nan],
              rf"aperture step .* outside the lens range \[{s_lo}, {s_hi}\]"),
             (t.step_from_f_number, n_hi, [n_lo * 0.99, n_hi * 1.01, math.nan],
              rf"f-number .* outside the lens range \[f/{n_lo:g}, f/{n_hi:g}\]")]
    for fn, ok, values, match in cases:
        fn(ok)                                                 # the limit itself is accepted
        for v in values:
            with pytest.raises(LensRangeError, match=match):
                fn(v)
            with pytest.raises(LensRangeError, match=match):
                fn(np.array([ok, v]))                          # in an array too


def test_range_error_names_value_and_limit():
    drv = LensTable.from_tables(*TABLES["sim.yaml"])
    with pytest.raises(LensRangeError, match=r"focus counts 1521 outside the calibrated range \[0, 1520\]"):
        drv.distance_from_counts(1521)
    with pytest.raises(LensRangeError, match=r"focus distance 200 mm outside the calibrated range "
                                                 r"\[250, 3000\] mm"):
        drv.counts_from_distance([300.0, 200.0])
    with pytest.raises(LensRangeError, match=r"f-number 1.4 outside the lens range \[f/2.8, f/32\]"):
        drv.step_from_f_number(1.4)
    with pytest.raises(LensRangeError, match=r"aperture step 65 outside the lens range \[0, 64\]"):
        drv.f_number_from_step(65)
    with pytest.raises(LensRangeError, match=r"focus distance nan mm"):      # NaN never passes
        drv.counts_from_distance(float("nan"))


@pytest.mark.parametrize("rows,match", [
    ([[0, 320.0], [200, 300.0], [400, 310.0]], r"focus\[2\]: distance_mm 310 breaks monotonicity "
                                               r"\(previous 300; must decrease strictly\)"),
    ([[0, 150.0], [500, math.inf], [900, math.inf]], r"focus\[2\]: distance_mm inf breaks monotonicity"),
    ([[0, 150.0], [500, math.inf], [900, 600.0]], r"focus\[2\]: distance_mm 600 breaks monotonicity"),
    ([[0, -math.inf], [500, 200.0]], r"focus\[0\]: values must be finite"),
    ([[0, 150.0], [500, math.nan]], r"focus\[1\]: values must be finite"),
    ([[0, 150.0], [500, 0.0]], r"focus\[1\]: distance_mm must be > 0"),
    ([[0, 150.0], [10.5, 200.0]], r"focus\[1\]: counts must be an integer"),
    ([[0, 150.0], [0, 200.0]], r"focus\[1\]: counts 0 is not greater than the previous row's 0"),
    ([[0, 150.0]], r"focus: needs at least 2 rows"),
])
def test_bad_focus_tables_name_the_row_in_detail(rows, match):
    with pytest.raises(LensTableError, match=match):
        LensTable.from_tables(rows, APERTURE)


def test_bad_aperture_tables_name_the_row_in_detail():
    with pytest.raises(LensTableError, match=r"aperture\[1\]: values must be finite"):
        LensTable.from_tables(FOCUS, [[0, 1.4], [56, math.inf]])
    with pytest.raises(LensTableError, match=r"aperture\[2\]: f_number 2 breaks monotonicity"):
        LensTable.from_tables(FOCUS, [[0, 1.4], [8, 2.8], [16, 2.0]])


def test_the_rule_matches_a_thin_lens_on_a_helicoid():
    """Why 1/D: a thin lens (1/f = 1/D + 1/d) focused by a helicoid (image distance d
    linear in counts). A table of a few rows of that truth, interpolated in 1/D, follows
    the truth between rows far better than the same table interpolated in D.

    (The exact rule for this model is counts linear in d, i.e. in 1/(D - f) by Newton's
    form (D - f)(d - f) = f^2; 1/D = 1/f - 1/d is its f-free approximation, good while the
    lens extension d - f is small against f. The cell table does not carry f, so the
    planner and the driver use 1/D. The figures below bound what that costs.)
    """
    f = 25.0
    d_near, d_far = f * 250.0 / (250.0 - f), f * 3000.0 / (3000.0 - f)
    counts_far = 1520

    def truth(c):                                      # thin lens + helicoid
        d = d_near + (d_far - d_near) * np.asarray(c, float) / counts_far
        return f * d / (d - f)

    c = np.linspace(0, counts_far, 3041)
    for n_rows, inv_bound in ((3, 0.025), (5, 0.01), (9, 0.003)):
        rc = np.linspace(0, counts_far, n_rows).round()
        rows = [[int(k), float(truth(k))] for k in rc]
        drv = LensTable.from_tables(rows, APERTURE)
        D = truth(c)
        err_inv = np.max(np.abs(drv.distance_from_counts(c) - D) / D)
        err_lin = np.max(np.abs(np.interp(c, rc, truth(rc)) - D) / D)     # the old rule
        assert err_inv < inv_bound
        assert err_lin > 20 * err_inv, (n_rows, err_lin, err_inv)
        # the inverse direction too: the counts that focus at D
        err_c_inv = np.max(np.abs(drv.counts_from_distance(D) - c))
        err_c_lin = np.max(np.abs(np.interp(D, truth(rc), rc) - c))
        assert err_c_lin > 5 * err_c_inv, (n_rows, err_c_lin, err_c_inv)
    # and the exact helicoid rule (linear in 1/(D - f)) reproduces the truth: the model is right
    exact = f + 1.0 / np.interp(c, rc, 1.0 / (truth(rc) - f))
    np.testing.assert_allclose(exact, truth(c), rtol=1e-9)


def test_shipped_tables_are_helicoid_like():
    """The shipped cells' focus tables are what the rule assumes: with the camera's f,
    the image distance d = f D / (D - f) changes about linearly in counts (slope within
    +-25 % of its mean over the rows), so 1/D (= 1/f - 1/d) is nearly linear too."""
    for name in ("sim.yaml", "hil.yaml"):
        cfg = yaml.safe_load((CELLS / name).read_text())
        f = float(cfg["camera"]["intrinsics"]["focal_length_mm"])
        rows = np.array(cfg["lens"]["calibration"]["focus"], float)
        d = f * rows[:, 1] / (rows[:, 1] - f)
        slope = np.diff(d) / np.diff(rows[:, 0])
        assert np.all(np.abs(slope / slope.mean() - 1) < 0.25), (name, slope)


def test_sim_lens_reports_f_numbers_by_the_same_rule():
    """The simulated EF-232 controller's f-number (what the renderer uses and the driver
    reads back) follows the calibration's log-linear rule, also on a two-row table where a
    linear rule is 84 % off at mid-range."""
    from sim.sim_lens import EF232Controller
    rows = [[0, 2.8], [80, 32.0]]
    ctl = EF232Controller(aperture_max_step=80, f_number_table=rows)
    cal = LensTable.from_tables([[0, 300.0], [1600, 3000.0]], rows)
    for step in (0, 13, 40, 67, 80):
        assert ctl.f_number(step) == pytest.approx(cal.f_number_from_step(step), rel=1e-12)
    assert ctl.f_number(40) == pytest.approx((2.8 * 32.0) ** 0.5, rel=1e-12)
