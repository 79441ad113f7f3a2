"""Cramer-Rao bounds for edges, corners and lengths measured from fitted lines.

The image model is the pixel-integrated blurred step of controller/measure/model.py with
independent pixel noise of variance noise_sd^2 + 1/12 (the 1/12 DN^2 of rounding to
integer codes). A line's Fisher information about (theta, rho, level, contrast, blur) is
J^T J / variance over every pixel near the segment (|s| <= 6 blur + 3); the nuisance
parameters are kept in the inverse. A corner is the intersection of two lines; a length
the distance between two corners found on one line with the lines before and after.
Lines are independent (their pixels are disjoint away from the corners).
"""
from __future__ import annotations

import numpy as np

from controller.measure.fit import band_pixels, intersect, line_frame, line_from_points
from controller.measure.model import edge_model


def line_information(p, q, *, level, contrast, blur_px, noise_sd, shape, quantized=True):
    """Fisher information (5x5) about (theta, rho, b, c, sigma) of the edge from p to q (px).

    ``contrast`` is signed: the level is ``level`` on the -n side (n the left normal of
    p -> q rotated as in measure_fit.line_from_points) and level + contrast on the +n side.
    """
    th, rho = line_from_points(p, q)
    _, d = line_frame(th)
    hw = 6.0 * max(blur_px, 0.3) + 3.0
    X, Y = band_pixels(th, rho, float(d @ np.asarray(p, float)), float(d @ np.asarray(q, float)), hw, shape)
    var = noise_sd ** 2 + (1.0 / 12.0 if quantized else 0.0)
    _, J = edge_model((th, rho, level, contrast, blur_px), X.astype(float), Y.astype(float), jacobian=True)
    return J.T @ J / var, (th, rho)


def line_covariance(p, q, **kw):
    """Covariance (2x2) of (theta, rho) and the line (theta, rho) itself."""
    F, l = line_information(p, q, **kw)
    return np.linalg.inv(F)[:2, :2], l


def polygon_bounds(vertices, *, level_in, level_out, blur_px, noise_sd, shape, quantized=True):
    """Bounds for a polygon's corners (each as the intersection of its two sides) and
    side lengths (side i from vertex i to i+1).

    Returns dict: ``corner_cov`` (n, 2, 2), ``corner_rms`` (n,) = sqrt(trace),
    ``length_sd`` (n,)."""
    V = np.asarray(vertices, float)
    n = len(V)
    lines, covs = [], []
    # orientation: the level inside the polygon is level_in
    for i in range(n):
        p, q = V[i], V[(i + 1) % n]
        th, rho = line_from_points(p, q)
        nrm, _ = line_frame(th)
        cen = V.mean(axis=0)
        inside_plus = (nrm @ cen - rho) > 0
        b, c = (level_out, level_in - level_out) if inside_plus else (level_in, level_out - level_in)
        C, l = line_covariance(p, q, level=b, contrast=c, blur_px=blur_px, noise_sd=noise_sd,
                               shape=shape, quantized=quantized)
        lines.append(np.array(l))
        covs.append(C)

    def corner_of(a, la, b, lb):
        return intersect((la[0], la[1]), (lb[0], lb[1]))[0]

    def jac(fun, x, hs):
        out = []
        for i, h in enumerate(hs):
            e = np.zeros_like(x)
            e[i] = h
            out.append((fun(x + e) - fun(x - e)) / (2 * h))
        return np.stack(out, -1)

    corner_cov = np.zeros((n, 2, 2))
    length_sd = np.zeros(n)
    hs2 = [1e-7, 1e-5]
    for i in range(n):                       # vertex i = sides i-1 and i
        a, b = (i - 1) % n, i
        x = np.concatenate([lines[a], lines[b]])
        J = jac(lambda v: intersect(v[:2], v[2:])[0], x, hs2 * 2)
        C = np.zeros((4, 4))
        C[:2, :2], C[2:, 2:] = covs[a], covs[b]
        corner_cov[i] = J @ C @ J.T
    for i in range(n):                       # side i: vertex i (sides i-1, i), vertex i+1 (sides i, i+1)
        a, b, c = (i - 1) % n, i, (i + 1) % n
        x = np.concatenate([lines[a], lines[b], lines[c]])

        def length(v):
            P = intersect(v[0:2], v[2:4])[0]
            Q = intersect(v[2:4], v[4:6])[0]
            return np.array([np.hypot(*(Q - P))])
        J = jac(length, x, hs2 * 3)
        C = np.zeros((6, 6))
        C[0:2, 0:2], C[2:4, 2:4], C[4:6, 4:6] = covs[a], covs[b], covs[c]
        length_sd[i] = float(np.sqrt((J @ C @ J.T)[0, 0]))
    return {"corner_cov": corner_cov, "corner_rms": np.sqrt(np.trace(corner_cov, axis1=1, axis2=2)),
            "length_sd": length_sd}
