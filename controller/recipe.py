"""Recipe files (config/recipes/*.yaml): load, validate, turn into planner.model.Recipe.

Every problem is reported as ``ConfigError(file, field, reason)``; ``check_recipe``
collects all of them instead of stopping at the first. YAML is read by
common.yamlio (safe loader; duplicate keys, non-UTF-8 text, alias bombs and oversized
files are refused naming the file).
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Set as AbstractSet
from typing import Any

import numpy as np

from common.errors import ConfigError, did_you_mean, unknown_key_reason
from common.limits import MAX_PIXEL_PITCH_MM, MAX_SENSOR_PIXELS, MAX_SENSOR_SIDE_PX, THRESHOLD_RANGE
from common.yamlio import load_config_file
from planner.camera import CameraModel
from planner.model import (BASES, DEFAULT_CAPABILITY, NOISE_MODELS, Entity, MeasurementNoise, PlannerOptions,
                           PoseError, Recipe, Requirements)
from planner.optimize.result import OPTIMIZERS

TOP_KEYS = {"name", "part", "entities", "requirements", "camera", "robot_error", "planner",
            "structured_light", "description"}
PART_KEYS = {"mesh", "vertices", "faces", "units"}
ENTITY_KEYS = {"name", "endpoints", "nominal_mm", "tolerance_mm", "description"}
REQ_KEYS = {"accuracy", "probability_threshold", "min_feature_mm", "min_image_length_mm", "min_edge_contrast",
            "basis", "capability", "process_sd_mm", "process_relative_sd"}
CAM_KEYS = {"pixel_pitch_mm", "width_px", "height_px", "focal_length_mm", "f_number",
            "image_distance_mm", "blur_circle_mm"}
ERR_KEYS = {"translation_var_mm2", "rotation_var_rad2", "repeatability"}
REP_KEYS = {"translation_var_mm2", "rotation_var_rad2"}
PLAN_KEYS = {"model", "measurement_noise", "objective", "optimizer", "seed"}
NOISE_KEYS = {"model", "sigma_px", "dn_per_radiance_f8", "e_per_dn", "read_noise_e", "contrast", "floor_px"}
MODELS = ("default", "paper", "montecarlo")
OBJECTIVES = ("min_probability", "total_mse", "sum_probability")
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off")


class _Collector:
    def __init__(self, file: str):
        self.file = file
        self.errors: list[ConfigError] = []

    def add(self, field: str, reason: str):
        self.errors.append(ConfigError(self.file, field, reason))

    def mapping(self, value: Any, field: str, allowed: AbstractSet[str],
                required: AbstractSet[str] = frozenset()) -> dict[str, Any]:
        if value is None:
            value = {}
        if not isinstance(value, dict):
            self.add(field, f"must be a mapping, got {type(value).__name__}")
            return {}
        for k in value:
            if k not in allowed:
                self.add(f"{field}.{k}" if field else str(k), unknown_key_reason(k, allowed))
        for k in sorted(required):
            if k not in value:
                self.add(f"{field}.{k}" if field else k, "missing")
            elif value[k] is None:          # `key:` with nothing after it
                self.add(f"{field}.{k}" if field else k, "missing (the key has no value)")
        return value

    def number(self, value, field: str, *, lo=None, hi=None, lo_open=False, hi_open=False,
               integer=False, default=None):
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.add(field, f"must be a number, got {value!r}")
            return default
        if integer and not float(value).is_integer():
            self.add(field, f"must be an integer, got {value!r}")
            return default
        v = float(value)
        if not math.isfinite(v):
            self.add(field, f"must be finite, got {value!r}")
            return default
        if lo is not None and (v < lo or (lo_open and v == lo)):
            self.add(field, f"must be {'>' if lo_open else '>='} {lo}, got {value!r}")
            return default
        if hi is not None and (v > hi or (hi_open and v == hi)):
            self.add(field, f"must be {'<' if hi_open else '<='} {hi}, got {value!r}")
            return default
        return int(v) if integer else v

    def vector(self, value, field: str, n: int, *, lo=None):
        if not isinstance(value, (list, tuple)) or len(value) != n:
            self.add(field, f"must be a list of {n} numbers, got {value!r}")
            return None
        out = []
        for i, v in enumerate(value):
            if v is None:
                self.add(f"{field}[{i}]", "must be a number, got None")
            out.append(self.number(v, f"{field}[{i}]", lo=lo))
        return None if any(v is None for v in out) else out


def _digest(doc: Any) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def _read_yaml(path: Path) -> Any:
    return load_config_file(path, json_suffix=False)


def check_recipe(path: str | Path, config_root: str | Path | None = None, *,
                 check_mesh: bool = True) -> tuple[Recipe | None, list[ConfigError]]:
    """Validate a recipe file; return (recipe or None, every problem found).

    ``config_root``: mesh paths must resolve inside this folder (default: the recipe's
    ``config/`` ancestor if there is one, else the recipe's own folder). ``check_mesh``:
    also load the part mesh and check every entity endpoint lies on it (mesh problems that
    were worked around land in ``recipe.extra["mesh_warnings"]``).

    The sections are checked in the file's reading order (top level, part, camera, robot
    error, requirements, planner, entities, then the entities against the requirements),
    each by its own function below, all into one collector.
    """
    path = Path(path)
    try:
        doc = _read_yaml(path)
    except ConfigError as exc:
        return None, [exc]
    c = _Collector(str(path))
    if not isinstance(doc, dict):
        c.add("(top level)", f"must be a mapping, got {type(doc).__name__}")
        return None, c.errors
    c.mapping(doc, "", TOP_KEYS, {"name", "entities", "requirements", "camera", "robot_error"})
    name = doc.get("name")
    if "name" in doc and (not isinstance(name, str) or not name.strip()):
        c.add("name", "must be a non-empty string")

    root = Path(config_root).resolve() if config_root else _default_root(path)
    mesh_path, verts, faces = _check_part(c, doc.get("part"), path, root)
    camera = _check_camera(c, doc.get("camera"))
    pose_error = _check_robot_error(c, doc.get("robot_error"))
    req = _check_requirements(c, doc.get("requirements"))
    options = _check_planner(c, doc.get("planner"), camera)
    raw_ents = doc.get("entities")
    ents: list[Entity] = []
    if "entities" in doc:
        ents, raw_ents = _check_entities(c, raw_ents)
    if req.requirements is not None and ents:
        _check_process_sd(c, req, ents)

    extra = {}
    if "structured_light" in doc:
        extra["structured_light"] = doc["structured_light"]

    if c.errors:
        return None, c.errors
    if (not isinstance(name, str) or camera is None or pose_error is None or req.requirements is None
            or len(ents) != len(raw_ents or ())):
        c.add("(recipe)", "incomplete: a required value is missing or empty")   # never a silent None
        return None, c.errors
    recipe = Recipe(name=name, entities=tuple(ents), camera=camera, pose_error=pose_error,
                    requirements=req.requirements, planner=options, mesh_path=mesh_path,
                    mesh_vertices=verts, mesh_faces=faces, source=str(path.resolve()),
                    digest=_digest(doc), extra=extra)
    if check_mesh and (mesh_path or verts is not None):
        # the part mesh itself: loadable, and every entity endpoint on its surface
        from planner.mesh import check_recipe_mesh

        mesh_errors, mesh_warnings = check_recipe_mesh(recipe)
        if mesh_errors:
            return None, [ConfigError(str(path), f, r) for f, r in mesh_errors]
        extra["mesh_warnings"] = list(mesh_warnings)
    return recipe, []


def _check_part(c: _Collector, raw: Any, path: Path, root: Path) -> tuple[str | None, Any, Any]:
    """``part``: a mesh file inside ``root`` or inline vertices + faces. -> (mesh path or
    None, vertices (n, 3) or None, faces (m, 3) or None)."""
    part = c.mapping(raw, "part", PART_KEYS)
    mesh_path = None
    verts = faces = None
    if part.get("units", "mm") != "mm":
        c.add("part.units", f"only 'mm' is supported, got {part.get('units')!r}")
    if "mesh" in part:
        m = part["mesh"]
        if not isinstance(m, str):
            c.add("part.mesh", "must be a path string")
        else:
            p = (path.parent / m).resolve()
            if not _inside(p, root):
                c.add("part.mesh", f"path {m!r} resolves outside the config folder {root}")
            elif p.suffix.lower() not in MESH_SUFFIXES:
                c.add("part.mesh", f"unsupported mesh format {p.suffix!r} (use {', '.join(MESH_SUFFIXES)})")
            elif not p.is_file():
                c.add("part.mesh", f"file not found: {p}")
            else:
                mesh_path = str(p)
    if "vertices" in part or "faces" in part:
        if "mesh" in part:
            c.add("part", "give either mesh or vertices+faces, not both")
        try:
            verts = np.asarray(part.get("vertices"), float)
            faces = np.asarray(part.get("faces"), int)
            if verts.ndim != 2 or verts.shape[1] != 3 or len(verts) < 3:
                raise ValueError("part.vertices: must be a list of at least 3 [x, y, z]")
            if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) < 1:
                raise ValueError("part.faces: must be a list of [i, j, k] triangles")
            if faces.min() < 0 or faces.max() >= len(verts):
                raise ValueError(f"part.faces: vertex index out of range 0..{len(verts) - 1}")
            bad = np.flatnonzero(~np.all(np.isfinite(verts), axis=1))
            if len(bad):
                raise ValueError(f"part.vertices[{bad[0]}]: must be finite numbers, got {verts[bad[0]].tolist()}")
        except (TypeError, ValueError) as exc:
            msg = str(exc)
            fld, _, reason = msg.partition(": ") if msg.startswith("part.") else ("part.vertices", "", msg)
            c.add(fld, reason or msg)
            verts = faces = None
    return mesh_path, verts, faces


def _check_camera(c: _Collector, raw: Any) -> CameraModel | None:
    """``camera``: pitch, sensor size (each side and the pixel count capped), lens. -> the
    camera model, or None when a required value is missing or bad."""
    cam = c.mapping(raw, "camera", CAM_KEYS, {"pixel_pitch_mm", "width_px", "height_px", "focal_length_mm"})
    camera = None
    pitch = c.vector(cam.get("pixel_pitch_mm"), "camera.pixel_pitch_mm", 2, lo=0) if "pixel_pitch_mm" in cam else None
    if pitch and min(pitch) <= 0:
        c.add("camera.pixel_pitch_mm", f"must be positive, got {pitch}")
        pitch = None
    if pitch and max(pitch) > MAX_PIXEL_PITCH_MM:
        c.add("camera.pixel_pitch_mm", f"{pitch} mm is above the limit <= {MAX_PIXEL_PITCH_MM:g} mm "
                                       f"(pixel pitch is given in mm, e.g. 0.00345)")
        pitch = None
    w_px = c.number(cam.get("width_px"), "camera.width_px", lo=1, hi=MAX_SENSOR_SIDE_PX, integer=True)
    h_px = c.number(cam.get("height_px"), "camera.height_px", lo=1, hi=MAX_SENSOR_SIDE_PX, integer=True)
    if w_px and h_px and w_px * h_px > MAX_SENSOR_PIXELS:
        c.add("camera.width_px", f"{w_px} x {h_px} px = {w_px * h_px / 1e6:g} MP is above the limit of "
                                 f"{MAX_SENSOR_PIXELS / 1e6:g} MP")
        w_px = None
    f = c.number(cam.get("focal_length_mm"), "camera.focal_length_mm", lo=0, lo_open=True)
    fnum = c.number(cam.get("f_number"), "camera.f_number", lo=0, lo_open=True, default=16.0)
    d_img = c.number(cam.get("image_distance_mm"), "camera.image_distance_mm", lo=0, lo_open=True)
    blur = c.number(cam.get("blur_circle_mm"), "camera.blur_circle_mm", lo=0, lo_open=True)
    if pitch is not None and w_px is not None and h_px is not None and f is not None:
        try:
            camera = CameraModel(tuple(pitch), w_px, h_px, f, d_img, fnum, blur)
        except ValueError as exc:
            fld, _, reason = str(exc).partition(": ")
            c.add(fld, reason)
    return camera


def _check_robot_error(c: _Collector, raw: Any) -> PoseError | None:
    """``robot_error``: the pose error's variances (and its repeatability). -> PoseError or None."""
    err = c.mapping(raw, "robot_error", ERR_KEYS, {"translation_var_mm2", "rotation_var_rad2"})
    tv = c.vector(err.get("translation_var_mm2"), "robot_error.translation_var_mm2", 3, lo=0) if "translation_var_mm2" in err else None
    rv = c.vector(err.get("rotation_var_rad2"), "robot_error.rotation_var_rad2", 3, lo=0) if "rotation_var_rad2" in err else None
    rep = c.mapping(err.get("repeatability"), "robot_error.repeatability", REP_KEYS) if "repeatability" in err else {}
    rtv = (c.vector(rep.get("translation_var_mm2"), "robot_error.repeatability.translation_var_mm2", 3, lo=0)
           if "translation_var_mm2" in rep else None)
    rrv = (c.vector(rep.get("rotation_var_rad2"), "robot_error.repeatability.rotation_var_rad2", 3, lo=0)
           if "rotation_var_rad2" in rep else None)
    pose_error = None
    if tv and rv:
        try:
            pose_error = PoseError(tuple(tv), tuple(rv), None if rtv is None else tuple(rtv),
                                   None if rrv is None else tuple(rrv))
        except ValueError as exc:
            fld, _, reason = str(exc).partition(": ")
            c.add(fld, reason)
    return pose_error


@dataclass(frozen=True)
class _Req:
    """The requirements section as checked: the record (None when incomplete) and the values
    the entity cross-check needs."""
    requirements: Requirements | None
    basis: str
    process_sd: dict[str, float] | None
    process_relative_sd: float | None


def _check_requirements(c: _Collector, raw: Any) -> _Req:
    """``requirements``: basis, accuracy or capability, the threshold (its one range check),
    the image and contrast minima, the process spread."""
    req = c.mapping(raw, "requirements", REQ_KEYS, {"probability_threshold"})
    basis = req.get("basis", "tolerance")
    if basis not in BASES:
        c.add("requirements.basis", f"must be one of {', '.join(BASES)}, got {basis!r}")
        basis = "tolerance"
    if basis == "relative" and "accuracy" not in req:
        c.add("requirements.accuracy", "missing (the relative basis needs it: dL = (1 - accuracy) x length)")
    if basis == "tolerance" and "accuracy" in req:
        c.add("requirements.accuracy", "only used with basis: relative (the tolerance basis plans on "
                                       "capability x tolerance_mm); remove it or set basis: relative")
    acc = c.number(req.get("accuracy"), "requirements.accuracy", lo=0, hi=1, lo_open=True, hi_open=True,
                   default=0.98)
    cap = c.number(req.get("capability"), "requirements.capability", lo=0, hi=1, lo_open=True,
                   default=DEFAULT_CAPABILITY)
    if basis == "relative" and "capability" in req:
        c.add("requirements.capability", "only used with basis: tolerance")
    # the one check of the threshold's range: plans and decisions take it from here
    thr = c.number(req.get("probability_threshold"), "requirements.probability_threshold",
                   lo=THRESHOLD_RANGE[0], hi=THRESHOLD_RANGE[1], lo_open=True, hi_open=True)
    lmin = c.number(req.get("min_feature_mm"), "requirements.min_feature_mm", lo=0, lo_open=True, default=1.0)
    wmin = c.number(req.get("min_image_length_mm"), "requirements.min_image_length_mm", lo=0, lo_open=True)
    cmin = c.number(req.get("min_edge_contrast"), "requirements.min_edge_contrast", lo=0, hi=1, hi_open=True,
                    default=0.0)
    psd = None
    if "process_sd_mm" in req:
        raw_sd = req["process_sd_mm"]
        if not isinstance(raw_sd, dict) or not raw_sd:
            c.add("requirements.process_sd_mm", "must be a mapping of entity name -> sd (mm)")
        else:
            psd = {}
            for k_, v in raw_sd.items():
                x = c.number(v, f"requirements.process_sd_mm.{k_}", lo=0)
                if x is not None:
                    psd[str(k_)] = x
    prel = c.number(req.get("process_relative_sd"), "requirements.process_relative_sd", lo=0)
    requirements = (Requirements(acc, thr, lmin, wmin, cmin if cmin is not None else 0.0, basis,
                                 cap if cap is not None else DEFAULT_CAPABILITY, psd, prel)
                    if acc is not None and thr is not None else None)
    return _Req(requirements, basis, psd, prel)


def _check_planner(c: _Collector, raw: Any, camera: CameraModel | None) -> PlannerOptions:
    """``planner``: error model, objective, optimizer, seed and measurement noise (an unknown
    choice is reported and the default planned with, so the other checks still run)."""
    pl = c.mapping(raw, "planner", PLAN_KEYS)
    model = pl.get("model", "default")
    if model not in MODELS:
        c.add("planner.model", f"must be one of {', '.join(MODELS)}, got {model!r}{did_you_mean(model, MODELS)}")
    objective = pl.get("objective", "min_probability")
    if objective not in OBJECTIVES:
        c.add("planner.objective", f"must be one of {', '.join(OBJECTIVES)}, got {objective!r}"
                                   f"{did_you_mean(objective, OBJECTIVES)}")
    optimizer = pl.get("optimizer", "default")
    if optimizer not in OPTIMIZERS:
        c.add("planner.optimizer", f"must be one of {', '.join(OPTIMIZERS)}, got {optimizer!r}"
                                   f"{did_you_mean(optimizer, OPTIMIZERS)}")
    seed = c.number(pl.get("seed"), "planner.seed", lo=0, integer=True, default=0)
    noise = _check_noise(c, pl.get("measurement_noise"), camera)
    return PlannerOptions(model if model in MODELS else "default", noise,
                          objective if objective in OBJECTIVES else "min_probability",
                          optimizer if optimizer in OPTIMIZERS else "default", seed or 0)


def _check_noise(c: _Collector, raw: Any, camera: CameraModel | None) -> MeasurementNoise:
    """``planner.measurement_noise``: the model and its parameters (the edge model's only
    with it). -> the noise (the default one when the section has a problem)."""
    F = "planner.measurement_noise"
    nz = c.mapping(raw, F, NOISE_KEYS)
    noise = MeasurementNoise()
    nmodel = nz.get("model", "pixel")
    sigma = c.number(nz.get("sigma_px"), F + ".sigma_px", lo=0, default=0.0)
    edge_kw = {}
    for key, lo, lo_open in (("dn_per_radiance_f8", 0, True), ("e_per_dn", 0, True), ("read_noise_e", 0, False),
                             ("contrast", 0, True), ("floor_px", 0, False)):
        if key in nz:
            if nmodel != "edge":
                c.add(f"{F}.{key}", "only used by the edge model")
            v = c.number(nz[key], f"{F}.{key}", lo=lo, lo_open=lo_open)
            if v is not None:
                edge_kw[key] = v
    if nmodel not in NOISE_MODELS:
        c.add(F + ".model", f"must be one of {', '.join(NOISE_MODELS)}, got {nmodel!r}")
    elif nmodel == "subpixel" and not nz.get("sigma_px"):
        c.add(F + ".sigma_px", "required (> 0) for the subpixel model")
    elif nmodel == "edge" and "sigma_px" in nz:
        c.add(F + ".sigma_px", "the edge model computes it per setting (use floor_px for a floor)")
    elif sigma is not None:
        noise = MeasurementNoise(nmodel, sigma, **edge_kw)
        if nmodel == "edge":
            from planner.error_model.measurement_noise import nominal_edge_sigma_px
            noise = MeasurementNoise(nmodel, nominal_edge_sigma_px(noise, camera) if camera else 0.05, **edge_kw)
    return noise


def _check_entities(c: _Collector, raw_ents: Any) -> tuple[list[Entity], Any]:
    """``entities``: a non-empty list of named, distinct entities. -> (the entities that
    passed, the list as read: [] when it was not a non-empty list)."""
    ents: list[Entity] = []
    if not isinstance(raw_ents, list) or not raw_ents:
        c.add("entities", "must be a non-empty list")
        raw_ents = []
    seen: set[str] = set()
    for i, e in enumerate(raw_ents):
        ent = _check_entity(c, i, e, seen)
        if ent is not None:
            ents.append(ent)
    return ents, raw_ents


def _check_entity(c: _Collector, i: int, raw: Any, seen: set[str]) -> Entity | None:
    """``entities[i]``: name (added to ``seen``), two distinct endpoints, nominal and
    tolerance, the nominal within 10 tolerances of the endpoint distance."""
    fld = f"entities[{i}]"
    e = c.mapping(raw, fld, ENTITY_KEYS, {"name", "endpoints", "nominal_mm", "tolerance_mm"})
    en = e.get("name")
    if "name" in e:
        if not isinstance(en, str) or not en:
            c.add(f"{fld}.name", "must be a non-empty string")
        elif en in seen:
            c.add(f"{fld}.name", f"duplicate entity name {en!r}")
        else:
            seen.add(en)
            fld = f"entities[{i}] ({en})"
    ep = e.get("endpoints")
    pts = None
    if "endpoints" in e:
        if not isinstance(ep, list) or len(ep) != 2:
            c.add(f"{fld}.endpoints", "must be two [x, y, z] points")
        else:
            a = c.vector(ep[0], f"{fld}.endpoints[0]", 3)
            b = c.vector(ep[1], f"{fld}.endpoints[1]", 3)
            if a and b:
                if np.linalg.norm(np.subtract(a, b)) <= 1e-9:
                    c.add(f"{fld}.endpoints", "degenerate: the two endpoints coincide")
                else:
                    pts = (np.array(a), np.array(b))
    nom = c.number(e.get("nominal_mm"), f"{fld}.nominal_mm", lo=0, lo_open=True)
    tol = c.number(e.get("tolerance_mm"), f"{fld}.tolerance_mm", lo=0, lo_open=True)
    if nom is not None and tol is not None and tol >= nom:
        c.add(f"{fld}.tolerance_mm", f"{tol:g} mm is not smaller than the nominal {nom:g} mm "
                                     f"(a tolerance is +- around the nominal length)")
        tol = None
    if pts is not None and nom is not None and tol is not None and isinstance(en, str):
        geo = float(np.linalg.norm(pts[1] - pts[0]))
        if abs(geo - nom) > max(tol, 1e-6 * nom) * 10:
            c.add(f"{fld}.nominal_mm", f"{nom} mm disagrees with the endpoint distance {geo:.4f} mm "
                                       f"by more than 10 tolerances")
        return Entity(en, pts[0], pts[1], nom, tol)
    return None


def _check_process_sd(c: _Collector, req: _Req, ents: list[Entity]) -> None:
    """The process spread against the entities: every named entity exists; the tolerance
    basis needs a spread for each (or the relative one)."""
    psd, prel = req.process_sd, req.process_relative_sd
    names = {e.name for e in ents}
    for k_ in sorted(set(psd or {}) - names):
        c.add(f"requirements.process_sd_mm.{k_}", f"no entity named {k_!r}")
    if req.basis == "tolerance" and prel is None:
        for e in ents:
            if e.name not in (psd or {}):
                c.add("requirements.process_sd_mm", f"missing for entity {e.name!r} (the tolerance basis "
                                                    "predicts false-reject/accept rates from it; or give "
                                                    "requirements.process_relative_sd)")
                break


def load_recipe(path: str | Path, config_root: str | Path | None = None, *, check_mesh: bool = True) -> Recipe:
    """Load and validate; raise the first ConfigError (``check_recipe`` lists them all)."""
    recipe, errors = check_recipe(path, config_root, check_mesh=check_mesh)
    if errors:
        raise errors[0]
    assert recipe is not None                   # a recipe whenever there is no problem
    return recipe


def _default_root(path: Path) -> Path:
    p = path.resolve().parent
    for anc in [p, *p.parents]:
        if anc.name == "config":
            return anc
    return p


def _inside(p: Path, root: Path) -> bool:
    try:
        p.relative_to(root)
        return True
    except ValueError:
        return False
