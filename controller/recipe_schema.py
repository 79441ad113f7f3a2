"""The recipe file's schema (config/recipes/*.yaml) on common.schema: every section a model,
its ranges once here (the threshold's from common/limits.py), its cross-field rules as model
validators. controller/recipe.py runs it (common.schema.validate: every problem in one pass,
in the project's words) and turns the checked document into planner.model.Recipe.

Validation context (``info.context``): ``dir``, the recipe's folder (a mesh path is relative
to it), and ``root``, the folder a mesh path must resolve inside.
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BeforeValidator, Field, ValidationInfo, model_validator
from pydantic_core import PydanticCustomError

from common.limits import MAX_PIXEL_PITCH_MM, MAX_SENSOR_PIXELS, MAX_SENSOR_SIDE_PX, THRESHOLD_RANGE
from common.schema import Bool, Choice, ConfigModel, Integer, Number, Problems, Vector, problem
from planner.camera import CameraModel
from planner.model import BASES, DEFAULT_CAPABILITY, EXPOSURE_POLICIES, NOISE_MODELS, MeasurementNoise, PoseError
from planner.optimize.result import OPTIMIZERS

MODELS = ("default", "paper", "montecarlo")
OBJECTIVES = ("min_probability", "total_mse", "sum_probability")
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off")
EDGE_NOISE_KEYS = ("dn_per_radiance_f8", "e_per_dn", "read_noise_e", "contrast", "floor_px", "exposure",
                   "peak_level", "full_scale_dn", "exposure_scale_min", "exposure_scale_max")


def _custom(kind: str, reason: str) -> PydanticCustomError:
    return PydanticCustomError(f"viper_{kind}", reason)


def _name(strip: bool) -> Any:
    def check(v: Any) -> Any:
        if not isinstance(v, str) or not (v.strip() if strip else v):
            raise _custom("name", "must be a non-empty string")
        return v
    return Annotated[str, BeforeValidator(check)]


def _path_string(v: Any) -> Any:
    if not isinstance(v, str):
        raise _custom("path", "must be a path string")
    return v


def _process_sd(v: Any) -> Any:
    if not isinstance(v, dict) or not v:
        raise _custom("process_sd", "must be a mapping of entity name -> sd (mm)")
    return {str(k): x for k, x in v.items()}


def _two_points(v: Any) -> Any:
    if not isinstance(v, list) or len(v) != 2:
        raise _custom("endpoints", "must be two [x, y, z] points")
    return v


def _entity_list(v: Any) -> Any:
    if not isinstance(v, list) or not v:
        raise _custom("entities", "must be a non-empty list")
    return v


PositiveNumber = Annotated[Number, Field(gt=0)]
Variances = Vector(3, ge=0)


class Section(ConfigModel):
    """A recipe section: an optional number or section given with no value (``seed:``,
    ``planner:``) takes its default, as the recipe reader always did; a required key, a
    choice or a path with no value is a problem."""

    @model_validator(mode="before")
    @classmethod
    def _none_is_default(cls, data: Any) -> Any:
        if isinstance(data, dict):
            return {k: v for k, v in data.items() if not (v is None and _defaults_on_none(cls, k))}
        return data


def _defaults_on_none(cls: type[ConfigModel], key: Any) -> bool:
    f = cls.model_fields.get(key) if isinstance(key, str) else None
    return f is not None and not f.is_required() and isinstance(f.default, (int, float, ConfigModel)) \
        and not isinstance(f.default, bool)


class Part(Section):
    """``part``: a mesh file inside the config root, or inline vertices + faces (mm)."""
    mesh: Annotated[str | None, BeforeValidator(_path_string)] = None
    vertices: Any = None
    faces: Any = None
    units: Any = "mm"

    @model_validator(mode="after")
    def _check(self, info: ValidationInfo) -> "Part":
        p = Problems()
        if self.units != "mm":
            p.add("units", f"only 'mm' is supported, got {self.units!r}")
        if self.mesh is not None:
            reason = _mesh_problem(self.mesh, info.context or {})
            if reason:
                p.add("mesh", reason)
        if "vertices" in self.model_fields_set or "faces" in self.model_fields_set:
            if self.mesh is not None:
                p.add("", "give either mesh or vertices+faces, not both")
            fld, reason = _inline_mesh_problem(self.vertices, self.faces)
            if reason:
                p.add(fld, reason)
        p.raise_if_any()
        return self

    def mesh_file(self, context: dict[str, Any]) -> str | None:
        return None if self.mesh is None else str((Path(context["dir"]) / self.mesh).resolve())

    def arrays(self) -> tuple[Any, Any]:
        if "vertices" not in self.model_fields_set and "faces" not in self.model_fields_set:
            return None, None
        return np.asarray(self.vertices, float), np.asarray(self.faces, int)


def _mesh_problem(m: str, context: dict[str, Any]) -> str:
    """Why the mesh path ``m`` is refused ('' if it is fine): inside the root, a known format, a file."""
    p = (Path(context.get("dir", ".")) / m).resolve()
    root = Path(context.get("root", p.parent))
    if not p.is_relative_to(root):
        return f"path {m!r} resolves outside the config folder {root}"
    if p.suffix.lower() not in MESH_SUFFIXES:
        return f"unsupported mesh format {p.suffix!r} (use {', '.join(MESH_SUFFIXES)})"
    if not p.is_file():
        return f"file not found: {p}"
    return ""


def _inline_mesh_problem(vertices: Any, faces: Any) -> tuple[str, str]:
    """(field, reason) of the first problem of an inline mesh, ('', '') if none."""
    try:
        verts = np.asarray(vertices, float)
        tris = np.asarray(faces, int)
    except (TypeError, ValueError) as exc:
        return "vertices", str(exc)
    if verts.ndim != 2 or verts.shape[1] != 3 or len(verts) < 3:
        return "vertices", "must be a list of at least 3 [x, y, z]"
    if tris.ndim != 2 or tris.shape[1] != 3 or len(tris) < 1:
        return "faces", "must be a list of [i, j, k] triangles"
    if tris.min() < 0 or tris.max() >= len(verts):
        return "faces", f"vertex index out of range 0..{len(verts) - 1}"
    bad = np.flatnonzero(~np.all(np.isfinite(verts), axis=1))
    if len(bad):
        return f"vertices[{bad[0]}]", f"must be finite numbers, got {verts[bad[0]].tolist()}"
    return "", ""


class Camera(Section):
    """``camera``: pitch, sensor size (each side and the pixel count capped), lens."""
    pixel_pitch_mm: Vector(2, ge=0)
    width_px: Integer = Field(ge=1, le=MAX_SENSOR_SIDE_PX)
    height_px: Integer = Field(ge=1, le=MAX_SENSOR_SIDE_PX)
    focal_length_mm: PositiveNumber
    f_number: PositiveNumber = 16.0
    image_distance_mm: PositiveNumber | None = None
    blur_circle_mm: PositiveNumber | None = None

    @model_validator(mode="after")
    def _check(self) -> "Camera":
        p = Problems()
        pitch = list(self.pixel_pitch_mm)
        if min(pitch) <= 0:
            p.add("pixel_pitch_mm", f"must be positive, got {pitch}")
        elif max(pitch) > MAX_PIXEL_PITCH_MM:
            p.add("pixel_pitch_mm", f"{pitch} mm is above the limit <= {MAX_PIXEL_PITCH_MM:g} mm "
                                    f"(pixel pitch is given in mm, e.g. 0.00345)")
        w, h = self.width_px, self.height_px
        if w * h > MAX_SENSOR_PIXELS:
            p.add("width_px", f"{w} x {h} px = {w * h / 1e6:g} MP is above the limit of "
                              f"{MAX_SENSOR_PIXELS / 1e6:g} MP")
        p.raise_if_any()
        try:
            self.camera_model()
        except ValueError as exc:
            fld, _, reason = str(exc).partition(": ")
            raise problem(fld.removeprefix("camera."), reason) from None
        return self

    def camera_model(self) -> CameraModel:
        return CameraModel(self.pixel_pitch_mm, self.width_px, self.height_px, self.focal_length_mm,
                           self.image_distance_mm, self.f_number, self.blur_circle_mm)


class Repeatability(Section):
    translation_var_mm2: Variances | None = None
    rotation_var_rad2: Variances | None = None


class RobotError(Section):
    """``robot_error``: the pose error's variances and the repeatability part of them."""
    translation_var_mm2: Variances
    rotation_var_rad2: Variances
    repeatability: Repeatability = Repeatability()

    @model_validator(mode="after")
    def _check(self) -> "RobotError":
        try:
            self.pose_error()
        except ValueError as exc:
            fld, _, reason = str(exc).partition(": ")
            raise problem(fld.removeprefix("robot_error."), reason) from None
        return self

    def pose_error(self) -> PoseError:
        rep = self.repeatability
        return PoseError(self.translation_var_mm2, self.rotation_var_rad2, rep.translation_var_mm2,
                         rep.rotation_var_rad2)


class Requirements(Section):
    """``requirements``: basis, accuracy or capability, the threshold (its one range check:
    plans and decisions take it from here), image and contrast minima, the process spread."""
    basis: Choice(*BASES) = "tolerance"
    accuracy: Number = Field(default=0.98, gt=0, lt=1)
    capability: Number = Field(default=DEFAULT_CAPABILITY, gt=0, le=1)
    probability_threshold: Number = Field(gt=THRESHOLD_RANGE[0], lt=THRESHOLD_RANGE[1])
    min_feature_mm: PositiveNumber = 1.0
    min_image_length_mm: PositiveNumber | None = None
    min_edge_contrast: Number = Field(default=0.0, ge=0, lt=1)
    process_sd_mm: Annotated[dict[str, Annotated[Number, Field(ge=0)]],
                             BeforeValidator(_process_sd)] | None = None
    process_relative_sd: Annotated[Number, Field(ge=0)] | None = None

    @model_validator(mode="after")
    def _check(self) -> "Requirements":
        p = Problems()
        given = self.model_fields_set
        if self.basis == "relative" and "accuracy" not in given:
            p.add("accuracy", "missing (the relative basis needs it: dL = (1 - accuracy) x length)")
        if self.basis == "tolerance" and "accuracy" in given:
            p.add("accuracy", "only used with basis: relative (the tolerance basis plans on "
                              "capability x tolerance_mm); remove it or set basis: relative")
        if self.basis == "relative" and "capability" in given:
            p.add("capability", "only used with basis: tolerance")
        p.raise_if_any()
        return self


class Noise(Section):
    """``planner.measurement_noise``: the model and its parameters (the edge model's only with it)."""
    model: Choice(*NOISE_MODELS) = "pixel"
    sigma_px: Annotated[Number, Field(ge=0)] = 0.0
    dn_per_radiance_f8: PositiveNumber | None = None
    e_per_dn: PositiveNumber | None = None
    read_noise_e: Annotated[Number, Field(ge=0)] | None = None
    contrast: PositiveNumber | None = None
    floor_px: Annotated[Number, Field(ge=0)] | None = None
    exposure: Choice(*EXPOSURE_POLICIES) | None = None          # planner/exposure.py
    peak_level: Annotated[Number, Field(gt=0, le=1)] | None = None
    full_scale_dn: PositiveNumber | None = None
    exposure_scale_min: PositiveNumber | None = None
    exposure_scale_max: PositiveNumber | None = None

    @model_validator(mode="after")
    def _check(self) -> "Noise":
        p = Problems()
        given = self.model_fields_set
        lo = self.exposure_scale_min or MeasurementNoise.exposure_scale_min
        hi = self.exposure_scale_max or MeasurementNoise.exposure_scale_max
        if lo > hi:
            p.add("exposure_scale_min", f"must not exceed exposure_scale_max ({lo:g} > {hi:g})")
        if self.model != "edge":
            for key in EDGE_NOISE_KEYS:
                if key in given:
                    p.add(key, "only used by the edge model")
        if self.model == "subpixel" and not self.sigma_px:
            p.add("sigma_px", "required (> 0) for the subpixel model")
        elif self.model == "edge" and "sigma_px" in given:
            p.add("sigma_px", "the edge model computes it per setting (use floor_px for a floor)")
        p.raise_if_any()
        return self

    def edge_parameters(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in EDGE_NOISE_KEYS if getattr(self, k) is not None}


class Planner(Section):
    """``planner``: error model, objective, optimizer, seed and measurement noise."""
    model: Choice(*MODELS) = "default"
    measurement_noise: Noise = Noise()
    objective: Choice(*OBJECTIVES) = "min_probability"
    optimizer: Choice(*OPTIMIZERS) = "default"
    seed: Integer = Field(default=0, ge=0)
    stop_down: Bool = False


class EntityDoc(Section):
    """``entities[i]``: name, two distinct endpoints, nominal and tolerance, the nominal within
    10 tolerances of the endpoint distance."""
    name: _name(strip=False)
    endpoints: Annotated[tuple[Vector(3), Vector(3)], BeforeValidator(_two_points)]
    nominal_mm: PositiveNumber
    tolerance_mm: PositiveNumber
    description: Any = None

    @model_validator(mode="after")
    def _check(self) -> "EntityDoc":
        a, b = (np.asarray(x, float) for x in self.endpoints)
        nom, tol = self.nominal_mm, self.tolerance_mm
        p = Problems()
        if np.linalg.norm(a - b) <= 1e-9:
            p.add("endpoints", "degenerate: the two endpoints coincide")
        if tol >= nom:
            p.add("tolerance_mm", f"{tol:g} mm is not smaller than the nominal {nom:g} mm "
                                  f"(a tolerance is +- around the nominal length)")
        p.raise_if_any()
        geo = float(np.linalg.norm(b - a))
        if abs(geo - nom) > max(tol, 1e-6 * nom) * 10:
            raise problem("nominal_mm", f"{nom} mm disagrees with the endpoint distance {geo:.4f} mm "
                                        f"by more than 10 tolerances")
        return self


class RecipeDoc(Section):
    """A recipe file. The sections are listed in the order their problems are reported."""
    name: _name(strip=True)
    description: Any = None
    part: Part = Part()
    camera: Camera
    robot_error: RobotError
    requirements: Requirements
    planner: Planner = Planner()
    entities: Annotated[list[EntityDoc], BeforeValidator(_entity_list)]
    structured_light: Any = None         # planner/structured_light/config.py reads it

    @model_validator(mode="after")
    def _check(self) -> "RecipeDoc":
        """Entity names distinct; the process spread against the entities: every named entity
        exists, the tolerance basis needs a spread for each (or the relative one)."""
        p = Problems()
        seen: set[str] = set()
        for i, e in enumerate(self.entities):
            if e.name in seen:
                p.add(f"entities[{i}].name", f"duplicate entity name {e.name!r}")
            seen.add(e.name)
        req = self.requirements
        psd = req.process_sd_mm or {}
        for k in sorted(set(psd) - seen):
            p.add(f"requirements.process_sd_mm.{k}", f"no entity named {k!r}")
        if req.basis == "tolerance" and req.process_relative_sd is None:
            lacking = [e.name for e in self.entities if e.name not in psd]
            if lacking:
                p.add("requirements.process_sd_mm", f"missing for entity {lacking[0]!r} (the tolerance basis "
                                                    "predicts false-reject/accept rates from it; or give "
                                                    "requirements.process_relative_sd)")
        p.raise_if_any()
        return self
