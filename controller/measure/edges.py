"""Sub-pixel measurement of line entities in an image: a pure function of image + expectations.

``measure_edges(image, targets, K, cam_T_part)`` -> {entity name: EntityMeasurement}.

For each entity (an :class:`EdgeTarget`: its predicted image segment from the planned pose
and the intrinsics, the CAD line in the part frame, and optionally the predicted far ends of
the adjacent edges leaving each endpoint):

1. a caliper search across the predicted segment (controller/measure/fit.py) finds coarse
   edge points, a robust line through them rejects neighbouring edges and texture;
2. the pixel-integrated blurred-step model is fitted to the raw pixels of a band around the
   line (line, levels and blur jointly): no resampling, so no interpolation bias;
3. each endpoint is the intersection with the fitted adjacent edge (a corner), or, with no
   adjacent edge given, the point where the edge response falls to half its contrast
   along the line (``extent``: unbiased at right-angle corners only);
4. the length in pixels, and in mm by back-projecting both endpoints at the planned pose
   onto the entity's CAD line (closest point of the CAD line to each viewing ray);
5. checks: edge found, contrast and SNR, saturation, endpoints inside the image away from
   the border, edge response present near both endpoints (else occluded). A failed check
   gives ``ok=False`` and a reason, never a number.

The quality record (``EntityMeasurement.quality``) holds the endpoints (px), the fit's own
covariance-propagated sd of endpoints and length, contrast, blur, residual, counts and
flags. Everything is JSON-serialisable.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.measure.fit import (EdgeFit, caliper_points, fit_edge, intersect, line_frame,
                                    line_from_points, robust_line)
from controller.measure.records import EntityMeasurement


class MeasureInputError(ValueError):
    """The image or the targets cannot be measured at all (wrong shape, dtype, empty)."""


@dataclass(frozen=True)
class EdgeTarget:
    """What the plan expects to see. Pixel coordinates (x = column, y = row), OpenCV centres.

    adjacent1_px / adjacent2_px: a predicted point on the adjacent edge that leaves endpoint
    1 / 2 (e.g. that edge's other end); the endpoint is then found as a corner.
    cad_a / cad_b: the entity's endpoints in the part frame (mm), for the length in mm.
    corners1_px / corners2_px: further candidate adjacent edges at endpoint 1 / 2 (their far
    points), e.g. the CAD's visible feature edges (controller/measure/corners.py). Every
    candidate found in the image gives a corner; the best-conditioned one is the endpoint,
    and two or more must agree. With candidates given but none found, the endpoint falls
    back to the extent model, trusted only at a near-right corner in the image
    (``off_square_deg`` when the CAD gives it, else the candidates' predicted directions).
    """
    name: str
    p1_px: tuple
    p2_px: tuple
    cad_a: tuple | None = None
    cad_b: tuple | None = None
    adjacent1_px: tuple | None = None
    adjacent2_px: tuple | None = None
    corners1_px: tuple = ()
    corners2_px: tuple = ()
    off_square_deg: tuple = (None, None)   # per endpoint, from the CAD: the visible adjacent
    #   edges' largest deviation from a right angle in the image (None: not known)

    def candidates(self, k: int) -> list:
        """Far points of every candidate adjacent edge at endpoint k (1 or 2)."""
        first = self.adjacent1_px if k == 1 else self.adjacent2_px
        more = self.corners1_px if k == 1 else self.corners2_px
        return ([first] if first is not None else []) + [c for c in more if c is not None]


@dataclass(frozen=True)
class MeasureOptions:
    search_px: float = 4.0            # how far the prediction may be off (px)
    max_blur_px: float = 3.0          # largest blur sd expected (px)
    border_px: float = 2.0            # endpoints closer than this (plus 2 blur sd) to the border fail
    min_snr: float = 5.0              # contrast / residual sd
    min_contrast_dn: float = 4.0
    min_valid_fraction: float = 0.4   # of caliper stations with a significant edge
    end_valid_fraction: float = 0.5   # of stations in the last 10 % at each end (else occluded)
    max_pixels_per_edge: int | None = 6000   # per edge in the fine fit (tails thinned first)
    saturated_fraction: float = 0.05  # of band pixels at the top code (or at 0) -> failed
    bits: int | None = None           # sensor bit depth for the saturation check (None: from dtype)
    wide_caliper_px: int = 15         # caliper width (px along the edge) for low-contrast retries
    min_corner_sin: float = 0.14      # adjacent edges closer than ~8 deg to the entity give no corner
    corner_agree_px: float = 0.3      # two corners of one endpoint must agree within this (+ 3 sd)
    extent_right_deg: float = 12.0    # extent fall-back trusted only within this of a right corner
    max_extent_bias_px: float = 0.25  # ... and where its bias bound (extent_bias_px) is below this
    max_endpoint_sd_px: float = 0.3   # a corner less certain than this (fit covariance) fails
    min_corner_leverage_px: float = 12.0   # predicted length x sin(angle) of an adjacent edge for a corner
    graded_levels: bool = True        # levels and contrast vary linearly along the edge (head-light
    #                                   shading gradients); False: one constant step per edge


# ------------------------------------------------------------------------------ helpers

def _check_image(image, expected_shape=None) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise MeasureInputError(f"image: expected a numpy array, got {type(image).__name__}")
    if image.size == 0:
        raise MeasureInputError("image: empty frame (size 0)")
    if image.ndim == 3 and image.shape[2] in (3, 4):
        image = image[..., :3].mean(axis=2)
    if image.ndim != 2:
        raise MeasureInputError(f"image: expected (H, W) grey or (H, W, 3) colour, got shape {image.shape}")
    if not (np.issubdtype(image.dtype, np.integer) or np.issubdtype(image.dtype, np.floating)):
        raise MeasureInputError(f"image: unsupported dtype {image.dtype} (uint8, uint16 or float)")
    if expected_shape is not None and tuple(image.shape) != tuple(expected_shape):
        raise MeasureInputError(f"image: size {image.shape[1]} x {image.shape[0]} does not match the "
                                f"camera's {expected_shape[1]} x {expected_shape[0]}")
    if np.issubdtype(image.dtype, np.floating) and not np.all(np.isfinite(image)):
        raise MeasureInputError("image: contains NaN or infinite values")
    return image


def _top_code(image, bits):
    if bits is not None:
        return float((1 << bits) - 1)
    if image.dtype == np.uint8:
        return 255.0
    if image.dtype == np.uint16:
        return float(image.max()) if image.max() > 4095 else 4095.0
    return float("inf")


@dataclass
class _Line:
    p: np.ndarray
    q: np.ndarray
    fit: EdgeFit | None = None
    reason: str = ""
    valid_fraction: float = 0.0
    n_points: int = 0
    saturated: bool = False
    noise_grad: float = 0.0       # robust sd of the caliper profile derivative (pass 1)


def _fit_line(img, line: _Line, opt: MeasureOptions, t_lim=None, init=None, exclude=()):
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
        cal = caliper_points(img, th, rho, t0, t1, half_range=sr + 3 * mb + 2,
                             spacing=min(max(2.0, (t1 - t0) / 60), max(1.0, (t1 - t0) / 6)), max_stations=60)
        if cal.valid.mean() < opt.min_valid_fraction and (t1 - t0) > 8 * opt.wide_caliper_px:
            # a low-contrast edge (two faces of similar shade): average the profiles over a
            # longer stretch of the edge; its noise falls as 1/sqrt(width)
            w = opt.wide_caliper_px
            cal = caliper_points(img, th, rho, t0, t1, half_range=sr + 3 * mb + 2,
                                 spacing=max(float(w), (t1 - t0) / 60), max_stations=60, width=w)
        line.cal_width = 3 if cal.valid.mean() >= opt.min_valid_fraction or (t1 - t0) <= 8 * opt.wide_caliper_px \
            else opt.wide_caliper_px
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
        return
    else:
        init_sigma = line.fit.params[4]
        c = line.fit.params[3]
        # stations clear of the corners (the adjacent edges bend the profile there)
        cm = min(4.0 * max(init_sigma, 0.5) + 3.0, 0.2 * (t1 - t0))
        w0 = getattr(line, "cal_width", 3)
        w = max(5, w0)
        gn = np.sqrt(w0 / w) * line.noise_grad          # the gradient noise at width w
        cal = caliper_points(img, th, rho, t0 + cm, t1 - cm, half_range=3 * init_sigma + 3,
                             spacing=max(2.0, w / 2, (t1 - t0) / 80), max_stations=80, width=w,
                             noise_grad=gn)
        expected = abs(c) / (np.sqrt(2 * np.pi) * np.sqrt(init_sigma ** 2 + 0.25))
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


def _propagate_corner(l1: EdgeFit, l2: EdgeFit):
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


def _extent_endpoint(img, fit: EdgeFit, t_pred, sign, opt):
    """Where the edge response along the fitted line falls to half its plateau, near t_pred.
    sign=+1: the edge lies at t < t_end (endpoint 2); -1: at t > t_end (endpoint 1)."""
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
            return None
        i0, i1 = k - 1, k
    else:
        idx = np.nonzero(~inside[:-1] & inside[1:])[0]
        if not idx.size:
            return None
        i0, i1 = idx[-1], idx[-1] + 1
    g0, g1 = g[i0] - 0.5 * full, g[i1] - 0.5 * full
    tt = ts[i0] + (ts[i1] - ts[i0]) * g0 / (g0 - g1) if g0 != g1 else ts[i0]
    return rho * n + tt * d


def extent_bias_px(img, fit: EdgeFit, P, sign, off_deg) -> tuple[float, float]:
    """Bound on the extent endpoint's bias (px) at a corner ``off_deg`` from square, and the
    step beyond the end relative to the entity's contrast. The extent samples the image at
    +-h across the line (h = 2 blur + 1 px, _extent_endpoint): past an adjacent edge that is
    not square to the line, the two samples leave the entity's faces h tan(off) apart in t,
    and the response crosses half its contrast up to that far from the corner. A region beyond
    the end that differs from the entity's faces by r times the entity's contrast c spreads
    its blurred step (sd sigma_e = sqrt(blur^2 + 1/12)) over the response wherever it exceeds
    c / 2, up to sigma_e Phi^-1(1 - 1 / (2 r)) further. So

        bias <= tan(off) (h + sigma_e max(0, Phi^-1(1 - 1 / (2 r)))).

    (floor_right on the pocket block, 10 DN against a 95-DN region beyond, 8 deg off square:
    0.6 px measured, 0.41 px by this bound; a 12-deg corner between faces of one contrast:
    0.42 px.) sign as in _extent_endpoint (+1: the edge lies at t < t_end)."""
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


def _ndtr(x):
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


def back_project_to_line(uv, K, cam_T_part, A, B):
    """Closest point of the CAD line AB (part mm) to the viewing ray of pixel uv.

    Returns (X (3,) on the line, distance from the ray (mm))."""
    K = np.asarray(K, float)
    T = np.asarray(cam_T_part, float)
    R, t = T[:3, :3], T[:3, 3]
    o = -R.T @ t                                        # camera centre in the part frame
    r = R.T @ np.linalg.solve(K, np.array([uv[0], uv[1], 1.0]))
    r = r / np.linalg.norm(r)
    A, B = np.asarray(A, float), np.asarray(B, float)
    u = B - A
    w0 = A - o
    a, b, c = u @ u, u @ r, r @ r
    dd, e = u @ w0, r @ w0
    den = a * c - b * b
    if abs(den) < 1e-12 * a * c:
        return None, np.inf
    s = (b * e - c * dd) / den
    tr = (a * e - b * dd) / den
    X = A + s * u
    return X, float(np.linalg.norm(X - (o + tr * r)))


# ------------------------------------------------------------------------------- driver

def measure_edges(image, targets, K=None, cam_T_part=None, *, options: MeasureOptions | None = None,
                  expected_shape=None) -> dict[str, EntityMeasurement]:
    """Measure every target in ``image``.

    image: (H, W) uint8/uint16/float (or (H, W, 3), averaged to grey).
    targets: sequence of :class:`EdgeTarget`.
    K: 3x3 intrinsics, cam_T_part: the planned pose (4x4) -- both needed for length_mm.
    Raises :class:`MeasureInputError` for an unusable image (wrong shape, dtype, empty);
    everything else is a per-entity failed record.
    """
    opt = options or MeasureOptions()
    img0 = _check_image(image, expected_shape)
    # work on the image as it is (no whole-frame float copy); samples are converted
    img = img0 if img0.dtype in (np.uint8, np.uint16, np.float32, np.float64) else img0.astype(np.float64)
    H, W = img.shape
    top = _top_code(img0, opt.bits)
    out: dict[str, EntityMeasurement] = {}
    lo_v, hi_v = float(img.min()), float(img.max())
    if hi_v - lo_v <= 0:
        what = "black" if hi_v <= 0 else ("saturated" if hi_v >= top else "uniform")
        for tg in targets:
            out[tg.name] = EntityMeasurement.failed(f"{what} frame: no edges", entity=tg.name)
        return out

    # ---- collect lines: entity lines, and adjacent edges (shared with entity lines when collinear)
    lines: list[_Line] = []
    ent_line: dict[str, int] = {}
    adj_line: dict[tuple[str, int], int] = {}

    def find_collinear(p, q):
        for i, ln in enumerate(lines):
            th, rho = line_from_points(ln.p, ln.q)
            n, _ = line_frame(th)
            if abs(n @ p - rho) < 1.0 and abs(n @ q - rho) < 1.0:
                return i
        return None

    for tg in targets:
        p, q = np.asarray(tg.p1_px, float), np.asarray(tg.p2_px, float)
        if p.shape != (2,) or q.shape != (2,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
            out[tg.name] = EntityMeasurement.failed("predicted segment is not two finite image points",
                                                    entity=tg.name)
            continue
        i = find_collinear(p, q)
        if i is None:
            lines.append(_Line(p, q))
            i = len(lines) - 1
        ent_line[tg.name] = i
    for tg in targets:
        if tg.name not in ent_line:
            continue
        for k in (1, 2):
            end = tg.p1_px if k == 1 else tg.p2_px
            idx = []
            for adj in tg.candidates(k):
                p, q = np.asarray(end, float), np.asarray(adj, float)
                if q.shape != (2,) or not np.all(np.isfinite(q)) or np.hypot(*(q - p)) < 1e-6:
                    continue
                i = find_collinear(p, q)
                if i is None:
                    lines.append(_Line(p, q))
                    i = len(lines) - 1
                if i != ent_line[tg.name] and i not in idx:
                    idx.append(i)
            if idx:
                adj_line[(tg.name, k)] = idx

    # ---- pass 1: every line on its predicted range
    for ln in lines:
        _fit_line(img, ln, opt)

    # ---- corners: every found adjacent line at an endpoint gives one; the best-conditioned wins
    corner_cache: dict = {}

    def corner(tg, k):
        """(P, C, info): the corner point, its covariance and a dict (n found, spread, reason);
        P None when no candidate adjacent line was found."""
        i = ent_line[tg.name]
        js = adj_line.get((tg.name, k), [])
        info = {"candidates": len(js), "found": 0, "weak": 0, "far": 0, "faint": 0, "spread_px": 0.0, "reason": ""}
        if lines[i].fit is None:
            return None, None, info
        fi = lines[i].fit
        found = []
        for j in js:
            fj = lines[j].fit
            if fj is None:
                continue
            if abs(fj.params[3]) < opt.min_contrast_dn or abs(fj.params[3]) < opt.min_snr * fj.rms:
                info["faint"] += 1            # an edge too faint to be measured gives no corner
                continue
            sin_a = abs(math.sin(fi.params[0] - fj.params[0]))
            if sin_a < opt.min_corner_sin:
                continue
            if float(np.hypot(*(lines[j].q - lines[j].p))) * sin_a < opt.min_corner_leverage_px:
                info["weak"] += 1             # too short a stretch of too oblique an edge
                continue
            hit = corner_cache.get((i, j))
            if hit is None or hit[0] is not fi or hit[1] is not fj:     # refitted since: recompute
                P, C, _ = _propagate_corner(fi, fj)
                hit = corner_cache[(i, j)] = (fi, fj, P, C)
            pred = np.asarray(tg.p1_px if k == 1 else tg.p2_px, float)
            if np.all(np.isfinite(hit[2])):
                if float(np.hypot(*(hit[2] - pred))) > 1.5 * opt.search_px + 1.0:
                    info["far"] += 1          # another edge crossing the line elsewhere
                    continue
                found.append((hit[2], hit[3], j))
        def sd_of(f):
            return float(np.sqrt(np.trace(f[1]) / 2)) if np.all(np.isfinite(f[1])) and np.trace(f[1]) >= 0 \
                else math.inf
        # a corner too uncertain to be an endpoint by itself (sd above max_endpoint_sd_px: a
        # faint or short adjacent edge) is no check on a certain one either
        sure = [f for f in found if sd_of(f) <= opt.max_endpoint_sd_px]
        info["uncertain"] = len(found) - len(sure)
        if sure:
            found = sure
        info["found"] = len(found)
        if not found:
            return None, None, info
        found.sort(key=sd_of)
        P, C, _ = found[0]
        if len(found) > 1:
            spread = max(float(np.hypot(*(f[0] - P))) for f in found[1:])
            sd = max(float(np.sqrt(max(np.trace(f[1]) + np.trace(C), 0.0))) for f in found[1:])
            info["spread_px"] = spread
            if spread > opt.corner_agree_px + 3.0 * sd:
                info["reason"] = (f"endpoint {k}: the {len(found)} corners found disagree by "
                                  f"{spread:.2f} px")
        return P, C, info

    def extent_trusted(tg, k):
        """The extent model is unbiased only where the visible adjacent edges meet the entity at
        a right angle in the image (no candidates given: trusted, the caller's model)."""
        known = tg.off_square_deg[k - 1] if tg.off_square_deg else None
        if known is not None:
            return float(known) <= opt.extent_right_deg, float(known)
        end = np.asarray(tg.p1_px if k == 1 else tg.p2_px, float)
        other = np.asarray(tg.p2_px if k == 1 else tg.p1_px, float)
        u = (other - end) / max(np.hypot(*(other - end)), 1e-9)
        worst = 0.0
        for c in tg.candidates(k):
            v = np.asarray(c, float) - end
            nv = np.hypot(*v)
            if nv < 1e-6:
                continue
            ang = math.degrees(math.acos(float(np.clip(u @ v / nv, -1, 1))))
            worst = max(worst, abs(ang - 90.0))
        return worst <= opt.extent_right_deg, worst

    # pass 2: the fine fit; each entity line between its corners, clear of the adjacent edges
    fine = set()
    for tg in targets:
        i = ent_line.get(tg.name)
        if i is None or lines[i].fit is None:
            continue
        ln = lines[i]
        th, rho = ln.fit.params[0], ln.fit.params[1]
        _, d = line_frame(th)
        ts, excl = [], []
        for k in (1, 2):
            P, _, _ = corner(tg, k)
            pred = np.asarray(tg.p1_px if k == 1 else tg.p2_px, float)
            for j in adj_line.get((tg.name, k), []):
                if lines[j].fit is not None:
                    fa = lines[j].fit.params
                    excl.append((float(fa[0]), float(fa[1]), 3.0 * max(fa[4], 0.3) + 1.5))
            if P is None:
                # no corner: stay clear of the predicted end
                ts.append(float(d @ pred) + (-1 if k == 2 else 1) * np.sign(
                    d @ (np.asarray(tg.p2_px, float) - pred if k == 1 else pred - np.asarray(tg.p1_px, float)))
                    * (opt.search_px + 3 * ln.fit.params[4] + 2))
                continue
            ts.append(float(d @ P))
        ta, tb = min(ts), max(ts)
        if i in fine:
            continue
        fine.add(i)
        if tb - ta > 10:
            _fit_line(img, ln, opt, t_lim=(ta, tb), init=(th, rho), exclude=excl)
        else:
            ln.fit, ln.reason = None, "edge shorter than 10 px between its corners"
    owners: dict[int, set] = {}
    for (name, _k), js in adj_line.items():
        for j in js:
            # the entity line, and the other adjacent edges leaving the same corner (a strong
            # edge there spills into a faint one's band: a 4-DN pocket edge fitted 32 DN and a
            # corner 1 px off next to the floor's 190-DN silhouette)
            owners.setdefault(j, set()).update({ent_line[name], *js} - {j})
    for i, ln in enumerate(lines):            # adjacent-only edges: their predicted range,
        if i not in fine and ln.fit is not None:   # clear of the edges they meet
            excl = [(float(lines[e].fit.params[0]), float(lines[e].fit.params[1]),
                     3.0 * max(float(lines[e].fit.params[4]), 0.3) + 1.5)
                    for e in owners.get(i, ()) if lines[e].fit is not None]
            init = (float(ln.fit.params[0]), float(ln.fit.params[1]))
            _fit_line(img, ln, opt, t_lim=t_in_frame(ln.t_fit, ln.t_frame, init), init=init, exclude=excl)

    # ---- results
    border = opt.border_px
    for tg in targets:
        if tg.name in out:
            continue
        ln = lines[ent_line[tg.name]]
        if ln.fit is None:
            out[tg.name] = EntityMeasurement.failed(ln.reason or "edge not found", entity=tg.name)
            continue
        f = ln.fit
        th, rho, lo, c, sgm = (float(v) for v in f.params)
        q = {"contrast_dn": abs(c), "background_dn": lo, "blur_px": sgm, "fit_rms_dn": f.rms,
             "snr": abs(c) / max(f.rms, 1e-9), "n_edge_points": ln.n_points, "n_pixels": f.n_pixels,
             "n_rejected": f.n_rejected, "valid_fraction": ln.valid_fraction}
        # predicted endpoints must be on the image (an edge running off it is not measured)
        ends, covs, methods, reasons, corner_info = [], [], [], [], []
        for k in (1, 2):
            pred = np.asarray(tg.p1_px if k == 1 else tg.p2_px, float)
            P, C, info = corner(tg, k)
            meth = "corner"
            if info["reason"]:
                reasons.append(info["reason"])
            if P is None:
                meth = "extent"
                ok_ext, off = True, None
                if info["candidates"] or (tg.off_square_deg and tg.off_square_deg[k - 1] is not None):
                    ok_ext, off = extent_trusted(tg, k)
                    why = ("the adjacent edges found are too short or too oblique for a corner"
                           if info["weak"] else
                           "the adjacent edges found are too faint for a corner"
                           if info["faint"] else
                           "the adjacent edges found cross the line far from the prediction"
                           if info["far"] else "no adjacent edge found for a corner")
                    if not ok_ext:
                        reasons.append(f"endpoint {k}: {why}, and the extent model is biased at this "
                                       f"corner ({off:.0f} deg from square)")
                _, d = line_frame(th)
                other = np.asarray(tg.p2_px if k == 1 else tg.p1_px, float)
                side = +1 if float(d @ other) < float(d @ pred) else -1
                P = _extent_endpoint(img, f, float(d @ pred), side, opt)
                C = None
                if P is None:
                    reasons.append(f"endpoint {k}: edge end not found")
                    P = pred
                elif ok_ext and off:
                    bias, ratio = extent_bias_px(img, f, P, side, off)
                    if bias > opt.max_extent_bias_px:
                        reasons.append(f"endpoint {k}: {why}, and the extent model is biased by ~{bias:.2f} px "
                                       f"here ({off:.0f} deg from square, an edge {ratio:.1f}x the entity's "
                                       f"contrast beyond the end)")
            corner_info.append(info)
            far = float(np.hypot(*(np.asarray(P, float) - pred)))
            if far > 1.5 * opt.search_px + 1.0:
                reasons.append(f"endpoint {k} found {far:.1f} px from the prediction (more than the "
                               f"{opt.search_px:g} px search allows)")
            ends.append(np.asarray(P, float))
            covs.append(C)
            methods.append(meth)
        p1, p2 = ends
        q["p1_px"] = [float(p1[0]), float(p1[1])]
        q["p2_px"] = [float(p2[0]), float(p2[1])]
        q["endpoint_method"] = methods
        q["corners_found"] = [c["found"] for c in corner_info]
        q["corner_spread_px"] = [c["spread_px"] for c in corner_info]
        margin = border + 2 * max(sgm, 0.5)
        near = []
        for k, P in enumerate((p1, p2), 1):
            pred = np.asarray(tg.p1_px if k == 1 else tg.p2_px, float)
            inside = lambda X, m: (m <= X[0] <= W - 1 - m) and (m <= X[1] <= H - 1 - m)
            nb = not (inside(P, margin) and inside(pred, 0.0))
            near.append(bool(nb))
            if not inside(pred, 0.0) or not inside(P, 0.0):
                reasons.append(f"endpoint {k} off the image")
            elif nb:
                reasons.append(f"endpoint {k} within {margin:.1f} px of the image border")
        q["near_border"] = near
        # saturation in the fitted band
        if np.isfinite(top):
            from controller.measure.fit import band_pixels
            X, Y = band_pixels(th, rho, *ln.t_fit, ln.hw, img.shape)
            v = img[Y, X].astype(np.float64)
            sat = float(np.mean(v >= top)) if v.size else 0.0
            blk = float(np.mean(v <= 0)) if v.size else 0.0
            q["saturated_fraction"] = sat
            if sat > opt.saturated_fraction:
                reasons.append(f"saturated: {sat:.0%} of the edge pixels at the top code")
            if blk > 0.5:
                reasons.append("black: the edge pixels are at 0")
        if abs(c) < opt.min_contrast_dn:
            reasons.append(f"contrast {abs(c):.1f} DN below {opt.min_contrast_dn}")
        if q["snr"] < opt.min_snr:
            reasons.append(f"SNR {q['snr']:.1f} below {opt.min_snr}")
        # occlusion: edge response along the whole measured extent, in particular near the ends
        _, d = line_frame(th)
        t1, t2 = float(d @ p1), float(d @ p2)
        st = getattr(ln, "stations", None)
        if st is not None and st[0].size >= 6:
            ts, strong = st
            q["occluded_fraction"] = float(1.0 - strong.mean())
            nend = max(3, int(0.1 * strong.size))
            occl = [bool(strong[:nend].mean() < opt.end_valid_fraction),
                    bool(strong[-nend:].mean() < opt.end_valid_fraction)]
            if (ts[-1] - ts[0]) * (t2 - t1) < 0:
                occl = occl[::-1]
            q["endpoint_occluded"] = occl
            for k, o in enumerate(occl, 1):
                if o:
                    reasons.append(f"endpoint {k} occluded: no edge response near it")
        length_px = float(np.hypot(*(p2 - p1)))
        q["length_px"] = length_px
        # covariance-propagated sd (corners only)
        if all(C is not None for C in covs):
            u = (p2 - p1) / max(length_px, 1e-9)
            def _sqrt(v):
                return float(np.sqrt(v)) if np.isfinite(v) and v >= 0 else math.nan
            q["endpoint_sd_px"] = [_sqrt(np.trace(C) / 2) for C in covs]
            q["length_sd_px"] = _sqrt(u @ covs[0] @ u + u @ covs[1] @ u)
        for k, C in enumerate(covs, 1):
            if C is None:
                continue
            sd = float(np.sqrt(np.trace(C) / 2)) if np.all(np.isfinite(C)) and np.trace(C) >= 0 else math.inf
            if sd > opt.max_endpoint_sd_px:
                reasons.append(f"endpoint {k}: corner uncertain (sd {sd:.2f} px > {opt.max_endpoint_sd_px:g})")
        length_mm = math.nan
        if K is not None and cam_T_part is not None and tg.cad_a is not None and tg.cad_b is not None:
            X1, d1 = back_project_to_line(p1, K, cam_T_part, tg.cad_a, tg.cad_b)
            X2, d2 = back_project_to_line(p2, K, cam_T_part, tg.cad_a, tg.cad_b)
            if X1 is None or X2 is None:
                reasons.append("viewing ray parallel to the CAD line: no length in mm")
            else:
                length_mm = float(np.linalg.norm(X2 - X1))
                q["ray_to_cad_mm"] = [d1, d2]
        if reasons:
            out[tg.name] = EntityMeasurement(ok=False, length_px=math.nan, length_mm=math.nan, quality=q,
                                             reason="; ".join(reasons), entity=tg.name)
        else:
            out[tg.name] = EntityMeasurement(ok=True, length_px=length_px, length_mm=length_mm, quality=q,
                                             entity=tg.name)
    return out


def targets_from_cad(entities, cam_T_part, K, *, corners: bool = True, adjacent_edges=()):
    """EdgeTargets for CAD entities [(name, A (3,), B (3,))] at the planned pose.

    With ``corners``, an entity endpoint shared with another entity, or with one of the
    extra CAD edges ``adjacent_edges`` [(A, B), ...] (used only to find corners), gets that
    edge's far end as its adjacent edge (a polygon's sides find their corners from each
    other)."""
    K = np.asarray(K, float)
    T = np.asarray(cam_T_part, float)

    def px(X):
        Xc = T[:3, :3] @ np.asarray(X, float) + T[:3, 3]
        if Xc[2] <= 0:
            return (math.nan, math.nan)
        u = K @ (Xc / Xc[2])
        return (float(u[0]), float(u[1]))

    ents = [(n, np.asarray(a, float), np.asarray(b, float)) for n, a, b in entities]
    out = []
    for name, A, B in ents:
        adj = [None, None]
        if corners:
            for k, E in enumerate((A, B)):
                extra = [("", np.asarray(a, float), np.asarray(b, float)) for a, b in adjacent_edges]
                for other, A2, B2 in ents + extra:
                    if other == name:
                        continue
                    if np.linalg.norm(A2 - E) < 1e-6:
                        adj[k] = px(B2)
                    elif np.linalg.norm(B2 - E) < 1e-6:
                        adj[k] = px(A2)
                    if adj[k] is not None:
                        break
        out.append(EdgeTarget(name, px(A), px(B), tuple(A), tuple(B), adj[0], adj[1]))
    return out
