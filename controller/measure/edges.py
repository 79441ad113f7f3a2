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
from typing import Any

import numpy as np

from controller.measure.fit import line_frame, line_from_points
from controller.measure.lines import (Line, extent_bias_px, extent_endpoint, fit_line, misfit_inflation,
                                      propagate_corner, response_near, t_in_frame)
from controller.measure.offset import offset_check
from controller.measure.records import EntityMeasurement
from controller.measure.targets import (EdgeTarget, MeasureInputError, MeasureOptions, check_image, targets_from_cad,
                                       top_code)

__all__ = ["EdgeTarget", "MeasureInputError", "MeasureOptions", "back_project_to_line", "measure_edges",
           "targets_from_cad"]


# ------------------------------------------------------------------------------ helpers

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
    img0 = check_image(image, expected_shape)
    # work on the image as it is (no whole-frame float copy); samples are converted
    img = img0 if img0.dtype in (np.uint8, np.uint16, np.float32, np.float64) else img0.astype(np.float64)
    top = top_code(img0, opt.bits)
    lo_v, hi_v = float(img.min()), float(img.max())
    if hi_v - lo_v <= 0:
        what = "black" if hi_v <= 0 else ("saturated" if hi_v >= top else "uniform")
        return {tg.name: EntityMeasurement.failed(f"{what} frame: no edges", entity=tg.name) for tg in targets}
    m = _Measurement(img, top, opt)
    m.collect_lines(targets)
    for ln in m.lines:                       # pass 1: every line on its predicted range
        fit_line(img, ln, opt)
    m.fine_fits(targets)                     # pass 2: between corners, clear of the adjacent edges
    for tg in targets:
        if tg.name not in m.out:
            m.out[tg.name] = m.result(tg, K, cam_T_part)
    return m.out


def _pred(tg: EdgeTarget, k: int) -> np.ndarray:
    """The predicted endpoint k (1 or 2) of a target."""
    return np.asarray(tg.p1_px if k == 1 else tg.p2_px, float)


def _sd_of_cov(C) -> float:
    """Isotropic sd (px) of a 2x2 corner covariance; inf when it is not a covariance."""
    return float(np.sqrt(np.trace(C) / 2)) if np.all(np.isfinite(C)) and np.trace(C) >= 0 else math.inf


def _exclusion(fit) -> tuple[float, float, float]:
    """A fitted edge as a band (theta, rho, half width) another line's fine fit stays clear of."""
    fa = fit.params
    return float(fa[0]), float(fa[1]), 3.0 * max(float(fa[4]), 0.3) + 1.5


class _Measurement:
    """The lines of one image and what is known of them: each entity's line, the adjacent
    lines at each of its endpoints (shared with other entities' lines when collinear), the
    corners between them, and the results per entity."""

    def __init__(self, img, top: float, opt: MeasureOptions):
        self.img, self.top, self.opt = img, top, opt
        self.H, self.W = img.shape
        self.lines: list[Line] = []
        self.ent_line: dict[str, int] = {}
        self.adj_line: dict[tuple[str, int], list[int]] = {}
        self.corner_cache: dict = {}
        self.out: dict[str, EntityMeasurement] = {}

    # ---- lines: entity lines, and adjacent edges (shared with entity lines when collinear)
    def find_collinear(self, p, q):
        for i, ln in enumerate(self.lines):
            th, rho = line_from_points(ln.p, ln.q)
            n, _ = line_frame(th)
            if abs(n @ p - rho) < 1.0 and abs(n @ q - rho) < 1.0:
                return i
        return None

    def _line_index(self, p, q) -> int:
        i = self.find_collinear(p, q)
        if i is None:
            self.lines.append(Line(p, q))
            i = len(self.lines) - 1
        return i

    def collect_lines(self, targets) -> None:
        for tg in targets:
            p, q = np.asarray(tg.p1_px, float), np.asarray(tg.p2_px, float)
            if p.shape != (2,) or q.shape != (2,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
                self.out[tg.name] = EntityMeasurement.failed("predicted segment is not two finite image points",
                                                             entity=tg.name)
                continue
            self.ent_line[tg.name] = self._line_index(p, q)
        for tg in targets:
            if tg.name not in self.ent_line:
                continue
            for k in (1, 2):
                idx: list[int] = []
                for adj in tg.candidates(k):
                    p, q = _pred(tg, k), np.asarray(adj, float)
                    if q.shape != (2,) or not np.all(np.isfinite(q)) or np.hypot(*(q - p)) < 1e-6:
                        continue
                    i = self._line_index(p, q)
                    if i != self.ent_line[tg.name] and i not in idx:
                        idx.append(i)
                if idx:
                    self.adj_line[(tg.name, k)] = idx

    # ---- corners: every found adjacent line at an endpoint gives one; the best-conditioned wins
    def corner(self, tg, k):
        """(P, C, info): the corner point, its covariance and a dict (n found, spread, reason);
        P None when no candidate adjacent line was found."""
        opt, lines = self.opt, self.lines
        i = self.ent_line[tg.name]
        js = self.adj_line.get((tg.name, k), [])
        info = {"candidates": len(js), "found": 0, "weak": 0, "far": 0, "faint": 0, "unseen": 0, "misfit": 0,
                "spread_px": 0.0, "reason": ""}
        if lines[i].fit is None:
            return None, None, info
        found = self._corner_candidates(tg, k, i, js, info)
        # a corner too uncertain to be an endpoint by itself (sd above max_endpoint_sd_px: a
        # faint or short adjacent edge) is no check on a certain one either
        sure = [f for f in found if _sd_of_cov(f[1]) <= opt.max_endpoint_sd_px]
        info["uncertain"] = len(found) - len(sure)
        if sure:
            found = sure
        info["found"] = len(found)
        if not found:
            return None, None, info
        found.sort(key=lambda f: _sd_of_cov(f[1]))
        P, C, _ = found[0]
        if len(found) > 1:
            spread = max(float(np.hypot(*(f[0] - P))) for f in found[1:])
            sd = max(float(np.sqrt(max(np.trace(f[1]) + np.trace(C), 0.0))) for f in found[1:])
            info["spread_px"] = spread
            if spread > opt.corner_agree_px + 3.0 * sd:
                info["reason"] = (f"endpoint {k}: the {len(found)} corners found disagree by "
                                  f"{spread:.2f} px")
        return P, C, info

    def _corner_candidates(self, tg, k, i, js, info) -> list:
        """(P, C, j) of every adjacent line j that gives a usable corner with line i."""
        opt, lines = self.opt, self.lines
        fi = lines[i].fit
        found = []
        fitted_rms = [ln.fit.rms for ln in lines if ln.fit is not None]    # the image's lines: the reference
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
            if not response_near(lines[j], fi, opt.end_valid_fraction):
                info["unseen"] += 1           # no edge response near the corner: extrapolated
                continue
            inflation = misfit_inflation(fj.rms, fitted_rms, opt.max_corner_rms_ratio)
            hit = self.corner_cache.get((i, j))
            if hit is None or hit[0] is not fi or hit[1] is not fj:     # refitted since: recompute
                P, C, _ = propagate_corner(fi, fj)
                hit = self.corner_cache[(i, j)] = (fi, fj, P, C * inflation)
            if inflation > 1.0:
                info["misfit"] += 1
            if np.all(np.isfinite(hit[2])):
                if float(np.hypot(*(hit[2] - _pred(tg, k)))) > 1.5 * opt.search_px + 1.0:
                    info["far"] += 1          # another edge crossing the line elsewhere
                    continue
                found.append((hit[2], hit[3], j))
        return found

    def extent_trusted(self, tg, k):
        """The extent model is unbiased only where the visible adjacent edges meet the entity at
        a right angle in the image (no candidates given: trusted, the caller's model)."""
        opt = self.opt
        known = tg.off_square_deg[k - 1] if tg.off_square_deg else None
        if known is not None:
            return float(known) <= opt.extent_right_deg, float(known)
        end, other = _pred(tg, k), _pred(tg, 3 - k)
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

    # ---- pass 2: the fine fit; each entity line between its corners, clear of the adjacent edges
    def fine_fits(self, targets) -> None:
        lines = self.lines
        fine: set[int] = set()
        for tg in targets:
            i = self.ent_line.get(tg.name)
            if i is None or lines[i].fit is None or i in fine:
                continue
            self._fine_fit_entity(tg, i)
            fine.add(i)
        owners: dict[int, set] = {}
        for (name, _k), js in self.adj_line.items():
            for j in js:
                # the entity line, and the other adjacent edges leaving the same corner (a strong
                # edge there spills into a faint one's band: a 4-DN pocket edge fitted 32 DN and a
                # corner 1 px off next to the floor's 190-DN silhouette)
                owners.setdefault(j, set()).update({self.ent_line[name], *js} - {j})
        for i, ln in enumerate(lines):            # adjacent-only edges: their predicted range,
            if i not in fine and ln.fit is not None:   # clear of the edges they meet
                excl = [_exclusion(lines[e].fit) for e in owners.get(i, ()) if lines[e].fit is not None]
                init = (float(ln.fit.params[0]), float(ln.fit.params[1]))
                fit_line(self.img, ln, self.opt, t_lim=t_in_frame(ln.t_fit, ln.t_frame, init), init=init,
                         exclude=excl)

    def _fine_fit_entity(self, tg, i: int) -> None:
        opt, ln = self.opt, self.lines[i]
        assert ln.fit is not None                 # fine_fits passes the lines with a coarse fit
        th, rho = ln.fit.params[0], ln.fit.params[1]
        _, d = line_frame(th)
        ts, excl = [], []
        for k in (1, 2):
            P, _, _ = self.corner(tg, k)
            pred = _pred(tg, k)
            for j in self.adj_line.get((tg.name, k), []):
                if self.lines[j].fit is not None:
                    excl.append(_exclusion(self.lines[j].fit))
            if P is None:
                # no corner: stay clear of the predicted end
                ts.append(float(d @ pred) + (-1 if k == 2 else 1) * np.sign(
                    d @ (_pred(tg, 2) - pred if k == 1 else pred - _pred(tg, 1)))
                    * (opt.search_px + 3 * ln.fit.params[4] + 2))
                continue
            ts.append(float(d @ P))
        ta, tb = min(ts), max(ts)
        if tb - ta > 10:
            fit_line(self.img, ln, opt, t_lim=(ta, tb), init=(th, rho), exclude=excl)
        else:
            ln.fit, ln.reason = None, "edge shorter than 10 px between its corners"

    # ---- results
    def result(self, tg, K, cam_T_part) -> EntityMeasurement:
        ln = self.lines[self.ent_line[tg.name]]
        if ln.fit is None:
            return EntityMeasurement.failed(ln.reason or "edge not found", entity=tg.name)
        f = ln.fit
        th, rho, lo, c, sgm = (float(v) for v in f.params)
        q: dict[str, Any] = {"contrast_dn": abs(c), "background_dn": lo, "blur_px": sgm, "fit_rms_dn": f.rms,
             "snr": abs(c) / max(f.rms, 1e-9), "n_edge_points": ln.n_points, "n_pixels": f.n_pixels,
             "n_rejected": f.n_rejected, "valid_fraction": ln.valid_fraction}
        reasons: list[str] = []
        ends, covs, methods, corner_info = [], [], [], []
        for k in (1, 2):
            P, C, meth, info = self._endpoint(tg, k, f, th, reasons)
            corner_info.append(info)
            far = float(np.hypot(*(np.asarray(P, float) - _pred(tg, k))))
            limit = 1.5 * self.opt.search_px + 1.0
            if far > limit:
                reasons.append(f"endpoint {k} found {far:.1f} px from the prediction (limit {limit:g} px: "
                               f"1.5 x the {self.opt.search_px:g} px search + 1)")
            ends.append(np.asarray(P, float))
            covs.append(C)
            methods.append(meth)
        p1, p2 = ends
        q["p1_px"] = [float(p1[0]), float(p1[1])]
        q["p2_px"] = [float(p2[0]), float(p2[1])]
        q["endpoint_method"] = methods
        q["corners_found"] = [ci["found"] for ci in corner_info]
        q["corner_misfit"] = [ci["misfit"] for ci in corner_info]
        q["corner_spread_px"] = [ci["spread_px"] for ci in corner_info]
        self._check_border(tg, p1, p2, sgm, q, reasons)
        self._check_levels(ln, th, rho, c, q, reasons)
        self._check_occlusion(ln, th, p1, p2, q, reasons)
        length_px = float(np.hypot(*(p2 - p1)))
        q["length_px"] = length_px
        self._endpoint_sd(p1, p2, length_px, covs, methods, q, reasons)
        length_mm = math.nan
        if K is not None and cam_T_part is not None and tg.cad_a is not None and tg.cad_b is not None:
            X1, d1 = back_project_to_line(p1, K, cam_T_part, tg.cad_a, tg.cad_b)
            X2, d2 = back_project_to_line(p2, K, cam_T_part, tg.cad_a, tg.cad_b)
            if X1 is None or X2 is None:
                reasons.append("viewing ray parallel to the CAD line: no length in mm")
            else:
                length_mm = float(np.linalg.norm(X2 - X1))
                q["ray_to_cad_mm"] = [d1, d2]
        bp = None if K is None or cam_T_part is None or tg.cad_a is None or tg.cad_b is None else \
            (lambda uv: back_project_to_line(uv, K, cam_T_part, tg.cad_a, tg.cad_b))
        q_off, why = offset_check(_pred(tg, 1), _pred(tg, 2), p1, p2, length_mm, bp, self.opt.max_offset_px,
                                  self.opt.max_offset_length_mm)
        q.update(q_off)
        if why:
            reasons.append(why)
        if reasons:
            return EntityMeasurement(ok=False, length_px=math.nan, length_mm=math.nan, quality=q,
                                     reason="; ".join(reasons), entity=tg.name)
        return EntityMeasurement(ok=True, length_px=length_px, length_mm=length_mm, quality=q, entity=tg.name)

    def _endpoint(self, tg, k, f, th, reasons):
        """(P, C, method, corner info) of endpoint k: the corner, or the extent model's point."""
        opt, pred = self.opt, _pred(tg, k)
        P, C, info = self.corner(tg, k)
        if info["reason"]:
            reasons.append(info["reason"])
        if P is not None:
            return P, C, "corner", info
        ok_ext, off = True, None
        why = ""
        if info["candidates"] or (tg.off_square_deg and tg.off_square_deg[k - 1] is not None):
            ok_ext, off = self.extent_trusted(tg, k)
            why = ("the adjacent edges found are too short or too oblique for a corner"
                   if info["weak"] else
                   "the adjacent edges found are too faint for a corner"
                   if info["faint"] else
                   "the adjacent edges found cross the line far from the prediction"
                   if info["far"] else
                   "the adjacent edges found show no edge response next to the corner"
                   if info["unseen"] else "no adjacent edge found for a corner")
            if not ok_ext:
                reasons.append(f"endpoint {k}: {why}, and the extent model is biased at this "
                               f"corner ({off:.0f} deg from square)")
        _, d = line_frame(th)
        other = _pred(tg, 3 - k)
        side = +1 if float(d @ other) < float(d @ pred) else -1
        P, C = extent_endpoint(self.img, f, float(d @ pred), side, opt, off)
        if P is None:
            reasons.append(f"endpoint {k}: edge end not found")
            return pred, None, "extent", info
        if ok_ext and off:
            bias, ratio = extent_bias_px(self.img, f, P, side, off)
            if bias > opt.max_extent_bias_px:
                reasons.append(f"endpoint {k}: {why}, and the extent model is biased by ~{bias:.2f} px "
                               f"here ({off:.0f} deg from square, an edge {ratio:.1f}x the entity's "
                               f"contrast beyond the end)")
            # the bias bound is part of the endpoint's uncertainty (as a variance along the line)
            _, dd = line_frame(th)
            C = C + bias ** 2 * np.outer(dd, dd)
        return P, C, "extent", info

    def _check_border(self, tg, p1, p2, sgm, q, reasons) -> None:
        """Predicted and found endpoints must be on the image (an edge running off it is not
        measured) and clear of its border."""
        W, H = self.W, self.H
        margin = self.opt.border_px + 2 * max(sgm, 0.5)

        def inside(X, m):
            return (m <= X[0] <= W - 1 - m) and (m <= X[1] <= H - 1 - m)
        near = []
        for k, P in enumerate((p1, p2), 1):
            pred = _pred(tg, k)
            nb = not (inside(P, margin) and inside(pred, 0.0))
            near.append(bool(nb))
            if not inside(pred, 0.0) or not inside(P, 0.0):
                reasons.append(f"endpoint {k} off the image")
            elif nb:
                reasons.append(f"endpoint {k} within {margin:.1f} px of the image border")
        q["near_border"] = near

    def _check_levels(self, ln: Line, th, rho, c, q, reasons) -> None:
        """Saturation in the fitted band, contrast and SNR."""
        opt, img, top = self.opt, self.img, self.top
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

    def _check_occlusion(self, ln, th, p1, p2, q, reasons) -> None:
        """Edge response along the whole measured extent, in particular near the ends."""
        _, d = line_frame(th)
        t1, t2 = float(d @ p1), float(d @ p2)
        st = getattr(ln, "stations", None)
        if st is None or st[0].size < 6:
            return
        ts, strong = st
        q["occluded_fraction"] = float(1.0 - strong.mean())
        nend = max(3, int(0.1 * strong.size))
        occl = [bool(strong[:nend].mean() < self.opt.end_valid_fraction),
                bool(strong[-nend:].mean() < self.opt.end_valid_fraction)]
        if (ts[-1] - ts[0]) * (t2 - t1) < 0:
            occl = occl[::-1]
        q["endpoint_occluded"] = occl
        for k, o in enumerate(occl, 1):
            if o:
                reasons.append(f"endpoint {k} occluded: no edge response near it")

    def _endpoint_sd(self, p1, p2, length_px, covs, methods, q, reasons) -> None:
        """Covariance-propagated sd of the endpoints and the length. Every endpoint has one
        (a corner's from both lines' fits, an extent's from extent_covariance plus its bias
        bound), and each must pass the precision check (max_endpoint_sd_px): a corner's
        isotropic sd, an extent's along the line (where it is uncertain). An endpoint without
        one fails the measurement: no length is reported without its uncertainty."""
        u = (p2 - p1) / max(length_px, 1e-9)
        if all(C is not None for C in covs):

            def _sqrt(v):
                return float(np.sqrt(v)) if np.isfinite(v) and v >= 0 else math.nan
            q["endpoint_sd_px"] = [_sqrt(np.trace(C) / 2) for C in covs]
            q["length_sd_px"] = _sqrt(u @ covs[0] @ u + u @ covs[1] @ u)
        lim = self.opt.max_endpoint_sd_px
        for k, (C, meth) in enumerate(zip(covs, methods), 1):
            if C is None:
                if not reasons:
                    reasons.append(f"endpoint {k}: no uncertainty for its position")
                continue
            if meth == "extent":
                v = float(u @ C @ u)
                sd = math.sqrt(v) if np.isfinite(v) and v >= 0 else math.inf
                if sd > lim:
                    reasons.append(f"endpoint {k}: extent end uncertain (sd {sd:.2f} px along the edge > {lim:g})")
                continue
            sd = _sd_of_cov(C)
            if sd > lim:
                reasons.append(f"endpoint {k}: corner uncertain (sd {sd:.2f} px > {lim:g})")
