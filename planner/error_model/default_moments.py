"""The default error model's set-up (planner.error_model.default.default_model): its Gauss
rules, the translation gradient of the length at the nominal pose, and the moments of the
length error over the rotations about x and y. Records, not positional lists, between the
stages: :class:`Nominal`, :class:`Moments` (and planner.error_model.frames.Projection)."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from planner.error_model.frames import Projection, image_xy
from planner.geometry import rx as _rx, ry as _ry

_GH_CACHE: dict = {}


def gauss_hermite(n):
    """Gauss-Hermite (probabilists') rule of n nodes, weights summing to 1. -> (nodes, weights)."""
    if ("h", n) not in _GH_CACHE:
        x, w = np.polynomial.hermite_e.hermegauss(n)
        _GH_CACHE[("h", n)] = (x, w / w.sum())
    return _GH_CACHE[("h", n)]


def gauss_legendre(n):
    """Gauss-Legendre rule of n nodes on [-1, 1]. -> (nodes, weights)."""
    if ("l", n) not in _GH_CACHE:
        _GH_CACHE[("l", n)] = np.polynomial.legendre.leggauss(n)
    return _GH_CACHE[("l", n)]


def gauss_legendre_table(n_max: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre rules of 1..n_max-1 nodes as two (n_max, n_max) arrays: row n holds
    the n-node rule's nodes / weights in its first n entries."""
    if ("t", n_max) not in _GH_CACHE:
        X = np.zeros((n_max, n_max))
        Wt = np.zeros((n_max, n_max))
        for n in range(1, n_max):
            X[n, :n], Wt[n, :n] = np.polynomial.legendre.leggauss(n)
        _GH_CACHE[("t", n_max)] = (X, Wt)
    return _GH_CACHE[("t", n_max)]



class Nominal(NamedTuple):
    """The nominal pose as the default model uses it: seed-frame endpoints Ca, Cb (N, k, 3)
    with an endpoint behind the camera moved to (0, 0, d + 1) (so every quantity is finite),
    their images xa, xb (N, k, 2), the translation Jacobian of the image vector a - b
    ``jac_t`` (N, k, 2, 3), the length's translation gradient g_t (N, k, 3) and the length
    variance from the translations var_t (N, k)."""

    Ca: np.ndarray
    Cb: np.ndarray
    xa: np.ndarray
    xb: np.ndarray
    jac_t: np.ndarray
    g_t: np.ndarray
    var_t: np.ndarray


def translation_jacobian(C, xy, d):
    """d(image x, y)/d(translation) of seed-frame points C (..., 3) imaged at xy (..., 2): the
    exact derivative of the projection x = d C1 / (C3 - d), y = d C2 / (C3 - d). -> (..., 2, 3)."""
    den = C[..., 2] - d
    J = np.zeros(C.shape[:-1] + (2, 3))
    J[..., 0, 0] = d / den
    J[..., 1, 1] = d / den
    J[..., 0, 2] = -xy[..., 0] / den
    J[..., 1, 2] = -xy[..., 1] / den
    return J


def nominal_pose(im: Projection, d: float, tv) -> Nominal:
    """The translations enter the length linearly: its exact gradient g_t at the nominal pose
    and the variance g_t^T diag(tv) g_t, tv the translation variances (mm^2)."""
    Ca_ = np.where(im.front[..., None], im.Ca, np.array([0.0, 0.0, d + 1.0]))
    Cb_ = np.where(im.front[..., None], im.Cb, np.array([0.0, 0.0, d + 1.0]))
    xa0, xb0 = image_xy(Ca_, d), image_xy(Cb_, d)
    diff0 = xa0 - xb0
    L0 = np.hypot(diff0[..., 0], diff0[..., 1])
    u = diff0 / np.maximum(L0, 1e-300)[..., None]
    jac = translation_jacobian(Ca_, xa0, d) - translation_jacobian(Cb_, xb0, d)
    g_t = np.einsum("...i,...ij->...j", u, jac)
    var_t = np.sum(g_t * g_t * tv, -1)
    return Nominal(Ca_, Cb_, xa0, xb0, jac, g_t, var_t)


class Moments(NamedTuple):
    """The length error at the nodes of an n x n Gauss-Hermite rule over (dpsi, dtheta): the
    displaced endpoints' images xym (N, k, n, n, 2, 2), the errors em (N, k, n, n) (0 where
    an endpoint is behind the camera), the rule's weights wmm (n, n), and the error's mean
    and variance (N, k) (lost endpoints ignored, as the paper defines the MSE)."""

    xym: np.ndarray
    em: np.ndarray
    wmm: np.ndarray
    mean: np.ndarray
    var: np.ndarray


def rotation_moments(nom: Nominal, L, sr, n_moments: int, d: float) -> Moments:
    """Moments of the displacement error over the rotations about x and y (sr: the three
    rotation sds), by an n_moments^2 Gauss-Hermite rule with the exact projection."""
    pts = np.stack([nom.Ca, nom.Cb], axis=-2)                # (N, k, 2, 3)
    tm, wm = gauss_hermite(n_moments)
    axm = sr[0] * tm
    aym = sr[1] * tm
    Rm = _ry(aym)[None, :] @ _rx(axm)[:, None]                # (n, n, 3, 3)
    Pm = np.einsum("abij,...pj->...abpi", Rm, pts)            # (N, k, n, n, 2, 3)
    xym = image_xy(Pm, d)
    Lm = np.hypot(xym[..., 0, 0] - xym[..., 1, 0], xym[..., 0, 1] - xym[..., 1, 1])
    em = np.nan_to_num(Lm - L[..., None, None])
    wmm = wm[:, None] * wm[None, :]
    mean_d = np.sum(wmm * em, axis=(-1, -2))
    var_d = np.maximum(np.sum(wmm * em * em, axis=(-1, -2)) - mean_d ** 2, 0.0)
    return Moments(xym, em, wmm, mean_d, var_d)
