"""Guard-banded conformance decision and the risks it implies.

The rule (/work/shared/design.md, "Decision rule"; in the spirit of ISO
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

Distributions are small objects with a vectorised ``cdf(x)``, ``ppf(p)`` and a
``mean`` (:class:`Gaussian`, :class:`QuantileTable`, :class:`CdfDistribution`);
anything with ``cdf`` and ``mean`` works.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Protocol, runtime_checkable

import numpy as np
from scipy import optimize, signal, special

from common.limits import THRESHOLD_RANGE

ACCEPT, REJECT, UNDECIDED, FAILED = "accept", "reject", "undecided", "failed"


@runtime_checkable
class ErrorDistribution(Protocol):
    @property
    def mean(self) -> float: ...

    def cdf(self, x): ...


# --------------------------------------------------------------------------- distributions

@dataclass(frozen=True)
class Gaussian:
    """Normal distribution N(mean, sd^2) (mm). sd = 0 is a point mass at mean."""
    mean: float
    sd: float

    def __post_init__(self):
        if not math.isfinite(self.mean):
            raise ValueError(f"Gaussian: mean must be finite, got {self.mean!r}")
        if not (math.isfinite(self.sd) and self.sd >= 0):
            raise ValueError(f"Gaussian: sd must be finite and >= 0, got {self.sd!r}")

    def cdf(self, x):
        x = np.asarray(x, dtype=float)
        if self.sd == 0:
            out = (x >= self.mean).astype(float)
        else:
            out = special.ndtr((x - self.mean) / self.sd)
        return out if out.ndim else float(out)

    def ppf(self, p):
        p = np.asarray(p, dtype=float)
        out = self.mean + self.sd * special.ndtri(p)
        return out if out.ndim else float(out)

    def sample(self, rng: np.random.Generator, size) -> np.ndarray:
        return rng.normal(self.mean, self.sd, size)


class QuantileTable:
    """Distribution given by quantiles: ``p`` (increasing, in [0, 1]) and ``x`` (mm,
    increasing). The CDF is piecewise linear through the points; below the
    first and above the last point the end segments are extended linearly to
    probability 0 and 1 (so the tails are bounded, and stated, not guessed)."""

    def __init__(self, p, x, mean: float | None = None):
        p = np.asarray(p, dtype=float)
        x = np.asarray(x, dtype=float)
        if p.ndim != 1 or p.shape != x.shape or p.size < 2:
            raise ValueError(f"QuantileTable: need two equal-length 1-D arrays of at least 2 points, "
                             f"got shapes {p.shape} and {x.shape}")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(x))):
            raise ValueError("QuantileTable: quantiles must be finite")
        if p[0] < 0 or p[-1] > 1 or np.any(np.diff(p) <= 0):
            raise ValueError(f"QuantileTable: probabilities must increase strictly within [0, 1], got {p.tolist()}")
        if np.any(np.diff(x) <= 0):
            raise ValueError(f"QuantileTable: quantile values must increase strictly, got {x.tolist()}")
        ps, xs = list(p), list(x)
        if ps[0] > 0:
            slope = (x[1] - x[0]) / (p[1] - p[0])
            ps.insert(0, 0.0)
            xs.insert(0, x[0] - p[0] * slope)
        if ps[-1] < 1:
            slope = (x[-1] - x[-2]) / (p[-1] - p[-2])
            ps.append(1.0)
            xs.append(x[-1] + (1 - p[-1]) * slope)
        self._p = np.array(ps)
        self._x = np.array(xs)
        table_mean = float(np.sum(np.diff(self._p) * (self._x[1:] + self._x[:-1]) / 2))
        self.mean = table_mean if mean is None else float(mean)

    def cdf(self, x):
        out = np.interp(np.asarray(x, dtype=float), self._x, self._p, left=0.0, right=1.0)
        return out if np.ndim(out) else float(out)

    def ppf(self, p):
        out = np.interp(np.asarray(p, dtype=float), self._p, self._x)
        return out if np.ndim(out) else float(out)

    def sample(self, rng: np.random.Generator, size) -> np.ndarray:
        return self.ppf(rng.uniform(0.0, 1.0, size))

    def __repr__(self) -> str:
        return f"QuantileTable({len(self._p)} points, mean={self.mean:.6g})"


class CdfDistribution:
    """Wraps a planner-supplied ``cdf`` callable (vectorised or scalar)."""

    def __init__(self, cdf: Callable, mean: float):
        self._cdf = cdf
        self.mean = float(mean)

    def cdf(self, x):
        x = np.asarray(x, dtype=float)
        try:
            out = np.asarray(self._cdf(x), dtype=float)
            if out.shape != x.shape:
                raise ValueError
        except (TypeError, ValueError):
            out = np.vectorize(lambda v: float(self._cdf(v)), otypes=[float])(x)
        return out if out.ndim else float(out)

    def ppf(self, p):
        return _quantile_by_search(self, float(p))


def _quantile_by_search(dist, p: float) -> float:
    width = 1.0
    lo, hi = dist.mean - width, dist.mean + width
    for _ in range(60):
        if dist.cdf(lo) < p:
            break
        lo -= width
        width *= 2
    width = 1.0
    for _ in range(60):
        if dist.cdf(hi) > p:
            break
        hi += width
        width *= 2
    return float(optimize.brentq(lambda v: dist.cdf(v) - p, lo, hi, xtol=1e-12))


def quantile(dist, p: float) -> float:
    ppf = getattr(dist, "ppf", None)
    return float(ppf(p)) if ppf is not None else _quantile_by_search(dist, p)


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
