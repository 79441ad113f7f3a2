"""Finding one straight edge in an image: caliper search, robust line, joint step-model fit.

Line parameters: unit normal n = (cos th, sin th), offset rho (n . x = rho on the line),
tangent d = (-sin th, cos th), arc position t = d . x. Pixel centres at integer (x, y)
(OpenCV: x = column, y = row).

1. ``caliper_points``: profiles across the predicted line at stations along it (bilinear
   sampling as scipy.ndimage.map_coordinates does it, compiled, averaged over a small width), the peak of
   the profile derivative with the majority polarity, refined by a parabola. Coarse.
2. ``robust_line``: total-least-squares line through those points with iterative
   outlier rejection (neighbouring edges, texture).
3. ``fit_edge``: Levenberg-Marquardt fit of the pixel-integrated blurred-step model
   (controller/measure/model.py) to the raw pixels of a band around the line, estimating
   (th, rho, level, contrast, blur) jointly, with level and contrast varying linearly along
   the edge (``graded_edge_model``: a head-light shades faces with a gradient); gross residuals (> 4 robust sd) are rejected
   and the fit repeated. Returns the parameters and their covariance.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from controller.measure.band_kernel import caliper_profiles, fit_pixels_kernel, median, median_abs_deviation
from controller.measure.edge_kernel import graded_model_kernel, graded_normal_kernel
from controller.measure.model import edge_model


def line_from_points(p, q):
    """(theta, rho) of the line through p and q (px), oriented so that d points p -> q."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    d = q - p
    d = d / np.hypot(*d)
    th = np.arctan2(-d[0], d[1])          # d = (-sin th, cos th)
    n = np.array([np.cos(th), np.sin(th)])
    return float(th), float(n @ p)


def line_frame(theta):
    n = np.array([np.cos(theta), np.sin(theta)])
    d = np.array([-np.sin(theta), np.cos(theta)])
    return n, d


def intersect(l1, l2):
    """Intersection of lines (th1, rho1), (th2, rho2); returns (point (2,), sin of the angle)."""
    a, b = math.cos(l1[0]), math.sin(l1[0])
    c, d = math.cos(l2[0]), math.sin(l2[0])
    s = a * d - b * c                      # sin of the angle between the normals
    if abs(s) < 1e-9:
        return np.array([np.nan, np.nan]), s
    r1, r2 = float(l1[1]), float(l2[1])
    return np.array([(r1 * d - b * r2) / s, (a * r2 - c * r1) / s]), s


# ----------------------------------------------------------------------------- caliper

@dataclass
class CaliperResult:
    points: np.ndarray            # (m, 2) edge points (x, y)
    stations_t: np.ndarray        # (k,) arc position of every station
    valid: np.ndarray             # (k,) bool: a significant edge found at the station
    polarity: float               # +1: brighter on the +n side
    strength: np.ndarray          # (k,) |gradient| peak (DN/px)
    noise_grad: float             # robust sd of the profile derivative (DN/px)


def caliper_points(img, theta, rho, t0, t1, *, half_range, spacing=2.0, width=3,
                   step=0.5, max_stations=300, noise_grad=None, smooth_px=0.0,
                   noise_beyond_px=None) -> CaliperResult:
    """Edge points across the line at stations t0..t1. ``noise_grad``: the sd of the profile
    derivative if known (else estimated robustly from these profiles, which needs profiles
    long compared with the blur). ``smooth_px`` > 0: each profile is smoothed across the
    line by a Gaussian of that sd (px) before it is differentiated (a derivative-of-Gaussian
    detector: at 10 % noise the 0.5-px difference of the raw profile leaves a 2-px-blurred
    edge's gradient peak under the 6-sd threshold; the symmetric kernel does not move a
    straight step's peak). ``noise_beyond_px``: the noise is estimated on the derivative
    samples farther than that from the line only (clear of the edge's own response)."""
    n, d = line_frame(theta)
    length = t1 - t0
    k = int(np.clip(np.floor(length / spacing), 3, max_stations))
    ts = np.linspace(t0, t1, k)
    us = np.arange(-half_range, half_range + step / 2, step)
    ws = np.arange(width) - (width - 1) / 2.0
    base = rho * n
    # bilinear samples at base + ts d + ws d + us n, averaged over the width (compiled:
    # map_coordinates' order-1 "nearest" arithmetic without the coordinate array)
    prof = caliper_profiles(img, base, d, n, ts, ws, us)          # (k, nu)
    if smooth_px > 0:
        prof = ndimage.gaussian_filter1d(prof, smooth_px / step, axis=1, mode="nearest")
    g = np.diff(prof, axis=1) / step               # (k, nu-1) at us[:-1] + step/2
    ug = us[:-1] + step / 2
    if noise_beyond_px is not None and np.any(np.abs(ug) > noise_beyond_px):
        gs = g[:, np.abs(ug) > noise_beyond_px].ravel()
    else:
        gs = g.ravel()[::3]                # a sample is plenty for the robust noise level
    mad = median_abs_deviation(np.ascontiguousarray(gs))
    noise = 1.4826 * mad if mad > 0 else 1e-6 * float(np.abs(g).max())   # noise-free image
    if noise_grad is not None:
        noise = float(noise_grad)
    thresh = max(6.0 * noise, 1e-9)
    rows = np.arange(k)
    absg = np.abs(g)
    # candidates: local maxima of |g| that are significant and at least 30 % of the
    # station's strongest; the one nearest the prediction (u = 0) wins, so a parallel
    # edge a few px away (a wall, a chamfer) is not taken for the predicted one
    strong_row = absg.max(axis=1, keepdims=True)

    def nearest(gg):
        lm = np.zeros_like(gg, bool)
        lm[:, 1:-1] = (gg[:, 1:-1] >= gg[:, :-2]) & (gg[:, 1:-1] > gg[:, 2:])
        lm &= (gg > thresh) & (gg >= 0.3 * strong_row)
        dist = np.where(lm, np.abs(ug)[None, :], np.inf)
        j = np.argmin(dist, axis=1)
        return j, np.isfinite(dist[rows, j])
    i0, has0 = nearest(absg)
    pol = np.sign(np.sum(np.sign(g[rows, i0]) * has0))
    pol = 1.0 if pol == 0 else float(pol)
    gp = pol * g
    i, has = nearest(gp)
    peak = np.where(has, gp[rows, i], 0.0)
    ic = np.clip(i, 1, g.shape[1] - 2)
    gm, g0, gq = gp[np.arange(k), ic - 1], gp[np.arange(k), ic], gp[np.arange(k), ic + 1]
    den = gm - 2 * g0 + gq
    off = np.where(np.abs(den) > 1e-12, 0.5 * (gm - gq) / np.where(den == 0, 1, den), 0.0)
    off = np.clip(off, -1.0, 1.0)
    u = ug[ic] + off * step
    valid = has & (peak > thresh) & (i > 0) & (i < g.shape[1] - 1)
    pts = base + ts[:, None] * d + u[:, None] * n
    return CaliperResult(points=pts[valid], stations_t=ts, valid=valid, polarity=pol,
                         strength=np.maximum(peak, 0.0), noise_grad=float(noise))


def robust_line(points, *, ref_theta=None, iterations=4, min_points=4):
    """TLS line through points with outlier rejection. Returns (theta, rho, inlier mask)
    or None when there are too few points. With ``ref_theta`` the normal is oriented
    within 90 degrees of that line's normal."""
    pts = np.asarray(points, float)
    mask = np.ones(len(pts), bool)
    if len(pts) < min_points:
        return None
    th = rho = None
    for _ in range(iterations):
        if mask.sum() < min_points:
            return None
        q = pts[mask]
        c = q.mean(axis=0)
        _, _, vt = np.linalg.svd(q - c, full_matrices=False)
        nrm = vt[1]
        if ref_theta is not None and nrm @ line_frame(ref_theta)[0] < 0:
            nrm = -nrm
        th = float(np.arctan2(nrm[1], nrm[0]))
        rho = float(nrm @ c)
        r = pts @ nrm - rho
        scale = 1.4826 * median(np.abs(r[mask]))
        new = np.abs(r) <= max(3.0 * scale, 0.25)
        if np.array_equal(new, mask):
            break
        mask = new
    return th, rho, mask


# -------------------------------------------------------------------- joint model fit

def _band_walk(theta, rho, t0, t1, half_width, shape):
    """The candidate pixels of band_pixels: (walk columns?, walk (k,), centre (k,), offs (j,),
    n, d); candidate (i, j) is (walk[i], centre[i] + offs[j]) (x, y) or, walking rows, (centre[i]
    + offs[j], walk[i])."""
    H, W = shape
    n, d = line_frame(theta)
    walk_x = bool(abs(n[1]) >= abs(n[0]))       # line more horizontal: walk the columns
    a, b = (0, 1) if walk_x else (1, 0)
    ends = np.array([rho * n + t * d for t in (t0, t1)])
    walk = np.arange(max(np.floor(ends[:, a].min() - half_width), 0.0),         # in the image only: a far
                     min(np.ceil(ends[:, a].max() + half_width), (W if walk_x else H) - 1.0) + 1)   # t0/t1
    centre = np.round((rho - walk * n[a]) / n[b])                                # allocates nothing
    span = half_width / abs(n[b])
    offs = np.arange(-np.ceil(span) - 1, np.ceil(span) + 2)
    return walk_x, walk, centre, offs, n, d


def band_pixels(theta, rho, t0, t1, half_width, shape):
    """Integer pixel centres (x, y) with |s| <= half_width and t0 <= t <= t1, inside the image."""
    H, W = shape
    walk_x, walk, centre, offs, n, d = _band_walk(theta, rho, t0, t1, half_width, shape)
    A = np.broadcast_to(walk[:, None], (walk.size, offs.size))
    B = centre[:, None] + offs[None, :]
    X, Y = (A, B) if walk_x else (B, A)
    X, Y = X.ravel(), Y.ravel()
    s = X * n[0] + Y * n[1] - rho
    t = X * d[0] + Y * d[1]
    m = (np.abs(s) <= half_width) & (t >= t0) & (t <= t1) & (X >= 0) & (X < W) & (Y >= 0) & (Y < H)
    return X[m].astype(np.intp), Y[m].astype(np.intp)


@dataclass
class EdgeFit:
    ok: bool
    params: np.ndarray = field(default_factory=lambda: np.full(5, np.nan))   # th, rho, b, c, sigma
    cov: np.ndarray = field(default_factory=lambda: np.full((5, 5), np.nan))
    rms: float = np.nan
    n_pixels: int = 0
    n_rejected: int = 0
    iterations: int = 0
    message: str = ""
    slopes: np.ndarray = field(default_factory=lambda: np.zeros(2))   # b1, c1: level and contrast
    #   change from the middle of the fitted stretch to its end (graded_edge_model)


SIGMA_MIN = 0.05        # px: below this the blur is invisible behind the pixel footprint


_NOT_BLUR = np.array([0, 1, 2, 3, 5, 6])    # every parameter of the graded model but the blur


def graded_edge_model(params, x, y, tau, *, jacobian: bool = False):
    """The blurred step with levels varying linearly along the edge:

        I = b + b1 tau + (c + c1 tau) E(s)

    params = (theta, rho, b, c, sigma, b1, c1); E the unit step response of
    controller/measure/model.py (its ``edge_model`` with b = 0, c = 1); tau (n,) a fixed
    coordinate along the edge (-1 .. 1 over the fitted stretch). A head-light shades a face
    with a slow gradient (n . l changes across it), so the levels on both sides of a long
    edge drift along it: held constant they bias the line (a level off by db shifts a sharp
    edge by about 1.8 db / c px, and tilts the line where db changes along it). ->
    I (n,), or (I, J (n, 7)). Evaluated by the compiled edge_kernel.graded_model_kernel."""
    I, J = graded_model_kernel(np.asarray(params, dtype=np.float64), np.ascontiguousarray(x, float),
                               np.ascontiguousarray(y, float), np.ascontiguousarray(tau, float), bool(jacobian))
    return (I, J) if jacobian else I


GRADED_CHI2 = 16.0      # score-test threshold for the two slopes (chi2, 2 dof: p ~ 3e-4)


def level_gradient_significant(p, x, y, tau, r, threshold: float = GRADED_CHI2) -> bool:
    """Do the data ask for the slopes? At the parameters ``p`` (slopes 0) with residuals r:
    the residual sum of squares a Gauss-Newton step of all 7 parameters leaves, against that
    of the 5 constant-step parameters; the difference, in units of the 7-parameter residual
    variance, against a chi-square threshold with 2 degrees of freedom (a linearised
    likelihood-ratio test, valid near the solution, e.g. from the caliper line)."""
    m = r.size
    if m < 20:
        return False
    G, g, rr = graded_normal_kernel(np.asarray(p, dtype=np.float64), np.ascontiguousarray(x, float),
                                    np.ascontiguousarray(y, float), np.ascontiguousarray(tau, float),
                                    np.ascontiguousarray(r, float), False)
    rss7, rss5 = _rss_of_fit(G, g, rr), _rss_of_fit(G[:5, :5], g[:5], rr)
    if rss7 is None or rss5 is None:
        return False
    s2 = rss7 / max(m - 7, 1)
    if s2 <= 0:
        return False
    return bool((rss5 - rss7) / s2 > threshold)


def _rss_of_fit(G, g, rr):
    """The residual sum of squares |r - J c|^2 of the least-squares c from the normal
    equations G = J'J, g = J'r, rr = r'r (columns scaled to unit norm; the form stationary in
    c, so a rounding error in c enters squared); None when a column of J is zero."""
    d = np.sqrt(np.diag(G))
    if not np.all(d > 0):
        return None
    Gs = G / d[:, None] / d[None, :]
    gs = g / d
    c, *_ = np.linalg.lstsq(Gs, gs, rcond=None)      # 7 x 7: the minimum-norm c if singular
    return float(rr - 2.0 * (gs @ c) + c @ (Gs @ c))


def _lm(params, x, y, v, tau, max_iter=30, graded=True):
    """Levenberg-Marquardt on the graded edge model (7 parameters; ``graded=False``: the
    slopes held at their start values, the constant-level step); stops when the line moves
    < 5e-5 px (the bound is ~1e-3 px). -> (p, J'J at p, r'r at p, iterations): the
    normal equations come from the compiled edge_kernel.graded_normal_kernel (no Jacobian
    formed)."""
    p = np.array(params, float)
    lam = 1e-3
    O = _NOT_BLUR if graded else _NOT_BLUR[:4]
    x, y, v, tau = (np.ascontiguousarray(u, float) for u in (x, y, v, tau))
    A, g, cost = graded_normal_kernel(p, x, y, tau, v, True)
    reach = float(np.sqrt(np.max(x * x + y * y))) if x.size else 1.0
    it = 0

    def held(M, g, s4):
        """The step with the blur step fixed at s4."""
        st = np.zeros(7)
        st[4] = s4
        st[O] = np.linalg.solve(M[np.ix_(O, O)], g[O] - M[O, 4] * s4)
        return st
    for it in range(1, max_iter + 1):
        M = A + lam * np.diag(np.diag(A) + 1e-12)
        try:
            if A[4, 4] <= 1e-10 * max(float(np.max(np.diag(A)[1:4])), 1e-300):
                # the model does not depend on the blur here (a step far sharper than a
                # pixel): Marquardt's scaling cannot damp a blur step, so hold the blur
                step = held(M, g, 0.0)
            else:
                F = np.r_[O, 4]
                step = np.zeros(7)
                step[F] = np.linalg.solve(M[np.ix_(F, F)], g[F])
                # a trust region on the blur: at most its own size (or 0.5 px) per step
                lim = max(0.5, p[4])
                if abs(step[4]) > lim:
                    step = held(M, g, float(np.clip(step[4], -lim, lim)))
            if p[4] + step[4] < SIGMA_MIN:          # blur at its bound: hold it there
                step = held(M, g, SIGMA_MIN - p[4])
        except np.linalg.LinAlgError:
            break
        q = p + step
        A2, g2, c2 = graded_normal_kernel(q, x, y, tau, v, True)
        small = abs(step[0]) * reach < 5e-5 and abs(step[1]) < 5e-5
        if c2 <= cost:
            flat = cost - c2 <= 1e-10 * cost
            p, A, g, cost = q, A2, g2, c2
            lam = max(lam / 10, 1e-9)
            if small or flat:
                break
        elif small:            # converged: what is left is rounding in the model
            break
        else:
            lam *= 10
            if lam > 1e8:
                break
    return p, A, cost, it


def fit_edge(img, theta, rho, t0, t1, *, half_width, init_sigma=1.0, reject_sd=4.0,
             max_pixels=None, exclude=(), t_keep=None, t_tol=1.0, reject_rounds=2,
             max_iter=30, init_levels=None, graded=True) -> EdgeFit:
    """Fit the blurred-step edge model to the band |s| <= half_width, t0 <= t <= t1.

    ``exclude``: lines (theta, rho, dist) whose neighbourhood |n . x - rho| < dist is left
    out (the adjacent edges at the corners). ``max_pixels`` caps the pixel count by keeping
    every k-th walking column/row (the information, hence the precision, falls with the
    count kept). ``max_iter=0`` with ``init_sigma=None``: only the blur grid search and the
    linear fit of the levels (a quick start for a later fit). ``graded``: level and contrast
    vary linearly along the edge (graded_edge_model; False: constant, the plain step)."""
    X, Y = _fit_pixels(img.shape, theta, rho, t0, t1, half_width, exclude, t_keep, t_tol, max_pixels,
                       init_sigma)
    if X.size < 20:
        return EdgeFit(False, message="too few pixels in the search band")
    v = img[Y, X].astype(float)
    x, y = X.astype(float), Y.astype(float)
    n, _ = line_frame(theta)
    s = x * n[0] + y * n[1] - rho
    lo_side, hi_side = s < -1.5, s > 1.5
    if lo_side.sum() < 5 or hi_side.sum() < 5:
        return EdgeFit(False, message="search band does not straddle the edge")
    if init_levels is not None:
        b0, c0 = (float(u) for u in init_levels)
    elif init_sigma is not None:
        b0 = float(median(v[lo_side]))
        c0 = float(median(v[hi_side])) - b0
        if c0 == 0:
            return EdgeFit(False, message="no contrast across the edge")
    if init_sigma is None:                  # coarse search of the blur, levels by linear LS
        start = _blur_grid_start(theta, rho, s, x, y, v)
        if start is None:
            return EdgeFit(False, message="too few pixels near the edge")
        init_sigma, b0, c0 = start
        if c0 == 0:
            return EdgeFit(False, message="no contrast across the edge")
    # centre the coordinates (well-conditioned theta/rho), fit, map back
    xc, yc = float(x.mean()), float(y.mean())
    xs, ys = x - xc, y - yc
    if max_iter == 0:                       # start values only: no covariance
        p = np.array([theta, rho, b0, c0, init_sigma], float)
        r = v - edge_model(p, x, y)
        return EdgeFit(True, params=p, rms=float(np.sqrt(r @ r / max(x.size - 5, 1))),
                       n_pixels=int(x.size))
    # tau: the position along the edge (-1 .. 1 over t0 .. t1), fixed per pixel
    _, d0 = line_frame(theta)
    tau = ((x * d0[0] + y * d0[1]) - 0.5 * (t0 + t1)) / max(0.5 * (t1 - t0), 1.0)
    p = np.array([theta, rho - (n[0] * xc + n[1] * yc), b0, c0, init_sigma, 0.0, 0.0], float)
    fit = _RejectingFit(xs, ys, v, tau, max_iter=max_iter, reject_rounds=reject_rounds, reject_sd=reject_sd)

    # the slopes only where the data ask for them (each free slope costs precision in the
    # line's angle: b1 tau is correlated with a rotation's c t phi(s))
    r0 = v - graded_edge_model(p, xs, ys, tau)
    noise0 = max(1.4826 * float(median_abs_deviation(r0)), 0.3)
    if graded:
        graded = level_gradient_significant(p, xs, ys, tau, r0)
    p_start = p.copy()
    p, A, cost, keep, total_it = fit(p, np.ones(x.size, bool), graded)
    if graded and not (abs(p[6]) < abs(p[3]) <= 3.0 * abs(p_start[3]) + 3.0 * noise0):
        # the contrast flips sign along the stretch (|c1| >= |c|) or ran off (a 4-DN edge
        # between two dark pocket walls came back with a 716-DN "contrast"): not one step
        # with a slow gradient; the constant step instead
        graded = False
        p, A, cost, keep, it2 = fit(p_start, np.ones(x.size, bool), False)
        total_it += it2
    m = int(keep.sum())
    cov, s2 = _covariance_in_image(p, A, cost, m, graded, xc, yc)
    ok = bool(np.all(np.isfinite(p)) and p[4] < half_width)
    return EdgeFit(ok, params=p[:5], cov=cov, rms=float(np.sqrt(s2)), n_pixels=m,
                   n_rejected=int(x.size - m), iterations=total_it,
                   message="" if ok else "edge model fit did not converge", slopes=p[5:].copy())


def _fit_pixels(shape, theta, rho, t0, t1, half_width, exclude, t_keep, t_tol, max_pixels, init_sigma):
    """The band's pixels (X, Y) the fit uses: clear of the excluded lines, near the kept
    stations (t_keep, within t_tol), thinned to ``max_pixels`` (the tails first: pixels beyond
    2 blur sd + 1 px carry the levels, little of the position; then, if still too many, every
    k-th column/row along the line). Selected by the compiled band_kernel.fit_pixels_kernel."""
    walk_x, walk, centre, offs, n, d = _band_walk(theta, rho, t0, t1, half_width, shape)
    ex = np.array([(np.cos(eth), np.sin(eth), erho, dist) for eth, erho, dist in exclude], float).reshape(-1, 4)
    tk = np.asarray(t_keep if t_keep is not None else (), float)
    ec, es, er, ed = (np.ascontiguousarray(ex[:, k]) for k in range(4))
    X, Y = fit_pixels_kernel(walk_x, walk, centre, offs, float(n[0]), float(n[1]), float(d[0]), float(d[1]),
                             float(rho), float(half_width), float(t0), float(t1), shape[1], shape[0],
                             ec, es, er, ed, tk, float(t_tol),
                             -1 if max_pixels is None else int(max_pixels), 2.0 * (init_sigma or 1.0) + 1.0)
    return X, Y


def _blur_grid_start(theta, rho, s, x, y, v):
    """(blur sd, level, contrast) of the best of a coarse blur grid, levels by linear least
    squares; None when no grid value has pixels enough. Each candidate is judged on its own
    band (|s| <= 3 sd + 2 px) by the mean squared residual: a neighbouring edge outside a
    sharp edge's band does not pull it wider."""
    best = None
    for sg in (SIGMA_MIN, 0.8, 2.0):
        inb = np.abs(s) <= 3.0 * sg + 2.0
        if inb.sum() < 20:
            continue
        E = edge_model((theta, rho, 0.0, 1.0, sg), x[inb], y[inb])
        vi = v[inb]
        coef = _level_contrast(E, vi)
        rr = vi - (coef[0] + coef[1] * E)
        score = (rr @ rr) / inb.sum()
        if best is None or score < best[0]:
            best = (score, sg, coef)
    if best is None:
        return None
    _, sg, (b0, c0) = best
    return sg, b0, c0


def _level_contrast(E, v):
    """(b, c) of the least-squares v ~ b + c E: the 2 x 2 normal equations about the means
    (lstsq's minimum-norm answer when E is constant)."""
    Em, vm = float(E.mean()), float(v.mean())
    dE = E - Em
    sxx = float(dE @ dE)
    if not sxx > 1e-12 * max(float(E @ E), 1e-300):
        coef, *_ = np.linalg.lstsq(np.c_[np.ones_like(E), E], v, rcond=None)
        return coef
    c = float(dE @ (v - vm)) / sxx
    return np.array([vm - c * Em, c])


class _RejectingFit:
    """LM fits of the (graded) edge model with gross-residual rejection between them."""

    def __init__(self, xs, ys, v, tau, *, max_iter, reject_rounds, reject_sd):
        self.xs, self.ys, self.v, self.tau = xs, ys, v, tau
        self.max_iter, self.reject_rounds, self.reject_sd = max_iter, reject_rounds, reject_sd

    def __call__(self, p, keep, with_slopes):
        xs, ys, v, tau = self.xs, self.ys, self.v, self.tau
        its = 0
        for k in range(max(1, self.reject_rounds)):
            p, A, cost, it = _lm(p, xs[keep], ys[keep], v[keep], tau[keep], max_iter=self.max_iter,
                                    graded=with_slopes)
            its += it
            if k == self.reject_rounds - 1:
                break
            res_all = v - graded_edge_model(p, xs, ys, tau)
            scale = max(1.4826 * median(np.abs(res_all[keep])), 0.3)
            new = np.abs(res_all) <= self.reject_sd * scale
            if np.array_equal(new, keep) or new.sum() < 20:
                break
            keep = new
        return p, A, cost, keep, its


def _covariance_in_image(p, A, cost, m: int, graded: bool, xc: float, yc: float):
    """The fit's covariance (5, 5) of line, levels and blur (slopes marginalised) in image
    coordinates, and the residual variance; maps ``p``'s rho back from the centred frame in
    place."""
    F = np.arange(7) if graded else np.arange(5)
    dof = max(m - F.size, 1)
    s2 = float(cost) / dof
    cov = np.zeros((7, 7))
    try:
        cov[np.ix_(F, F)] = np.linalg.inv(A[np.ix_(F, F)]) * s2
    except np.linalg.LinAlgError:
        cov[:] = np.nan
    th = p[0]
    drho_dth = -np.sin(th) * xc + np.cos(th) * yc
    Tm = np.eye(7)
    Tm[1, 0] = drho_dth
    p[1] = p[1] + np.cos(th) * xc + np.sin(th) * yc
    return (Tm @ cov @ Tm.T)[:5, :5], s2


