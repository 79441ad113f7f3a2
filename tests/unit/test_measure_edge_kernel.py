"""The compiled edge model (controller/measure/edge_kernel.py) against its NumPy reference
(model.edge_model_reference, and the graded model written out here on it): the same values
and Jacobians to 1e-12 of the contrast (the Jacobian to 5e-12 of its column: the blur
derivative of the trapezoid form cancels four terms of up to (s/sigma)^2, so libm's erf and
scipy's ndtr part by more than one rounding there), on both evaluation paths (closed form for <= 1500
pixels, the 0.04-px table above), both footprint branches (an axis-aligned edge: the
single box; an oblique one: the trapezoid), sharp and blurred edges, and a line an LM trial
step threw far away (the saturation cap)."""
from __future__ import annotations

import numpy as np
import pytest

from controller.measure.edge_kernel import graded_normal_kernel
from controller.measure.fit import graded_edge_model
from controller.measure.model import edge_model, edge_model_reference


def graded_reference(params, x, y, tau, jacobian=False):
    """fit.graded_edge_model as it was written in NumPy: b + b1 tau + (c + c1 tau) E(s)."""
    th, rho, b, c, sg, b1, c1 = params
    ct = c + c1 * tau
    E, J5 = edge_model_reference((th, rho, 0.0, 1.0, sg), x, y, jacobian=True)
    J = np.column_stack([ct * J5[:, 0], ct * J5[:, 1], np.ones_like(E), E, ct * J5[:, 4], tau, tau * E])
    return (b + b1 * tau + ct * E, J) if jacobian else b + b1 * tau + ct * E


def pixels(n, theta, rho, half_width, seed):
    """n pixel centres scattered over a band |s| <= half_width around the line (and beyond)."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(-300, 300, n)
    s = rng.uniform(-half_width, half_width, n)
    nrm, d = np.array([np.cos(theta), np.sin(theta)]), np.array([-np.sin(theta), np.cos(theta)])
    P = np.round(rho * nrm + t[:, None] * d + s[:, None] * nrm) + 500.0
    return P[:, 0], P[:, 1], np.linspace(-1, 1, n)


@pytest.mark.parametrize("n", [600, 6000])                 # closed form / table
@pytest.mark.parametrize("theta", [0.0002, 0.7, 2.9])     # single box / trapezoid
@pytest.mark.parametrize("sigma", [0.05, 0.8, 2.5])
def test_kernel_equals_numpy_reference(n, theta, sigma):
    x, y, tau = pixels(n, theta, 0.0, 4 * sigma + 3, seed=n)
    rho = float(np.cos(theta) * 500 + np.sin(theta) * 500) + 0.37      # the line through the band
    p5 = (theta, rho, 20.0, 140.0, sigma)
    I, J = edge_model(p5, x, y, jacobian=True)
    Ir, Jr = edge_model_reference(p5, x, y, jacobian=True)
    assert np.max(np.abs(I - Ir)) < 1e-12 * 140 and np.max(np.abs(edge_model(p5, x, y) - Ir)) < 1e-12 * 140
    scale = np.maximum(np.max(np.abs(Jr), axis=0), 1.0)
    assert np.max(np.abs(J - Jr) / scale) < 5e-12
    p7 = np.array([theta, rho, 20.0, 140.0, sigma, 3.0, -7.0])
    Ig, Jg = graded_edge_model(p7, x, y, tau, jacobian=True)
    Igr, Jgr = graded_reference(p7, x, y, tau, jacobian=True)
    assert np.max(np.abs(Ig - Igr)) < 1e-12 * 140
    assert np.max(np.abs(Jg - Jgr) / np.maximum(np.max(np.abs(Jgr), axis=0), 1.0)) < 5e-12
    assert np.max(np.abs(graded_edge_model(p7, x, y, tau) - Igr)) < 1e-12 * 140
    # the normal equations the LM takes, without the Jacobian: J'J, J'r, r'r at r = v - I
    # (against the checked I and J of the graded kernel: the same r to the last bit)
    v = Igr + np.random.default_rng(n).normal(0, 2.0, n)
    G, g, rr = graded_normal_kernel(p7, x, y, tau, v, True)
    r = v - Ig
    assert np.max(np.abs(G - Jg.T @ Jg)) < 1e-12 * np.max(np.abs(Jg.T @ Jg))
    assert np.max(np.abs(g - Jg.T @ r)) < 1e-12 * np.max(np.abs(Jg).T @ np.abs(r))
    assert abs(rr - r @ r) < 1e-12 * (r @ r)
    G2, g2, rr2 = graded_normal_kernel(p7, x, y, tau, r, False)        # a given residual vector
    assert np.max(np.abs(G2 - G)) == 0.0 and np.max(np.abs(g2 - g)) < 1e-12 * np.max(np.abs(Jg).T @ np.abs(r))
    # the model is what it says: a step from 20 to 160 across the line
    s = x * np.cos(theta) + y * np.sin(theta) - rho
    assert np.all(np.abs(I[s < -(6 * sigma + 1)] - 20.0) < 1e-6)
    assert np.all(np.abs(I[s > 6 * sigma + 1] - 160.0) < 1e-6)


def test_kernel_far_line_is_the_saturated_level():
    """A line thrown 1e5 px away (beyond the table's cap): the same as the reference."""
    x, y, _ = pixels(4000, 0.4, 0.0, 6.0, seed=1)
    for rho in (1e5, -1e5):
        p5 = (0.4, rho, 20.0, 140.0, 0.8)
        I, J = edge_model(p5, x, y, jacobian=True)
        Ir, Jr = edge_model_reference(p5, x, y, jacobian=True)
        assert np.max(np.abs(I - Ir)) < 1e-9 and np.max(np.abs(J - Jr)) < 1e-9
        assert np.allclose(I, 20.0 if rho > 0 else 160.0)


def fit_pixels_reference(shape, theta, rho, t0, t1, half_width, exclude, t_keep, t_tol, max_pixels, init_sigma):
    """fit._fit_pixels as it was written in NumPy (filters in turn on fit.band_pixels)."""
    from controller.measure.fit import band_pixels, line_frame
    X, Y = band_pixels(theta, rho, t0, t1, half_width, shape)
    for eth, erho, dist in exclude:
        keep_px = np.abs(X * np.cos(eth) + Y * np.sin(eth) - erho) >= dist
        X, Y = X[keep_px], Y[keep_px]
    if t_keep is not None and len(t_keep):
        tk = np.asarray(t_keep, float)
        _, dd = line_frame(theta)
        tt = X * dd[0] + Y * dd[1]
        i = np.clip(np.searchsorted(tk, tt), 1, len(tk) - 1) if len(tk) > 1 else np.zeros(tt.size, int)
        near = np.minimum(np.abs(tt - tk[i - 1 if len(tk) > 1 else 0]), np.abs(tt - tk[i]))
        X, Y = X[near <= t_tol], Y[near <= t_tol]
    if max_pixels is not None and X.size > max_pixels:
        n, _ = line_frame(theta)
        key = X if abs(n[1]) >= abs(n[0]) else Y
        core = np.abs(X * n[0] + Y * n[1] - rho) <= 2.0 * (init_sigma or 1.0) + 1.0
        n_core = int(core.sum())
        tail_keep = (max_pixels - n_core) / max(X.size - n_core, 1)
        if tail_keep >= 0.25:
            sel = core | ((key % int(np.ceil(1.0 / tail_keep))) == 0)
        else:
            sel = (key % int(np.ceil(X.size / max_pixels))) == 0
        X, Y = X[sel], Y[sel]
    return X, Y


def test_pixel_selection_kernel_is_the_numpy_selection_pixel_for_pixel():
    """Random lines (both walking directions, ends past the image), corner exclusions,
    station filters with gaps (one station, several, none) and caps that thin the tails or
    everything: the compiled selection returns exactly the NumPy form's pixels, in order."""
    from controller.measure.fit import _fit_pixels
    rng = np.random.default_rng(5)
    shape = (300, 420)
    checked = thinned = 0
    for case in range(60):
        theta = rng.uniform(-np.pi, np.pi)
        rho = float(np.array([np.cos(theta), np.sin(theta)]) @ rng.uniform((50, 50), (370, 250)))
        t0 = rng.uniform(-400, 0)
        t1 = t0 + rng.uniform(20, 600)
        hw = rng.uniform(2.0, 9.0)
        d = np.array([-np.sin(theta), np.cos(theta)])
        n = np.array([np.cos(theta), np.sin(theta)])
        exclude = [(theta + np.pi / 2 + rng.uniform(-0.3, 0.3), float((rho * n + t * d) @ np.array(
            [np.cos(theta + np.pi / 2), np.sin(theta + np.pi / 2)])), rng.uniform(2, 8)) for t in (t0, t1)][:case % 3]
        if case % 2:                         # a few stations, or none
            stations = np.sort(rng.uniform(t0, t1, case % 7))
        else:                                # every 2 px, with a gap
            stations = np.arange(t0, t1, 2.0)
            g = rng.uniform(t0, t1)
            stations = stations[np.abs(stations - g) > 0.1 * (t1 - t0)]
        sigma = (None, 0.05, 1.0, 2.0)[case % 4]
        full = fit_pixels_reference(shape, theta, rho, t0, t1, hw, exclude, stations, 1.5, None, sigma)[0].size
        frac = (None, 0.85, 0.5, 0.2)[(case // 2) % 4]      # caps that thin the tails, or all of it
        cap = None if frac is None else max(int(frac * full), 1)
        args = (shape, theta, rho, t0, t1, hw, exclude, stations, 1.5, cap, sigma)
        Xr, Yr = fit_pixels_reference(*args)
        X, Y = _fit_pixels(*args)
        assert X.dtype == np.intp and np.array_equal(X, Xr) and np.array_equal(Y, Yr), case
        checked += Xr.size > 0
        thinned += Xr.size < full
    assert checked > 40 and thinned > 15


@pytest.mark.parametrize("dtype", [np.uint8, np.float64])
def test_caliper_profiles_are_map_coordinates_samples(dtype):
    """The compiled caliper sampling against scipy.ndimage.map_coordinates (order 1, mode
    "nearest") as fit.caliper_points used it, on an image with stations running off every
    border (the clamped and the mirrored edge index), to 1e-12 DN."""
    from scipy import ndimage

    from controller.measure.band_kernel import caliper_profiles
    rng = np.random.default_rng(2)
    img = (rng.uniform(0, 255, (90, 130))).astype(dtype)
    for theta, rho in ((0.3, 40.0), (1.9, -20.0), (-2.6, -100.0), (np.pi / 2, 89.0), (0.0, 129.0)):
        n, d = np.array([np.cos(theta), np.sin(theta)]), np.array([-np.sin(theta), np.cos(theta)])
        ts = np.linspace(-160, 160, 57)
        ws = np.arange(5) - 2.0
        us = np.arange(-6.0, 6.25, 0.5)
        base = rho * n
        P = (base[None, None, None, :] + ts[:, None, None, None] * d
             + ws[None, :, None, None] * d + us[None, None, :, None] * n)
        ref = ndimage.map_coordinates(img, [P[..., 1].ravel(), P[..., 0].ravel()], order=1, output=np.float64,
                                      mode="nearest").reshape(P.shape[:3]).mean(axis=1)
        prof = caliper_profiles(img, base, d, n, ts, ws, us)
        assert prof.shape == ref.shape and np.max(np.abs(prof - ref)) < 1e-12


def test_level_contrast_is_the_least_squares_fit():
    """fit._level_contrast (the blur grid's levels) against numpy's lstsq of [1, E]: a step
    response sampled across an edge, and a band all on one side (E constant: min-norm)."""
    from controller.measure.fit import _level_contrast
    rng = np.random.default_rng(3)
    E = 1.0 / (1.0 + np.exp(-rng.uniform(-6, 6, 900)))
    v = 30.0 + 120.0 * E + rng.normal(0, 1.5, E.size)
    for e in (E, np.ones(50)):
        vv = v[:e.size]
        ref, *_ = np.linalg.lstsq(np.c_[np.ones_like(e), e], vv, rcond=None)
        assert np.allclose(_level_contrast(e, vv), ref, rtol=1e-10, atol=1e-10)
