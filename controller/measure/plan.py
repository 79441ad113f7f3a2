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

``load_measure_plan(path)`` is the one function that reads it; every problem is a
``ConfigError(file, field, reason)``. A plan from ``viper plan`` is not this format: it is read
by the one plan loader (controller.plan_model.Plan.load) and, with its recipe, turned into a
MeasurePlan by ``measure_plan_from_viper_plan``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from common.errors import ConfigError, unknown_key_reason
from common.yamlio import load_config_file
from controller.measure.edges import MeasureOptions
from planner.camera import CameraModel
from planner.geometry import matrix_from_pose6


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


def _point3(v, file, fld):
    try:
        a = np.asarray(v, float) if isinstance(v, (list, tuple)) else None
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ConfigError(file, fld, f"expected [x, y, z] in mm, got {v!r}")
    return a


def _segment(v, file, fld):
    """Two points [[x, y, z], [x, y, z]] -> (A, B); ConfigError naming ``fld`` otherwise."""
    if not isinstance(v, list) or len(v) != 2:
        raise ConfigError(file, fld, "expected two points [[x, y, z], [x, y, z]]")
    return _point3(v[0], file, f"{fld}[0]"), _point3(v[1], file, f"{fld}[1]")


def _keys(d, allowed, file, fld):
    if not isinstance(d, dict):
        raise ConfigError(file, fld, f"expected a mapping, got {type(d).__name__}")
    extra = sorted(set(d) - set(allowed))
    if extra:
        field = f"{fld}.{extra[0]}" if fld != "(top level)" else str(extra[0])
        raise ConfigError(file, field, unknown_key_reason(extra[0], allowed))


def load_measure_plan(path) -> MeasurePlan:
    """The hand-written measurement plan ``path`` (the format above); ConfigError(file, field,
    reason) on every problem."""
    file = str(path)
    raw = load_config_file(file, json_suffix=False)
    _keys(raw, ("camera", "entities", "adjacent_edges", "settings", "measure", "name"), file, "(top level)")
    camera = _camera(raw.get("camera"), file)
    entities = _entities(raw.get("entities"), file)
    adj = []
    if not isinstance(raw.get("adjacent_edges") or [], list):
        raise ConfigError(file, "adjacent_edges", "expected a list of edges [[x, y, z], [x, y, z]]")
    for i, e in enumerate(raw.get("adjacent_edges") or []):
        adj.append(_segment(e, file, f"adjacent_edges[{i}]"))
    sets_raw = raw.get("settings")
    if not isinstance(sets_raw, list) or not sets_raw:
        raise ConfigError(file, "settings", "expected a non-empty list")
    settings: dict[int, MeasureSetting] = {}
    for i, st in enumerate(sets_raw):
        s = _setting(st, f"settings[{i}]", file, camera, entities, settings)
        settings[s.index] = s
    return MeasurePlan(camera, entities, tuple(adj), settings, _options(raw.get("measure") or {}, file),
                       source=file)


def _camera(cam, file) -> CameraModel:
    ckeys = ("pixel_pitch_mm", "width_px", "height_px", "focal_length_mm", "f_number")
    _keys(cam, ckeys, file, "camera")
    missing = [k for k in ckeys[:4] if k not in cam]
    if missing:
        raise ConfigError(file, "camera", f"missing {', '.join(missing)}")
    try:
        pp = cam["pixel_pitch_mm"]
        if not (isinstance(pp, (list, tuple)) and len(pp) == 2):
            raise ValueError(f"camera.pixel_pitch_mm: expected [rx, ry], got {pp!r}")
        return CameraModel(pixel_pitch_mm=(float(pp[0]), float(pp[1])), width_px=int(cam["width_px"]),
                           height_px=int(cam["height_px"]), focal_length_mm=float(cam["focal_length_mm"]),
                           f_number=float(cam.get("f_number", 16.0)))
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        fld, _, why = msg.partition(": ") if msg.startswith("camera.") else ("camera", "", msg)
        raise ConfigError(file, fld, why or msg) from None


def _entities(ents_raw, file) -> dict:
    if not isinstance(ents_raw, list) or not ents_raw:
        raise ConfigError(file, "entities", "expected a non-empty list of {name, endpoints}")
    entities = {}
    for i, e in enumerate(ents_raw):
        fld = f"entities[{i}]"
        _keys(e, ("name", "endpoints", "nominal_mm", "tolerance_mm"), file, fld)
        name = e.get("name")
        if not isinstance(name, str) or not name:
            raise ConfigError(file, f"{fld}.name", "expected a non-empty string")
        if name in entities:
            raise ConfigError(file, f"{fld}.name", f"duplicate entity {name!r}")
        A, B = _segment(e.get("endpoints"), file, f"{fld}.endpoints")
        if np.linalg.norm(B - A) <= 0:
            raise ConfigError(file, f"{fld}.endpoints", "the two endpoints coincide")
        entities[name] = (A, B)
    return entities


def _setting(st, fld, file, camera: CameraModel, entities: dict, settings: dict) -> MeasureSetting:
    """``settings[i]``: index, camera pose (cam_T_part or pose), image distance, entities."""
    _keys(st, ("index", "cam_T_part", "pose", "image_distance_mm", "focus_distance_mm", "entities",
               "f_number"), file, fld)
    idx = st.get("index")
    if not isinstance(idx, int) or isinstance(idx, bool):
        raise ConfigError(file, f"{fld}.index", f"expected an integer, got {idx!r}")
    if idx in settings:
        raise ConfigError(file, f"{fld}.index", f"duplicate setting index {idx}")
    if ("cam_T_part" in st) == ("pose" in st):
        raise ConfigError(file, fld, "give exactly one of cam_T_part (4x4) or pose [x, y, z, rx, ry, rz]")
    T = _cam_T_part(st["cam_T_part"], file, f"{fld}.cam_T_part") if "cam_T_part" in st else \
        _pose6(st["pose"], file, f"{fld}.pose")
    d = _image_distance(st, fld, file, camera.focal_length_mm)
    names = st.get("entities")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ConfigError(file, f"{fld}.entities", "expected a non-empty list of entity names")
    unknown = [n for n in names if n not in entities]
    if unknown:
        raise ConfigError(file, f"{fld}.entities", f"unknown entity {unknown[0]!r} (have {', '.join(entities)})")
    return MeasureSetting(idx, T, d, tuple(names))


def _cam_T_part(v, file, fld) -> np.ndarray:
    try:
        T = np.asarray(v, float)
    except (TypeError, ValueError):
        T = np.zeros(0)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ConfigError(file, fld, "expected a finite 4x4 matrix")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0 \
            or not np.allclose(T[3], [0, 0, 0, 1]):
        raise ConfigError(file, fld, "not a rigid transform (rotation must be orthonormal, last row 0 0 0 1)")
    return T


def _pose6(v, file, fld) -> np.ndarray:
    try:
        p = np.asarray(v, float)
    except (TypeError, ValueError):
        p = np.zeros(0)
    if p.shape != (6,) or not np.all(np.isfinite(p)):
        raise ConfigError(file, fld, "expected [x, y, z, rx, ry, rz] (mm, rotation vector)")
    return matrix_from_pose6(p)


def _image_distance(st, fld, file, f: float) -> float:
    """image_distance_mm, or the thin-lens image distance of focus_distance_mm; default f."""
    if "image_distance_mm" in st and "focus_distance_mm" in st:
        raise ConfigError(file, fld, "give image_distance_mm or focus_distance_mm, not both")
    try:
        if "image_distance_mm" in st:
            d = float(st["image_distance_mm"])
            if not (math.isfinite(d) and d >= f):
                raise ConfigError(file, f"{fld}.image_distance_mm", f"must be >= the focal length {f} mm, got {d}")
            return d
        if "focus_distance_mm" in st:
            D = float(st["focus_distance_mm"])
            if not (math.isfinite(D) and D > f):
                raise ConfigError(file, f"{fld}.focus_distance_mm", f"must exceed the focal length {f} mm, got {D}")
            return f * D / (D - f)
    except ConfigError:
        raise
    except (TypeError, ValueError):
        raise ConfigError(file, fld, "image_distance_mm / focus_distance_mm must be numbers") from None
    return f


def _options(mo, file) -> MeasureOptions:
    allowed = [f.name for f in fields(MeasureOptions)]
    _keys(mo, allowed, file, "measure")
    try:
        kw: dict[str, Any] = {k: (None if v is None else type(getattr(MeasureOptions(), k) or 0)(v))
                              for k, v in mo.items()}
        return MeasureOptions(**kw)
    except (TypeError, ValueError) as exc:
        raise ConfigError(file, "measure", str(exc)) from None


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
