"""Gauge study statistics: each entity's measured error at each planned setting, fitted and
compared with the plan, and the certified distribution the decision then uses.

Data: per repeat r and setting, three looks of every entity (controller/sequencer/study.py):
``tour`` (arrived from the previous setting), ``in_place`` (captured again, the arm still),
``away`` (after moving away and back). The error of a look is measured length minus the
reference (the simulated part's true length in a virtual study; the master part's
certified size in a type-1 study).

Per (setting, entity), with e_r the tour errors of n repeats:
- bias_mm = mean(e_r); observed_sd_mm = s = sd(e_r) (ddof 1); ratio = s / planned sd;
- independent_sd_mm^2 = var(tour - in_place) / 2 (what every capture draws anew);
  move^2 = max(var(tour - away) / 2 - independent^2, 0) (what moving away and back draws
  anew); shared_sd_mm^2 = max(s^2 - independent^2, 0) (what looks at the setting share
  when the arm stays); move is capped at shared;
- Cg = 0.2 T / (6 s), Cgk = (0.1 T - |bias|) / (3 s), T = 2 tolerance_mm (the type-1
  study convention of VDA 5 / Bosch booklet 10 / AIAG MSA: 20 % of the tolerance width
  against the 6 s spread; Cg, Cgk >= 1.33 is the usual acceptance);
- gof_p: Shapiro-Wilk p-value of e_r against a normal (n >= 3), the goodness of fit of the
  Gaussian the decision will assume;
- certified: the predictive distribution of the next look's error given the n repeats
  (Gaussian errors, unknown mean and sd, the reference prior): Student t with n - 1
  degrees of freedom, centre the bias, scale s sqrt(1 + 1/n), stored as a quantile table
  (``quantiles``) with mean_mm = bias and sd_mm = s sqrt(1 + 1/n). Few repeats give heavy
  tails (n = 2: a Cauchy), so a short study cannot certify a narrower distribution than its
  data support; for large n it tends to N(bias, s). The split parts are scaled likewise.

Linearity (:func:`linearity`): in a virtual study every repeat is a new part, each with its
own true deviation x_r = true - nominal. The error of a look may depend on it (the pocket
block's top_front: e = -0.015 - 0.031 x + r, the gauge shrinks every deviation by 3 %):
the error averaged over the production spread is then not the error at the tolerance
limit, where the decision matters, and a part just outside is read inside (the false
accept of the pocket run's part 1035). With at least LINEARITY_MIN_N repeats whose x
vary, the tour errors are regressed on x (the linearity study of AIAG MSA, 4th ed., ch.
III-B: bias against the reference value), e = a + b x + r; the certified ``linearity_slope``
is b, the reading is corrected to nominal + (m - nominal) / (1 + b) before it is decided
(controller.decision.linearity_corrected) and every figure above is of the corrected
looks' errors (e - b x) / (1 + b). The certified Student t then has n - 2 degrees of
freedom and the predictive scale of the regression at the tolerance limit x0 = +-tol,
s sqrt(1 + 1/n + max (x0 - mean x)^2 / Sxx) (the uncertainty of b enters there;
``linearity_sd_mm`` = s sqrt(max (x0 - mean x)^2 / Sxx) is that part of sd_mm). The slope is
fitted only where a t test at 1 % tells it from 0 (AIAG's linearity acceptance); a type-1
study of one master (one x) has no slope.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats

from controller.report import gauge_type1

LOOKS = ("tour", "in_place", "away")
_P = [0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.16, 0.25, 0.35]
QUANTILE_P = np.array(_P + [0.5] + [1 - p for p in reversed(_P)])
LINEARITY_MIN_N = 10       # repeats with a known deviation needed to fit a slope (the regression's n - 2 dof)
LINEARITY_ALPHA = 0.01     # the slope is corrected only where a two-sided t test rejects b = 0 at this level


@dataclass
class Cell:
    """The looks of one entity at one setting: errors (mm) per repeat and look."""
    setting: int
    entity: str
    errors: dict = field(default_factory=lambda: {k: [] for k in LOOKS})   # look -> [error or nan]
    deviations: dict = field(default_factory=lambda: {k: [] for k in LOOKS})   # look -> [true - nominal or nan]

    def add(self, look: str, error_mm: float, deviation_mm: float = math.nan) -> None:
        self.errors[look].append(float(error_mm))
        self.deviations[look].append(float(deviation_mm))


def linearity(errors, deviations) -> float | None:
    """The slope b of the tour errors on the parts' true deviations, e = a + b x + r (least
    squares; module doc, AIAG MSA linearity), or None: fewer than LINEARITY_MIN_N repeats with
    a finite error and deviation, deviations that do not vary (one master part), or a slope
    the t test (b / se(b), n - 2 dof) does not tell from 0 at LINEARITY_ALPHA: then the
    study's sd holds the slope's scatter as before and fitting it would only widen the
    certificate by its uncertainty."""
    e, x = np.asarray(errors, float), np.asarray(deviations, float)
    n = min(e.size, x.size)
    e, x = e[:n], x[:n]
    ok = np.isfinite(e) & np.isfinite(x)
    e, x = e[ok], x[ok]
    if e.size < LINEARITY_MIN_N:
        return None
    sxx = float(np.sum((x - x.mean()) ** 2))
    if sxx <= 1e-18:
        return None
    b = float(np.sum((x - x.mean()) * (e - e.mean())) / sxx)
    res = e - e.mean() - b * (x - x.mean())
    se = math.sqrt(float(res @ res) / (e.size - 2) / sxx)
    if se > 0 and abs(b) / se < stats.t.ppf(1 - LINEARITY_ALPHA / 2, e.size - 2):
        return None                         # not significant: no linearity to correct (AIAG's t test)
    return b if abs(b) < 0.5 else None      # a gain outside (0.5, 1.5) is no linearity error to correct


def _linear_corrected(c: Cell, b: float) -> dict:
    """The looks' errors of the reading corrected for the slope b: (e - b x) / (1 + b)."""
    out = {}
    for k in LOOKS:
        e, x = np.asarray(c.errors[k], float), np.asarray(c.deviations[k], float)
        out[k] = list((e - b * x) / (1 + b))      # a look without its deviation is NaN: not used
    return out


def _pairs(a, b) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = min(a.size, b.size)
    d = a[:n] - b[:n]
    return d[np.isfinite(d)]


def fit_cell(c: Cell, tolerance_mm: float, planned_mean_mm: float, planned_sd_mm: float,
             planned_split=None) -> dict:
    """The figures of the module doc for one (setting, entity)."""
    slope = linearity(c.errors["tour"], c.deviations["tour"])
    if slope is not None:
        x_all = np.asarray(c.deviations["tour"], float)
        e_raw = np.asarray(c.errors["tour"], float)
        x = x_all[np.isfinite(x_all) & np.isfinite(e_raw)]
        c = Cell(c.setting, c.entity, _linear_corrected(c, slope), c.deviations)
    e = np.asarray(c.errors["tour"], float)
    e = e[np.isfinite(e)]
    n = int(e.size)
    out: dict[str, Any] = {"setting": c.setting, "n": n, "planned_mean_mm": planned_mean_mm,
                           "planned_sd_mm": planned_sd_mm}
    if planned_split is not None:
        out["planned_shared_sd_mm"] = planned_split.shared_sd_mm
        out["planned_independent_sd_mm"] = planned_split.independent_sd_mm
    if n < 2:
        out.update(observed_sd_mm=math.nan, ratio=math.nan, bias_mm=math.nan, cg=math.nan, cgk=math.nan,
                   gof_p=math.nan, certified=None, reason=f"only {n} usable look(s)")
        return out
    dof = n - 2 if slope is not None else n - 1
    s = float(np.std(e, ddof=n - dof))
    bias = float(np.mean(e))
    g = gauge_type1(e, tolerance_mm, 0.0)
    d_in = _pairs(c.errors["tour"], c.errors["in_place"])
    d_aw = _pairs(c.errors["tour"], c.errors["away"])
    indep = math.sqrt(float(np.mean(d_in ** 2)) / 2) if d_in.size else math.nan
    moved = math.sqrt(float(np.mean(d_aw ** 2)) / 2) if d_aw.size else math.nan
    if not math.isfinite(indep):
        indep = 0.0                       # no pairs: no evidence that looks average
    shared = math.sqrt(max(s ** 2 - indep ** 2, 0.0))
    move = math.sqrt(max(moved ** 2 - indep ** 2, 0.0)) if math.isfinite(moved) else 0.0
    move = min(move, shared)
    gof = float(stats.shapiro(e).pvalue) if n >= 3 and s > 0 else math.nan
    f = math.sqrt(1 + 1 / n)
    if slope is not None:      # the regression's predictive at the tolerance limit (module doc)
        lever = max((tolerance_mm - x.mean()) ** 2, (tolerance_mm + x.mean()) ** 2) / float(np.sum((x - x.mean()) ** 2))
        f = math.sqrt(1 + 1 / n + lever)
    scale = s * f
    # sample-based (mean of squares) split estimates can exceed s: keep them consistent with the scale
    indep_c = min(indep * f, scale)
    shared_c = math.sqrt(max(scale ** 2 - indep_c ** 2, 0.0))
    move_c = min(move * f, shared_c)
    quants = None
    if scale > 0:
        q = bias + scale * stats.t.ppf(QUANTILE_P, dof)
        quants = [[float(p), float(v)] for p, v in zip(QUANTILE_P, q)]
    ratio = s / planned_sd_mm if planned_sd_mm > 0 else math.nan
    out.update(observed_sd_mm=s, ratio=ratio, bias_mm=bias,
               cg=g["cg"], cgk=g["cgk"], gof_p=gof, shared_sd_mm=shared, move_sd_mm=move,
               independent_sd_mm=indep,
               certified={"mean_mm": bias, "sd_mm": scale, "shared_sd_mm": shared_c, "move_sd_mm": move_c,
                          "independent_sd_mm": indep_c, "n": n, "planned_sd_mm": planned_sd_mm,
                          "ratio": _finite(ratio), "bias_mm": bias,
                          "cg": _finite(g["cg"]), "cgk": _finite(g["cgk"]), "gof_p": _finite(gof)})
    out["linearity_slope"] = slope
    if slope is not None:
        out["certified"].update(linearity_slope=slope, linearity_sd_mm=s * math.sqrt(lever))
    if quants is not None:
        out["certified"]["quantiles"] = quants
    return out


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None
