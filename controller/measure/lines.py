"""One image line of a measurement: the caliper search and the fine fit of the blurred-step
model along it (fit_line), its corner with another line (propagate_corner), and the
extent endpoint where no corner is available (extent_endpoint, extent_bias_px)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.measure.fit import EdgeFit, caliper_points, fit_edge, intersect, line_frame, line_from_points, robust_line
from controller.measure.targets import MeasureOptions


@dataclass
class Line:
    p: np.ndarray
    q: np.ndarray
    fit: EdgeFit | None = None
    reason: str = ""
    valid_fraction: float = 0.0
    n_points: int = 0
    saturated: bool = False
    noise_grad: float = 0.0       # robust sd of the caliper profile derivative (pass 1)
    cal_width: int = 3            # caliper width of pass 1 (px): 3, or wide for a low-contrast edge
    cal_smooth: float = 0.0       # profile smoothing of pass 1 (px; > 0 for a noisy edge)
    hw: float = 0.0               # half width of the fitted band (px)
    t_fit: tuple[float, float] = (0.0, 0.0)       # arc range of the fit on t_frame
    t_frame: tuple[float, float] = (0.0, 0.0)     # (theta, rho) of the line the range is on
    stations: tuple[np.ndarray, np.ndarray] | None = None   # fine pass: (station t, strong)


def fit_line(img, line: Line, opt: MeasureOptions, t_lim=None, init=None, exclude=()):
    """Find the edge near the segment line.p -> line.q; t_lim = (t0, t1) restricts the range."""
    if init is None:
        th, rho = line_from_points(line.p, line.q)
    else:
        th, rho = init
    _, d = line_frame(th)
    tp, tq = float(d @ line.p), float(d @ line.q)
    L = tq - tp
    if L < 6:
        line.reason = "predicted segment shorter than 6 px"
        return
    sr, mb = opt.search_px, opt.max_blur_px
    if t_lim is None:
        m = min(sr + 2 * mb + 2, 0.3 * L)
        t0, t1 = tp + m, tq - m
    else:
        t0, t1 = t_lim
    if init is None:
        _coarse_fit(img, line, opt, th, rho, t0, t1)
    else:
        _fine_fit(img, line, opt, th, rho, t0, t1, init, exclude)


def _coarse_fit(img, line: Line, opt: MeasureOptions, th, rho, t0, t1) -> None:
    """Pass 1: caliper points near the predicted segment (a wide caliper for a low-contrast
    edge), a robust line through them, then a joint fit on a sample of the band: the line,
    levels and blur that start the fine fit."""
    sr, mb = opt.search_px, opt.max_blur_px
    # the detectors in turn until one sees the edge along enough of it: the 3-px caliper; for
    # a noisy edge the same profiles smoothed across the line (opt.caliper_smooth_px) before they
    # are differentiated; for a low-contrast edge (two faces of similar shade) profiles averaged
    # over a longer stretch (noise falls as 1/sqrt(width)), unsmoothed, then smoothed
    w = opt.wide_caliper_px
    ladder = [(3, 0.0), (3, opt.caliper_smooth_px), (w, 0.0), (w, opt.caliper_smooth_px)]
    cal = None
    for width, smooth in ladder:
        if (width > 3 and (t1 - t0) <= 8 * w) or (smooth > 0 and opt.caliper_smooth_px <= 0):
            continue
        cal = caliper_points(img, th, rho, t0, t1, half_range=sr + 3 * mb + 2,
                             spacing=(min(max(2.0, (t1 - t0) / 60), max(1.0, (t1 - t0) / 6)) if width == 3
                                      else max(float(width), (t1 - t0) / 60)),
                             max_stations=60, width=width, smooth_px=smooth)
        line.cal_width, line.cal_smooth = width, smooth
        if cal.valid.mean() >= opt.min_valid_fraction:
            break
    assert cal is not None                      # the 3-px, unsmoothed caliper always runs
    line.valid_fraction = float(cal.valid.mean())
    line.noise_grad = cal.noise_grad
    line.n_points = int(cal.valid.sum())
    if line.valid_fraction < opt.min_valid_fraction:
        line.reason = (f"no edge found near the predicted segment ({line.n_points} of "
                       f"{cal.valid.size} caliper stations)")
        return
    rl = robust_line(cal.points, ref_theta=th)
    if rl is None:
        line.reason = "too few edge points for a line"
        return
    pred_frame = (th, rho)
    th, rho = rl[0], rl[1]
    # the range and the stations in the fitted line's own arc positions (t_in_frame)
    t0, t1 = t_in_frame((t0, t1), pred_frame, (th, rho))
    tv = np.sort(t_positions(cal.stations_t[cal.valid][rl[2]], pred_frame, (th, rho)))
    spacing = float(np.median(np.diff(cal.stations_t))) if cal.stations_t.size > 1 else 1.0
    f = fit_edge(img, th, rho, t0, t1, half_width=3 * mb + 2, init_sigma=None,
                 max_pixels=1500, t_keep=tv, t_tol=0.75 * spacing, reject_rounds=1, max_iter=0)
    if not f.ok:
        line.reason = f.message
        return
    # coarse fit (a sample of the band): line, levels and blur to start the fine fit
    line.fit, line.hw, line.t_fit = f, 3 * mb + 2, (t0, t1)
    line.t_frame = (th, rho)


def _fine_fit(img, line: Line, opt: MeasureOptions, th, rho, t0, t1, init, exclude) -> None:
    """Pass 2: from the coarse fit, the stations clear of the corners where the edge response
    is present, then the joint model fit on the band (refitted on a narrower band when the
    blur came out smaller than its start value)."""
    assert line.fit is not None       # a fine pass (init given) starts from the coarse fit
    init_sigma = line.fit.params[4]
    c = line.fit.params[3]
    # stations clear of the corners (the adjacent edges bend the profile there)
    cm = min(4.0 * max(init_sigma, 0.5) + 3.0, 0.2 * (t1 - t0))
    w0, sm0 = line.cal_width, line.cal_smooth
    w = max(5, w0)
    if sm0 > 0 or w0 > 3:
        # pass 1 needed a more sensitive detector (a noisy or a faint edge): smooth the
        # profiles as much as the edge is blurred (the matched filter), the gradient noise
        # then estimated on these profiles away from the edge response
        sm = max(sm0, min(float(init_sigma), 3.0), opt.caliper_smooth_px)
        tail = 2.5 * math.sqrt(init_sigma ** 2 + sm ** 2 + 0.25) + 1.0
        cal = caliper_points(img, th, rho, t0 + cm, t1 - cm, half_range=tail + 4.0,
                             spacing=max(2.0, w / 2, (t1 - t0) / 80), max_stations=80, width=w,
                             smooth_px=sm, noise_beyond_px=tail)
        gn = cal.noise_grad
    else:
        sm = 0.0
        gn = np.sqrt(w0 / w) * line.noise_grad          # the gradient noise at width w
        cal = caliper_points(img, th, rho, t0 + cm, t1 - cm, half_range=3 * init_sigma + 3,
                             spacing=max(2.0, w / 2, (t1 - t0) / 80), max_stations=80, width=w,
                             noise_grad=gn)
    expected = abs(c) / (np.sqrt(2 * np.pi) * np.sqrt(init_sigma ** 2 + 0.25 + sm ** 2))
    # present: 40 % of the expected gradient and 4 sd of the (width-w) gradient noise
    strong = cal.strength > max(0.4 * expected, 4.0 * gn)
    if strong.mean() < opt.min_valid_fraction:
        line.reason = f"edge response only along {strong.mean():.0%} of the edge"
        line.fit = None
        return
    tv, spacing = cal.stations_t[strong], float(np.median(np.diff(cal.stations_t)))
    line.stations = (cal.stations_t, strong)
    hw = 3.5 * max(init_sigma, 0.3) + 2.0
    f = fit_edge(img, th, rho, t0, t1, half_width=hw, init_sigma=init_sigma,
                 max_pixels=opt.max_pixels_per_edge, exclude=exclude, t_keep=tv, t_tol=0.75 * spacing,
                 init_levels=None if init is None else (line.fit.params[2], line.fit.params[3]),
                 graded=opt.graded_levels)
    if f.ok and 3.5 * max(f.params[4], 0.3) + 2.0 < hw - 1.0:
        # the blur came out smaller than the start value: refit on the narrower band, so a
        # neighbouring edge the wide band reached cannot pull the line
        hw = 3.5 * max(f.params[4], 0.3) + 2.0
        f = fit_edge(img, f.params[0], f.params[1], t0, t1, half_width=hw, init_sigma=f.params[4],
                     max_pixels=opt.max_pixels_per_edge, exclude=exclude, t_keep=tv, t_tol=0.75 * spacing,
                     init_levels=(f.params[2], f.params[3]), graded=opt.graded_levels)
    if not f.ok:
        # the fine fit failed: the coarse start (no covariance) is no measurement either
        line.reason, line.fit = f.message, None
        return
    line.fit = f
    line.hw = hw
    line.t_fit = (t0, t1)
    line.t_frame = (th, rho)


def t_positions(ts, frame, new_frame) -> np.ndarray:
    """Arc positions ts (n,) on the line ``frame`` of the points there, on ``new_frame``."""
    n0, d0 = line_frame(frame[0])
    _, d1 = line_frame(new_frame[0])
    return float(frame[1]) * float(d1 @ n0) + np.asarray(ts, float) * float(d1 @ d0)


def t_in_frame(t_lim, frame, new_frame):
    """Arc positions (t0, t1) along the line ``frame`` = (theta, rho) of the same two points
    projected on the line ``new_frame``. The arc position is measured from the image origin's
    foot point, so a line refitted at a slightly different angle shifts it by |x| dtheta:
    80 px at x ~ 1600 px for a 0.05 rad change, more than a short edge's length (a short
    adjacent edge near the image border was then searched for away from itself)."""
    n0, d0 = line_frame(frame[0])
    _, d1 = line_frame(new_frame[0])
    a, b = (float(d1 @ (frame[1] * n0 + t * d0)) for t in t_lim)
    return (min(a, b), max(a, b))


def misfit_inflation(rms: float, fitted_rms, max_ratio: float) -> float:
    """The factor on a corner's covariance for an adjacent line whose fit is not one step:
    (rms / reference)^2 where its residual ``rms`` exceeds ``max_ratio`` (MeasureOptions.
    max_corner_rms_ratio) x the reference, the median residual ``fitted_rms`` of the image's
    fitted lines (at least 0.5 DN), else 1. The fit's covariance takes its residual for white
    noise; a misfit is structured along the stretch (another edge in the band), and the corner
    is off by far more: the stepped block's e1 far corner on a 77-px stretch of e2 with the
    riser's front edge e6 beside it (truth run, part 1153): residual 6-10 DN against 1.3-1.5 on
    the other lines, the corner 0.5-2 px off with a stated sd of 0.03-0.07 px (issue 13).
    Inflated, such a corner loses to a better one at the same endpoint, fails the precision
    check, or states a length sd the decision's imprecise-reading guard refuses."""
    finite = [float(r) for r in fitted_rms if np.isfinite(r)]
    ref = max(float(np.median(finite)) if finite else 0.0, 0.5)
    ratio = float(rms) / ref if np.isfinite(rms) else math.inf
    return ratio ** 2 if ratio > max_ratio else 1.0


def propagate_corner(l1: EdgeFit, l2: EdgeFit):
    """Corner point and its 2x2 covariance from two line fits (first-order)."""
    a = np.array([l1.params[0], l1.params[1], l2.params[0], l2.params[1]])
    def f(v):
        return intersect((v[0], v[1]), (v[2], v[3]))[0]
    P = f(a)
    J = np.zeros((2, 4))
    for i in range(4):
        h = 1e-7 if i in (0, 2) else 1e-5
        e = np.zeros(4)
        e[i] = h
        J[:, i] = (f(a + e) - f(a - e)) / (2 * h)
    C = np.zeros((4, 4))
    C[:2, :2] = l1.cov[:2, :2]
    C[2:, 2:] = l2.cov[:2, :2]
    return P, J @ C @ J.T, J


def response_near(adj: Line, fi: EdgeFit, end_valid_fraction: float) -> bool:
    """Whether the adjacent edge ``adj`` has edge response next to its corner with the line of
    fit ``fi``: of its fine-pass stations, the 10 % nearest the corner (at least 3) must be
    at least ``end_valid_fraction`` strong, the test an entity's own endpoints get
    (edges._check_occlusion). An adjacent edge seen only away from the corner gives a corner
    by extrapolation from where it was seen, and the edge there need not be the one that
    reaches the corner: the stepped block's riser, seen edge-on from above, is a 1-px dark
    sliver between two faces of one shade along most of the top face's edge and a
    silhouette only near its ends; the step fitted to the sliver missed the silhouette next
    to the corner and put the corner 1.8 px beyond it. No fine pass yet (no stations): True."""
    st, fj = adj.stations, adj.fit
    if st is None or st[0].size < 6 or fj is None:
        return True
    ts, strong = st
    P = intersect((fi.params[0], fi.params[1]), (fj.params[0], fj.params[1]))[0]
    if not np.all(np.isfinite(P)):
        return True
    tP = float(line_frame(adj.t_frame[0])[1] @ P)          # the stations' arc positions are on t_frame
    near = np.argsort(np.abs(ts - tP))[:max(3, int(0.1 * ts.size))]
    return bool(strong[near].mean() >= end_valid_fraction)


def extent_endpoint(img, fit: EdgeFit, t_pred, sign, opt, off_deg: float | None = None):
    """Where the edge response along the fitted line falls to half its plateau, near t_pred,
    and its covariance: ``(P (2,), C (2, 2))``, or ``(None, None)`` when no end is found.
    sign=+1: the edge lies at t < t_end (endpoint 2); -1: at t > t_end (endpoint 1).

    C (extent_covariance): across the line, the fitted line's own variance at P; along it,
    the response's noise over its slope at the crossing, widened by every other half-contrast
    crossing nearby (noise that makes the response cross half its plateau again leaves the
    end ambiguous by that much). At 15-20 % noise the extent end was found up to 0.8-1.6 px
    off and reported ok with no uncertainty (issue 19)."""
    from scipy import ndimage
    th, rho, _, c, sg = fit.params
    n, d = line_frame(th)
    h = 2.0 * max(sg, 0.5) + 1.0
    R = opt.search_px + 3 * opt.max_blur_px + 4
    ts = np.arange(t_pred - R, t_pred + R + 0.01, 0.25)
    base = rho * n + ts[:, None] * d
    ws = np.array([-1.0, 0.0, 1.0])
    def sample(off):
        P = base[:, None, :] + off * n + ws[None, :, None] * n * 0.5
        return ndimage.map_coordinates(img, [P[..., 1].ravel(), P[..., 0].ravel()], order=1, output=np.float64,
                                       mode="nearest").reshape(P.shape[:2]).mean(1)
    g = (sample(+h) - sample(-h)) * np.sign(c)
    full = abs(c) * (2 * _ndtr(h / max(sg, 1e-3)) - 1)
    inside = g >= 0.5 * full
    if sign > 0:
        idx = np.nonzero(~inside & (ts > ts[0] + 1))[0]
        idx = idx[idx > 0]
        k = idx[0] if idx.size else None
        if k is None or not inside[k - 1]:
            return None, None
        i0, i1 = k - 1, k
    else:
        idx = np.nonzero(~inside[:-1] & inside[1:])[0]
        if not idx.size:
            return None, None
        i0, i1 = idx[-1], idx[-1] + 1
    g0, g1 = g[i0] - 0.5 * full, g[i1] - 0.5 * full
    tt = ts[i0] + (ts[i1] - ts[i0]) * g0 / (g0 - g1) if g0 != g1 else ts[i0]
    P = rho * n + tt * d
    return P, extent_covariance(fit, P, ts, g, full, tt, sign, h, off_deg)


def extent_covariance(fit: EdgeFit, P, ts, g, full, tt, sign, h, off_deg) -> np.ndarray:
    """2x2 covariance of an extent endpoint P at arc position tt (see extent_endpoint).

    Along the line: sd = sd_g / slope, with sd_g the response's noise (robust, from
    differences 2 px apart on the plateau inside the edge, clear of the end) and the slope
    of the blurred end full / (sqrt(2 pi) sigma_t), sigma_t^2 = blur^2 + 1/12 (pixel) + 1/6
    (bilinear sampling) + (2 h tan(off))^2 / 12 (the two sample lines cross an end ``off`` from square 2 h tan(off) apart); at least
    half the spread of the half-contrast crossings within 3 sigma_t + 1 px. Across: the fit's
    (theta, rho) covariance at P."""
    th, sg = float(fit.params[0]), float(fit.params[4])
    n, d = line_frame(th)
    tan_off = math.tan(math.radians(off_deg)) if off_deg else 0.0
    sig_t = math.sqrt(sg * sg + 1.0 / 12.0 + 1.0 / 6.0 + (2.0 * h * tan_off) ** 2 / 12.0)
    # plateau: inside the edge, farther than 3 sigma_t + 1 px from the end
    plateau = (ts - tt) * sign < -(3.0 * sig_t + 1.0)
    gp = g[plateau]
    lag = 8                                              # 2 px at 0.25 px: nearly independent
    if gp.size > lag + 4:
        dg = gp[lag:] - gp[:-lag]
        sd_g = 1.4826 * float(np.median(np.abs(dg - np.median(dg)))) / math.sqrt(2.0)
    else:
        sd_g = math.inf
    slope = full / (math.sqrt(2.0 * math.pi) * sig_t)
    sd_t = EXTENT_SD_FACTOR * sd_g / max(slope, 1e-12)
    near = np.abs(ts - tt) <= 3.0 * sig_t + 1.0
    gg = g[near] - 0.5 * full
    cross = np.nonzero(np.sign(gg[:-1]) * np.sign(gg[1:]) < 0)[0]
    if cross.size > 1:
        tc = ts[near][cross]
        sd_t = max(sd_t, 0.5 * float(tc.max() - tc.min()))
    J = np.array([float(d @ np.asarray(P, float)), -1.0])    # d(n . P - rho) / d(theta, rho)
    C2 = np.asarray(fit.cov, float)[:2, :2]
    var_n = float(J @ C2 @ J) if np.all(np.isfinite(C2)) else math.inf
    return sd_t ** 2 * np.outer(d, d) + var_n * np.outer(n, n)


def extent_bias_px(img, fit: EdgeFit, P, sign, off_deg) -> tuple[float, float]:
    """Bound on the extent endpoint's bias (px) at a corner ``off_deg`` from square, and the
    step beyond the end relative to the entity's contrast. The extent samples the image at
    +-h across the line (h = 2 blur + 1 px, extent_endpoint): past an adjacent edge that is
    not square to the line, the two samples leave the entity's faces h tan(off) apart in t,
    and the response crosses half its contrast up to that far from the corner. A region beyond
    the end that differs from the entity's faces by r times the entity's contrast c spreads
    its blurred step (sd sigma_e = sqrt(blur^2 + 1/12)) over the response wherever it exceeds
    c / 2, up to sigma_e Phi^-1(1 - 1 / (2 r)) further. So

        bias <= tan(off) (h + sigma_e max(0, Phi^-1(1 - 1 / (2 r)))).

    (floor_right on the pocket block, 10 DN against a 95-DN region beyond, 8 deg off square:
    0.6 px measured, 0.41 px by this bound; a 12-deg corner between faces of one contrast:
    0.42 px.) sign as in extent_endpoint (+1: the edge lies at t < t_end)."""
    from scipy import ndimage
    from scipy.special import ndtri
    th, rho, lo, c, sg = (float(v) for v in fit.params)
    n, d = line_frame(th)
    h = 2.0 * max(sg, 0.5) + 1.0
    us = np.arange(3.0, 7.01, 1.0) + 2.0 * max(sg, 0.5)
    pts = (np.asarray(P, float)[None, None, :] + sign * us[:, None, None] * d
           + np.array([-h, 0.0, h])[None, :, None] * n)                     # (5, 3, 2)
    v = ndimage.map_coordinates(img, [pts[..., 1].ravel(), pts[..., 0].ravel()], order=1,
                                output=np.float64, mode="nearest")
    ratio = float(np.max(np.minimum(np.abs(v - lo), np.abs(v - lo - c))) / max(abs(c), 1e-9))
    sig_e = math.sqrt(sg * sg + 1.0 / 12.0)
    z = float(ndtri(1.0 - 1.0 / (2.0 * ratio))) if ratio > 0.5 else 0.0
    return math.tan(math.radians(off_deg)) * (h + sig_e * max(z, 0.0)), ratio


# the first-order sd above is short of the errors a Monte Carlo of extent ends finds (square
# ends, 2-15 % noise, blur 0.7-1.5 px: RMS z 1.3-1.5 without it); with this factor, measured
# there, fresh draws give RMS z 0.83-0.96 (conservative, 0.5, at low noise and 1 px blur;
# tests/unit/test_measure_extent.py checks it is not understated)
EXTENT_SD_FACTOR = 1.4


def _ndtr(x):
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))
