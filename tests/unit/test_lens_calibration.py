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
