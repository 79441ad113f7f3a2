"""The error budget's localisation term (planner.error_model.measurement_noise, the ``edge``
and ``subpixel`` models: the Cramer-Rao bound of a right-angle corner times the fitter's
measured efficiency) against viper's own edge measurement of rendered images: squares
(both edges of every corner as long as the entity, at right angles: the model's own
assumption), exact pixel-area coverage, Gaussian blur 0.5 / 1 / 2 px, noise 1 % and 3 % of
the contrast, 8-bit rounding, the prediction off by up to 3 px. Per group the RMS error per
image coordinate of the corners, and of the lengths, against the model's sd (issue 13)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from controller.measure.edges import EdgeTarget, measure_edges
from planner.error_model.measurement_noise import subpixel_sigma_px
from sim.render_polygon import blurred_polygon_image, quantize

W, H, LOW, HIGH, SIDE = 512, 480, 50.0, 210.0, 260.0


def _square(rng):
    a = rng.uniform(-0.4, 0.4)
    c = np.array([W / 2, H / 2]) + rng.uniform(-15, 15, 2)
    u, v = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    h = SIDE / 2
    return np.array([c - h * u - h * v, c + h * u - h * v, c + h * u + h * v, c - h * u + h * v])


def _measure_group(blur, noise_frac, trials, rng):
    sd = noise_frac * (HIGH - LOW)
    corner_err, length_err = [], []
    for _ in range(trials):
        V = _square(rng)
        P = V + rng.uniform(-1.5, 1.5, V.shape)                       # the planned prediction, off
        img = quantize(blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=blur)
                       + rng.normal(0, sd, (H, W)))
        targets = [EdgeTarget(f"s{i}", tuple(P[i]), tuple(P[(i + 1) % 4]),
                              adjacent1_px=tuple(P[(i - 1) % 4]), adjacent2_px=tuple(P[(i + 2) % 4]))
                   for i in range(4)]
        res = measure_edges(img, targets)
        for i in (0, 2):                              # opposite sides: each corner once
            m = res[f"s{i}"]
            assert m.ok, m.reason
            corner_err += list(np.array(m.quality["p1_px"]) - V[i]) + list(np.array(m.quality["p2_px"]) - V[(i + 1) % 4])
        for i in range(4):
            length_err.append(res[f"s{i}"].length_px - SIDE)
    return (float(np.sqrt(np.mean(np.square(corner_err)))), float(np.sqrt(np.mean(np.square(length_err)))),
            len(corner_err), sd)


@pytest.mark.parametrize("noise_frac", [0.01, 0.03])
@pytest.mark.parametrize("blur", [0.5, 1.0, 2.0])
def test_localisation_term_matches_rendered_measurements(blur, noise_frac):
    rng = np.random.default_rng(int(blur * 10) + int(noise_frac * 1000))
    rms_coord, rms_len, n, sd = _measure_group(blur, noise_frac, 10, rng)
    model = subpixel_sigma_px(SIDE, HIGH - LOW, blur, sd)           # per image coordinate, no floor
    # n coordinate errors: the RMS is known to about 1/sqrt(2 n) (8 % here); the model holds
    # the fitter's pooled efficiency, so a group may sit some way from 1 either side
    assert 0.6 * model <= rms_coord <= 1.6 * model, (rms_coord, model)
    # a length is the difference of two corners along the edge: sqrt(2) x the coordinate sd
    assert 0.6 * math.sqrt(2) * model <= rms_len <= 1.6 * math.sqrt(2) * model, (rms_len, model)
