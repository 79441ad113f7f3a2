"""Lens calibration tables: interpolation both ways, range checks, monotonicity errors."""
from __future__ import annotations

import numpy as np
import pytest

from drivers.errors import SetpointOutOfRange
from drivers.lens_calibration import LensCalibration

FOCUS = [[0, 300.0], [800, 600.0], [1600, 5000.0]]
APERTURE = [[0, 2.8], [40, 8.0], [80, 32.0]]


def test_interpolation_matches_hand_computation():
    cal = LensCalibration.from_tables(FOCUS, APERTURE)
    # independent: the straight line through the bracketing rows
    assert cal.distance_from_counts(1200) == pytest.approx(600 + (1200 - 800) / 800 * (5000 - 600))
    assert cal.counts_from_distance(450.0) == pytest.approx(400.0)
    assert cal.f_number_from_step(20) == pytest.approx(2.8 + 0.5 * (8.0 - 2.8))
    assert cal.step_from_f_number(20.0) == pytest.approx(40 + (20 - 8) / (32 - 8) * 40)


def test_round_trip_both_directions(rng):
    cal = LensCalibration.from_tables(FOCUS, APERTURE)
    c = rng.uniform(0, 1600, 200)
    np.testing.assert_allclose(cal.counts_from_distance(cal.distance_from_counts(c)), c, rtol=1e-12, atol=1e-9)
    s = rng.uniform(0, 80, 50)
    np.testing.assert_allclose(cal.step_from_f_number(cal.f_number_from_step(s)), s, atol=1e-9)


def test_decreasing_distance_table_supported():
    cal = LensCalibration.from_tables([[0, 5000.0], [1000, 400.0]], APERTURE)
    assert cal.counts_from_distance(400.0) == pytest.approx(1000.0)
    assert cal.counts_from_distance(2700.0) == pytest.approx(500.0)


@pytest.mark.parametrize("call,arg,match", [
    ("distance_from_counts", 1601, r"1601 .*\[0, 1600\]"),
    ("counts_from_distance", 299.0, r"299 mm .*\[300, 5000\]"),
    ("f_number_from_step", -1, r"-1 .*\[0, 80\]"),
    ("step_from_f_number", 40.0, r"40 .*f/32"),
])
def test_out_of_range_names_value_and_limit(call, arg, match):
    cal = LensCalibration.from_tables(FOCUS, APERTURE)
    with pytest.raises(SetpointOutOfRange, match=match):
        getattr(cal, call)(arg)


@pytest.mark.parametrize("focus,aperture,match", [
    ([[0, 300.0], [800, 600.0], [700, 900.0]], APERTURE, r"focus\[2\]: counts 700"),
    ([[0, 300.0], [800, 600.0], [1600, 500.0]], APERTURE, r"focus\[2\]: distance_mm 500 breaks"),
    (FOCUS, [[0, 2.8], [40, 2.0]], r"aperture\[1\]: f_number 2 breaks"),
    ([[0, 300.0]], APERTURE, r"focus: needs at least 2 rows"),
    ([[0, 300.0], [10, "x"]], APERTURE, r"focus\[1\]: expected"),
    ([[0, -3.0], [10, -1.0]], APERTURE, r"focus\[0\]: distance_mm must be > 0"),
    (FOCUS, [[0.5, 2.8], [40, 8.0]], r"aperture\[0\]: step must be an integer"),
])
def test_bad_tables_name_the_row(focus, aperture, match):
    with pytest.raises(ValueError, match=match):
        LensCalibration.from_tables(focus, aperture)


def test_as_tables_round_trip():
    cal = LensCalibration.from_tables(FOCUS, APERTURE)
    t = cal.as_tables()
    assert t == {"focus": FOCUS, "aperture": APERTURE}
