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
