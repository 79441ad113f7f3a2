"""A truth run's observed scatter against the certificate it ran with (benchmarks/truth_run.py):
per entity the ratio of the observed sd to the study's and whether the two are one sd given
both sample sizes (a two-sided F test), the figure the issue's +-25 % band does not give.

The study certifies the predictive scale sd_mm = s sqrt(1 + 1/n) (controller/measure/study.py;
with a linearity slope, s sqrt(1 + 1/n + lever), linearity_sd_mm = s sqrt(lever) being the
slope's uncertainty at the tolerance limit). Its s has nu = n - 1 degrees of freedom (n - 2
with a slope). The run's sd s_r of m parts' errors then tests against it by
F = s_r^2 / s^2 ~ F(m - 1, nu) when the certificate is the cell's scatter. With n = 30 and
m = 100 a true certificate lands within +-25 % with probability 0.90 per entity (0.36 for all
of 10; tests/unit/test_truth_consistency.py): the band is no test at this n, the p-value is.
"""
from __future__ import annotations

import math

from scipy import stats


def certificate_consistency(plan, measurement_error: dict) -> dict:
    """entity -> {setting, certified_n, linearity_slope, certified_sd_mm, study_sd_mm, ratio,
    ratio_p}: ``measurement_error`` as truthlib.records gives it (sd_mm, n, setting per entity);
    ratio = observed sd / certified sd_mm (the issue's figure); ratio_p the two-sided F-test
    p-value of the observed sd against the study's s. Entities without a certificate at their
    setting are left out."""
    block = getattr(plan, "certification", None) or {}
    cert = {(int(cs["index"]), str(n)): ce for cs in block.get("settings") or () for n, ce in cs["entities"].items()}
    out = {}
    for name, e in measurement_error.items():
        ce = cert.get((e.get("setting"), name))
        if ce is None or not (e.get("n", 0) > 1 and math.isfinite(e.get("sd_mm", math.nan))):
            continue
        n, slope = int(ce["n"]), ce.get("linearity_slope")
        nu = n - (2 if slope is not None else 1)
        lin = float(ce.get("linearity_sd_mm") or 0.0)
        s_study = math.sqrt(max(ce["sd_mm"] ** 2 - lin ** 2, 0.0) / (1 + 1 / n))
        F = (e["sd_mm"] / s_study) ** 2 if s_study > 0 else math.inf
        p = 2 * min(stats.f.sf(F, e["n"] - 1, nu), stats.f.cdf(F, e["n"] - 1, nu))
        out[name] = {"setting": e["setting"], "certified_n": n, "linearity_slope": slope,
                     "certified_sd_mm": float(ce["sd_mm"]), "study_sd_mm": s_study,
                     "ratio": e["sd_mm"] / float(ce["sd_mm"]), "ratio_p": min(float(p), 1.0)}
    return out


def band_probability(n_study: int, n_run: int, band: float = 0.25, slope: bool = False) -> float:
    """P(observed sd / certified sd_mm within 1 +- band) when the certificate is right: the run's
    s_r^2 / s^2 ~ F(n_run - 1, nu), sd_mm = s sqrt(1 + 1/n) (closed form)."""
    nu = n_study - (2 if slope else 1)
    k = 1 + 1 / n_study
    return float(stats.f.cdf((1 + band) ** 2 * k, n_run - 1, nu) - stats.f.cdf((1 - band) ** 2 * k, n_run - 1, nu))
