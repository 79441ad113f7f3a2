"""A usable reading whose fit states a length sd far above the certified repeat sd is not
decided on the certificate (controller.decision.imprecise_reading): it is re-measured, and it
is neither averaged with later looks nor used by a neighbour's shared-corner correction. On
FAKE devices (tests/unit/test_cycle_fakes.py); the rule itself against its closed form."""
from __future__ import annotations

import math

import numpy as np
import pytest

from controller import decision as dc
from controller.measure.records import EntityMeasurement
from controller.plan_model import Plan
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.store import ResultsStore
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts

SPLIT = dict(shared_sd_mm=0.0005, independent_sd_mm=0.0019, budget={"robot_repeatability": 0.0013})
ROOT_PLAN = __import__("pathlib").Path(__file__).resolve().parents[2] / "config/plans/stepped_block.yaml"
PX = 1000.0          # the fake readings' length in px: 25 mm / 1000 px = 0.025 mm a pixel


def test_rule_against_its_closed_form():
    rep = 0.004
    # stated sd in mm = length_sd_px x length_mm / length_px; the limit is 2 x rep
    assert dc.imprecise_reading(0.3, 1000.0, 25.0, rep) is None               # 0.0075 mm <= 0.008
    why = dc.imprecise_reading(0.4, 1000.0, 25.0, rep)                        # 0.0100 mm > 0.008
    assert why is not None and "0.0100 mm is 2.5x" in why and "limit 2x" in why
    assert dc.imprecise_reading(0.4, 1000.0, 25.0, rep, factor=3.0) is None
    for missing in [(None, 1000.0, 25.0, rep), (0.4, 1000.0, 25.0, None), (0.4, 1000.0, 25.0, 0.0),
                    (0.4, 0.0, 25.0, rep), (math.nan, 1000.0, 25.0, rep)]:
        assert dc.imprecise_reading(*missing) is None


def _plan():
    ents = {"width": dict(nominal_mm=25.0, tolerance_mm=0.05, threshold=0.95)}
    settings = []
    for i in range(2):
        pose = np.eye(4)
        pose[:3, 3] = [100.0 + 10 * i, -50.0, 400.0]
        settings.append(dict(index=i, base_T_tcp=pose.tolist(), focus_counts=1000 + 37 * i, aperture_step=8,
                             entities={"width": dict(mean_mm=0.0, sd_mm=0.002, p_planned=0.99, **SPLIT)}))
    return Plan.from_dict(dict(recipe_digest="sha256:recipe-a", model={"name": "fake"}, entities=ents,
                               settings=settings))


def _run(tmp_path, first_sd_factor):
    """One part; the first look reads 25.030 mm (accepted on the certificate) with a stated sd
    of ``first_sd_factor`` x the repeat sd, every later look 25.000 mm with a small one."""
    plan = _plan()
    split = plan.settings[0].entities["width"].decision_split
    rep = math.hypot(split.move_sd_mm, split.independent_sd_mm)
    rng = np.random.default_rng(3)
    cell = FakeCell(make_parts(1, lambda k: {"width": 25.0}), rng)
    meas = FakeMeasure(cell, rng)
    looks = []

    def hook(e, s):
        looks.append(s)
        if len(looks) == 1:
            return EntityMeasurement(True, PX, 25.030, {"length_sd_px": first_sd_factor * rep * PX / 25.030})
        return EntityMeasurement(True, PX, 25.000, {"length_sd_px": 0.2 * rep * PX / 25.0})
    meas.hook = hook
    cfg = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2, max_remeasure=2)
    store = ResultsStore(tmp_path / "results.db", image_policy="failures")
    try:
        (o,) = run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=cfg).outcomes
        rows = store.measurements()
    finally:
        store.close()
    return o, rows


def test_a_precise_reading_is_decided_at_once(tmp_path):
    o, rows = _run(tmp_path, 1.5)
    assert o.verdict == "pass" and len(rows) == 1
    assert rows[0]["decision"] == "accept" and rows[0]["length_mm"] == pytest.approx(25.030)


def test_an_imprecise_reading_is_re_measured_and_not_averaged(tmp_path):
    o, rows = _run(tmp_path, 2.5)
    assert o.verdict == "pass" and len(rows) >= 2
    first, last = rows[0], rows[-1]
    assert first["decision"] == "undecided" and not first["final"]
    assert "imprecise reading" in first["reason"] and "2.5x the certified repeat sd" in first["reason"]
    assert last["final"] and last["final_decision"] == "accept"
    # decided on the precise look alone: a mean with the imprecise 25.030 would read 25.015
    assert last["length_mm"] == pytest.approx(25.000)


def test_a_small_studys_repeat_sd_is_taken_at_its_upper_bound():
    """With the study's repeats n the limit is 2 x the repeat sd's 95 % upper confidence bound,
    sqrt((n - 1) / chi2_0.025(n - 1)) x the sd (31.9 at n 2, 1.16 at n 100): a 2-repeat study
    whose looks agreed by chance (the pocket block's floor_left on sim_motion, certified sd
    5.8e-6 mm) does not refuse readings that state 2.5e-4 mm."""
    from scipy.stats import chi2

    rep = 5.8e-6
    stated_px = 2.5e-4 * 1000.0 / 25.0                      # 2.5e-4 mm at 0.025 mm a pixel
    assert dc.imprecise_reading(stated_px, 1000.0, 25.0, rep) is not None          # 43x: refused
    assert dc.imprecise_reading(stated_px, 1000.0, 25.0, rep, n=2) is None         # limit 63.8x
    assert dc.sd_upper_factor(2) == pytest.approx((1 / chi2.ppf(0.025, 1)) ** 0.5)
    # n 100: the limit 2 x 1.16 x the sd (the 100-repeat runs' largest healthy ratio is 1.08)
    k = dc.sd_upper_factor(100)
    assert k == pytest.approx((99 / chi2.ppf(0.025, 99)) ** 0.5) and 1.1 < k < 1.2
    rep = 0.004
    at = 2 * k * rep * 1000.0 / 25.0                                              # the limit, in px
    assert dc.imprecise_reading(at * 0.999, 1000.0, 25.0, rep, n=100) is None
    why = dc.imprecise_reading(at * 1.01, 1000.0, 25.0, rep, n=100)
    assert why is not None and "95 % upper bound from 100 repeats, 2.32x" in why


def test_the_certified_split_carries_the_studys_repeats(tmp_path):
    """planner/plan_certification.py: the certified split knows its n (the guard's bound);
    a planned split has none."""
    import yaml

    from controller.cli.study import certify_plan_file

    plan = Plan.load(ROOT_PLAN)
    assert all(se.decision_split.n is None for s in plan.settings for se in s.entities.values())
    s0 = plan.settings[0]
    ents = {name: {"mean_mm": 0.001, "sd_mm": 0.003, "shared_sd_mm": 0.002, "move_sd_mm": 0.001,
                   "independent_sd_mm": 0.002, "n": 7} for name in s0.entities}
    block = {"kind": "virtual", "date": "2026-12-25T00:00:00Z", "n": 7, "cell": "config/cells/sim.yaml",
             "certifies": "", "settings": [{"index": s0.index, "entities": ents}]}
    out = tmp_path / "cert.yaml"
    certify_plan_file(ROOT_PLAN, out, block)
    cert = Plan.load(out)
    assert yaml.safe_load(out.read_text())["certification"]["n"] == 7
    split = cert.settings[0].entities[next(iter(s0.entities))].decision_split
    assert split.source == "certified" and split.n == 7
