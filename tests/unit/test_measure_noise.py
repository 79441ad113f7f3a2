"""planner/error_model/measurement_noise.py: the closed-form bound against the numerical Cramer-Rao bound."""
from __future__ import annotations

import math

import numpy as np
import pytest

from controller.measure.crb import polygon_bounds
from planner.error_model.measurement_noise import EFFICIENCY_FACTOR, corner_sd_bound_px, subpixel_sigma_px


def square(cx, cy, side, ang):
    c, s = np.cos(ang), np.sin(ang)
    pts = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * side / 2
    return pts @ np.array([[c, s], [-s, c]]) + [cx, cy]


@pytest.mark.parametrize("blur", [0.5, 1.0, 2.0])
@pytest.mark.parametrize("noise", [0.8, 3.2])
@pytest.mark.parametrize("side", [120.0, 300.0])
def test_closed_form_matches_the_numerical_bound(blur, noise, side):
    V = square(256.0, 240.0, side, 0.3)
    b = polygon_bounds(V, level_in=210.0, level_out=50.0, blur_px=blur, noise_sd=noise, shape=(480, 512))
    numeric = np.sqrt(np.trace(b["corner_cov"], axis1=1, axis2=2) / 2)      # per coordinate
    closed = corner_sd_bound_px(side, 160.0, blur, noise)
    assert numeric == pytest.approx(np.full(4, closed), rel=0.08)
    # the length of a side: two corners, their along-side errors from the two adjacent sides
    assert b["length_sd"] == pytest.approx(np.full(4, math.sqrt(2) * closed), rel=0.1)


def test_scaling_and_calibration():
    s = subpixel_sigma_px(300, 160, 1.0, 1.6)
    assert s == pytest.approx(EFFICIENCY_FACTOR * corner_sd_bound_px(300, 160, 1.0, 1.6))
    assert subpixel_sigma_px(1200, 160, 1.0, 1.6) == pytest.approx(s / 2, rel=1e-9)     # 1/sqrt(L)
    q = dict(quantization=False)                                                          # noise/contrast
    assert subpixel_sigma_px(300, 80, 1.0, 0.8, **q) == pytest.approx(subpixel_sigma_px(300, 160, 1.0, 1.6, **q))
    assert subpixel_sigma_px(300, 80, 1.0, 0.8) > subpixel_sigma_px(300, 80, 1.0, 0.8, **q)   # + 1/12 DN^2
    assert subpixel_sigma_px(300, 160, 1.0, 1.6, corner_angle_rad=math.pi / 6) == pytest.approx(2 * s)
    assert subpixel_sigma_px(300, 160, 1.0, 1.6, floor_px=0.01) == pytest.approx(math.hypot(s, 0.01))
    # "a few thousandths of a pixel" for a few hundred px at 1 % noise, 1 px blur
    assert 0.001 < corner_sd_bound_px(300, 160, 1.0, 1.6) < 0.005


@pytest.mark.parametrize("kw", [dict(length_px=0), dict(contrast=-1), dict(blur_px=float("nan")),
                                dict(noise_sd=-0.1), dict(corner_angle_rad=0.0)])
def test_bad_arguments_raise(kw):
    args = dict(length_px=300, contrast=160, blur_px=1.0, noise_sd=1.6)
    args.update(kw)
    with pytest.raises(ValueError):
        subpixel_sigma_px(**args)
