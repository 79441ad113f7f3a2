"""The shared-corner correction (issue 13): an entity's measured length corrected for its
shared corners' sideways move, estimated from its neighbours' measured lengths
(planner/part_form.py corner_correction, planner/corner_plan.py, controller/decision.py
corner_correction, controller/sequencer/inspection.py).

The planner's residual is checked against a Monte Carlo of the measurement's geometry done
here independently (closest points of two lines by least squares, not the planner's closed
form or its finite differences); the sequencer's use of it on FAKE devices: the corrected
length decided, the record's raw and corrected length and neighbours, a re-look of a
neighbour updating the correction, a neighbour that failed leaving the entity undecided
(fail safe), and the plan file's check of the correction block."""
from __future__ import annotations

import numpy as np
import pytest

from controller.measure.records import EntityMeasurement
from controller.plan_model import Plan
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from drivers.errors import ConfigError
from planner.part_form import corner_correction, deviation_basis, form_sensitivity, part_form_sd
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict

CFG = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2, max_remeasure=2)

# a pocket's corner: entity 0 vertical (the depth), 1 the floor edge from its foot, 2 the rim
# edge into its top; seen obliquely from above, so the corners' sideways moves are read
A = np.array([[0, 0, 0], [0, 0, -10], [-20, 0, 0]], float)
B = np.array([[0, 0, -10], [20, 0, -10], [0, 0, 0]], float)
PROCESS_SD = np.array([0.05, 0.08, 0.06])
MEASURED_SD = np.array([0.01, 0.004, 0.006])     # the neighbours' measurement error sd


def _camera(C, target=(0.0, 0.0, -5.0)):
    """part -> camera with the camera centre at C looking at ``target`` (orientation only
    needs to be a rotation: the back-projection is by rays through the centre)."""
    z = np.subtract(target, C) / np.linalg.norm(np.subtract(target, C))
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, -R @ np.asarray(C, float)
    return T


def _read_length(C, a, b, Xa, Xb):
    """The measurement's geometry, done independently: each endpoint X (n, 3) is seen along
    the ray C + s (X - C) and read as the point of the CAD line a + t u nearest that ray
    (least squares over (s, t), by the normal equations); length = t_b - t_a (n,)."""
    u = (b - a) / np.linalg.norm(b - a)
    ts = []
    for X in (Xa, Xb):
        M = np.stack([X - C, np.broadcast_to(-u, X.shape)], axis=2)      # (n, 3, 2): C + s (X - C) = a + t u
        MtM = np.einsum("nki,nkj->nij", M, M)
        rhs = np.einsum("nki,k->ni", M, a - C)
        ts.append(np.linalg.solve(MtM, rhs[..., None])[:, 1, 0])
    return ts[1] - ts[0]


def test_residual_against_a_monte_carlo_of_the_geometry():
    """Deviated parts (the planner's deviation model: minimum-norm corner moves for
    independent length deviations) read through the back-projection; the neighbours'
    readings carry their measurement error. The raw error's sd is the part_form term and
    the corrected error's sd the correction's residual (2.5 % at n = 4000, ~4 sigma)."""
    rng = np.random.default_rng(7)
    C = np.array([30.0, -25.0, 90.0])
    T = _camera(C)
    j = 0
    g = form_sensitivity(T, A, B, j)
    assert abs(g[1]) > 0.05 and abs(g[2]) > 0.05            # a view where both corners matter
    cc = corner_correction(T, A, B, j, MEASURED_SD, PROCESS_SD, [0, 1, 2], np.linalg.norm(B - A, axis=1))
    assert cc is not None and {n["k"] for n in cc["neighbours"]} == {1, 2}
    P, idx, basis = deviation_basis(A, B)
    L = np.linalg.norm(B - A, axis=1)
    n = 4000
    e = rng.normal(0.0, PROCESS_SD, size=(n, 3))
    X = P[None] + (e @ basis.T).reshape(n, *P.shape)
    ia, ib = idx[j]
    raw = _read_length(C, P[ia], P[ib], X[:, ia], X[:, ib]) - (L[j] + e[:, j])
    m = L + e + rng.normal(0.0, MEASURED_SD, size=(n, 3))      # the neighbours' measured lengths
    corrected = raw - sum(nb["g"] * (m[:, nb["k"]] - nb["cad_mm"]) for nb in cc["neighbours"])
    assert np.std(raw) == pytest.approx(part_form_sd(T, A, B, j, PROCESS_SD), rel=0.025)
    assert np.std(raw) == pytest.approx(cc["part_form_mm"], rel=0.025)
    assert np.std(corrected) == pytest.approx(cc["residual_mm"], rel=0.025)
    assert cc["residual_mm"] < 0.3 * cc["part_form_mm"]


def test_no_correction_where_it_does_not_help():
    """A distant view at right angles to the line reads (nearly) no sideways move: nothing
    to correct (None); nor without a setting to read the neighbours at."""
    T = _camera([1e5, 0.0, -5.0], target=(0.0, 0.0, -5.0))          # rays ~ at right angles to the line
    lengths = np.linalg.norm(B - A, axis=1)
    assert corner_correction(T, A, B, 0, MEASURED_SD, PROCESS_SD, [0, 1, 2], lengths) is None
    T = _camera([30.0, -25.0, 90.0])
    assert corner_correction(T, A, B, 0, MEASURED_SD, PROCESS_SD, [0, None, None], lengths) is None
    # neighbours measured far worse than their spread: the correction would add error
    assert corner_correction(T, A, B, 0, [1.0, 1.0, 1.0], PROCESS_SD, [0, 1, 2], lengths) is None


# ----------------------------------------------------------------- the sequencer

def _plan_dict(n_settings=2, g=0.8):
    """width (setting 0) corrected by height (read at setting ``n_settings - 1``)."""
    d = make_plan_dict(n_settings=n_settings)
    d["model"]["corner_correction"] = {"g_min": 1e-3, "settings": {"0": {"width": {
        "neighbours": [{"entity": "height", "g": g, "cad_mm": 12.0, "setting": n_settings - 1}],
        "part_form_mm": 0.009, "residual_mm": 0.0015}}}}
    return d


@pytest.fixture
def store(tmp_path):
    s = ResultsStore(tmp_path / "results.db", image_policy="none")
    yield s
    s.close()


def _run(rng, store, plan_dict, readings):
    """One part (width 25.0, height 12.012 true), each entity read in turn from ``readings``."""
    cell = FakeCell(make_parts(1, lambda k: {"width": 25.0, "height": 12.012}), rng)
    meas = FakeMeasure(cell, rng)
    seqs = {k: iter(v) for k, v in readings.items()}

    def hook(name, setting):
        v = next(seqs[name])
        return v if isinstance(v, EntityMeasurement) else EntityMeasurement(True, 0.0, v, {})
    meas.hook = hook
    s = run_parts(cell, Plan.from_dict(plan_dict), "sha256:recipe-a", store, meas, 1, config=CFG)
    rows = {}
    for m in store.measurements():
        rows.setdefault(m["entity"], []).append(m)
    return s.outcomes[0], rows


def test_the_corrected_length_is_decided_and_recorded(rng, store):
    """width reads 0.8 x height's 0.012 mm deviation too long (25.0096: undecided at tol 0.01,
    sd 0.002); corrected by height's measured length it is 25.000 and accepted. The record
    keeps the raw and corrected length and the neighbour used."""
    o, rows = _run(rng, store, _plan_dict(), {"width": [25.0096] * 5, "height": [12.012] * 5})
    assert o.verdict == "pass", o
    (w,) = rows["width"]
    assert w["decision"] == "accept" and w["length_mm"] == pytest.approx(25.0)
    note = w["quality"]["corner_correction"]
    assert note["raw_mm"] == pytest.approx(25.0096) and note["corrected_mm"] == pytest.approx(25.0)
    assert note["correction_mm"] == pytest.approx(0.0096)
    assert note["neighbours"]["height"] == {"g": 0.8, "measured_mm": pytest.approx(12.012), "looks": 1, "setting": 1}


def test_without_the_correction_the_same_part_is_not_accepted(rng, store):
    """The test above has teeth: the plan without the correction block rejects the part."""
    o, rows = _run(rng, store, make_plan_dict(), {"width": [25.0096] * 5, "height": [12.012] * 5})
    assert o.verdict == "reject" and rows["width"][0]["decision"] == "undecided"
    assert "corner_correction" not in (rows["width"][0]["quality"] or {})


def test_a_relook_of_the_neighbour_updates_the_correction(rng, store):
    """Both at one setting: width's first look, corrected by height's first (12.000: no
    correction), is undecided; its re-look captures height again (12.012), and width is
    decided on its looks' mean corrected by the mean of height's two looks (12.006)."""
    o, rows = _run(rng, store, _plan_dict(n_settings=1), {"width": [25.0096] * 5, "height": [12.0, 12.012, 12.012]})
    w = rows["width"]
    assert [m["decision"] for m in w] == ["undecided", "accept"] and o.verdict == "pass"
    n0, n1 = (m["quality"]["corner_correction"] for m in w)
    assert n0["correction_mm"] == pytest.approx(0.0) and n0["neighbours"]["height"]["looks"] == 1
    assert n1["neighbours"]["height"] == {"g": 0.8, "measured_mm": pytest.approx(12.006), "looks": 2, "setting": 0}
    assert n1["correction_mm"] == pytest.approx(0.0048)
    assert w[1]["quality"]["remeasure"]["looks"] == 2


def test_a_failed_neighbour_leaves_the_entity_undecided_fail_safe(rng, store):
    """height fails at its only setting: width is not decided uncorrected (its decision
    distribution is the corrected length's): undecided at every look, the part rejected,
    the reason naming the neighbour."""
    bad = EntityMeasurement.failed("edge end not found")
    o, rows = _run(rng, store, _plan_dict(), {"width": [25.0] * 5, "height": [bad] * 5})
    assert o.verdict == "reject"
    assert o.code in (RC.REJECT_MEASUREMENT_FAILED, RC.REJECT_UNDECIDED)
    assert all(m["decision"] == "undecided" for m in rows["width"])
    assert len(rows["width"]) == 1 + CFG.max_remeasure
    assert "corner correction: no usable look of neighbour height (setting 1)" in rows["width"][0]["reason"]
    assert "width: undecided" in store.parts()[0]["reason"] and "neighbour height" in store.parts()[0]["reason"]


def test_a_neighbour_far_outside_its_tolerance_leaves_the_entity_undecided(rng, store):
    """height reads 0.034 mm long (1.7 x its 0.02 mm tolerance, beyond the 1.5 x the linear
    correction is trusted to: the pocket block's truth run had a corrected top_left 0.45 mm off on
    a part 1.9 tolerances out at top_front): width is not corrected and not decided, the part
    rejected (height rejects it too), the reason naming the neighbour and the limit. Within the
    range (0.012 mm, the first test) width is corrected and accepted."""
    from controller.decision import CORRECTION_RANGE_TOL

    o, rows = _run(rng, store, _plan_dict(), {"width": [25.0272] * 5, "height": [12.034] * 5})
    assert o.verdict == "reject"
    assert all(m["decision"] == "undecided" for m in rows["width"])
    why = rows["width"][0]["reason"]
    assert "neighbour height measured +0.034 mm from its CAD length" in why and "not decided" in why
    assert f"limit {CORRECTION_RANGE_TOL * 0.02:g} mm" in why
    assert rows["width"][0]["quality"]["corner_correction"]["correction_mm"] is None


@pytest.mark.parametrize("edit,field", [
    (lambda c: c["neighbours"][0].update(setting=0), "model.corner_correction.settings.0.width.neighbours[0]"),
    (lambda c: c["neighbours"][0].update(entity="width"), "model.corner_correction.settings.0.width.neighbours[0]"),
    (lambda c: c["neighbours"][0].update(g="x"), "model.corner_correction.settings.0.width.neighbours[0].g"),
    (lambda c: c.update(neighbours=[]), "model.corner_correction.settings.0.width.neighbours"),
])
def test_a_bad_correction_block_is_a_config_error_naming_the_field(edit, field):
    d = _plan_dict()
    edit(d["model"]["corner_correction"]["settings"]["0"]["width"])
    with pytest.raises(ConfigError) as ei:
        Plan.from_dict(d, source="plan.yaml")
    assert (ei.value.file, ei.value.field) == ("plan.yaml", field), (ei.value.field, ei.value.reason)


# ----------------------------------------------------------------- the budget

def test_the_committed_stepped_plan_corrected_budget_and_file(tmp_path):
    """correct_plan on the committed stepped plan's settings and capability record: e4's
    part_form becomes the correction's residual (its corners e3, e5, e6, e7), U95 and the
    rates follow from the new term (recomputed here: planner.capability's split,
    planner.risk's rates; U95's error-model part unchanged), and the plan with the block
    reads back through the plan file's schema, its corrections for the sequencer."""
    import copy
    from types import SimpleNamespace

    import yaml

    from controller.decision import corner_terms
    from controller.recipe import load_recipe
    from planner.capability import split
    from planner.corner_plan import correct_plan
    from planner.risk import entity_risks, part_risks

    from controller.cli.main import main

    root = __import__("pathlib").Path(__file__).resolve().parents[2]
    recipe = load_recipe(root / "config" / "recipes" / "stepped_block.yaml")
    raw = tmp_path / "raw.yaml"           # the committed plan's settings, decided on the raw lengths
    assert main(["plan", str(root / "config" / "recipes" / "stepped_block.yaml"), "--cell",
                 str(root / "config" / "cells" / "sim.yaml"), "--no-corner-correction", "-o", str(raw)]) == 0
    doc = yaml.safe_load(raw.read_text())
    committed = yaml.safe_load((root / "config" / "plans" / "stepped_block.yaml").read_text())
    assert doc["settings"] == [dict(s) for s in committed["settings"]]          # the same settings
    assert "corner_correction" not in doc["model"] and "corner_correction" in committed["model"]
    before = copy.deepcopy(doc["model"]["capability"]["entities"])
    settings = [SimpleNamespace(index=s["index"], cam_T_part=np.asarray(s["cam_T_part"]),
                                entities=[SimpleNamespace(name=n) for n in s["entities"]])
                for s in doc["model"]["settings"]]
    plan = SimpleNamespace(settings=settings, model=doc["model"])
    block = correct_plan(plan, recipe, cover=False)
    assert "part_form" not in doc["model"] and doc["model"]["corner_correction"] is block
    rec, old = doc["model"]["capability"]["entities"]["e4"], before["e4"]
    cc = block["settings"][str(rec["setting"])]["e4"]
    assert {n["entity"] for n in cc["neighbours"]} == {"e3", "e5", "e6", "e7"}
    assert cc["part_form_mm"] == pytest.approx(old["budget"]["part_form"], rel=1e-9)
    assert rec["budget"]["part_form"] == cc["residual_mm"] < 0.25 * old["budget"]["part_form"]
    assert rec["part_form_uncorrected_mm"] == old["budget"]["part_form"]
    # U95 = hypot(the error model's U95, 1.96 x part_form): the model's part is kept, the term replaced
    z = 1.959964
    assert rec["u95_mm"] ** 2 - (z * cc["residual_mm"]) ** 2 == pytest.approx(
        old["u95_mm"] ** 2 - (z * old["budget"]["part_form"]) ** 2, rel=1e-9)
    assert rec["tur"] == pytest.approx(0.4 / rec["u95_mm"]) and rec["tur"] > old["tur"]
    sd, sh, ind = split(rec["budget"])
    assert (rec["sd_mm"], rec["shared_sd_mm"], rec["independent_sd_mm"]) == (sd, sh, ind)
    r = entity_risks(0.4, recipe.requirements.probability_threshold, 0.15, sh, ind)
    assert rec["false_reject_rate"] == pytest.approx(r["false_reject_rate"])
    assert rec["false_reject_rate"] < old["false_reject_rate"]
    cap = doc["model"]["capability"]
    assert cap["false_reject_rate"] == pytest.approx(part_risks(list(cap["entities"].values()))["false_reject_rate"])
    doc.pop("plan_digest")
    p = Plan.from_dict(doc, source="plan.yaml")
    terms = corner_terms(p)
    assert {t.entity for t in terms[(rec["setting"], "e4")]} == {"e3", "e5", "e6", "e7"}
    assert all(t.setting == cap["entities"][t.entity]["setting"] for ts in terms.values() for t in ts)


def test_the_study_corrects_every_look_with_the_neighbours_tour_look():
    """viper study (controller/cli/study.py): each look of a corrected entity (tour, in place,
    away) is corrected with the neighbour's ``tour`` look of the same repeat, as the
    inspection's main pass reads it; a repeat without that look gives NaN (a failed look)."""
    from controller.cli.study import _corrected
    from controller.decision import corner_terms

    corner = corner_terms(Plan.from_dict(_plan_dict()))
    repeat = {("tour", 0, "width"): 25.0096, ("in_place", 0, "width"): 25.0100, ("away", 0, "width"): 25.0090,
              ("tour", 1, "height"): 12.012, ("in_place", 1, "height"): 12.0, ("away", 1, "height"): 12.5}
    out = _corrected(repeat, corner)
    assert out[("tour", 0, "width")] == pytest.approx(25.0)
    assert out[("in_place", 0, "width")] == pytest.approx(25.0004)
    assert out[("away", 0, "width")] == pytest.approx(24.9994)
    assert out[("away", 1, "height")] == 12.5                       # not corrected: no terms
    del repeat[("tour", 1, "height")]
    assert np.isnan(_corrected(repeat, corner)[("tour", 0, "width")])


def test_a_look_without_p_keeps_the_hmi_state_strict_json():
    """A failed look, or one left undecided by a missing neighbour, has NaN P (and a failed one
    NaN length): the HMI's live state (controller/hmi/live.py, /api/state) gives None there, so
    strict JSON (allow_nan=False, as the HMI's responses) serialises it. (Before: "Out of range
    float values are not JSON compliant" with a plan whose view fails a measurement.)"""
    import json
    import math

    from controller.hmi.live import LiveState

    live = LiveState()
    live.set_plan(Plan.from_dict(_plan_dict()))
    live({"type": "start", "part_id": 1, "inspection_id": 1})
    live({"type": "event", "data": {"entity": "width", "setting_index": 0, "decision": "undecided",
                                    "length_mm": 25.0, "p_conform": math.nan, "reason": "corner correction: ...",
                                    "attempt": 0}})
    live({"type": "event", "data": {"entity": "height", "setting_index": 1, "decision": "failed",
                                    "length_mm": math.nan, "p_conform": math.nan, "reason": "edge end not found",
                                    "attempt": 0}})
    snap = live.snapshot()
    json.dumps(snap, allow_nan=False)
    ents = {e["name"]: e for s in snap["current"]["settings"] for e in s["entities"]}
    assert ents["width"]["p_conform"] is None and ents["width"]["length_mm"] == 25.0
    assert ents["height"]["length_mm"] is None
