"""The truth run's check of the observed scatter against the certificate (benchmarks/truthlib/
consistency.py): the +-25 % band's probability for a right certificate against a Monte Carlo of
the two sample sds, and the F test's p-value on a run that does and one that does not match."""
from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from truthlib.consistency import band_probability, certificate_consistency  # noqa: E402


@pytest.mark.parametrize("n_study,n_run,slope", [(30, 99, False), (30, 99, True), (100, 193, False)])
def test_band_probability_against_a_monte_carlo(n_study, n_run, slope):
    rng = np.random.default_rng(1)
    nu = n_study - (2 if slope else 1)
    s = np.sqrt(rng.chisquare(nu, 400000) / nu) * np.sqrt(1 + 1 / n_study)     # the certified sd_mm, sigma 1
    r = np.sqrt(rng.chisquare(n_run - 1, 400000) / (n_run - 1)) / s
    mc = float(np.mean((r >= 0.75) & (r <= 1.25)))
    assert band_probability(n_study, n_run, slope=slope) == pytest.approx(mc, abs=0.003)
    if (n_study, n_run, slope) == (30, 99, False):       # the pocket run: 10 entities
        p = band_probability(30, 99)
        assert 0.88 < p < 0.92 and p ** 10 < 0.4      # a right certificate misses about one of ten


def _plan(sd_mm, n=30, slope=None, lin=None):
    ce = {"mean_mm": 0.0, "sd_mm": sd_mm, "n": n}
    if slope is not None:
        ce.update(linearity_slope=slope, linearity_sd_mm=lin)
    return SimpleNamespace(certification={"settings": [{"index": 3, "entities": {"e": ce}}]})


def test_f_test_p_tells_a_wrong_certificate_from_sampling():
    sd = 0.01 * np.sqrt(1 + 1 / 30)
    right = certificate_consistency(_plan(sd), {"e": {"sd_mm": 0.0113, "n": 99, "setting": 3}})["e"]
    assert right["ratio"] == pytest.approx(0.0113 / sd) and right["ratio_p"] > 0.2
    wrong = certificate_consistency(_plan(sd), {"e": {"sd_mm": 0.02, "n": 99, "setting": 3}})["e"]
    assert wrong["ratio_p"] < 1e-4
    # the slope's part of sd_mm is not the study's s: taken out before the test
    lin = certificate_consistency(_plan(np.hypot(sd, 0.004), slope=-0.03, lin=0.004),
                                  {"e": {"sd_mm": 0.01, "n": 99, "setting": 3}})["e"]
    assert lin["study_sd_mm"] == pytest.approx(0.01) and lin["linearity_slope"] == -0.03
    # another setting, or an uncertified plan: nothing to compare
    assert certificate_consistency(_plan(sd), {"e": {"sd_mm": 0.01, "n": 99, "setting": 0}}) == {}
    assert certificate_consistency(SimpleNamespace(certification=None), {"e": {"sd_mm": 0.01, "n": 9, "setting": 3}}) == {}
