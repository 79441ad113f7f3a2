"""A plan's certification block (viper study): parsed, bound to the plan it certifies, and
used by the decision; the study's statistics against synthetic looks of known split."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml
from scipy import stats

from controller.cli.study import certify_plan_file
from controller.measure import study as st
from controller.measure.records import EntityMeasurement
from controller.plan_model import Plan
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.store import ResultsStore
from drivers.errors import ConfigError
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict

CFG = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2, max_remeasure=2)


def certified_dict(sd=0.0003, mean=0.0, **extra):
    d = make_plan_dict()
    block = {"kind": "virtual", "date": "2026-12-19T01:00:00Z", "n": 10, "cell": "config/cells/sim.yaml",
             "certifies": Plan.from_dict(copy.deepcopy(d)).uncertified_digest(),
             "settings": [{"index": 0, "entities": {"width": {
                 "mean_mm": mean, "sd_mm": sd, "shared_sd_mm": sd * 0.8, "move_sd_mm": sd * 0.5,
                 "independent_sd_mm": sd * 0.6, "n": 10, **extra}}}]}
    d["certification"] = block
    return d


def test_certified_distribution_is_what_the_decision_uses():
    plan = Plan.from_dict(certified_dict())
    assert plan.certified and not Plan.from_dict(make_plan_dict()).certified
    se = plan.settings[0].entities["width"]
    assert se.error.sd_mm == 0.002 and se.decision_error.sd_mm == 0.0003
    assert se.decision_split.source == "certified"
    assert se.decision_split.move_sd_mm == pytest.approx(0.00015)
    # height has no certified distribution: the planned one
    h = plan.settings[1].entities["height"]
    assert h.decision_error is h.error and h.decision_split.source == "all-shared fallback"
    # the block is part of the plan's content (and so of its digest)
    assert plan.content_digest() != Plan.from_dict(make_plan_dict()).content_digest()
    assert Plan.from_dict(plan.to_dict()).certification == plan.certification


def test_a_plan_changed_after_its_study_is_refused():
    d = certified_dict()
    d["settings"][0]["focus_counts"] += 1
    with pytest.raises(ConfigError) as ei:
        Plan.from_dict(d, "p.yaml")
    assert ei.value.field == "certification.certifies" and "run `viper study` again" in ei.value.reason


@pytest.mark.parametrize("edit,field", [
    (lambda b: b.update(kind="guess"), "certification.kind"),
    (lambda b: b.update(n=1), "certification.n"),
    (lambda b: b.pop("date"), "certification.date"),
    (lambda b: b["settings"][0].update(index=7), "certification.settings[0].index"),
    (lambda b: b["settings"][0]["entities"].update(height={"mean_mm": 0, "sd_mm": 0.001, "shared_sd_mm": 0,
                                                           "move_sd_mm": 0, "independent_sd_mm": 0, "n": 3}),
     "certification.settings[0].entities.height"),
    (lambda b: b["settings"][0]["entities"]["width"].update(move_sd_mm=0.01),
     "certification.settings[0].entities.width.move_sd_mm"),
    (lambda b: b["settings"][0]["entities"]["width"].update(sd_mm=-1),
     "certification.settings[0].entities.width.sd_mm"),
])
def test_bad_certification_fields_are_named(edit, field):
    d = certified_dict()
    edit(d["certification"])
    with pytest.raises(ConfigError) as ei:
        Plan.from_dict(d, "p.yaml")
    assert ei.value.field == field and ei.value.file == "p.yaml"


def test_cycle_decides_with_the_certified_distribution(tmp_path):
    # 25.0085 mm: with the planned N(0.0005, 0.002) P conform is 0.84 (undecided, then
    # rejected after the re-measures); with the certified N(0, 0.0003) it is ~1 (accept)
    results = {}
    for name, d in (("planned", make_plan_dict()), ("certified", certified_dict())):
        rng = np.random.default_rng(0)
        cell = FakeCell(make_parts(1, lambda k: {"width": 25.0085, "height": 12.0}), rng)
        plan = Plan.from_dict(d)
        meas = FakeMeasure(cell, rng)
        meas.hook = lambda e, s: EntityMeasurement(True, 0.0, 25.0085, {}) if e == "width" else \
            EntityMeasurement(True, 0.0, 12.0, {})
        store = ResultsStore(tmp_path / f"{name}.db", image_dir=tmp_path / name, image_policy="none")
        s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=CFG)
        ms = [m for m in store.measurements() if m["entity"] == "width"]
        results[name] = (s.outcomes[0].verdict, ms)
        store.close()
    assert results["planned"][0] == "reject" and results["certified"][0] == "pass"
    assert results["planned"][1][0]["planned_sd_mm"] == 0.002
    assert results["certified"][1][0]["planned_sd_mm"] == 0.0003      # the row says what decided


def test_certify_plan_file_writes_a_loadable_certified_plan(tmp_path):
    src = tmp_path / "plan.yaml"
    src.write_text(yaml.safe_dump(make_plan_dict()))
    block = certified_dict()["certification"]
    out = tmp_path / "cert.yaml"
    digest = certify_plan_file(src, out, {k: v for k, v in block.items() if k != "certifies"})
    plan = Plan.load(out)
    assert plan.certified and plan.plan_digest == digest == plan.content_digest()
    assert plan.certification["certifies"] == Plan.load(src).uncertified_digest()
    # the planner's capability record is marked certified too
    d = make_plan_dict()
    d["model"]["capability"] = {"certified": False, "entities": {}}
    src.write_text(yaml.safe_dump(d))
    certify_plan_file(src, out, {k: v for k, v in block.items() if k != "certifies"})
    assert Plan.load(out).model["capability"]["certified"] is True and Plan.load(out).certified
    # certifying again replaces the block
    digest2 = certify_plan_file(out, out, dict(block, n=12))
    assert Plan.load(out).certification["n"] == 12 and digest2 != digest


def test_study_fit_recovers_a_known_split():
    rng = np.random.default_rng(5)
    n, bias, fixed, move, indep = 4000, 0.004, 0.003, 0.002, 0.001
    c = st.Cell(0, "e")
    S = rng.normal(0, fixed, n)                     # per repeat (part, pose): shared by all looks
    M = rng.normal(0, move, n)                      # drawn by the move to the setting
    M2 = rng.normal(0, move, n)                     # drawn again by moving away and back
    for r in range(n):
        c.add("tour", bias + S[r] + M[r] + rng.normal(0, indep))
        c.add("in_place", bias + S[r] + M[r] + rng.normal(0, indep))
        c.add("away", bias + S[r] + M2[r] + rng.normal(0, indep))
    f = st.fit_cell(c, 0.05, 0.0, 0.01)
    sd = math.sqrt(fixed ** 2 + move ** 2 + indep ** 2)
    assert f["observed_sd_mm"] == pytest.approx(sd, rel=0.02)
    assert f["bias_mm"] == pytest.approx(bias, abs=4 * sd / math.sqrt(n))
    assert f["independent_sd_mm"] == pytest.approx(indep, rel=0.03)
    assert f["move_sd_mm"] == pytest.approx(move, rel=0.05)
    assert f["shared_sd_mm"] == pytest.approx(math.hypot(fixed, move), rel=0.03)
    assert f["ratio"] == pytest.approx(sd / 0.01, rel=0.02)
    # Cg = 0.2 T / 6 s, Cgk = (0.1 T - |bias|) / 3 s with T = 2 tol
    s = f["observed_sd_mm"]
    assert f["cg"] == pytest.approx(0.2 * 0.1 / (6 * s)) and f["cgk"] == pytest.approx((0.01 - abs(f["bias_mm"])) / (3 * s))


def test_study_certified_distribution_is_the_predictive_t():
    c = st.Cell(0, "e")
    vals = [0.010, 0.013, 0.008, 0.011, 0.012]
    for v in vals:
        c.add("tour", v)
    f = st.fit_cell(c, 0.05, 0.0, 0.01)
    s, m, n = np.std(vals, ddof=1), np.mean(vals), len(vals)
    q = dict((p, x) for p, x in f["certified"]["quantiles"])
    assert q[0.975] == pytest.approx(m + s * math.sqrt(1 + 1 / n) * stats.t.ppf(0.975, n - 1))
    assert f["certified"]["sd_mm"] == pytest.approx(s * math.sqrt(1 + 1 / n))
    assert f["independent_sd_mm"] == 0.0          # no in-place looks: no evidence that looks average
    one = st.Cell(0, "e")
    one.add("tour", 0.01)
    assert st.fit_cell(one, 0.05, 0.0, 0.01)["certified"] is None


def test_split_from_the_planners_capability_record():
    d = make_plan_dict()
    d["model"]["capability"] = {"certified": False, "entities": {"width": {
        "setting": 0, "sd_mm": 0.002, "shared_sd_mm": 0.0012, "independent_sd_mm": 0.0016,
        "budget": {"robot_repeatability": 0.001, "robot_systematic": 0.0012, "localisation": 0.00125}}}}
    plan = Plan.from_dict(copy.deepcopy(d))
    sp = plan.settings[0].entities["width"].decision_split
    assert sp.source == "planned" and sp.fixed_sd_mm == pytest.approx(0.0012)
    assert sp.move_sd_mm == pytest.approx(0.001)
    assert sp.independent_sd_mm == pytest.approx(math.sqrt(0.0016 ** 2 - 0.001 ** 2))
    assert plan.settings[1].entities["height"].decision_split.source == "all-shared fallback"
    # the record stays under model: the settings' layout (and what to_dict writes) is unchanged
    assert "shared_sd_mm" not in plan.to_dict()["settings"][0]["entities"]["width"]
    d["model"]["capability"]["entities"]["width"]["setting"] = 1
    with pytest.raises(ConfigError) as ei:
        Plan.from_dict(d, "p.yaml")
    assert ei.value.field == "model.capability.entities.width.setting"
    d["model"]["capability"]["entities"]["width"].update(setting=0, shared_sd_mm=-0.1)
    with pytest.raises(ConfigError) as ei:
        Plan.from_dict(d, "p.yaml")
    assert ei.value.field == "model.capability.entities.width.shared_sd_mm"
