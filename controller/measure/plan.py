"""The minimal measurement plan that ``viper measure`` reads (docs/measurement.md).

```yaml
camera: {pixel_pitch_mm: [0.00345, 0.00345], width_px: 2448, height_px: 2048,
         focal_length_mm: 16, f_number: 8}
entities:
  - {name: rim_front, endpoints: [[100, 75, 200], [300, 75, 200]]}
adjacent_edges:                 # optional: CAD edges used only to find corners
  - [[100, 75, 100], [100, 225, 100]]
settings:
  - index: 1
    cam_T_part: [[1, 0, 0, -200], [0, -1, 0, 150], [0, 0, -1, 900], [0, 0, 0, 1]]
    # or  pose: [x, y, z, rx, ry, rz]   (cam_T_part as mm + rotation vector, rad)
    image_distance_mm: 16.3     # optional (or focus_distance_mm: thin lens); default f
    entities: [rim_front]
measure: {search_px: 4.0}       # optional MeasureOptions overrides
```

``load_measure_plan(path)`` is the one function that reads it, through its schema (pydantic
models on common.schema, below): every problem in one pass, each a
``ConfigError(file, field, reason)``. A plan from ``viper plan`` is not this format: it is read
by the one plan loader (controller.plan_model.Plan.load) and, with its recipe, turned into a
MeasurePlan by ``measure_plan_from_viper_plan``.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Annotated, Any

import numpy as np
from pydantic import BeforeValidator, create_model, model_validator
from pydantic_core import PydanticCustomError

from common.errors import ConfigError
from common.schema import ConfigModel, Integer, Number, Problems, Vector, problem, validate
from common.yamlio import load_config_file
from controller.measure.edges import MeasureOptions
from planner.camera import CameraModel
from planner.geometry import matrix_from_pose6
from planner.plan_reader import PlanErrors


@dataclass(frozen=True)
class MeasureSetting:
    index: int
    cam_T_part: np.ndarray
    image_distance_mm: float
    entities: tuple[str, ...]


@dataclass(frozen=True)
class MeasurePlan:
    camera: CameraModel
    entities: dict            # name -> (A (3,), B (3,))
    adjacent_edges: tuple     # ((A, B), ...)
    settings: dict            # index -> MeasureSetting
    options: MeasureOptions
    source: str = ""
    part: object = None       # PartMesh: corner candidates from its feature edges (plans from `viper plan`)

    def setting(self, index: int) -> MeasureSetting:
        if index not in self.settings:
            have = ", ".join(str(i) for i in sorted(self.settings)) or "none"
            raise ConfigError(self.source, "settings", f"no setting with index {index} (have {have})")
        return self.settings[index]

    def intrinsics(self, setting: MeasureSetting) -> np.ndarray:
        return self.camera.intrinsics(setting.image_distance_mm)


def _non_empty(reason: str) -> Any:
    def check(v: Any) -> Any:
        if not isinstance(v, list) or not v:
            raise PydanticCustomError("viper_measure_plan", reason)
        return v
    return check


def _edge_list(v: Any) -> Any:
    if v is None:
        return []
    if not isinstance(v, list):
        raise PydanticCustomError("viper_measure_plan", "expected a list of edges [[x, y, z], [x, y, z]]")
    return v


def _names(v: Any) -> Any:
    if not isinstance(v, list) or not v or not all(isinstance(n, str) for n in v):
        raise PydanticCustomError("viper_measure_plan", "expected a non-empty list of entity names")
    return v


def _point3(v: Any) -> Any:
    try:
        a = np.asarray(v, float) if isinstance(v, (list, tuple)) else None
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (3,) or not np.all(np.isfinite(a)):
        raise PydanticCustomError("viper_measure_plan", "expected [x, y, z] in mm, got {got}", {"got": repr(v)})
    return a


def _two(v: Any) -> Any:
    if not isinstance(v, list) or len(v) != 2:
        raise PydanticCustomError("viper_measure_plan", "expected two points [[x, y, z], [x, y, z]]")
    return v


def _rigid(v: Any) -> Any:
    try:
        T = np.asarray(v, float)
    except (TypeError, ValueError):
        T = np.zeros(0)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise PydanticCustomError("viper_measure_plan", "expected a finite 4x4 matrix")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0 \
            or not np.allclose(T[3], [0, 0, 0, 1]):
        raise PydanticCustomError("viper_measure_plan",
                                  "not a rigid transform (rotation must be orthonormal, last row 0 0 0 1)")
    return T


def _pose6(v: Any) -> Any:
    try:
        p = np.asarray(v, float)
    except (TypeError, ValueError):
        p = np.zeros(0)
    if p.shape != (6,) or not np.all(np.isfinite(p)):
        raise PydanticCustomError("viper_measure_plan", "expected [x, y, z, rx, ry, rz] (mm, rotation vector)")
    return p


def _name(v: Any) -> Any:
    if not isinstance(v, str) or not v:
        raise PydanticCustomError("viper_measure_plan", "expected a non-empty string")
    return v


def _distance(v: Any) -> Any:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise PydanticCustomError("viper_measure_plan", "image_distance_mm / focus_distance_mm must be numbers")
    return float(v)


Distance = Annotated[float | None, BeforeValidator(_distance)]
Point3 = Annotated[Any, BeforeValidator(_point3)]
Segment = Annotated[tuple[Point3, Point3], BeforeValidator(_two)]
RigidTransform = Annotated[Any, BeforeValidator(_rigid)]
Pose6 = Annotated[Any, BeforeValidator(_pose6)]
Name = Annotated[str, BeforeValidator(_name)]


def _strict_int(v: Any) -> Any:
    if not isinstance(v, int) or isinstance(v, bool):
        raise PydanticCustomError("viper_measure_plan", "expected an integer, got {got}", {"got": repr(v)})
    return v


StrictInt = Annotated[int, BeforeValidator(_strict_int)]


class _Entity(ConfigModel):
    name: Name
    endpoints: Segment
    nominal_mm: Any = None        # allowed, not used here
    tolerance_mm: Any = None

    @model_validator(mode="after")
    def _distinct(self) -> "_Entity":
        if np.linalg.norm(np.subtract(*self.endpoints)) <= 0:
            raise problem("endpoints", "the two endpoints coincide")
        return self


class _Setting(ConfigModel):
    """``settings[i]``: index, camera pose (cam_T_part or pose), image distance, entities."""
    index: StrictInt
    cam_T_part: RigidTransform = None          # given: checked (None too); absent: None
    pose: Pose6 = None
    image_distance_mm: Distance = None
    focus_distance_mm: Distance = None
    entities: Annotated[list[Name], BeforeValidator(_names)]
    f_number: Any = None

    @model_validator(mode="after")
    def _check(self) -> "_Setting":
        given = self.model_fields_set
        if ("cam_T_part" in given) == ("pose" in given):
            raise problem("", "give exactly one of cam_T_part (4x4) or pose [x, y, z, rx, ry, rz]")
        if "image_distance_mm" in given and "focus_distance_mm" in given:
            raise problem("", "give image_distance_mm or focus_distance_mm, not both")
        return self

    def T(self) -> np.ndarray:
        return np.asarray(self.cam_T_part) if self.cam_T_part is not None else matrix_from_pose6(self.pose)

    def image_distance(self, f: float) -> float:
        """image_distance_mm, or the thin-lens image distance of focus_distance_mm; default f."""
        if self.image_distance_mm is not None:
            return self.image_distance_mm
        if self.focus_distance_mm is not None:
            return f * self.focus_distance_mm / (self.focus_distance_mm - f)
        return f


class _Camera(ConfigModel):
    pixel_pitch_mm: Vector(2)     # type: ignore[valid-type]
    width_px: Integer
    height_px: Integer
    focal_length_mm: Number
    f_number: Number = 16.0

    @model_validator(mode="after")
    def _check(self) -> "_Camera":
        try:
            self.model()
        except ValueError as exc:
            fld, _, reason = str(exc).partition(": ")
            raise problem(fld.removeprefix("camera."), reason) from None
        return self

    def model(self) -> CameraModel:
        return CameraModel(pixel_pitch_mm=self.pixel_pitch_mm, width_px=self.width_px, height_px=self.height_px,
                           focal_length_mm=self.focal_length_mm, f_number=self.f_number)


_OPTION_TYPES: dict[str, Any] = {"float": Number, "int": Integer, "int | None": Integer | None, "bool": bool}
_OPTION_FIELDS: dict[str, Any] = {f.name: (_OPTION_TYPES[str(f.type)], f.default) for f in fields(MeasureOptions)}
_Options: Any = create_model("_Options", __base__=ConfigModel, **_OPTION_FIELDS)   # MeasureOptions' fields


class _MeasurePlanDoc(ConfigModel):
    """The hand-written measurement plan (the module docstring's format)."""
    name: Any = None
    camera: _Camera
    entities: Annotated[list[_Entity], BeforeValidator(_non_empty("expected a non-empty list of {name, endpoints}"))]
    adjacent_edges: Annotated[list[Segment], BeforeValidator(_edge_list)] = []
    settings: Annotated[list[_Setting], BeforeValidator(_non_empty("expected a non-empty list"))]
    measure: Annotated[_Options, BeforeValidator(lambda v: {} if v is None else v)] = _Options()

    @model_validator(mode="after")
    def _between(self) -> "_MeasurePlanDoc":
        """Entity names and setting indices distinct, settings name plan entities, an image
        distance beyond the focal length."""
        p = Problems()
        names = [e.name for e in self.entities]
        for i, n in enumerate(names):
            if n in names[:i]:
                p.add(f"entities[{i}].name", f"duplicate entity {n!r}")
        f = self.camera.focal_length_mm
        seen: set[int] = set()
        for i, s in enumerate(self.settings):
            g = f"settings[{i}]"
            if s.index in seen:
                p.add(g + ".index", f"duplicate setting index {s.index}")
            seen.add(s.index)
            unknown = [n for n in s.entities if n not in names]
            if unknown:
                p.add(g + ".entities", f"unknown entity {unknown[0]!r} (have {', '.join(names)})")
            if s.image_distance_mm is not None and not s.image_distance_mm >= f:
                p.add(g + ".image_distance_mm", f"must be >= the focal length {f} mm, got {s.image_distance_mm}")
            if s.focus_distance_mm is not None and not s.focus_distance_mm > f:
                p.add(g + ".focus_distance_mm", f"must exceed the focal length {f} mm, got {s.focus_distance_mm}")
        p.raise_if_any()
        return self


def load_measure_plan(path) -> MeasurePlan:
    """The hand-written measurement plan ``path`` (the format above): every problem in one pass
    (the first raised, planner.plan_reader.PlanErrors listing them all when there are more),
    each ConfigError(file, field, reason)."""
    file = str(path)
    raw = load_config_file(file, json_suffix=False)
    doc, errors = validate(_MeasurePlanDoc, raw, file)
    if doc is None:
        raise errors[0] if len(errors) == 1 else PlanErrors(errors)
    camera = doc.camera.model()
    entities = {e.name: (np.asarray(e.endpoints[0]), np.asarray(e.endpoints[1])) for e in doc.entities}
    adj = tuple((np.asarray(a), np.asarray(b)) for a, b in doc.adjacent_edges)
    settings = {s.index: MeasureSetting(s.index, s.T(), s.image_distance(camera.focal_length_mm), tuple(s.entities))
                for s in doc.settings}
    options = MeasureOptions(**doc.measure.model_dump())
    return MeasurePlan(camera, entities, adj, settings, options, source=file)


def measure_plan_from_viper_plan(plan_path, recipe) -> MeasurePlan:
    """A plan written by ``viper plan`` (format viper-plan/1) with its recipe (camera,
    entity lines, part mesh) as a MeasurePlan. The plan is read by the one plan loader
    (controller.plan_model.Plan.load; a plan without a cell is fine here); ConfigError on a
    plan of another recipe."""
    from controller.plan_model import Plan
    from planner.mesh import mesh_from_recipe

    file = str(plan_path)
    pl = Plan.load(plan_path, motion=False)
    if pl.model.get("format") is None:
        raise ConfigError(file, "model.format", "missing: not a plan from `viper plan`")
    if recipe.digest and pl.recipe_digest not in (recipe.digest, f"sha256:{recipe.digest}"):
        raise ConfigError(file, "recipe_digest", f"the plan was made for another recipe than {recipe.source}")
    settings = {}
    for i, s in enumerate(pl.settings):
        if s.cam_T_part is None or s.image_distance_mm is None:
            raise ConfigError(file, "model.settings", f"no camera pose (cam_T_part, image_distance_mm) for "
                                                      f"settings[{i}] (index {s.index})")
        settings[s.index] = MeasureSetting(s.index, np.asarray(s.cam_T_part, float), float(s.image_distance_mm),
                                           tuple(s.entities))
    return MeasurePlan(camera=recipe.camera, entities={e.name: (np.asarray(e.a, float), np.asarray(e.b, float))
                                                       for e in recipe.entities},
                       adjacent_edges=(), settings=settings, options=MeasureOptions(), source=file,
                       part=mesh_from_recipe(recipe))
