"""The edge fit with levels that change along the edge (controller.measure.fit.graded_edge_model).

Images from exact pixel-area coverage (sim/render_polygon.polygon_coverage, independent of
the step model) of an oblique straight edge, with the dark level and the contrast changing
linearly along it as a head-light's shading does on a long edge of two large faces, plus
sensor noise. Held constant, the levels tilt the fitted line (its ends move by a tenth of a
pixel and more); with the slopes fitted, the line is within a few thousandths of a pixel.
On a constant-level edge the slope test stays off (no precision is spent on slopes)."""
from __future__ import annotations

import numpy as np
import pytest

from controller.measure.fit import fit_edge, graded_edge_model, level_gradient_significant, line_frame
from sim.render_polygon import polygon_coverage

H, W = 400, 160
X0, SLOPE = 80.3, 0.08          # edge x = X0 + SLOPE * y


def image(b_range, c_range, noise=1.0, seed=0):
    """dark level b and contrast c linear in y (along the edge): b_range, c_range at y = 0, H-1."""
    ring = np.array([[X0 + SLOPE * -1.0, -1.0], [W + 1.0, -1.0], [W + 1.0, H + 1.0],
                     [X0 + SLOPE * (H + 1.0), H + 1.0]])
    cover = polygon_coverage(ring, W, H)
    y = np.arange(H)[:, None] / (H - 1)
    b = b_range[0] + (b_range[1] - b_range[0]) * y
    c = c_range[0] + (c_range[1] - c_range[0]) * y
    img = b + c * cover
    return img + np.random.default_rng(seed).normal(0, noise, img.shape)


def line():
    th = float(np.arctan2(-SLOPE, 1.0))         # normal (1, -SLOPE)/|.|: x - SLOPE y = X0
    return th, X0 / np.hypot(1.0, SLOPE)


def end_errors(f):
    """Distance (px) of the fitted line from the true one at y = 20 and y = H - 20."""
    th, rho = f.params[0], f.params[1]
    out = []
    for y in (20.0, H - 20.0):
        x_fit = (rho - np.sin(th) * y) / np.cos(th)
        out.append(abs(x_fit - (X0 + SLOPE * y)) * np.cos(np.arctan(SLOPE)))
    return out


def fit(img, graded):
    th, rho = line()
    _, d = line_frame(th)
    t0, t1 = sorted(float(d @ p) for p in (np.array([X0 + SLOPE * 10, 10.0]),
                                          np.array([X0 + SLOPE * (H - 10), H - 10.0])))
    return fit_edge(img, th, rho + 0.2, t0, t1, half_width=4.0, init_sigma=0.5,
                    init_levels=(50.0, 80.0), graded=graded)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_graded_levels_keep_the_line_where_constant_levels_tilt_it(seed):
    img = image((40.0, 62.0), (60.0, 100.0), seed=seed)
    flat, graded = fit(img, False), fit(img, True)
    assert flat.ok and graded.ok
    assert max(end_errors(graded)) < 0.01, end_errors(graded)
    assert max(end_errors(flat)) > 0.05, end_errors(flat)
    # the slopes found: half the change over the fitted stretch (tau runs -1..1)
    b1, c1 = graded.slopes
    assert b1 == pytest.approx(11.0 * 380 / 399, abs=1.0)
    assert c1 == pytest.approx(20.0 * 380 / 399, abs=1.5)


def test_the_slope_test_stays_off_on_constant_levels():
    fired = 0
    for seed in range(12):
        img = image((50.0, 50.0), (80.0, 80.0), seed=seed)
        f = fit(img, True)
        assert f.ok and max(end_errors(f)) < 0.01
        fired += bool(np.any(f.slopes != 0.0))
    assert fired <= 1, fired                       # the chi2 threshold's false alarms: p ~ 3e-4


def test_graded_model_jacobian_matches_finite_differences(rng):
    x = rng.uniform(0, 50, 300)
    y = rng.uniform(0, 50, 300)
    tau = rng.uniform(-1, 1, 300)
    p = np.array([0.3, 20.0, 40.0, 70.0, 0.8, 5.0, -9.0])
    _, J = graded_edge_model(p, x, y, tau, jacobian=True)
    for k in range(1, 7):          # theta's column omits the footprint change (documented): skip
        h = 1e-6 * max(1.0, abs(p[k]))
        e = np.zeros(7)
        e[k] = h
        num = (graded_edge_model(p + e, x, y, tau) - graded_edge_model(p - e, x, y, tau)) / (2 * h)
        assert np.allclose(J[:, k], num, atol=1e-5 * max(1.0, np.abs(num).max())), k


def test_gradient_test_needs_pixels():
    p = np.array([0.0, 10.0, 40.0, 70.0, 0.8, 0.0, 0.0])
    x = np.arange(10.0)
    assert not level_gradient_significant(p, x, x, np.zeros(10), np.zeros(10))


def test_a_contrast_that_flips_along_the_edge_is_not_fitted_as_a_gradient():
    """|c1| >= |c|: the polarity flips inside the stretch -- not one step with a slow gradient
    (the measurement's model); the fit falls back to the constant step (slopes 0)."""
    img = image((50.0, 50.0), (40.0, -25.0), seed=4)
    f = fit(img, True)
    assert np.all(f.slopes == 0.0)


def test_edge_model_far_line_tabulates_only_the_saturated_range():
    """An LM trial step can throw the line millions of px away; the table of E(s) used to
    reach every pixel's s (a 200-part study died allocating 739 MiB). Past the footprint E is
    saturated: the model must equal the exact step response there, without the big table."""
    import tracemalloc

    import numpy as np

    from controller.measure.model import edge_model, step_response
    yy, xx = np.mgrid[0:60, 0:60]
    x, y = xx.ravel().astype(float), yy.ravel().astype(float)
    for rho in (30.0, 400.0, -2.5e7):
        params = (0.3, rho, 10.0, 100.0, 0.8)
        tracemalloc.start()
        I, J = edge_model(params, x, y, jacobian=True)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak < 50e6, peak
        s = x * np.cos(0.3) + y * np.sin(0.3) - rho
        # the closed form cancels catastrophically at |s| ~ 1e7 (u^2 terms of 1e15): there the
        # saturated level lo + c is the exact value
        exact = np.full(s.shape, 110.0) if abs(rho) > 1e6 else 10.0 + 100.0 * step_response(s, 0.3, 0.8)
        assert np.max(np.abs(I - exact)) < 1e-4 and np.all(np.isfinite(J))
