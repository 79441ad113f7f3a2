"""The plan's records: its capability record (model.capability, docs/planning.md) and the
model record around it (error model, optimizer, parameters, versions)."""
from __future__ import annotations

import numpy as np


def model_record(recipe, optimizer: str, seed: int, groups: str, capability: dict, candidates: int,
                 cover_optimal: bool) -> dict:
    """The plan's ``model`` record: how it was planned (error model, objective, optimizer, seed,
    groups), the parameters it was planned with, its capability record, the candidate count,
    whether the cover is proven optimal, and the versions of viper, numpy, scipy and python."""
    import platform

    import scipy

    cam = recipe.camera
    thr = recipe.requirements.probability_threshold
    return {
        "error_model": recipe.planner.model, "objective": recipe.planner.objective, "optimizer": optimizer,
        "seed": seed, "groups": groups,
        "parameters": {
            "basis": recipe.requirements.basis, "capability": recipe.requirements.capability,
            "accuracy": recipe.requirements.accuracy, "probability_threshold": thr,
            "min_feature_mm": recipe.requirements.min_feature_mm,
            "translation_var_mm2": list(recipe.pose_error.translation_var_mm2),
            "rotation_var_rad2": list(recipe.pose_error.rotation_var_rad2),
            "measurement_noise": _noise_record(recipe.planner.measurement_noise),
            "camera": {"pixel_pitch_mm": list(cam.pixel_pitch_mm), "width_px": cam.width_px,
                       "height_px": cam.height_px, "focal_length_mm": cam.focal_length_mm,
                       "f_number": cam.f_number},
        },
        "capability": capability,
        "candidates": int(candidates), "cover_optimal": bool(cover_optimal),
        "versions": {"viper": _viper_version(), "numpy": np.__version__, "scipy": scipy.__version__,
                     "python": platform.python_version()},
    }


def _noise_record(noise) -> dict:
    """The noise model's parameters for the plan file (the edge model's image formation too)."""
    from dataclasses import asdict
    d = asdict(noise)
    if noise.exposure == "fixed":           # the cell's exposure: the record as before the policy existed
        for key in ("exposure", "peak_level", "full_scale_dn", "exposure_scale_min", "exposure_scale_max"):
            d.pop(key)
    return d if noise.model == "edge" else {"model": d["model"], "sigma_px": d["sigma_px"]}


_RATES = ("false_reject_rate", "false_accept_rate", "p_conforming", "p_accept")     # an entity's predicted rates


def capability_of(settings, recipe, calibration=None, *, rates: bool = True) -> dict:
    """The plan's capability record (model.capability, docs/planning.md) for its settings;
    ``calibration``: the cell's camera calibration, whose sd fills the budget's calibration term.
    ``rates=False``: each entity's predicted rates (false_reject_rate, false_accept_rate,
    p_conforming, p_accept) are left None, in their places, and the part's rates out, for
    planner.corner_plan.correct_plan to fill (it recomputes them for the corrected entities
    anyway: planning computes each entity's rates once)."""
    from planner.capability import entity_record
    from planner.risk import MAX_REMEASURE, entity_risks, part_risks
    names = [e.name for e in recipe.entities]
    req = recipe.requirements
    ents = {}
    for st in settings:
        for pe in st.entities:
            j = names.index(pe.name)
            rec = entity_record(st.cam_T_part, recipe, j, pe.probability, pe.mean_mm * pe.object_per_image,
                                setting=st.index, sigma_px=pe.sigma_px, calibration=calibration,
                                image_distance_mm=getattr(st, "image_distance_mm", None))
            rec["requirement_mm"] = float(pe.dL_mm * pe.object_per_image)   # dL on the object
            psd = recipe.process_sd(j)
            rec["process_sd_mm"] = psd
            if psd is not None and not rates:
                for key in _RATES:
                    rec[key] = None
            elif psd is not None:
                r = entity_risks(recipe.entities[j].tolerance_mm, req.probability_threshold, psd,
                                 rec["shared_sd_mm"], rec["independent_sd_mm"])
                rec["false_reject_rate"], rec["false_accept_rate"] = r["false_reject_rate"], r["false_accept_rate"]
                rec["p_conforming"], rec["p_accept"] = r["p_conforming"], r["p_accept"]
            ents[pe.name] = rec
    out = {"basis": req.basis, "k": req.capability if req.basis == "tolerance" else None,
           "threshold": req.probability_threshold, "certified": False, "max_remeasure": MAX_REMEASURE,
           "entities": {n: ents[n] for n in names if n in ents}}
    recs = list(out["entities"].values())
    if rates and recs and all("false_reject_rate" in r for r in recs):
        out.update(part_risks(recs))
    return out


def _viper_version() -> str:
    try:
        from importlib.metadata import version
        return version("viper")
    except Exception:   # not installed as a distribution
        return "unknown"
