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
and the reason. The records (entity, error model, setting) are planner/plan_records.py; a gauge
study's ``certification`` block is read by planner/plan_certification.py.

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
from common.limits import THRESHOLD_RANGE
from common.yamlio import load_config_file
from planner.plan_certification import as_studied, certify
from planner.plan_reader import FieldReader, PlanErrors
from planner.plan_records import (PLAN_FORMAT, PLANNER_ENTITY_FIELDS, EntitySpec, ErrorModel, Setting,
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


def _parse_setting(r: FieldReader, i: int, s, entities: dict, tcp_T_cam, settings: list, seen_idx: set,
                   motion: bool = True) -> Setting:
    """``settings[i]`` of a plan file (``settings``: the ones parsed before it)."""
    f = f"settings[{i}]"
    r.mapping(s, f, {"index", "entities"} | ({"focus_counts"} if motion else set()),
              {"base_T_tcp", "base_T_cam", "aperture_step", "f_number", "window_s", "focus_counts"})
    idx = r.integer(s["index"], f + ".index", lo=0)
    if idx in seen_idx:
        r.fail(f + ".index", f"index {idx} used twice")
    seen_idx.add(idx)
    given = ("base_T_tcp" in s) + ("base_T_cam" in s)
    if given == 2 or (motion and given == 0):
        r.fail(f + ".base_T_tcp", "give exactly one of base_T_tcp and base_T_cam")
    pose: np.ndarray | None = None
    if "base_T_tcp" in s:
        pose = r.transform(s["base_T_tcp"], f + ".base_T_tcp")
    elif "base_T_cam" in s:
        if tcp_T_cam is None:
            r.fail(f + ".base_T_cam", "a camera pose needs the plan's tcp_T_cam (hand-eye)")
        pose = r.transform(s["base_T_cam"], f + ".base_T_cam") @ np.linalg.inv(tcp_T_cam)
    focus = r.integer(s["focus_counts"], f + ".focus_counts") if "focus_counts" in s else None
    if ("aperture_step" in s) == ("f_number" in s):
        r.fail(f + ".aperture_step", "give exactly one of aperture_step and f_number")
    step = r.integer(s["aperture_step"], f + ".aperture_step", lo=0) if "aperture_step" in s else None
    fnum = r.number(s["f_number"], f + ".f_number", lo=0, lo_open=True) if "f_number" in s else None
    sents = _parse_setting_entities(r, f, s["entities"], entities)
    window = r.window(s["window_s"], f + ".window_s") if "window_s" in s else None
    if window is not None:
        prev = [(j, w) for j, w in enumerate(x.window_s for x in settings) if w is not None]
        if prev and window[0] < prev[-1][1][0]:
            r.fail(f + ".window_s", f"opens at {window[0]:g} s, before settings[{prev[-1][0]}] "
                                    f"(opens at {prev[-1][1][0]:g} s): the sequencer runs the settings "
                                    "in file order, so windowed settings must be sorted by t0")
    return Setting(idx, pose, focus, step, fnum, sents, window)   # type: ignore[arg-type]  # motion=False


def _parse_setting_entities(r: FieldReader, f: str, se_raw, entities: dict) -> dict[str, SettingEntity]:
    """``settings[i].entities``: per entity the planned error model and probability."""
    if not isinstance(se_raw, dict) or not se_raw:
        r.fail(f + ".entities", "expected a non-empty mapping of entity name -> error model")
    sents: dict[str, SettingEntity] = {}
    for name, em in se_raw.items():
        g = f"{f}.entities.{name}"
        if str(name) not in entities:
            r.fail(g, f"entity {name!r} is not in the plan's entities ({', '.join(entities)})")
        r.mapping(em, g, {"mean_mm", "sd_mm", "p_planned"}, {"quantiles"} | PLANNER_ENTITY_FIELDS)
        planner_fields = {k: em[k] for k in PLANNER_ENTITY_FIELDS if k in em}
        for k in ("shared_sd_mm", "independent_sd_mm"):
            if k in em:
                r.number(em[k], f"{g}.{k}", lo=0)
        if "budget" in em:
            if not isinstance(em["budget"], dict):
                r.fail(g + ".budget", "expected a mapping of term name -> sd_mm")
            for bk, bv in em["budget"].items():
                r.number(bv, f"{g}.budget.{bk}", lo=0)
        mean = r.number(em["mean_mm"], g + ".mean_mm")
        sd = r.number(em["sd_mm"], g + ".sd_mm", lo=0)
        pp = r.number(em["p_planned"], g + ".p_planned", lo=0, hi=1)
        quants = r.quantiles(em["quantiles"], g + ".quantiles") if "quantiles" in em else ()
        try:
            err = ErrorModel(mean, sd, quants)
        except ValueError as e:
            r.fail(g + (".quantiles" if quants else ".sd_mm"), str(e))
        sents[str(name)] = SettingEntity(str(name), err, pp, planner_fields)
    return sents


def _with_planned_poses(r: FieldReader, settings: list[Setting], model: dict) -> list[Setting]:
    """A ``viper plan`` file (``model.format``): each setting's camera pose ``cam_T_part`` and
    image / focus distance from ``model.settings`` (matched by index), checked and joined to
    the setting; a setting without a record there keeps None (``viper measure`` refuses it)."""
    fmt = model.get("format")
    if fmt is None:
        return settings
    if fmt != PLAN_FORMAT:
        r.fail("model.format", f"expected {PLAN_FORMAT!r} (a plan from `viper plan`), got {fmt!r}")
    extra = model.get("settings")
    if not isinstance(extra, list):
        r.fail("model.settings", "expected a list of {index, cam_T_part, image_distance_mm, ...}")
    poses: dict[int, dict[str, Any]] = {}
    for k, x in enumerate(extra):
        g = f"model.settings[{k}]"
        if not isinstance(x, dict):
            r.fail(g, f"expected a mapping, got {type(x).__name__}")
        for key in ("index", "cam_T_part", "image_distance_mm", "focus_distance_mm"):
            if key not in x:
                r.fail(f"{g}.{key}", "missing")
        poses[r.integer(x["index"], g + ".index", lo=0)] = {
            "cam_T_part": r.transform(x["cam_T_part"], g + ".cam_T_part"),
            "image_distance_mm": r.number(x["image_distance_mm"], g + ".image_distance_mm", lo=0, lo_open=True),
            "focus_distance_mm": r.number(x["focus_distance_mm"], g + ".focus_distance_mm", lo=0, lo_open=True)}
    return [dataclasses.replace(s, **poses[s.index]) if s.index in poses else s for s in settings]


def _parse_plan(data: Any, source: str, motion: bool = True) -> Plan:
    r = FieldReader(source)
    top = r.mapping(data, "", {"recipe_digest", "entities", "settings"},
                    {"plan_digest", "model", "tcp_T_cam", "certification"})
    recipe_digest = r.string(top["recipe_digest"], "recipe_digest")
    model = top.get("model") or {}
    if not isinstance(model, dict):
        r.fail("model", "expected a mapping")
    if model.get("base_T_part") is not None:          # the fixture the plan was made for
        r.transform(model["base_T_part"], "model.base_T_part")
    tcp_T_cam = r.transform(top["tcp_T_cam"], "tcp_T_cam") if "tcp_T_cam" in top else None

    ents_raw = top["entities"]
    if not isinstance(ents_raw, dict) or not ents_raw:
        r.fail("entities", "expected a non-empty mapping of entity name -> spec")
    entities: dict[str, EntitySpec] = {}
    errors: list[ConfigError] = []
    for name, spec in ents_raw.items():           # every entity's first problem, in one pass
        f = f"entities.{name}"
        try:
            r.mapping(spec, f, {"nominal_mm", "tolerance_mm", "threshold"}, set())
            entities[str(name)] = EntitySpec(
                str(name),
                r.number(spec["nominal_mm"], f + ".nominal_mm", lo=0, lo_open=True),
                r.number(spec["tolerance_mm"], f + ".tolerance_mm", lo=0, lo_open=True),
                r.number(spec["threshold"], f + ".threshold", lo=THRESHOLD_RANGE[0], hi=THRESHOLD_RANGE[1],
                         lo_open=True, hi_open=True))
        except ConfigError as exc:
            errors.append(exc)
    if errors:
        raise PlanErrors(errors)

    sets_raw = top["settings"]
    if not isinstance(sets_raw, list) or not sets_raw:
        r.fail("settings", "expected a non-empty list of sensor settings")
    settings: list[Setting] = []
    seen_idx: set[int] = set()
    for i, s in enumerate(sets_raw):          # every setting's first problem, in one pass
        try:
            settings.append(_parse_setting(r, i, s, entities, tcp_T_cam, settings, seen_idx, motion))
        except ConfigError as exc:
            errors.append(exc)
    if errors:
        raise PlanErrors(errors)

    settings = _with_planned_poses(r, _with_capability(r, settings, model.get("capability")), model)
    unmeasured = [n for n in entities if not any(n in s.entities for s in settings)]
    if unmeasured:
        r.fail(f"entities.{unmeasured[0]}", "no setting of the plan measures this entity")
    uncertified = content_digest(as_studied(top))
    certification = None
    if "certification" in top:
        settings = list(certify(r, settings, uncertified, top["certification"]))
        certification = dict(top["certification"])
    plan = Plan("", recipe_digest, tuple(settings), entities, dict(model), tcp_T_cam,
                certification=certification, uncertified=uncertified)
    digest = top.get("plan_digest")
    if digest is not None:
        digest = r.string(digest, "plan_digest")
        content = content_digest(top)
        if digest != content:
            r.fail("plan_digest", f"{digest!r} does not match the plan's content ({content!r}): the file was "
                                  "changed after it was planned; re-plan with `viper plan`")
        object.__setattr__(plan, "stated_digest", True)
    object.__setattr__(plan, "plan_digest", digest if digest is not None else plan.content_digest())
    return plan


def _with_capability(r: FieldReader, settings: list, cap) -> list:
    """The planner's capability record (``model.capability.entities.NAME``, docs/planning.md):
    its split fields (shared_sd_mm, independent_sd_mm, budget) join the setting entity it
    names (``setting``), unless that entity's own fields give them."""
    if not isinstance(cap, dict) or not isinstance(cap.get("entities"), dict):
        return settings
    by_index = {s.index: s for s in settings}
    out = {s.index: s for s in settings}
    for name, rec in cap["entities"].items():
        f = f"model.capability.entities.{name}"
        if not isinstance(rec, dict) or "setting" not in rec:
            continue
        idx = r.integer(rec["setting"], f + ".setting", lo=0)
        s = by_index.get(idx)
        if s is None or str(name) not in s.entities:
            r.fail(f + ".setting", f"setting {idx} of the plan does not measure {name!r}")
        fields_: dict[str, Any] = {}
        for k in ("shared_sd_mm", "independent_sd_mm"):
            if rec.get(k) is not None:
                fields_[k] = r.number(rec[k], f"{f}.{k}", lo=0)
        if isinstance(rec.get("budget"), dict):
            fields_["budget"] = {str(bk): r.number(bv, f"{f}.budget.{bk}", lo=0)
                                 for bk, bv in rec["budget"].items() if bv is not None}
        se = out[idx].entities[str(name)]
        ents = dict(out[idx].entities)
        ents[str(name)] = SettingEntity(se.name, se.error, se.p_planned, se.planner, se.certified,
                                        se.certified_split, fields_)
        out[idx] = dataclasses.replace(out[idx], entities=ents)
    return [out[s.index] for s in settings]
