"""The imprecise-reading guard of the decision rule (re-exported by controller/decision.py):
a usable reading whose fit states a length sd far above the certified repeat sd is not decided
on the certificate (docs/sequencer.md, "Imprecise readings")."""
from __future__ import annotations

import math

import numpy as np

# a reading whose own stated length sd exceeds this many times the certified repeat sd is not
# decided on the certificate: over the 3,416 readings of the 2026-12-25 100-repeat truth runs
# (stepped and pocket block, 200 parts each) the ratio was at most 1.08, except for one gross
# reading at 4.05 (the stepped block's part 1153, e1, +0.0685 mm off). A certified repeat sd is
# taken at its 95 % upper confidence bound (sd_upper_factor of the study's repeats: 1.16 x at
# 100, 31.9 x at 2), so a small study whose few looks agreed by chance does not refuse every
# reading (the pocket block's 2-repeat study on sim_motion: floor_left's certified sd 5.8e-6 mm)
IMPRECISE_FACTOR = 2.0


def sd_upper_factor(n: int) -> float:
    """The 95 % upper confidence bound of a normal sd from ``n`` values, as a factor of the
    sample sd: sqrt((n - 1) / chi2_0.025(n - 1))."""
    from scipy.stats import chi2

    return float(np.sqrt((n - 1) / chi2.ppf(0.025, n - 1)))


def imprecise_reading(length_sd_px: float | None, length_px: float, length_mm: float,
                      repeat_sd_mm: float | None, factor: float = IMPRECISE_FACTOR,
                      n: int | None = None) -> str | None:
    """Why a usable reading cannot be decided on the plan's distribution, or None. The
    distribution (the gauge study's certificate, or the budget) holds for readings as precise
    as the ones it was made from: their spread between looks is ``repeat_sd_mm`` (the decision
    split's move and per-capture parts). A reading whose fit states a length sd (``length_sd_px``,
    covariance-propagated, in mm by the reading's own scale) above ``factor`` times that is
    outside what the certificate describes, and is re-measured instead (fail safe). ``n``: the
    gauge study's repeats the repeat sd was estimated from; the limit is then ``factor`` times
    its 95 % upper confidence bound (:func:`sd_upper_factor`)."""
    if length_sd_px is None or repeat_sd_mm is None or not (repeat_sd_mm > 0) or not (length_px > 0):
        return None
    stated = float(length_sd_px) * float(length_mm) / float(length_px)
    bound = sd_upper_factor(int(n)) if n is not None and int(n) >= 2 else 1.0
    if not math.isfinite(stated) or stated <= factor * bound * repeat_sd_mm:
        return None
    limit = f"{factor:g}x" if n is None or bound == 1.0 else (
        f"{factor:g}x its 95 % upper bound from {int(n)} repeats, {factor * bound:.3g}x")
    return (f"imprecise reading: its fit's length sd {stated:.4f} mm is {stated / repeat_sd_mm:.1f}x the "
            f"certified repeat sd {repeat_sd_mm:.4f} mm (limit {limit}): not decided on the certificate")
