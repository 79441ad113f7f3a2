"""The planner's builder of an inspection plan, and its YAML/JSON file.

A :class:`PlanBuilder` is what the planner produces (planner/coverage.py:plan_recipe): the
ordered list of sensor settings (camera pose in the part frame and, with a cell, the flange
pose and joint angles; lens focus and f-number and, with a lens table, the lens commands), the
entities each setting measures with their planned probability, binding constraint and
predicted error distribution, the entities no setting can measure (plan incomplete), and the
model, parameters, versions and seed that produced it. It writes the plan file
(:meth:`PlanBuilder.dump`) and gives the one plan in memory (:meth:`PlanBuilder.plan`).

The plan itself, the one class every consumer uses, is :class:`planner.plan_model.Plan`
(also importable from here): its schema, loader and digest, which ``viper run``, ``check``,
``study`` and ``measure`` share. :meth:`PlanBuilder.plan` hands the builder's document to its
parser in memory (no file is written or read), and :func:`content_digest`
(planner/plan_records.py) is the digest rule of both. The file layout is the sequencer's.
The top level holds ``recipe_digest``, ``entities``, ``settings``,
``tcp_T_cam``, ``plan_digest`` and ``model``; what the sequencer does not run by (camera
poses, joints, focus distance, binding constraints, the unmeasured entities, versions,
seed) lives under ``model`` (the loader checks the camera poses and image distances there,
which ``viper measure`` uses). A plan made without a cell has no flange poses and a plan
made without a lens table has no focus counts: ``viper run`` refuses both, by design.
A setting scheduled around moving obstacles (``viper plan --window``) carries
``window_s`` [t0, t1] (s after the part trigger) in the sequencer's layout;
:func:`apply_schedule` puts such settings into a plan.
No timestamps or timings are written: the same inputs and seed give the same file.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from planner.plan_model import Plan
from planner.plan_records import PLAN_FORMAT, EntityRequirement, content_digest

__all__ = ["PLAN_FORMAT", "EntityRequirement", "Plan", "PlanBuilder", "PlannedEntity", "PlannedSetting",
           "UnmeasuredEntity", "apply_schedule", "content_digest"]


@dataclass
class PlannedEntity:
    """One entity at one setting: planned P(|eps| <= dL), the predicted error (mean, sd, mse,
    mm on the sensor), dL (mm), image length (px), the binding constraint and its margin, and
    the object mm per sensor mm that turns the error into the object-length error the
    sequencer decides with (the plan file's per-setting mean_mm / sd_mm are object mm)."""

    name: str
    probability: float
    mean_mm: float
    sd_mm: float
    mse_mm2: float
    dL_mm: float
    image_length_px: float
    binding: str = ""
    margin: float = float("nan")
    object_per_image: float = 1.0     # object mm per sensor mm of this entity at this setting
    sigma_px: float | None = None     # the edge model's localisation sd at this setting (px)


@dataclass
class PlannedSetting:
    index: int
    cam_T_part: np.ndarray                       # (4, 4) OpenCV camera pose, part frame
    entities: list[PlannedEntity]
    focus_distance_mm: float
    image_distance_mm: float
    f_number: float
    base_T_tcp: np.ndarray | None = None          # (4, 4) with a cell
    joints_rad: np.ndarray | None = None          # (6,) IK solution chosen (with a cell)
    focus_counts: int | None = None               # with a lens table
    aperture_step: int | None = None
    source: str = ""                              # where the candidate came from
    window_s: tuple | None = None                 # (t0, t1) s after the part trigger (a scheduled
                                                  # setting, seed 002 sec. 3); None: any time
    exposure_scale: float | None = None           # x the cell's exposure_us at exposure_f_number
    exposure_f_number: float | None = None        # (planner/exposure.py); None: the cell's exposure

    @property
    def worst_probability(self) -> float:
        return min(e.probability for e in self.entities) if self.entities else float("nan")


@dataclass
class UnmeasuredEntity:
    name: str
    best_probability: float
    binding: str
    reason: str
    best_u95_mm: float | None = None     # U95 (object mm) at the best setting found (binding "probability")
    requirement_mm: float | None = None  # the bound it misses (k x tolerance_mm on the tolerance basis)


@dataclass
class PlanBuilder:
    """The planner's result for a recipe (planner/coverage.py:plan_recipe), complete or not:
    it writes the plan file (:meth:`dump`) and, when complete, gives the one
    :class:`planner.plan_model.Plan` (:meth:`plan`)."""
    recipe_name: str
    recipe_digest: str
    settings: list[PlannedSetting]
    entities: list[EntityRequirement]
    unmeasured: list[UnmeasuredEntity] = field(default_factory=list)
    model: dict = field(default_factory=dict)     # error model, objective, optimizer, parameters, versions, seed
    tcp_T_cam: np.ndarray | None = None
    base_T_part: np.ndarray | None = None
    home_base_T_tcp: np.ndarray | None = None
    tour_cost: float | None = None
    motion: dict | None = None      # planner/collision/plan_motion.py: model.motion (checked moves)

    @property
    def complete(self) -> bool:
        return not self.unmeasured and bool(self.settings)

    @property
    def worst_probability(self) -> float:
        ps = [s.worst_probability for s in self.settings if s.entities]
        return min(ps) if ps else float("nan")

    # ------------------------------------------------------------ serialise
    def to_dict(self) -> dict:
        ents = {e.name: {"nominal_mm": _f(e.nominal_mm), "tolerance_mm": _f(e.tolerance_mm),
                         "threshold": _f(e.threshold)} for e in self.entities}
        settings, extra_settings = [], []
        for s in self.settings:
            d: dict[str, Any] = {"index": int(s.index)}
            if s.base_T_tcp is not None:
                d["base_T_tcp"] = _m(s.base_T_tcp)
            if s.focus_counts is not None:
                d["focus_counts"] = int(s.focus_counts)
            if s.aperture_step is not None:
                d["aperture_step"] = int(s.aperture_step)
            else:
                d["f_number"] = _f(s.f_number)
            if s.window_s is not None:
                d["window_s"] = [_f(s.window_s[0]), _f(s.window_s[1])]
            if s.exposure_scale is not None:
                d["exposure_scale"] = _f(s.exposure_scale)
                d["exposure_f_number"] = _f(s.exposure_f_number)
            # The sequencer decides on object lengths: its error distribution is the sensor-plane
            # error scaled to the object (object length / image length of the entity).
            d["entities"] = {e.name: {"mean_mm": _f(e.mean_mm * e.object_per_image),
                                      "sd_mm": _f(e.sd_mm * e.object_per_image),
                                      "p_planned": _f(e.probability)} for e in s.entities}
            settings.append(d)
            extra_settings.append({
                "index": int(s.index), "cam_T_part": _m(s.cam_T_part),
                "joints_rad": None if s.joints_rad is None else [_f(v) for v in s.joints_rad],
                "focus_distance_mm": _f(s.focus_distance_mm), "image_distance_mm": _f(s.image_distance_mm),
                "f_number": _f(s.f_number), "source": s.source,
                "entities": {e.name: {"image_mean_mm": _f(e.mean_mm), "image_sd_mm": _f(e.sd_mm),
                                      "object_per_image": _f(e.object_per_image),
                                      "mse_mm2": _f(e.mse_mm2), "dL_mm": _f(e.dL_mm),
                                      "image_length_px": _f(e.image_length_px), "binding": e.binding,
                                      "margin": _f(e.margin),
                                      **({} if e.sigma_px is None else {"sigma_px": _f(e.sigma_px)})}
                             for e in s.entities}})
        model = dict(self.model)
        model.update({
            "format": PLAN_FORMAT, "recipe_name": self.recipe_name, "complete": self.complete,
            "worst_probability": _f(self.worst_probability),
            "unmeasured": [{"name": u.name, "best_probability": _f(u.best_probability),
                            "binding": u.binding, "reason": u.reason,
                            **({"best_u95_mm": u.best_u95_mm, "requirement_mm": u.requirement_mm}
                               if u.requirement_mm is not None else {})} for u in self.unmeasured],
            "settings": extra_settings,
            "base_T_part": None if self.base_T_part is None else _m(self.base_T_part),
            "home_base_T_tcp": None if self.home_base_T_tcp is None else _m(self.home_base_T_tcp),
            "tour_cost": None if self.tour_cost is None else _f(self.tour_cost),
        })
        if self.motion is not None:
            model["motion"] = self.motion
        out: dict[str, Any] = {"recipe_digest": self.recipe_digest, "entities": ents, "settings": settings,
                               "model": _plain(model)}
        if self.tcp_T_cam is not None:
            out["tcp_T_cam"] = _m(self.tcp_T_cam)
        out["plan_digest"] = content_digest(out)
        return out

    def dump(self, path: str | Path) -> None:
        """Write the plan (JSON for a .json suffix, YAML otherwise)."""
        path = Path(path)
        d = self.to_dict()
        text = (json.dumps(d, indent=1, sort_keys=False) + "\n" if path.suffix.lower() == ".json"
                else yaml.safe_dump(d, sort_keys=False, default_flow_style=None, width=120))
        path.write_text(text)

    def plan(self, source: str = "<planned>") -> Plan:
        """The one plan (planner.plan_model.Plan) of this builder's document, in memory: the
        same parser, checks and digest as its file (``source`` names the file it was also
        written to, if any). Refused (ConfigError) as its file would be: an incomplete plan
        (an entity no setting measures), a plan made without a cell or a lens table."""
        return Plan.from_planned(self, source)


def _f(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def _m(T) -> list:
    return [[float(v) for v in row] for row in np.asarray(T, float)]


def _plain(v):
    """numpy scalars/arrays -> plain Python for YAML."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, (np.floating,)):
        return _f(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, float):
        return _f(v)
    return v


def apply_schedule(plan: PlanBuilder, scheduled: list, entities) -> PlanBuilder:
    """The plan with scheduled settings (each a PlannedSetting with ``window_s``, e.g. from
    planner.optimize.mvp.schedule_for_recipe with a cell) measuring ``entities`` (names).

    The scheduled settings replace the ordinary coverage of those entities: they are taken
    out of the ordinary settings (a setting left with no entity is dropped; its lens
    setting, solved for all its entities, still holds the rest in focus). Order: the
    windowed settings first, sorted by t0 (their deadlines come first; an unwindowed
    setting has none), then the ordinary settings in their tour order; indices are
    renumbered 0..n-1. The tour cost no longer describes the order and is cleared.
    Returns a new PlanBuilder; ``plan`` is not changed."""
    import copy

    names = set(entities)
    missing = names - {e.name for s in scheduled for e in s.entities}
    if missing:
        raise ValueError(f"no scheduled setting measures {', '.join(sorted(missing))}")
    if any(s.window_s is None for s in scheduled):
        raise ValueError("every scheduled setting needs its window_s")
    windowed = sorted((copy.deepcopy(s) for s in scheduled), key=lambda s: (s.window_s[0], s.window_s[1]))
    ordinary = []
    for s in plan.settings:
        keep = [e for e in s.entities if e.name not in names]
        if keep:
            s2 = copy.deepcopy(s)
            s2.entities = keep
            ordinary.append(s2)
    settings = windowed + ordinary
    for i, s in enumerate(settings):
        s.index = i
    out = copy.copy(plan)
    out.settings = settings
    out.model = dict(plan.model)
    out.tour_cost = None
    return out
