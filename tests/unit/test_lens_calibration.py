"""planner/lens_calibration.py: tables, interpolation, and (d_optimal, a_max) -> lens commands."""
from __future__ import annotations

import math

import numpy as np
import pytest

from planner.lens_calibration import (LensRangeError, LensTableError, counts_from_distance,
                                      depth_range_from_optics, distance_from_counts, f_number_from_step,
                                      lens_command, lens_table_from_rows, step_from_f_number)
from planner.optics import depth_of_field, max_aperture, optimal_image_distance

F, C = 16.0, 0.00345
# a 16 mm lens: focus counts 0 (near stop, 150 mm) .. 3000 (infinity)
FOCUS = [[0, 150.0], [500, 200.0], [1200, 300.0], [2000, 600.0], [2600, 1500.0], [3000, math.inf]]
# EF-232 style aperture steps: 0 = wide open f/1.4, 1/8 stop per step up to f/16
APERTURE = [[0, 1.4], [56, 16.0]]


def test_tables_parse_and_interpolate_in_inverse_distance():
    t = lens_table_from_rows(FOCUS, APERTURE)
    assert distance_from_counts(t, 500) == pytest.approx(200.0)
    mid = distance_from_counts(t, 850)
    assert 1 / mid == pytest.approx((1 / 200 + 1 / 300) / 2)
    assert distance_from_counts(t, 3000) == math.inf
    for D in (150.0, 233.3, 777.0, 5000.0):
        assert distance_from_counts(t, counts_from_distance(t, D)) == pytest.approx(D)
    assert f_number_from_step(t, 0) == pytest.approx(1.4)
    assert f_number_from_step(t, 28) == pytest.approx(np.sqrt(1.4 * 16))      # log-linear
    assert step_from_f_number(t, f_number_from_step(t, 17.3)) == pytest.approx(17.3)


@pytest.mark.parametrize("rows,match", [
    ([[0, 150.0], [500, 200.0], [1200, 190.0], [2000, 600.0]], r"focus\[2\]: distance 190 mm breaks the monotone"),
    ([[0, 150.0], [500, 200.0], [500, 300.0]], r"focus\[2\]: counts 500 does not increase"),
    ([[0, 150.0], [500, -2.0]], r"focus\[1\]: distance_mm must be > 0"),
    ([[0, 150.0], [10.5, 200.0]], r"focus\[1\]: counts must be an integer"),
    ([[0, 150.0], "x"], r"focus\[1\]: expected \[counts, distance_mm\]"),
    ([[0, 150.0]], r"focus: needs at least 2 rows"),
])
def test_bad_focus_tables_name_the_row(rows, match):
    with pytest.raises(LensTableError, match=match):
        lens_table_from_rows(rows, APERTURE)


def test_bad_aperture_table_names_the_row():
    with pytest.raises(LensTableError, match=r"aperture\[2\]: f-number 2 does not increase"):
        lens_table_from_rows(FOCUS, [[0, 1.4], [8, 2.8], [16, 2.0]])


def test_decreasing_distance_tables_work():
    rows = [[0, math.inf], [400, 1500.0], [1000, 600.0], [3000, 150.0]]
    t = lens_table_from_rows(rows, APERTURE)
    assert distance_from_counts(t, counts_from_distance(t, 800.0)) == pytest.approx(800.0)


def test_out_of_range_is_refused():
    # 250 .. 1000 mm at 3.45 um blur needs about f/116: refused, not clipped
    with pytest.raises(LensRangeError, match="stops down only to f/16"):
        lens_command(FOCUS, APERTURE, float(optimal_image_distance(250.0, 1000.0, F)),
                     float(max_aperture(250.0, 1000.0, F, C)), F, C)
    t = lens_table_from_rows(FOCUS, APERTURE)
    with pytest.raises(LensRangeError, match="outside the calibrated range"):
        counts_from_distance(t, 100.0)
    with pytest.raises(LensRangeError, match="outside the calibrated range"):
        distance_from_counts(t, 3001)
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
    t = lens_table_from_rows(FOCUS, APERTURE)
    widest = math.ceil(step_from_f_number(t, max(F / a, 1.4)) - 1e-9)
    assert cmd.aperture_setting in (widest, widest + 1, widest + 2)


def test_preferred_f_number_is_kept_when_it_is_safe():
    d = float(optimal_image_distance(600.0, 650.0, F))
    a = float(max_aperture(600.0, 650.0, F, C))
    cmd = lens_command(FOCUS, APERTURE, d, a, F, C, f_number=8.0)
    assert F / a < 8.0 and cmd.f_number >= 8.0 - 1e-9 and cmd.f_number < 8.0 * 2 ** (1 / 8) + 1e-9
    _check_command(cmd, 600.0, 650.0)


def test_focus_rounding_that_breaks_the_dof_stops_down_further():
    # a_max exactly on a table step: no slack, so rounding the focus counts must be paid for
    t = lens_table_from_rows(FOCUS, APERTURE)
    n_step = float(f_number_from_step(t, 20))
    Dn = 500.0
    # choose Dfar so that f / a_max == f-number at step 20 exactly
    from scipy.optimize import brentq
    Dfar = brentq(lambda x: F / max_aperture(Dn, x, F, C) - n_step, Dn + 1e-3, Dn + 400)
    d = float(optimal_image_distance(Dn, Dfar, F))
    cmd = lens_command(FOCUS, APERTURE, d, float(max_aperture(Dn, Dfar, F, C)), F, C)
    _check_command(cmd, Dn, Dfar)
    assert cmd.aperture_setting >= 20
    cf = counts_from_distance(t, F * d / (d - F))
    if abs(cf - round(cf)) > 1e-6:
        assert cmd.aperture_setting > 20


def test_accepts_drivers_style_tables():
    # the driver helper's table form has the same rows (counts, mm) / (step, f-number)
    rows = {"focus": [[0, 150.0], [3000, 5000.0]], "aperture": [[0, 1.4], [56, 16.0]]}
    d = float(optimal_image_distance(600.0, 700.0, F))
    cmd = lens_command(rows["focus"], rows["aperture"], d, float(max_aperture(600.0, 700.0, F, C)), F, C)
    _check_command(cmd, 600.0, 700.0)
    assert set(cmd.as_dict()) >= {"focus_counts", "aperture_setting", "focus_distance_mm",
                                  "image_distance_mm", "f_number"}


# ---- the driver's twin (drivers/lens_calibration.py) uses the same rule ------------------
# The planner converts the plan's focus distance to counts; the driver (and the simulated
# lens, whose focus the renderer uses) converts counts back to a distance. Both must use
# one rule or the lens lands somewhere the planner did not plan for.

from pathlib import Path  # noqa: E402

import yaml  # noqa: E402

from drivers.errors import SetpointOutOfRange  # noqa: E402
from drivers.lens_calibration import LensCalibration  # noqa: E402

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


def _assert_rel(a, b, rtol=RTOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    with np.errstate(invalid="ignore"):                  # inf - inf
        same = (a == b) | (np.abs(a - b) <= rtol * np.abs(b))
    assert np.all(same), f"worst: {a[~same][:3]} vs {b[~same][:3]}"


def _samples(rng, table, driver):
    """Random counts, distances, steps, f-numbers inside the table, plus its rows."""
    c_lo, c_hi = driver.focus_count_range
    counts = np.concatenate([rng.uniform(c_lo, c_hi, 400), rng.integers(c_lo, c_hi + 1, 100),
                             table.focus_counts])
    inv = 1.0 / driver.focus_distance_mm
    d_lo, d_hi = driver.focus_distance_range_mm
    with np.errstate(divide="ignore"):
        dist = np.concatenate([1.0 / rng.uniform(inv.min(), inv.max(), 300),     # uniform in 1/D
                               rng.uniform(d_lo, min(d_hi, 20 * d_lo), 200),    # uniform in D
                               driver.focus_distance_mm])
    s_lo, s_hi = driver.aperture_step_range
    steps = np.concatenate([rng.uniform(s_lo, s_hi, 300), np.arange(s_lo, s_hi + 1)])
    n_lo, n_hi = driver.f_number_range
    fnums = np.concatenate([np.exp(rng.uniform(np.log(n_lo), np.log(n_hi), 300)),
                            rng.uniform(n_lo, n_hi, 100), driver.aperture_f_numbers])
    return counts, dist, steps, fnums


@pytest.mark.parametrize("name", list(TABLES))
def test_planner_and_driver_conversions_agree(name, rng):
    focus, aperture = TABLES[name]
    table = lens_table_from_rows(focus, aperture)
    drv = LensCalibration.from_tables(focus, aperture)
    counts, dist, steps, fnums = _samples(rng, table, drv)
    # counts -> distance and back, distance -> counts and back
    _assert_rel(drv.distance_from_counts(counts), distance_from_counts(table, counts))
    _assert_rel(drv.counts_from_distance(dist), counts_from_distance(table, dist))
    _assert_rel(drv.f_number_from_step(steps), f_number_from_step(table, steps))
    _assert_rel(drv.step_from_f_number(fnums), step_from_f_number(table, fnums))
    # scalars give the same as arrays, as floats
    k = int(counts[7])
    assert isinstance(drv.distance_from_counts(k), float)
    assert drv.distance_from_counts(k) == drv.distance_from_counts(np.array([k]))[0]
    # round trips (the driver on its own)
    span_c = float(np.ptp(drv.focus_counts))
    np.testing.assert_allclose(drv.counts_from_distance(drv.distance_from_counts(counts)), counts,
                               rtol=0, atol=1e-9 * span_c)
    _assert_rel(drv.distance_from_counts(drv.counts_from_distance(dist)), dist)
    np.testing.assert_allclose(drv.step_from_f_number(drv.f_number_from_step(steps)), steps,
                               rtol=0, atol=1e-9 * float(np.ptp(drv.aperture_steps)))
    _assert_rel(drv.f_number_from_step(drv.step_from_f_number(fnums)), fnums)
    # the table rows come back exactly
    assert np.array_equal(drv.distance_from_counts(drv.focus_counts), drv.focus_distance_mm)
    assert np.array_equal(drv.counts_from_distance(drv.focus_distance_mm), drv.focus_counts)
    assert np.array_equal(drv.f_number_from_step(drv.aperture_steps), drv.aperture_f_numbers)
    assert np.array_equal(drv.step_from_f_number(drv.aperture_f_numbers), drv.aperture_steps)


def test_driver_rule_between_rows_by_hand():
    """Independent of both implementations: the segment formulas written out."""
    drv = LensCalibration.from_tables(*TABLES["sim.yaml"])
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
    inf = LensCalibration.from_tables(FOCUS, APERTURE)
    assert inf.distance_from_counts(3000) == math.inf and inf.counts_from_distance(math.inf) == 3000
    assert inf.distance_from_counts(2800) == pytest.approx(3000.0, rel=1e-12)
    assert inf.focus_distance_range_mm == (150.0, math.inf)
    dec = LensCalibration.from_tables(DECREASING, SIM_APERTURE)
    assert dec.distance_from_counts(0) == math.inf and dec.distance_from_counts(200) == pytest.approx(3000.0)
    assert dec.counts_from_distance(1 / (0.5 / 600 + 0.5 / 300)) == pytest.approx(1400.0)


@pytest.mark.parametrize("name", list(TABLES))
def test_planner_and_driver_refuse_the_same_values(name):
    focus, aperture = TABLES[name]
    table = lens_table_from_rows(focus, aperture)
    drv = LensCalibration.from_tables(focus, aperture)
    c_lo, c_hi = drv.focus_count_range
    d_lo, d_hi = drv.focus_distance_range_mm
    s_lo, s_hi = drv.aperture_step_range
    n_lo, n_hi = drv.f_number_range
    cases = [(drv.distance_from_counts, distance_from_counts, c_lo, [c_lo - 1, c_hi + 0.5],
              rf"focus counts .* outside the calibrated range \[{c_lo}, {c_hi}\]"),
             (drv.counts_from_distance, counts_from_distance, d_lo,
              [d_lo * 0.999] + ([d_hi * 1.001] if math.isfinite(d_hi) else []),
              r"focus distance .* mm outside the calibrated range \["),
             (drv.f_number_from_step, f_number_from_step, s_hi, [s_lo - 1, s_hi + 1],
              rf"aperture step .* outside the lens range \[{s_lo}, {s_hi}\]"),
             (drv.step_from_f_number, step_from_f_number, n_hi, [n_lo * 0.99, n_hi * 1.01],
              rf"f-number .* outside the lens range \[f/{n_lo:g}, f/{n_hi:g}\]")]
    for d_fn, p_fn, ok, values, match in cases:
        d_fn(ok)
        p_fn(table, ok)                                        # the limit itself is accepted
        for v in values:
            with pytest.raises(SetpointOutOfRange, match=match):
                d_fn(v)
            with pytest.raises(SetpointOutOfRange, match=match):
                d_fn(np.array([ok, v]))                         # in an array too
            with pytest.raises(LensRangeError):
                p_fn(table, v)


def test_driver_range_error_names_value_and_limit():
    drv = LensCalibration.from_tables(*TABLES["sim.yaml"])
    with pytest.raises(SetpointOutOfRange, match=r"focus counts 1521 outside the calibrated range \[0, 1520\]"):
        drv.distance_from_counts(1521)
    with pytest.raises(SetpointOutOfRange, match=r"focus distance 200 mm outside the calibrated range "
                                                 r"\[250, 3000\] mm"):
        drv.counts_from_distance([300.0, 200.0])
    with pytest.raises(SetpointOutOfRange, match=r"f-number 1.4 outside the lens range \[f/2.8, f/32\]"):
        drv.step_from_f_number(1.4)
    with pytest.raises(SetpointOutOfRange, match=r"aperture step 65 outside the lens range \[0, 64\]"):
        drv.f_number_from_step(65)
    with pytest.raises(SetpointOutOfRange, match=r"focus distance nan mm"):      # NaN never passes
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
def test_driver_bad_focus_tables_name_the_row(rows, match):
    with pytest.raises(ValueError, match=match):
        LensCalibration.from_tables(rows, APERTURE)


def test_driver_bad_aperture_tables_name_the_row():
    with pytest.raises(ValueError, match=r"aperture\[1\]: values must be finite"):
        LensCalibration.from_tables(FOCUS, [[0, 1.4], [56, math.inf]])
    with pytest.raises(ValueError, match=r"aperture\[2\]: f_number 2 breaks monotonicity"):
        LensCalibration.from_tables(FOCUS, [[0, 1.4], [8, 2.8], [16, 2.0]])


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
        drv = LensCalibration.from_tables(rows, APERTURE)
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
    from drivers.lens_calibration import LensCalibration as DriverCal
    rows = [[0, 2.8], [80, 32.0]]
    ctl = EF232Controller(aperture_max_step=80, f_number_table=rows)
    cal = DriverCal.from_tables([[0, 300.0], [1600, 3000.0]], rows)
    for step in (0, 13, 40, 67, 80):
        assert ctl.f_number(step) == pytest.approx(cal.f_number_from_step(step), rel=1e-12)
    assert ctl.f_number(40) == pytest.approx((2.8 * 32.0) ** 0.5, rel=1e-12)
