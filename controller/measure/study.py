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


@dataclass
class Cell:
    """The looks of one entity at one setting: errors (mm) per repeat and look."""
    setting: int
    entity: str
    errors: dict = field(default_factory=lambda: {k: [] for k in LOOKS})   # look -> [error or nan]

    def add(self, look: str, error_mm: float) -> None:
        self.errors[look].append(float(error_mm))


def _pairs(a, b) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = min(a.size, b.size)
    d = a[:n] - b[:n]
    return d[np.isfinite(d)]


def fit_cell(c: Cell, tolerance_mm: float, planned_mean_mm: float, planned_sd_mm: float,
             planned_split=None) -> dict:
    """The figures of the module doc for one (setting, entity)."""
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
    s = float(np.std(e, ddof=1))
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
    scale = s * math.sqrt(1 + 1 / n)
    f = math.sqrt(1 + 1 / n)
    # sample-based (mean of squares) split estimates can exceed s: keep them consistent with the scale
    indep_c = min(indep * f, scale)
    shared_c = math.sqrt(max(scale ** 2 - indep_c ** 2, 0.0))
    move_c = min(move * f, shared_c)
    quants = None
    if scale > 0:
        x = bias + scale * stats.t.ppf(QUANTILE_P, n - 1)
        quants = [[float(p), float(v)] for p, v in zip(QUANTILE_P, x)]
    ratio = s / planned_sd_mm if planned_sd_mm > 0 else math.nan
    out.update(observed_sd_mm=s, ratio=ratio, bias_mm=bias,
               cg=g["cg"], cgk=g["cgk"], gof_p=gof, shared_sd_mm=shared, move_sd_mm=move,
               independent_sd_mm=indep,
               certified={"mean_mm": bias, "sd_mm": scale, "shared_sd_mm": shared_c, "move_sd_mm": move_c,
                          "independent_sd_mm": indep_c, "n": n, "planned_sd_mm": planned_sd_mm,
                          "ratio": _finite(ratio), "bias_mm": bias,
                          "cg": _finite(g["cg"]), "cgk": _finite(g["cgk"]), "gof_p": _finite(gof)})
    if quants is not None:
        out["certified"]["quantiles"] = quants
    return out


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None
