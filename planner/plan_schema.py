"""The plan file's schema (docs/sequencer.md) on common.schema: every section a model in the
plan reader's words (planner/plan_reader.py), the rules between sections as the model
validators of :class:`PlanDoc`. planner/plan_model.py runs it (every problem in one pass) and
turns the checked document into its records.

Validation context (``info.context``): ``motion`` (every setting needs its flange pose and
focus counts) and ``doc``, the document as read (the digests are of it).
"""
from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from pydantic import BeforeValidator, ConfigDict, ValidationInfo, model_validator

from common.limits import THRESHOLD_RANGE
from common.schema import ConfigModel, Problems, problem
from planner.plan_certification import as_studied
from planner.plan_reader import Int, Num, Quantiles, Str, Transform, Window, non_empty, not_none, of_kind, one_of
from planner.plan_records import PLAN_FORMAT, ErrorModel, content_digest

Sd = Num(lo=0)
Positive = Num(lo=0, lo_open=True)


class EntityDoc(ConfigModel):
    """``entities.NAME``: what the sequencer decides with (the recipe's, bound at `viper run`)."""
    nominal_mm: Positive
    tolerance_mm: Positive
    threshold: Num(lo=THRESHOLD_RANGE[0], hi=THRESHOLD_RANGE[1], lo_open=True, hi_open=True)


def _error_model_problem(mean: float, sd: float, quantiles: Any) -> tuple[str, str] | None:
    try:
        ErrorModel(mean, sd, tuple(quantiles or ()))
    except ValueError as e:
        return ("quantiles" if quantiles else "sd_mm"), str(e)
    return None


class SettingEntityDoc(ConfigModel):
    """``settings[i].entities.NAME``: the planned error model, probability and the planner's
    own fields (PLANNER_ENTITY_FIELDS, kept as written)."""
    mean_mm: Num()
    sd_mm: Sd
    p_planned: Num(lo=0, hi=1)
    quantiles: Quantiles = None
    shared_sd_mm: Sd = None
    independent_sd_mm: Sd = None
    budget: Annotated[dict[str, Sd] | None, of_kind(dict, "expected a mapping of term name -> sd_mm")] = None
    basis: Any = None
    tolerance_mm: Any = None
    k: Any = None
    u95_mm: Any = None
    tur: Any = None
    probability: Any = None
    predicted_cg: Any = None
    false_reject_rate: Any = None
    false_accept_rate: Any = None

    @model_validator(mode="after")
    def _distribution(self) -> "SettingEntityDoc":
        bad = _error_model_problem(self.mean_mm, self.sd_mm, self.quantiles)
        if bad:
            raise problem(*bad)
        return self


class SettingDoc(ConfigModel):
    """``settings[i]``: the flange pose (or camera pose), lens set-points, window, entities."""
    index: Int(lo=0)
    base_T_tcp: Transform = None
    base_T_cam: Transform = None
    focus_counts: Int() = None
    aperture_step: Int(lo=0) = None
    f_number: Positive = None
    window_s: Window = None
    exposure_scale: Positive = None
    exposure_f_number: Positive = None
    entities: Annotated[dict[str, SettingEntityDoc],
                        non_empty(dict, "expected a non-empty mapping of entity name -> error model")]

    @model_validator(mode="after")
    def _check(self, info: ValidationInfo) -> "SettingDoc":
        p = Problems()
        given = self.model_fields_set
        motion = (info.context or {}).get("motion", True)
        if motion and "focus_counts" not in given:
            p.add("focus_counts", "missing")
        poses = ("base_T_tcp" in given) + ("base_T_cam" in given)
        if poses == 2 or (motion and poses == 0):
            p.add("base_T_tcp", "give exactly one of base_T_tcp and base_T_cam")
        if ("aperture_step" in given) == ("f_number" in given):
            p.add("aperture_step", "give exactly one of aperture_step and f_number")
        if self.window_s is not None and not self.window_s[1] > self.window_s[0]:
            t0, t1 = self.window_s
            p.add("window_s", f"the window must end after it starts: [{t0:g}, {t1:g}] s")
        if ("exposure_scale" in given) != ("exposure_f_number" in given):
            p.add("exposure_scale", "give both exposure_scale and exposure_f_number, or neither")
        p.raise_if_any()
        return self


class PlannedPose(ConfigModel):
    """``model.settings[k]`` of a `viper plan` file: a setting's camera pose and distances."""
    model_config = ConfigDict(extra="allow")
    index: Int(lo=0)
    cam_T_part: Transform
    image_distance_mm: Positive
    focus_distance_mm: Positive


class CapabilityRecord(ConfigModel):
    """``model.capability.entities.NAME`` (docs/planning.md): the split fields of the setting it names."""
    model_config = ConfigDict(extra="allow")
    setting: Int(lo=0)
    shared_sd_mm: Sd | None = None          # a record's None is no value (as the planner writes it)
    independent_sd_mm: Sd | None = None
    budget: Annotated[dict[str, Sd | None] | None, of_kind(dict, "expected a mapping")] = None


class Capability(ConfigModel):
    entities: dict[str, CapabilityRecord] = {}


class MoveRecord(ConfigModel):
    """``model.motion.moves[k]`` (planner/collision/plan_motion.py): the move into setting ``to``
    and its via-points (flange poses), checked against the collision model."""
    model_config = ConfigDict(extra="allow")
    to: Int(lo=0)
    via: Annotated[list[Transform], of_kind(list, "expected a list of 4 x 4 flange poses")] = []


class MotionRecord(ConfigModel):
    """``model.motion``: the digest of the collision model the moves were checked against, the moves."""
    model_config = ConfigDict(extra="allow")
    model_digest: Str
    moves: Annotated[list[MoveRecord], of_kind(list, "expected a list of {to, via, ...}")] = []


class CornerNeighbour(ConfigModel):
    """``model.corner_correction.settings.S.NAME.neighbours[i]`` (planner/part_form.py): an entity
    whose measured length (at its ``setting``) corrects NAME's: m - g x (its length - cad_mm)."""
    model_config = ConfigDict(extra="forbid")
    entity: Str
    g: Num()
    cad_mm: Positive
    setting: Int(lo=0)


class CornerEntity(ConfigModel):
    """``model.corner_correction.settings.S.NAME``: the neighbours and the part_form term before and after."""
    model_config = ConfigDict(extra="forbid")
    neighbours: Annotated[list[CornerNeighbour], non_empty(list, "expected a non-empty list of neighbours")]
    part_form_mm: Sd
    residual_mm: Sd


class CornerCorrection(ConfigModel):
    """``model.corner_correction`` (``viper plan --part-form`` / ``--corner-correction``, planner/corner_plan.py)."""
    model_config = ConfigDict(extra="forbid")
    g_min: Sd
    settings: Annotated[dict[str, dict[str, CornerEntity]],
                        of_kind(dict, "expected a mapping of setting index -> entity -> correction")] = {}


class PlannerRecord(ConfigModel):
    """``model``: the planner's record, free-form but for the parts read here: the fixture
    pose, the format, the planned camera poses (with a format) and the capability record's
    split fields (records that name a setting)."""
    model_config = ConfigDict(extra="allow")
    base_T_part: Transform | None = None    # the fixture the plan was made for
    format: Any = None
    settings: Annotated[list[PlannedPose],
                        of_kind(list, "expected a list of {index, cam_T_part, image_distance_mm, ...}")] = []
    capability: Capability | None = None
    motion: MotionRecord | None = None      # the checked moves (planner/collision/plan_motion.py)
    part_form: bool | None = None           # planned with --part-form (absent: without)
    corner_correction: CornerCorrection | None = None   # the shared-corner correction (--part-form)

    @model_validator(mode="before")
    @classmethod
    def _read_parts(cls, data: Any) -> Any:
        """Only what the reader uses is checked: model.settings with a format; capability
        records that are mappings naming a setting (their budget when a mapping)."""
        if not isinstance(data, dict):
            return data
        out = {k: v for k, v in data.items() if k not in ("settings", "capability", "motion")}
        if data.get("motion") is not None:
            out["motion"] = data.get("motion")
        if data.get("format") is not None:
            out["settings"] = data.get("settings")
        cap = data.get("capability")
        if isinstance(cap, dict) and isinstance(cap.get("entities"), dict):
            out["capability"] = {"entities": {
                str(n): {k: v for k, v in r.items() if not (k == "budget" and not isinstance(v, dict))}
                for n, r in cap["entities"].items() if isinstance(r, dict) and "setting" in r}}
        return out

    @model_validator(mode="after")
    def _format(self) -> "PlannerRecord":
        if self.format is not None and self.format != PLAN_FORMAT:
            raise problem("format", f"expected {PLAN_FORMAT!r} (a plan from `viper plan`), got {self.format!r}")
        return self


class CertifiedEntity(ConfigModel):
    """``certification.settings[i].entities.NAME``: the certified distribution and its split."""
    model_config = ConfigDict(extra="forbid")
    mean_mm: Num()
    sd_mm: Sd
    shared_sd_mm: Sd
    move_sd_mm: Sd
    independent_sd_mm: Sd
    n: Int(lo=2)
    quantiles: Quantiles = None
    planned_sd_mm: Any = None
    ratio: Any = None
    bias_mm: Any = None
    cg: Any = None
    cgk: Any = None
    gof_p: Any = None
    gof: Any = None
    reference_mm: Any = None
    # the study's slope of the error on the part's deviation (controller/measure/study.py linearity):
    # the reading is corrected by it before the decision (controller.decision.linearity_corrected)
    linearity_slope: Num(lo=-0.5, hi=0.5, lo_open=True, hi_open=True) | None = None
    linearity_sd_mm: Any = None         # the part of sd_mm that is the slope's uncertainty at the tolerance limit

    @model_validator(mode="after")
    def _check(self) -> "CertifiedEntity":
        if self.move_sd_mm > self.shared_sd_mm * (1 + 1e-9):
            raise problem("move_sd_mm", f"{self.move_sd_mm} exceeds shared_sd_mm {self.shared_sd_mm}")
        bad = _error_model_problem(self.mean_mm, self.sd_mm, self.quantiles)
        if bad:
            raise problem(*bad)
        return self

    @property
    def fixed_sd_mm(self) -> float:
        return math.sqrt(max(self.shared_sd_mm ** 2 - self.move_sd_mm ** 2, 0.0))


class CertifiedSetting(ConfigModel):
    index: Int(lo=0)
    entities: Annotated[dict[str, CertifiedEntity],
                        of_kind(dict, "expected a mapping of entity name -> certified distribution")]
    away_look: Any = None            # "not made: why" where the cell refused the study's move away and back


class Certification(ConfigModel):
    """``certification``: the gauge study's block (``viper study``, planner/plan_certification.py)."""
    kind: one_of("virtual", "type1")
    date: Str
    n: Int(lo=2)
    cell: Str
    certifies: Str
    settings: Annotated[list[CertifiedSetting], non_empty(list, "expected a non-empty list of {index, entities}")]
    cell_name: Any = None
    cell_digest: Any = None          # the cell's measurement sections at the study (controller/run_setup.py)
    seed: Any = None
    note: Any = None
    reference: Any = None


def _falsy_is_none(v: Any) -> Any:
    """``model:`` empty (or absent) is no planner record; anything else must be a mapping."""
    if not v:
        return None
    if not isinstance(v, dict):
        raise problem("", "expected a mapping")
    return v


class PlanDoc(ConfigModel):
    """A plan file. Fields in the order their problems are reported; the rules between the
    sections (setting indices, the entities the settings measure, windows in file order, the
    capability record and the certification against the settings, the stated digest) last."""
    recipe_digest: Str
    model: Annotated[PlannerRecord | None, BeforeValidator(_falsy_is_none)] = None
    tcp_T_cam: Transform = None
    entities: Annotated[dict[str, EntityDoc],
                        non_empty(dict, "expected a non-empty mapping of entity name -> spec")]
    settings: Annotated[list[SettingDoc], non_empty(list, "expected a non-empty list of sensor settings")]
    certification: Annotated[Certification | None, BeforeValidator(not_none)] = None
    plan_digest: Str | None = None

    @model_validator(mode="after")
    def _between_sections(self, info: ValidationInfo) -> "PlanDoc":
        doc = (info.context or {}).get("doc", {})
        p = Problems()
        _check_settings(self, p)
        _check_capability(self, p)
        _check_corner_correction(self, p)
        for name in self.entities:
            if not any(name in s.entities for s in self.settings):
                p.add(f"entities.{name}", "no setting of the plan measures this entity")
        if self.certification is not None:
            _check_certification(self.certification, self, content_digest(as_studied(doc)), p)
        if self.plan_digest is not None and self.plan_digest != content_digest(doc):
            p.add("plan_digest", f"{self.plan_digest!r} does not match the plan's content ({content_digest(doc)!r}): "
                                 "the file was changed after it was planned; re-plan with `viper plan`")
        p.raise_if_any()
        return self


def _check_settings(plan: PlanDoc, p: Problems) -> None:
    """Indices distinct, a camera pose with the hand-eye, entities of the plan, windowed
    settings sorted by t0 (the sequencer runs them in file order)."""
    seen: set[int] = set()
    last: tuple[int, float] | None = None        # the last windowed setting: (i, t0)
    for i, s in enumerate(plan.settings):
        f = f"settings[{i}]"
        if s.index in seen:
            p.add(f + ".index", f"index {s.index} used twice")
        seen.add(s.index)
        if s.base_T_cam is not None and s.base_T_tcp is None and plan.tcp_T_cam is None:
            p.add(f + ".base_T_cam", "a camera pose needs the plan's tcp_T_cam (hand-eye)")
        for name in s.entities:
            if name not in plan.entities:
                p.add(f"{f}.entities.{name}", f"entity {name!r} is not in the plan's entities "
                                              f"({', '.join(plan.entities)})")
        if s.window_s is not None:
            if last is not None and s.window_s[0] < last[1]:
                p.add(f + ".window_s", f"opens at {s.window_s[0]:g} s, before settings[{last[0]}] (opens at "
                                       f"{last[1]:g} s): the sequencer runs the settings in file order, so "
                                       "windowed settings must be sorted by t0")
            last = (i, s.window_s[0])


def _check_capability(plan: PlanDoc, p: Problems) -> None:
    """Each capability record names a setting that measures its entity."""
    cap = plan.model.capability if plan.model is not None else None
    by_index = {s.index: s for s in plan.settings}
    for name, rec in (cap.entities if cap is not None else {}).items():
        s = by_index.get(rec.setting)
        if s is None or name not in s.entities:
            p.add(f"model.capability.entities.{name}.setting",
                  f"setting {rec.setting} of the plan does not measure {name!r}")


def _check_corner_correction(plan: PlanDoc, p: Problems) -> None:
    """Each corrected entity and each neighbour is measured by the setting named for it."""
    cc = plan.model.corner_correction if plan.model is not None else None
    by_index = {str(s.index): s for s in plan.settings}
    for si, ents in (cc.settings if cc is not None else {}).items():
        for name, c in ents.items():
            f = f"model.corner_correction.settings.{si}.{name}"
            if si not in by_index or name not in by_index[si].entities:
                p.add(f, f"setting {si} of the plan does not measure {name!r}")
            for i, nb in enumerate(c.neighbours):
                s = by_index.get(str(nb.setting))
                if nb.entity == name or s is None or nb.entity not in s.entities:
                    p.add(f"{f}.neighbours[{i}]", f"neighbour {nb.entity!r} is not measured by setting {nb.setting} "
                                                  f"of the plan (or is the entity itself)")


def _check_certification(c: Certification, plan: PlanDoc, uncertified: str, p: Problems) -> None:
    """The block certifies this very plan (as studied), and its settings' entities."""
    f = "certification"
    if c.certifies != uncertified:
        p.add(f + ".certifies", f"the study certified another plan ({c.certifies}); this plan is {uncertified}: "
                                "it changed after the study, run `viper study` again")
    by_index = {s.index: s for s in plan.settings}
    for i, cs in enumerate(c.settings):
        g = f"{f}.settings[{i}]"
        if cs.index not in by_index:
            p.add(g + ".index", f"the plan has no setting {cs.index}")
            continue
        for name in cs.entities:
            if name not in by_index[cs.index].entities:
                p.add(f"{g}.entities.{name}", f"setting {cs.index} does not measure {name!r}")


def pose_of(s: SettingDoc, tcp_T_cam: Any) -> np.ndarray | None:
    """The setting's flange pose: base_T_tcp, or base_T_cam with the hand-eye."""
    if s.base_T_tcp is not None:
        return np.asarray(s.base_T_tcp)
    if s.base_T_cam is not None:
        return np.asarray(s.base_T_cam) @ np.linalg.inv(tcp_T_cam)
    return None
