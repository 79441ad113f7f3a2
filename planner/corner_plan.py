"""The shared-corner correction in a plan (``viper plan --part-form`` / ``--corner-correction``):
the per-setting corrections (planner/part_form.py corner_correction) written into the plan's
``model.corner_correction``, and the capability record's ``part_form`` term replaced by the
correction's residual with U95, TUR, the split and the predicted rates recomputed
(docs/planning.md, "The shared-corner correction")."""
from __future__ import annotations

import math

from planner.capability import split
from planner.part_form import G_MIN, corner_correction
from planner.risk import entity_risks, part_risks


def correct_plan(plan, recipe, cover: bool = True) -> dict:
    """Give a planned plan (planner.plan.PlanBuilder, complete) the shared-corner correction
    (``viper plan --part-form`` or ``--corner-correction``): ``model.corner_correction`` (per setting, per entity: the
    neighbours, their g, CAD length and the setting each is read at; the term before and
    after) and, in the capability record, ``part_form`` = the residual where the correction
    applies at the record's setting (the uncorrected term kept as ``part_form_uncorrected_mm``)
    with U95, TUR, predicted Cg, the split and the predicted rates recomputed from it;
    ``model.part_form`` = ``cover`` (the settings were chosen by the form-aware cover) when
    True. Neighbour k is read at its capability record's setting, its
    measured sd the record's sd_mm. Returns ``model.corner_correction``."""
    names = [e.name for e in recipe.entities]
    A, B = recipe.endpoints
    lengths = [e.length_mm for e in recipe.entities]
    psd = [recipe.process_sd(k) for k in range(len(names))]
    cap = plan.model.get("capability") or {}
    recs = cap.get("entities") or {}
    where = [recs[n]["setting"] if n in recs else None for n in names]
    msd = [float(recs[n]["sd_mm"]) if n in recs and recs[n].get("sd_mm") is not None else math.inf for n in names]
    block: dict = {"g_min": G_MIN, "settings": {}}
    for s in plan.settings:
        for pe in s.entities:
            j = names.index(pe.name)
            cc = corner_correction(s.cam_T_part, A, B, j, msd, psd, where, lengths)
            if cc is None:
                continue
            for nb in cc["neighbours"]:
                nb["entity"] = names[nb.pop("k")]
            block["settings"].setdefault(str(s.index), {})[pe.name] = cc
    thr = recipe.requirements.probability_threshold
    for name, rec in recs.items():
        cc = block["settings"].get(str(rec["setting"]), {}).get(name)
        if cc is None:
            if rec.get("process_sd_mm") is not None and rec.get("false_reject_rate") is None:
                _set_rates(rec, entity_risks(float(rec["tolerance_mm"]), thr, rec["process_sd_mm"],
                                             rec["shared_sd_mm"], rec["independent_sd_mm"]))
            continue
        bud = rec["budget"]
        cal = float(bud.get("calibration") or 0.0)
        old, new = float(bud["part_form"]), cc["residual_mm"]
        rec["part_form_uncorrected_mm"] = old
        bud["part_form"] = new
        rec["corner_correction"] = {"neighbours": [nb["entity"] for nb in cc["neighbours"]], "residual_mm": new}
        rec["sd_mm"], rec["shared_sd_mm"], rec["independent_sd_mm"] = split(bud)
        tol = float(rec["tolerance_mm"])
        if rec.get("u95_mm") is not None:
            u_model = math.sqrt(max(rec["u95_mm"] ** 2 - (1.959964 * math.hypot(old, cal)) ** 2, 0.0))
            rec["u95_mm"] = math.hypot(u_model, 1.959964 * math.hypot(new, cal))
            rec["tur"] = tol / rec["u95_mm"] if rec["u95_mm"] > 0 else None
        rec["predicted_cg"] = 0.2 * 2 * tol / (6 * rec["sd_mm"]) if rec["sd_mm"] > 0 else None
        if rec.get("process_sd_mm") is not None:
            _set_rates(rec, entity_risks(tol, thr, rec["process_sd_mm"], rec["shared_sd_mm"],
                                         rec["independent_sd_mm"]))
    vals = list(recs.values())
    if vals and all("false_reject_rate" in r for r in vals):
        cap.update(part_risks(vals))
    if cover:
        plan.model["part_form"] = True
    plan.model["corner_correction"] = block
    return block


def _set_rates(rec: dict, r: dict) -> None:
    """An entity's predicted rates from planner.risk.entity_risks, into its capability record."""
    rec["false_reject_rate"], rec["false_accept_rate"] = r["false_reject_rate"], r["false_accept_rate"]
    rec["p_conforming"], rec["p_accept"] = r["p_conforming"], r["p_accept"]
