"""Guard-banded conformance decision and the risks it implies.

The rule (in the spirit of ISO
14253-1 and JCGM 106): a measured length m carries an error e with the
planner's distribution F (m = true + e, F includes the planner's mean, i.e.
its bias). The probability that the part conforms is

    P_c(m) = P(nom - tol <= m - e <= nom + tol) = F(m - nom + tol) - F(m - nom - tol)

(:func:`p_conform`). With threshold t (0.5 < t < 1): accept when P_c >= t,
reject when 1 - P_c >= t, otherwise the entity is undecided and is re-measured
a bounded number of times, then rejected (fail safe). A failed measurement is
never an accept (:func:`decide`).

:func:`rule_risks` integrates the rule over a prior of true lengths (the
production spread) and the error distribution: the false-accept (consumer's)
and false-reject (producer's) risks, joint and conditional.

The error distributions and the split of an error by what repeated looks share
(:class:`Gaussian`, :class:`QuantileTable`, :class:`CdfDistribution`,
:class:`ErrorSplit`, :func:`split_from_fields`) live in
planner/error_model/distributions.py, which the plan as read builds them with; this
module re-exports them under their old names, and the imprecise-reading guard
(:func:`imprecise_reading`, controller/reading_guard.py) under its documented name.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal, special

from common.limits import THRESHOLD_RANGE
from planner.error_model.distributions import (IN_PLACE, MIN_GAIN, MOVE_AWAY, NEXT_SETTING,  # noqa: F401
                                               CdfDistribution, ErrorDistribution, ErrorSplit,
                                               Gaussian, QuantileTable, quantile, split_from_fields)
from controller.reading_guard import IMPRECISE_FACTOR, imprecise_reading, sd_upper_factor  # noqa: F401

ACCEPT, REJECT, UNDECIDED, FAILED = "accept", "reject", "undecided", "failed"


# --------------------------------------------------------------------------- the rule

def check_threshold(threshold: float) -> float:
    """The decision threshold must lie in (0.5, 1): at or below 0.5 both accept
    and reject could hold; 1 would never accept."""
    t = float(threshold)
    lo, hi = THRESHOLD_RANGE
    if not (lo < t < hi):
        raise ValueError(f"threshold {threshold!r} outside the open interval ({lo:g}, {hi:g})")
    return t


def check_tolerance(tolerance_mm: float) -> float:
    tol = float(tolerance_mm)
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tolerance {tolerance_mm!r} mm must be a finite number > 0")
    return tol


def p_conform(measured_mm, nominal_mm: float, tolerance_mm: float, error):
    """Probability that the true length lies in [nominal - tol, nominal + tol]
    given the measured length(s) ``measured_mm`` (scalar or array, any shape)
    and the error distribution ``error`` (m = true + e):
    F(m - nom + tol) - F(m - nom - tol) (design.md decision rule). Same shape
    as ``measured_mm``."""
    m = np.asarray(measured_mm, dtype=float)
    d = m - nominal_mm
    out = np.clip(np.asarray(error.cdf(d + tolerance_mm), dtype=float)
                  - np.asarray(error.cdf(d - tolerance_mm), dtype=float), 0.0, 1.0)
    return out if out.ndim else float(out)


@dataclass(frozen=True)
class Decision:
    verdict: str          # accept | reject | undecided | failed
    p_conform: float      # nan for a failed measurement

    @property
    def decisive(self) -> bool:
        return self.verdict in (ACCEPT, REJECT)


def classify(pc, threshold: float):
    """Vectorised rule on P_c: returns an array of 'accept'/'reject'/'undecided'."""
    pc = np.asarray(pc, dtype=float)
    return np.where(pc >= threshold, ACCEPT, np.where(1.0 - pc >= threshold, REJECT, UNDECIDED))


def decide(measured_mm: float | None, nominal_mm: float, tolerance_mm: float,
           threshold: float, error, ok: bool = True) -> Decision:
    """One entity, one measurement: the guard-banded rule of the module doc.
    ``ok=False``, a missing or non-finite measurement -> 'failed' (never accepts)."""
    if not ok or measured_mm is None or not math.isfinite(float(measured_mm)):
        return Decision(FAILED, math.nan)
    pc = float(p_conform(float(measured_mm), nominal_mm, tolerance_mm, error))
    if not math.isfinite(pc):
        return Decision(FAILED, math.nan)
    if pc >= threshold:
        return Decision(ACCEPT, pc)
    if 1.0 - pc >= threshold:
        return Decision(REJECT, pc)
    return Decision(UNDECIDED, pc)


# --------------------------------------------------------------------------- risks

@dataclass(frozen=True)
class RuleRisks:
    false_accept: float                    # P(accepted and nonconforming), per part-entity
    false_reject: float                    # P(rejected and conforming)
    p_conforming: float                    # P(true length within tolerance) under the prior
    false_accept_given_nonconforming: float
    false_reject_given_conforming: float
    p_accept: float
    p_undecided_first: float               # P(first measurement undecided)
    acceptance_zone_mm: tuple[float, float]  # measured lengths that accept (nan if none)
    max_remeasure: int

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["acceptance_zone_mm"] = list(self.acceptance_zone_mm)
        return d


def rule_risks(nominal_mm: float, tolerance_mm: float, threshold: float, prior, error,
               max_remeasure: int = 0, cells_per_tolerance: int = 400) -> RuleRisks:
    """False-accept and false-reject risks implied by the rule.

    True lengths T ~ ``prior`` (e.g. Gaussian(process mean, process sd));
    per measurement attempt m = T + e, e ~ ``error``, independently per attempt.
    Per attempt a(T) = P(accept | T), u(T) = P(undecided | T); with R allowed
    re-measurements P(accept | T) = a (1 + u + ... + u^R) and everything else is
    rejected (fail safe). Then
    false accept = E[P(accept | T); T outside tolerance] and
    false reject = E[1 - P(accept | T); T inside tolerance].

    Numerics: T and e on one uniform grid of step h (the tolerance limits lie on
    cell edges), probabilities per cell from the CDFs, the correlation of the
    acceptance indicator on the m grid with the error weights (FFT).
    The independence of repeated errors is an assumption: a re-measurement that
    shares a systematic error with the first makes the real risk higher.
    """
    t = check_threshold(threshold)
    tol = check_tolerance(tolerance_mm)
    if max_remeasure < 0:
        raise ValueError(f"max_remeasure {max_remeasure} must be >= 0")
    eps = 1e-10
    e_lo, e_hi = quantile(error, eps), quantile(error, 1 - eps)
    t_lo, t_hi = quantile(prior, eps), quantile(prior, 1 - eps)
    e_scale = max(quantile(error, 0.8413) - quantile(error, 0.1587), 0.0) / 2
    p_scale = max(quantile(prior, 0.8413) - quantile(prior, 0.1587), 0.0) / 2
    scales = [2 * tol / cells_per_tolerance] + [s / 20 for s in (e_scale, p_scale) if s > 0]
    h = min(scales)
    n_tol = max(int(math.ceil(2 * tol / h)), 1)
    h = 2 * tol / n_tol
    lsl, usl = nominal_mm - tol, nominal_mm + tol
    # true-length grid, aligned on the tolerance limits
    k_lo = int(math.floor((min(t_lo, lsl) - lsl) / h)) - 1
    k_hi = int(math.ceil((max(t_hi, usl) - lsl) / h)) + 1
    if k_hi - k_lo > 4_000_000:
        raise ValueError("rule_risks: prior spread too wide for the error scale (grid > 4e6 cells)")
    t_edges = lsl + h * np.arange(k_lo, k_hi + 1)
    pt = np.diff(np.asarray(prior.cdf(t_edges), dtype=float))
    t_mid = (t_edges[:-1] + t_edges[1:]) / 2
    # error grid (same step), cells centred on multiples of h so that e = 0 is a cell
    # centre (a point-mass or very narrow error is then not shifted by h/2)
    j_lo = int(math.floor(e_lo / h)) - 1
    j_hi = int(math.ceil(e_hi / h)) + 1
    e_edges = h * (np.arange(j_lo, j_hi + 1) - 0.5)
    we = np.diff(np.asarray(error.cdf(e_edges), dtype=float))
    e_mid = (e_edges[:-1] + e_edges[1:]) / 2
    # measured-length grid: m = t_mid[i] + e_mid[j] = m0 + (i + j) h
    m = t_mid[0] + e_mid[0] + h * np.arange(t_mid.size + e_mid.size - 1)
    pc = np.asarray(p_conform(m, nominal_mm, tol, error))
    acc = (pc >= t).astype(float)
    und = ((pc < t) & (1.0 - pc < t)).astype(float)
    a = np.clip(signal.correlate(acc, we, mode="valid", method="auto"), 0.0, 1.0)
    u = np.clip(signal.correlate(und, we, mode="valid", method="auto"), 0.0, 1.0)
    geo = np.ones_like(u)
    term = np.ones_like(u)
    for _ in range(max_remeasure):
        term = term * u
        geo = geo + term
    p_acc_t = np.clip(a * geo, 0.0, 1.0)
    conf = (t_mid >= lsl) & (t_mid <= usl)
    p_conf = float(np.sum(pt[conf]))
    p_non = float(np.sum(pt[~conf]))
    fa = float(np.sum(pt[~conf] * p_acc_t[~conf]))
    fr = float(np.sum(pt[conf] * (1.0 - p_acc_t[conf])))
    zone = m[acc > 0]
    zone_t = (float(zone.min() - h / 2), float(zone.max() + h / 2)) if zone.size else (math.nan, math.nan)
    return RuleRisks(
        false_accept=fa, false_reject=fr, p_conforming=p_conf,
        false_accept_given_nonconforming=fa / p_non if p_non > 0 else 0.0,
        false_reject_given_conforming=fr / p_conf if p_conf > 0 else 0.0,
        p_accept=float(np.sum(pt * p_acc_t)),
        p_undecided_first=float(np.sum(pt * u)),
        acceptance_zone_mm=zone_t, max_remeasure=int(max_remeasure))


# --------------------------------------------------------------------------- correlated looks

def mode_without_away(split: ErrorSplit) -> str:
    """The re-measure mode of ``split`` where moving away and back is not allowed (a cell whose
    collision model refuses that move, controller/sequencer/remeasure.py MoveCheck): its
    :meth:`ErrorSplit.remeasure_mode` if that is not move_away, else in_place where staying and
    capturing again lowers the mean's sd by MIN_GAIN, else next_setting. The looks are then
    scored with the in-place split (the shared part includes the arm's pose error), so the risk
    figures of :func:`correlated_rule_risks` with this mode are the rule's as run."""
    mode = split.remeasure_mode()
    if mode != MOVE_AWAY:
        return mode
    return IN_PLACE if split.looks_sd(2, IN_PLACE) <= (1 - MIN_GAIN) * split.sd_mm else NEXT_SETTING


def _acceptance_by_c(c: np.ndarray, nominal_mm: float, tol: float, t: float, split: ErrorSplit,
                     mode: str, max_remeasure: int, single=None) -> tuple[np.ndarray, np.ndarray]:
    """P(accept) and P(undecided at the first look) of the averaging rule, given
    c = true length + mean + the looks' shared error, for every c.

    Look k (k = 1 .. R + 1) decides on the mean of the k looks so far,
    x_k = c + (J_1 + ... + J_k) / k, J iid N(0, per-look sd), with the distribution of
    that mean (:meth:`ErrorSplit.distribution_of_mean`); a look that is decisive ends the
    entity. The running sum's density is carried on a grid (step per-look sd / 10) and
    convolved with J's weights for every further look."""
    _, sj = split.components(mode)
    dists = [split.distribution_of_mean(k, mode, single) for k in range(1, max_remeasure + 2)]

    def regions(x, k):
        pc = np.asarray(p_conform(x, nominal_mm, tol, dists[k - 1]))
        return (pc >= t).astype(float), ((pc < t) & (1.0 - pc < t)).astype(float)

    # the mean error of the decision distributions is the split's mean: c already holds it
    if sj == 0:
        a, u = regions(c, 1)
        return a, u
    hs = sj / 10
    n = int(math.ceil(7 * sj / hs))
    s1 = hs * np.arange(-n, n + 1)
    w = np.diff(special.ndtr((np.append(s1 - hs / 2, s1[-1] + hs / 2)) / sj))
    w /= w.sum()
    acc = np.zeros(c.size)
    x = c[:, None] + s1[None, :]
    a1, u1 = regions(x, 1)
    acc += a1 @ w
    p_und_first = u1 @ w
    r = u1 * w[None, :]              # density of the running sum on the still-undecided paths
    s = s1
    for k in range(2, max_remeasure + 2):
        r = signal.fftconvolve(r, w[None, :], mode="full", axes=1)
        r = np.clip(r, 0.0, None)
        s = hs * (np.arange(r.shape[1]) - (r.shape[1] - 1) // 2)
        ak, uk = regions(c[:, None] + s[None, :] / k, k)
        acc += np.sum(r * ak, axis=1)
        r = r * uk
        # drop negligible tails of the running sum to keep the grid small
        keep = np.nonzero(r.max(axis=0) > 1e-14)[0]
        if keep.size == 0:
            break
        lo, hi = keep[0], keep[-1]
        r = r[:, lo:hi + 1]
        # keep the grid centred: pad symmetrically so index (size-1)//2 is s = 0 again
        centre = (len(s) - 1) // 2
        left, right = centre - lo, hi - centre
        m = max(left, right)
        pad_l, pad_r = m - left, m - right
        r = np.pad(r, ((0, 0), (pad_l, pad_r)))
    return np.clip(acc, 0.0, 1.0), p_und_first


def correlated_rule_risks(nominal_mm: float, tolerance_mm: float, threshold: float, prior,
                          split: ErrorSplit, max_remeasure: int = 0, mode: str | None = None,
                          single=None, cells_per_tolerance: int = 400) -> RuleRisks:
    """False-accept and false-reject risks of the rule with correlated re-measurement.

    True length T ~ ``prior``; every look at the setting carries the same shared error
    (``split.components(mode)[0]``, Gaussian) plus its own per-look error; the rule decides
    look k on the mean of the k looks so far with the distribution of that mean (a
    repeated look at the same setting averages only the per-look part), up to
    ``max_remeasure`` repeated looks, then rejects (fail safe). ``mode``: in_place or
    move_away (default: ``split.remeasure_mode()``; next_setting is scored as in_place,
    i.e. what looking again here would give). ``single``: the distribution the first look
    is decided with (default Gaussian(mean, sd) of the split).
    P(accept | T) = E_S[g(T + mean + S)] with g from :func:`_acceptance_by_c`."""
    t = check_threshold(threshold)
    tol = check_tolerance(tolerance_mm)
    if max_remeasure < 0:
        raise ValueError(f"max_remeasure {max_remeasure} must be >= 0")
    mode = mode or split.remeasure_mode()
    if mode == NEXT_SETTING:
        mode = IN_PLACE
    ss, sj = split.components(mode)
    sd = split.sd_mm
    eps = 1e-10
    t_lo, t_hi = quantile(prior, eps), quantile(prior, 1 - eps)
    p_scale = max(quantile(prior, 0.8413) - quantile(prior, 0.1587), 0.0) / 2
    # a shared part below 1/20 of the error's sd is resolved by no grid that matters here: the
    # step follows the tolerance, the prior and the whole error (the CDF cell weights put a
    # narrow shared part into one or two cells)
    scales = [2 * tol / cells_per_tolerance] + [s / 20 for s in (ss, p_scale, sd) if s > sd / 20]
    h = min(scales)
    n_tol = max(int(math.ceil(2 * tol / h)), 1)
    h = 2 * tol / n_tol
    lsl, usl = nominal_mm - tol, nominal_mm + tol
    k_lo = int(math.floor((min(t_lo, lsl) - lsl) / h)) - 1
    k_hi = int(math.ceil((max(t_hi, usl) - lsl) / h)) + 1
    if k_hi - k_lo > 4_000_000:
        raise ValueError("correlated_rule_risks: prior spread too wide for the error scale (grid > 4e6 cells)")
    t_edges = lsl + h * np.arange(k_lo, k_hi + 1)
    pt = np.diff(np.asarray(prior.cdf(t_edges), dtype=float))
    t_mid = (t_edges[:-1] + t_edges[1:]) / 2
    shared = Gaussian(split.mean_mm, ss)
    e_lo, e_hi = quantile(shared, eps), quantile(shared, 1 - eps)
    j_lo = int(math.floor(e_lo / h)) - 1
    j_hi = int(math.ceil(e_hi / h)) + 1
    e_edges = h * (np.arange(j_lo, j_hi + 1) - 0.5)
    we = np.diff(np.asarray(shared.cdf(e_edges), dtype=float))
    e_mid = (e_edges[:-1] + e_edges[1:]) / 2
    m = t_mid[0] + e_mid[0] + h * np.arange(t_mid.size + e_mid.size - 1)
    # g is 0 far outside the band (every look rejects) and needs the grid only where it moves
    reach = 9 * max(sd, h) + 9 * sj * math.sqrt(max_remeasure + 1)
    inside = (m > lsl - reach) & (m < usl + reach)
    g = np.zeros(m.size)
    u1 = np.zeros(m.size)
    if inside.any():
        g[inside], u1[inside] = _acceptance_by_c(m[inside], nominal_mm, tol, t, split, mode,
                                                 max_remeasure, single)
    p_acc_t = np.clip(signal.correlate(g, we, mode="valid", method="auto"), 0.0, 1.0)
    u = np.clip(signal.correlate(u1, we, mode="valid", method="auto"), 0.0, 1.0)
    conf = (t_mid >= lsl) & (t_mid <= usl)
    p_conf = float(np.sum(pt[conf]))
    p_non = float(np.sum(pt[~conf]))
    fa = float(np.sum(pt[~conf] * p_acc_t[~conf]))
    fr = float(np.sum(pt[conf] * (1.0 - p_acc_t[conf])))
    first = single if single is not None else Gaussian(split.mean_mm, sd)
    zone_pc = np.asarray(p_conform(m, nominal_mm, tol, first))
    zone = m[zone_pc >= t]
    zone_t = (float(zone.min() - h / 2), float(zone.max() + h / 2)) if zone.size else (math.nan, math.nan)
    return RuleRisks(
        false_accept=fa, false_reject=fr, p_conforming=p_conf,
        false_accept_given_nonconforming=fa / p_non if p_non > 0 else 0.0,
        false_reject_given_conforming=fr / p_conf if p_conf > 0 else 0.0,
        p_accept=float(np.sum(pt * p_acc_t)),
        p_undecided_first=float(np.sum(pt * u)),
        acceptance_zone_mm=zone_t, max_remeasure=int(max_remeasure))


def accept_given_true(true_mm, nominal_mm: float, tolerance_mm: float, threshold: float, split: ErrorSplit,
                      max_remeasure: int = 0, mode: str | None = None, single=None,
                      cells_per_tolerance: int = 400, n_shared: int = 241) -> np.ndarray:
    """P(the rule accepts | true length) for every value of ``true_mm`` (array), the rule of
    :func:`correlated_rule_risks`: g(c) (:func:`_acceptance_by_c`) on a grid of c = true +
    mean + shared error, interpolated, and averaged over the shared error (Gaussian, cell
    weights from its CDF over +-8 sd in ``n_shared`` cells)."""
    t = check_threshold(threshold)
    tol = check_tolerance(tolerance_mm)
    mode = mode or split.remeasure_mode()
    if mode == NEXT_SETTING:
        mode = IN_PLACE
    ss, sj = split.components(mode)
    T = np.asarray(true_mm, dtype=float)
    flat = T.ravel()
    sd = split.sd_mm
    if ss > 0:
        z = np.linspace(-8.0, 8.0, n_shared + 1)
        w = np.diff(special.ndtr(z))
        w /= w.sum()
        S = ss * (z[:-1] + z[1:]) / 2
    else:
        w, S = np.ones(1), np.zeros(1)
    h = min([2 * tol / cells_per_tolerance] + [x / 20 for x in (sd, sj) if x > 0])
    reach = 9 * max(sd, h) + 9 * sj * math.sqrt(max_remeasure + 1)
    lo = max(flat.min() + split.mean_mm + S[0], nominal_mm - tol - reach)
    hi = min(flat.max() + split.mean_mm + S[-1], nominal_mm + tol + reach)
    out = np.zeros(flat.size)
    if hi > lo:
        c = np.arange(lo - h, hi + 2 * h, h)
        g, _ = _acceptance_by_c(c, nominal_mm, tol, t, split, mode, max_remeasure, single)
        x = flat[:, None] + split.mean_mm + S[None, :]
        out = np.interp(x, c, g, left=0.0, right=0.0) @ w
    return np.clip(out, 0.0, 1.0).reshape(T.shape)


# --------------------------------------------------------------------------- shared corners

@dataclass(frozen=True)
class CornerTerm:
    """One neighbour of a corrected entity (the plan's ``model.corner_correction``, made by
    planner/part_form.py correct_plan): its measured length at ``setting`` moves the entity's
    reading by ``g`` per mm of its deviation from ``cad_mm``."""
    entity: str
    g: float
    cad_mm: float
    setting: int


def corner_terms(plan) -> dict[tuple[int, str], tuple[CornerTerm, ...]]:
    """(setting index, entity) -> its neighbours, from the plan's ``model.corner_correction``
    (checked by the plan's schema; empty for a plan made without ``--part-form``)."""
    block = (getattr(plan, "model", None) or {}).get("corner_correction") or {}
    out = {}
    for si, ents in (block.get("settings") or {}).items():
        for name, c in ents.items():
            out[(int(si), str(name))] = tuple(CornerTerm(str(n["entity"]), float(n["g"]), float(n["cad_mm"]),
                                                         int(n["setting"])) for n in c["neighbours"])
    return out


# a neighbour measured further than this many of its tolerances from its CAD length is outside the
# range the linear shared-corner correction holds in (found by the pocket block's truth run: a
# part 1.9 tolerances out on top_front gave a corrected top_left 0.45 mm off)
CORRECTION_RANGE_TOL = 1.5


def corner_correction(terms, looks, limits=None) -> tuple[float | None, dict]:
    """The shared-corner correction of one entity (docs/planning.md): sum over the neighbours
    of g x (neighbour's measured length - its CAD length), the neighbour's measured length
    the mean of its usable looks at its setting (``looks(entity, setting)`` -> list of mm, the
    newest last). -> (correction mm to subtract from the entity's measured length, details per
    neighbour), or (None, details) when a neighbour has no usable look there: the entity is
    then not corrected and not decided (fail safe: the caller leaves it undecided, so it is
    rejected unless a later look of the neighbour comes in). ``limits`` (entity -> mm): a
    neighbour measured further than that from its CAD length is outside the correction's range
    (``details["beyond"]``): also (None, details), the entity not decided."""
    total = 0.0
    details: dict = {}
    missing, beyond = [], []
    for t in terms:
        v = [x for x in (looks(t.entity, t.setting) or []) if math.isfinite(x)]
        if not v:
            missing.append(f"{t.entity} (setting {t.setting})")
            continue
        m = float(np.mean(v))
        total += t.g * (m - t.cad_mm)
        details[t.entity] = {"g": t.g, "measured_mm": m, "looks": len(v), "setting": t.setting}
        lim = (limits or {}).get(t.entity)
        if lim is not None and abs(m - t.cad_mm) > lim:
            beyond.append(f"{t.entity} measured {m - t.cad_mm:+.3f} mm from its CAD length (limit {lim:g} mm)")
    if missing:
        details["missing"] = missing
    if beyond:
        details["beyond"] = beyond
    if missing or beyond:
        return None, details
    return total, details


# --------------------------------------------------------------------------- linearity

def linearity_terms(plan) -> dict[tuple[int, str], float]:
    """(setting index, entity) -> the gauge study's ``linearity_slope`` b (the error's slope on
    the part's deviation, controller/measure/study.py linearity; checked by the plan's schema
    to lie in (-0.5, 0.5)); empty for an uncertified plan or a type-1 study of one master."""
    block = getattr(plan, "certification", None) or {}
    out = {}
    for cs in block.get("settings") or ():
        for name, ce in (cs.get("entities") or {}).items():
            b = ce.get("linearity_slope")
            if b is not None:
                out[(int(cs["index"]), str(name))] = float(b)
    return out


def linearity_corrected(length_mm: float, nominal_mm: float, slope: float) -> float:
    """The reading corrected for the gauge's linearity: the study found m - nominal =
    (1 + b)(true - nominal) + a + r, so nominal + (m - nominal) / (1 + b) is the reading
    whose error (a + r) / (1 + b) the certificate holds (AIAG MSA linearity; the
    certificate's distribution is of this corrected reading)."""
    return nominal_mm + (length_mm - nominal_mm) / (1.0 + slope)
