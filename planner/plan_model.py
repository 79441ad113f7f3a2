"""The one model of an inspection plan: schema, loader and digest, shared by the planner,
``viper run``, ``check``, ``study`` and ``measure``.

``viper plan`` builds a :class:`planner.plan.PlanBuilder` and writes its ``to_dict`` (the layout
of docs/sequencer.md); the builder's :meth:`~planner.plan.PlanBuilder.plan` gives this
:class:`Plan` in memory. Every reader of a plan reads it here: :meth:`Plan.load` (a file),
:meth:`Plan.from_dict` (a document) and :meth:`Plan.from_planned` (the builder in memory:
``viper run`` planning now, with no file read back) run one parser and give the same Plan for
the same content. The digest is :func:`planner.plan_records.content_digest`; a stated
``plan_digest`` must match the content. Every problem is a :class:`common.errors.ConfigError`
naming the file, the dotted field (``settings[1].entities.slot.sd_mm``; planner/plan_reader.py)
and the reason, every problem in one pass (the schema: planner/plan_schema.py). The records
(entity, error model, setting) are planner/plan_records.py; a gauge study's ``certification``
block is attached by planner/plan_certification.py.

``motion=True`` (the default): every setting needs its flange pose and focus counts;
``viper measure`` also reads a plan made without a cell (``motion=False``). A ``viper plan``
file (``model.format``) gives each setting's camera pose and image distance
(``model.settings``), checked here.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from common.errors import ConfigError
from common.schema import validate
from common.yamlio import load_config_file
from planner.plan_certification import as_studied, certify
from planner.plan_reader import PlanErrors
from planner.plan_schema import PlanDoc, PlannerRecord, pose_of
from planner.plan_schema import SettingDoc as PlanSettingDoc
from planner.plan_records import (PLANNER_ENTITY_FIELDS, EntitySpec, ErrorModel, Setting,
                                  SettingEntity, content_digest)

__all__ = ["EntitySpec", "ErrorModel", "SettingEntity", "Setting", "Plan", "PlanErrors", "check_plan_for_recipe"]

@dataclass(frozen=True)
class Plan:
    plan_digest: str
    recipe_digest: str
    settings: tuple[Setting, ...]
    entities: dict[str, EntitySpec]
    model: dict = field(default_factory=dict)
    tcp_T_cam: np.ndarray | None = None
    stated_digest: bool = field(default=False, compare=False)   # the file stated its plan_digest
                                                                 # (and it matched the content)
    certification: dict | None = None     # the gauge study's block (viper study), as in the file
    uncertified: str = field(default="", compare=False)   # content digest of the file without it
    source: str = field(default="<plan>", compare=False)  # the file it was read from (errors name it)

    @property
    def certified(self) -> bool:
        return self.certification is not None

    def candidates(self, entity: str) -> list[Setting]:
        """Settings that measure ``entity``, best planned probability first
        (ties keep the plan's order)."""
        cands = [s for s in self.settings if entity in s.entities]
        return sorted(cands, key=lambda s: -s.entities[entity].p_planned)

    @property
    def recipe_name(self) -> str:
        """The recipe the plan was made for, as the planner recorded it ('' if not)."""
        return str((self.model or {}).get("recipe_name") or "")

    # ----- files
    @classmethod
    def load(cls, path: str | Path, *, motion: bool = True) -> "Plan":
        """The plan file ``path`` (YAML, or JSON for .json; common.yamlio's safe reader)."""
        name = str(path)
        return cls.from_dict(load_config_file(name), source=name, motion=motion)

    @classmethod
    def from_dict(cls, data: Any, source: str = "<plan>", *, motion: bool = True) -> "Plan":
        return _parse_plan(data, source, motion)

    @classmethod
    def from_planned(cls, planned, source: str = "<planned>") -> "Plan":
        """The planner's builder (planner.plan.PlanBuilder, or anything with its ``to_dict``) in
        memory, through the same parser and digest as its file: ``source`` names the file it
        was also written to, if any. The same as ``planned.plan(source)``."""
        return _parse_plan(planned.to_dict(), source, True)

    def to_dict(self) -> dict:
        out: dict[str, Any] = {
            "plan_digest": self.plan_digest,
            "recipe_digest": self.recipe_digest,
            "entities": {n: {"nominal_mm": e.nominal_mm, "tolerance_mm": e.tolerance_mm,
                             "threshold": e.threshold} for n, e in self.entities.items()},
            "settings": [],
        }
        if self.model:
            out["model"] = self.model
        if self.tcp_T_cam is not None:
            out["tcp_T_cam"] = np.asarray(self.tcp_T_cam).tolist()
        if self.certification is not None:
            out["certification"] = self.certification
        for s in self.settings:
            d: dict[str, Any] = {"index": s.index}
            if s.base_T_tcp is not None:
                d["base_T_tcp"] = np.asarray(s.base_T_tcp).tolist()
            if s.focus_counts is not None:
                d["focus_counts"] = s.focus_counts
            if s.aperture_step is not None:
                d["aperture_step"] = s.aperture_step
            else:
                d["f_number"] = s.f_number
            if s.window_s is not None:
                d["window_s"] = [float(s.window_s[0]), float(s.window_s[1])]
            if s.exposure is not None:
                d["exposure_scale"], d["exposure_f_number"] = float(s.exposure[0]), float(s.exposure[1])
            d["entities"] = {}
            for n, se in s.entities.items():
                if se.error.cdf is not None and not se.error.quantiles:
                    raise ValueError(f"entity {n!r} of setting {s.index} has a callable cdf: "
                                     "a plan file needs mean_mm/sd_mm or quantiles")
                ed: dict[str, Any] = {"mean_mm": se.error.mean_mm, "sd_mm": se.error.sd_mm,
                                      "p_planned": se.p_planned}
                if se.error.quantiles:
                    ed["quantiles"] = [list(q) for q in se.error.quantiles]
                ed.update(se.planner)
                d["entities"][n] = ed
            out["settings"].append(d)
        return out

    def content_digest(self) -> str:
        """The plan's content digest (planner.plan_records.content_digest of :meth:`to_dict`)."""
        return content_digest(self.to_dict())

    def uncertified_digest(self) -> str:
        """What a gauge study certifies: the content digest (planner.plan_records.content_digest)
        of the plan file as studied (planner.plan_certification.as_studied; as read, else from
        to_dict)."""
        if self.uncertified:
            return self.uncertified
        return content_digest(as_studied(self.to_dict()))


def check_plan_for_recipe(plan: Plan, recipe_digest: str, source: str = "<plan>", *,
                          recipe_name: str | None = None, recipe_source: str | None = None) -> None:
    """A plan made for another recipe is refused before any motion."""
    if plan.recipe_digest != recipe_digest:
        made_for = f"{recipe_name!r} (digest {plan.recipe_digest!r})" if recipe_name else repr(plan.recipe_digest)
        this = f"{recipe_source} (digest {recipe_digest!r})" if recipe_source else repr(recipe_digest)
        raise ConfigError(source, "recipe_digest",
                          f"plan was made for recipe {made_for}, not for this recipe {this}; "
                          f"re-plan with `viper plan`")


def _parse_plan(data: Any, source: str, motion: bool = True) -> Plan:
    """The plan document ``data`` (of the file ``source``) checked by its schema
    (planner/plan_schema.py: every problem in one pass, PlanErrors when more than one) and
    turned into the Plan and its records."""
    checked, errors = validate(PlanDoc, data, source, context={"motion": motion, "doc": data})
    if checked is None:
        errors = _unknown_keys_first(errors)
        raise errors[0] if len(errors) == 1 else PlanErrors(errors)
    model = checked.model
    raw_model = dict(data.get("model") or {})
    tcp_T_cam = None if checked.tcp_T_cam is None else np.asarray(checked.tcp_T_cam)
    entities = {str(n): EntitySpec(str(n), e.nominal_mm, e.tolerance_mm, e.threshold)
                for n, e in checked.entities.items()}
    settings = [_setting(s, data["settings"][i], tcp_T_cam) for i, s in enumerate(checked.settings)]
    if model is not None:
        settings = _with_planned_poses(_with_capability(settings, model), model)
        if model.motion is not None:     # the via-points of the checked moves (planner/collision/)
            vias = {mv.to: tuple(np.asarray(V, float) for V in mv.via) for mv in model.motion.moves}
            settings = [dataclasses.replace(s, via_base_T_tcp=vias.get(s.index, ())) for s in settings]
    uncertified = content_digest(as_studied(data))
    certification = None
    if checked.certification is not None:
        settings = list(certify(settings, checked.certification))
        certification = dict(data["certification"])
    plan = Plan("", checked.recipe_digest, tuple(settings), entities, raw_model, tcp_T_cam,
                certification=certification, uncertified=uncertified, source=str(source))
    digest = checked.plan_digest
    object.__setattr__(plan, "stated_digest", digest is not None)
    object.__setattr__(plan, "plan_digest", digest if digest is not None else plan.content_digest())
    return plan


def _unknown_keys_first(errors: list[ConfigError]) -> list[ConfigError]:
    """A section's unknown keys before its other problems (a misspelt key is also missing)."""
    out: list[ConfigError] = []
    for e in errors:
        parent = e.field.rpartition(".")[0] if e.reason.startswith("unknown key") else None
        at = next((i for i, o in enumerate(out) if parent is not None and
                   (o.field.startswith(parent + ".") or o.field.startswith(parent + "[") or not parent)), len(out))
        out.insert(at, e)
    return out


def _setting(s: PlanSettingDoc, raw: dict[str, Any], tcp_T_cam: np.ndarray | None) -> Setting:
    """``settings[i]`` as checked -> the Setting (its entities' planner fields as written)."""
    sents = {}
    for name, em in s.entities.items():
        fields_ = {k: raw["entities"][name][k] for k in PLANNER_ENTITY_FIELDS if k in raw["entities"][name]}
        sents[str(name)] = SettingEntity(str(name), ErrorModel(em.mean_mm, em.sd_mm, tuple(em.quantiles or ())),
                                         em.p_planned, fields_)
    return Setting(s.index, pose_of(s, tcp_T_cam), s.focus_counts, s.aperture_step,  # type: ignore[arg-type]
                   s.f_number, sents, s.window_s,                                # (None: motion=False)
                   None if s.exposure_scale is None else (float(s.exposure_scale), float(s.exposure_f_number)))


def _with_planned_poses(settings: list[Setting], model: PlannerRecord) -> list[Setting]:
    """A ``viper plan`` file (``model.format``): each setting's camera pose ``cam_T_part`` and
    image / focus distance from ``model.settings`` (matched by index) joined to the setting; a
    setting without a record there keeps None (``viper measure`` refuses it)."""
    poses = {x.index: {"cam_T_part": np.asarray(x.cam_T_part), "image_distance_mm": x.image_distance_mm,
                       "focus_distance_mm": x.focus_distance_mm} for x in model.settings}
    return [dataclasses.replace(s, **poses[s.index]) if s.index in poses else s for s in settings]


def _with_capability(settings: list[Setting], model: PlannerRecord) -> list[Setting]:
    """The planner's capability record (``model.capability.entities.NAME``, docs/planning.md):
    its split fields (shared_sd_mm, independent_sd_mm, budget) join the setting entity it
    names (``setting``), unless that entity's own fields give them."""
    if model.capability is None:
        return settings
    out = {s.index: s for s in settings}
    for name, rec in model.capability.entities.items():
        fields_: dict[str, Any] = {k: getattr(rec, k) for k in ("shared_sd_mm", "independent_sd_mm")
                                   if getattr(rec, k) is not None}
        if rec.budget is not None:
            fields_["budget"] = {str(bk): bv for bk, bv in rec.budget.items() if bv is not None}
        se = out[rec.setting].entities[str(name)]
        ents = dict(out[rec.setting].entities)
        ents[str(name)] = SettingEntity(se.name, se.error, se.p_planned, se.planner, se.certified,
                                        se.certified_split, fields_)
        out[rec.setting] = dataclasses.replace(out[rec.setting], entities=ents)
    return [out[s.index] for s in settings]
