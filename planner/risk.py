"""Predicted false-reject and false-accept rates of a plan at plan time (issue 13).

The decision rule (design.md, "Decision rule"; controller/decision.py): with the planned error
distribution F of an entity (here Gaussian(mean, sd), sd^2 = shared^2 + independent^2), a
measured length m conforms with probability P_c(m) = F(m - nom + tol) - F(m - nom - tol);
accept at P_c >= t, reject at 1 - P_c >= t, otherwise re-measure (at most R times), then
reject (fail safe). P_c is symmetric and unimodal about nom + mean, so the rule is two
guard bands on x = m - nom - mean: accept |x| <= g_a, reject |x| >= g_r.

Looks at one part share the shared part of the error (robot systematic, calibration):
m_i = T + mean + S + U_i, S ~ N(0, shared^2) once per part, U_i ~ N(0, independent^2) per
look. Given T and S, one look accepts with a = P(|y + U| <= g_a), rejects with
r = P(|y + U| >= g_r), y = T - nom + S, and P(accept) = a (1 + u + ... + u^R), u = 1 - a - r.
The true length T ~ N(nom, process_sd^2) (``requirements.process_sd_mm``). Integrated by a
fine grid in S and in T.

Entity rates: false_reject_rate = P(rejected | conforming), false_accept_rate =
P(accepted and nonconforming) (per part inspected). Part rates (entities independent):
P(part rejected | part conforms) and P(every entity accepted and some nonconforming).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import optimize
from scipy.special import ndtr

MAX_REMEASURE = 2          # the sequencer's default (controller/sequencer/cycle.py)


def guard_bands(tol: float, sd: float, threshold: float) -> tuple[float, float]:
    """(g_a, g_r): |x| <= g_a accepts, |x| >= g_r rejects, x = m - nom - mean (mm)."""
    if sd <= 0:
        return tol, tol

    def pc(x):
        return ndtr((tol - x) / sd) - ndtr((-tol - x) / sd)
    if pc(0.0) < threshold:
        g_a = -1.0                                  # nothing accepts
    else:
        g_a = optimize.brentq(lambda x: pc(x) - threshold, 0.0, tol + 40 * sd, xtol=1e-12 * (tol + sd))
    if 1.0 - pc(0.0) >= threshold:
        g_r = 0.0
    else:
        g_r = optimize.brentq(lambda x: 1.0 - pc(x) - threshold, 0.0, tol + 40 * sd, xtol=1e-12 * (tol + sd))
    return g_a, g_r


# ndtr(z) is exactly 1.0 for z >= 9 (the tail, 1.1e-19, is below half an ulp of 1) and exactly
# 0.0 for z <= -40 (it underflows); tests/unit/test_risk.py checks both densely
_NDTR_ONE, _NDTR_ZERO = 9.0, -40.0
_ROWS = 4                  # shared-grid nodes per block in entity_risks (small: the block stays in cache)


def _ndtr_exact_ends(z):
    """ndtr(z), bit for bit, for a (m, n) block: the leading columns where every value is >= 9
    are 1.0 and the trailing columns where every value is <= -40 are 0.0 without evaluating
    them (a look's y grid is sorted, so these are most of the block); ndtr does the rest."""
    z = np.asarray(z, float)
    if z.ndim != 2 or z.size == 0:
        return ndtr(z)
    inner_lo = ~(z.min(axis=0) >= _NDTR_ONE)         # some value below 9 (or NaN) in the column
    inner_hi = ~(z.max(axis=0) <= _NDTR_ZERO)        # some value above -40 (or NaN)
    n = z.shape[1]
    head = int(np.argmax(inner_lo)) if inner_lo.any() else n
    tail = n - int(np.argmax(inner_hi[::-1])) if inner_hi.any() else 0
    out = np.empty_like(z)
    out[:, :head] = 1.0
    out[:, head:tail] = ndtr(z[:, head:tail])
    out[:, tail:] = 0.0
    return out


def _p_abs_le(y, s, g):
    """P(|y + U| <= g), U ~ N(0, s^2)."""
    if g < 0:
        return np.zeros_like(y)
    if s <= 0:
        return (np.abs(y) <= g).astype(float)
    return _ndtr_exact_ends((g - y) / s) - _ndtr_exact_ends((-g - y) / s)


def _geometric(u, n):
    """1 + u + ... + u^n, bit for bit as sum(u ** i for i in range(n + 1)): 0 + u**0 is 1.0,
    u**1 is u and u**2 is u * u (numpy squares), so the first three terms need no power."""
    if n < 1:
        return np.ones_like(u)
    geo = 1.0 + u
    for i in range(2, n + 1):
        geo = geo + (u * u if i == 2 else u ** i)
    return geo


def _accept_probability(t, xs, ws, shared_sd, independent_sd, g_a, g_r, max_remeasure):
    """P(accept | T - nom = t) (n_true,), summed over the shared grid (xs, ws) node by node in
    order (the same sum as one node at a time), the nodes taken _ROWS at a time."""
    p_acc = np.zeros_like(t)
    for k in range(0, xs.size, _ROWS):
        y = t[None, :] + (shared_sd * xs[k:k + _ROWS])[:, None]
        a = _p_abs_le(y, independent_sd, g_a)
        r = 1.0 - _p_abs_le(y, independent_sd, g_r) if g_r > 0 else np.ones_like(y)
        u = np.clip(1.0 - a - r, 0.0, 1.0)
        acc = np.clip(a * _geometric(u, max_remeasure), 0.0, 1.0)
        for w, row in zip(ws[k:k + _ROWS], acc):
            p_acc += w * row
    return p_acc


def entity_risks(tol: float, threshold: float, process_sd: float, shared_sd: float, independent_sd: float,
                 *, process_mean: float = 0.0, max_remeasure: int = MAX_REMEASURE, n_shared: int = 321,
                 n_true: int = 4001) -> dict:
    """Rates of one entity (see the module doc). process_mean: the process mean minus nominal
    (mm); the error's mean cancels (the rule centres on it). -> dict with false_reject_rate,
    false_accept_rate, p_conforming, p_accept, guard bands."""
    if not (tol > 0 and process_sd >= 0 and shared_sd >= 0 and independent_sd >= 0):
        raise ValueError(f"entity_risks: need tol > 0 and sds >= 0, got {tol}, {process_sd}, {shared_sd}, "
                         f"{independent_sd}")
    sd = math.hypot(shared_sd, independent_sd)
    g_a, g_r = guard_bands(tol, sd, threshold)
    span = 8.0 * max(process_sd, 1e-9) + abs(process_mean)
    lo, hi = min(-span, -tol - 8 * sd), max(span, tol + 8 * sd)
    t = np.linspace(lo, hi, n_true)                         # T - nom
    if process_sd > 0:
        w_t = np.exp(-0.5 * ((t - process_mean) / process_sd) ** 2)
        w_t /= w_t.sum()
    else:
        w_t = np.zeros_like(t)
        w_t[np.argmin(np.abs(t - process_mean))] = 1.0
    # the shared part on a uniform grid (the look's accept indicator is a step in S when the
    # independent part is small: a Gauss rule would converge slowly)
    xs = np.linspace(-8.0, 8.0, n_shared) if shared_sd > 0 else np.zeros(1)
    ws = np.exp(-0.5 * xs * xs)
    ws = ws / ws.sum()
    p_acc = _accept_probability(t, xs, ws, shared_sd, independent_sd, g_a, g_r, max_remeasure)
    conf = np.abs(t) <= tol
    p_conf = float(np.sum(w_t[conf]))
    fr = float(np.sum(w_t[conf] * (1.0 - p_acc[conf])))
    fa = float(np.sum(w_t[~conf] * p_acc[~conf]))
    return {"false_reject_rate": fr / p_conf if p_conf > 0 else 0.0, "false_accept_rate": fa,
            "p_conforming": p_conf, "p_accept": float(np.sum(w_t * p_acc)),
            "acceptance_band_mm": g_a, "rejection_band_mm": g_r, "max_remeasure": int(max_remeasure)}


def part_risks(entity: list[dict]) -> dict:
    """Part rates from independent entities' rates (see the module doc)."""
    p_conf = float(np.prod([e["p_conforming"] for e in entity]))
    keep = float(np.prod([1.0 - e["false_reject_rate"] for e in entity]))
    p_acc = float(np.prod([e["p_accept"] for e in entity]))
    acc_and_conf = float(np.prod([(1.0 - e["false_reject_rate"]) * e["p_conforming"] for e in entity]))
    return {"false_reject_rate": 1.0 - keep, "false_accept_rate": max(p_acc - acc_and_conf, 0.0),
            "p_conforming": p_conf}
