"""The recipe's ``structured_light:`` section and the part mesh.

Validated here; every problem raises drivers.errors.ConfigError(file, field,
reason).  See docs/structured_light.md for the format.  trimesh is used only to
load the mesh (STL/OBJ/PLY), named by ``part.mesh`` relative to the recipe.
"""
from __future__ import annotations

import math
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from common.errors import ConfigError, unknown_key_reason
from common.yamlio import load_config_file

from .gaussian_map import GaussianMap, GaussianMapError, gaussian_map_from_mesh
from .intensity import OpticalModel
from .refine import GridSpec
from .rig import Setup, make_setup

SECTION = "structured_light"


@dataclass(frozen=True)
class StructuredLightConfig:
    """Validated inputs: mesh (vertices (v, 3), faces (f, 3)); selected (f,)
    bool; kd (f,); region names per face (f,) ('' = default); camera names;
    existing setup; optical model; grid; refine options; seed."""

    file: str
    mesh_path: str
    vertices: np.ndarray
    faces: np.ndarray
    selected: np.ndarray
    kd: np.ndarray
    region: np.ndarray
    camera_names: tuple
    existing: Setup
    model: OpticalModel
    grid: GridSpec
    perturbations: int
    perturbation_deg: float
    seed: int

    def gaussian_map(self) -> GaussianMap:
        return gaussian_map_from_mesh(self.vertices, self.faces, self.selected, self.kd)

    def geometry(self, gmap: GaussianMap) -> np.ndarray:
        """(v, 3) vertices of the inspected faces about their area centroid (mm)."""
        tri = self.vertices[self.faces[gmap.face_ids]]
        centroid = (tri.mean(axis=1) * gmap.areas[:, None]).sum(axis=0) / gmap.areas.sum()
        used = np.unique(self.faces[gmap.face_ids])
        return self.vertices[used] - centroid


class _V:
    """Small validator bound to a file name."""

    def __init__(self, file: str):
        self.file = file

    def err(self, field: str, reason: str) -> ConfigError:
        return ConfigError(self.file, field, reason)

    def mapping(self, obj: Any, field: str, allowed: AbstractSet[str],
                required: AbstractSet[str] = frozenset()) -> dict:
        if not isinstance(obj, dict):
            raise self.err(field, f"expected a mapping, got {type(obj).__name__}")
        extra = set(obj) - allowed
        if extra:
            raise self.err(f"{field}.{sorted(extra)[0]}", unknown_key_reason(sorted(extra)[0], allowed))
        missing = required - set(obj)
        if missing:
            raise self.err(f"{field}.{sorted(missing)[0]}", "required")
        return obj

    def number(self, obj: Any, field: str, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False, default: float | None = None) -> float:
        if obj is None:
            if default is None:
                raise self.err(field, "required")
            return default
        if isinstance(obj, bool) or not isinstance(obj, (int, float)) or not math.isfinite(obj):
            raise self.err(field, f"expected a finite number, got {obj!r}")
        x = float(obj)
        if lo is not None and (x < lo or (lo_open and x == lo)):
            raise self.err(field, f"{x} must be {'>' if lo_open else '>='} {lo}")
        if hi is not None and x > hi:
            raise self.err(field, f"{x} must be <= {hi}")
        return x

    def integer(self, obj: Any, field: str, lo: int = 0, default: int | None = None) -> int:
        if obj is None and default is not None:
            return default
        if isinstance(obj, bool) or not isinstance(obj, int):
            raise self.err(field, f"expected an integer, got {obj!r}")
        if obj < lo:
            raise self.err(field, f"{obj} must be >= {lo}")
        return int(obj)

    def vector(self, obj: Any, field: str, unit: bool = False) -> np.ndarray:
        if not isinstance(obj, (list, tuple)) or len(obj) != 3:
            raise self.err(field, f"expected a list of 3 numbers, got {obj!r}")
        v = np.array([self.number(x, f"{field}[{i}]") for i, x in enumerate(obj)])
        if unit:
            n = np.linalg.norm(v)
            if n < 1e-12:
                raise self.err(field, "direction must not be zero")
            v = v / n
        return v

    def face_ids(self, obj: Any, field: str, n_faces: int) -> np.ndarray:
        if not isinstance(obj, list) or not obj:
            raise self.err(field, "expected a non-empty list of face indices")
        for i, x in enumerate(obj):
            if isinstance(x, bool) or not isinstance(x, int):
                raise self.err(f"{field}[{i}]", f"expected an integer, got {x!r}")
            if not 0 <= x < n_faces:
                raise self.err(f"{field}[{i}]", f"face {x} out of range 0..{n_faces - 1}")
        return np.asarray(obj, dtype=int)


def load_mesh(file: str, mesh_field: Any) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    """Load ``part.mesh`` (STL/OBJ/PLY/OFF, relative to the recipe file): (path, vertices, faces, face normals)."""
    v = _V(file)
    if not isinstance(mesh_field, str) or not mesh_field:
        raise v.err("part.mesh", "expected the path of an STL/OBJ/PLY file")
    path = Path(mesh_field)
    if not path.is_absolute():
        path = (Path(file).resolve().parent / path).resolve()
    if path.suffix.lower() not in (".stl", ".obj", ".ply", ".off"):
        raise v.err("part.mesh", f"{path.name}: unsupported format (use .stl, .obj, .ply or .off)")
    if not path.is_file():
        raise v.err("part.mesh", f"{path}: no such file")
    import trimesh  # mesh loading only

    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types on a bad file
        raise v.err("part.mesh", f"{path.name}: cannot read mesh ({exc})") from None
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=int)
    verts = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=float)
    if faces.ndim != 2 or faces.shape[0] == 0:
        raise v.err("part.mesh", f"{path.name}: no triangles")
    tri = verts[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nrm = np.linalg.norm(cross, axis=1)
    normals = np.where(nrm[:, None] > 0, cross / np.where(nrm > 0, nrm, 1)[:, None], 0.0)
    return str(path), verts, faces, normals


def _cone(v: _V, obj: Any, field: str) -> tuple[np.ndarray, float]:
    m = v.mapping(obj, field, {"axis", "half_angle_deg"}, {"axis", "half_angle_deg"})
    axis = v.vector(m["axis"], f"{field}.axis", unit=True)
    half = v.number(m["half_angle_deg"], f"{field}.half_angle_deg", 0.0, 180.0)
    return axis, half


def _select(v: _V, obj: Any, normals: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    field = f"{SECTION}.surfaces"
    nf = normals.shape[0]
    if obj is None or obj == "all":
        return np.ones(nf, dtype=bool)
    m = v.mapping(obj, field, {"select", "axis", "half_angle_deg", "faces", "exclude_faces"}, {"select"})
    kind = m["select"]
    if kind == "all":
        sel = np.ones(nf, dtype=bool)
    elif kind == "normal_cone":
        axis, half = _cone(v, {k: m.get(k) for k in ("axis", "half_angle_deg")}, field)
        sel = normals @ axis >= np.cos(np.radians(half)) - 1e-12
    elif kind == "faces":
        sel = np.zeros(nf, dtype=bool)
        sel[v.face_ids(m.get("faces"), f"{field}.faces", nf)] = True
    else:
        raise v.err(f"{field}.select", f"{kind!r}: expected all, normal_cone or faces")
    if "exclude_faces" in m:
        sel[v.face_ids(m["exclude_faces"], f"{field}.exclude_faces", nf)] = False
    if not sel.any():
        raise v.err(field, "the selection contains no face")
    return sel


def _diffuse(v: _V, obj: Any, normals: np.ndarray, centroids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    field = f"{SECTION}.diffuse"
    nf = normals.shape[0]
    if obj is None:
        return np.ones(nf), np.full(nf, "", dtype=object)
    m = v.mapping(obj, field, {"default", "regions"})
    kd = np.full(nf, v.number(m.get("default"), f"{field}.default", 0.0, lo_open=True, default=1.0))
    region = np.full(nf, "", dtype=object)
    regions = m.get("regions", [])
    if not isinstance(regions, list):
        raise v.err(f"{field}.regions", "expected a list")
    for i, r in enumerate(regions):
        f = f"{field}.regions[{i}]"
        r = v.mapping(r, f, {"name", "kd", "box_mm", "faces", "normal_cone"}, {"kd"})
        k = v.number(r["kd"], f"{f}.kd", 0.0, lo_open=True)
        shapes = [s for s in ("box_mm", "faces", "normal_cone") if s in r]
        if len(shapes) != 1:
            raise v.err(f, "give exactly one of box_mm, faces, normal_cone")
        if shapes[0] == "box_mm":
            b = v.mapping(r["box_mm"], f"{f}.box_mm", {"min", "max"}, {"min", "max"})
            lo = v.vector(b["min"], f"{f}.box_mm.min")
            hi = v.vector(b["max"], f"{f}.box_mm.max")
            if np.any(hi < lo):
                raise v.err(f"{f}.box_mm", "max must be >= min on every axis")
            mask = np.all((centroids >= lo) & (centroids <= hi), axis=1)
        elif shapes[0] == "faces":
            mask = np.zeros(nf, dtype=bool)
            mask[v.face_ids(r["faces"], f"{f}.faces", nf)] = True
        else:
            axis, half = _cone(v, r["normal_cone"], f"{f}.normal_cone")
            mask = normals @ axis >= np.cos(np.radians(half)) - 1e-12
        if not mask.any():
            raise v.err(f, "the region contains no face")
        name = r.get("name", f"region{i}")
        if not isinstance(name, str):
            raise v.err(f"{f}.name", "expected a string")
        kd[mask] = k
        region[mask] = name
    return kd, region


def parse(recipe: dict, file: str) -> StructuredLightConfig:
    """Validate a loaded recipe (dict) and load its mesh."""
    v = _V(file)
    if not isinstance(recipe, dict):
        raise v.err("(top level)", "expected a mapping")
    part = recipe.get("part")
    if not isinstance(part, dict) or "mesh" not in part:
        raise v.err("part.mesh", "required")
    if SECTION not in recipe:
        raise v.err(SECTION, "required for --sensor structured-light")
    sec = v.mapping(recipe[SECTION], SECTION,
                    {"surfaces", "diffuse", "sensor", "existing", "refine", "grid"}, {"sensor", "existing"})
    path, verts, faces, normals = load_mesh(file, part["mesh"])
    centroids = verts[faces].mean(axis=1)
    selected = _select(v, sec.get("surfaces"), normals, centroids)
    kd, region = _diffuse(v, sec.get("diffuse"), normals, centroids)

    sd, names, bds, offs, model = _sensor(v, sec["sensor"])

    ef = f"{SECTION}.existing"
    ex = v.mapping(sec["existing"], ef, {"elevation_deg", "azimuth_deg", "twist_deg"},
                   {"elevation_deg", "azimuth_deg"})
    existing = make_setup(math.radians(v.number(ex["elevation_deg"], f"{ef}.elevation_deg", -90.0, 90.0)),
                          math.radians(v.number(ex["azimuth_deg"], f"{ef}.azimuth_deg", -360.0, 360.0)),
                          math.radians(v.number(ex.get("twist_deg"), f"{ef}.twist_deg", -360.0, 360.0,
                                                default=0.0)),
                          sd, bds, offs)

    rf = f"{SECTION}.refine"
    ref = v.mapping(sec.get("refine", {}), rf, {"perturbations", "perturbation_deg", "seed"})
    grid = _grid(v, sec.get("grid", {}))
    return StructuredLightConfig(
        file=file, mesh_path=path, vertices=verts, faces=faces, selected=selected, kd=kd, region=region,
        camera_names=tuple(names), existing=existing, model=model, grid=grid,
        perturbations=v.integer(ref.get("perturbations"), f"{rf}.perturbations", 0, default=8),
        perturbation_deg=v.number(ref.get("perturbation_deg"), f"{rf}.perturbation_deg", 0.0, 90.0,
                                  lo_open=True, default=10.0),
        seed=v.integer(ref.get("seed"), f"{rf}.seed", 0, default=0))


def _sensor(v: "_V", raw: Any) -> tuple:
    """The sensor section: standoff, cameras (names, baselines, twist offsets), optical model."""
    sf = f"{SECTION}.sensor"
    sen = v.mapping(raw, sf, {"standoff_mm", "k_c", "cameras", "depth_of_field_mm",
                                        "max_magnification_error_pct", "min_sensitivity",
                                        "min_triangulation_deg"}, {"standoff_mm", "cameras"})
    sd = v.number(sen["standoff_mm"], f"{sf}.standoff_mm", 0.0, lo_open=True)
    cams = sen["cameras"]
    if not isinstance(cams, list) or not cams:
        raise v.err(f"{sf}.cameras", "expected a non-empty list of cameras")
    names, bds, offs = [], [], []
    for i, c in enumerate(cams):
        cf = f"{sf}.cameras[{i}]"
        c = v.mapping(c, cf, {"name", "baseline_mm", "twist_offset_deg"}, {"baseline_mm", "twist_offset_deg"})
        bds.append(v.number(c["baseline_mm"], f"{cf}.baseline_mm", 0.0, lo_open=True))
        offs.append(math.radians(v.number(c["twist_offset_deg"], f"{cf}.twist_offset_deg", -360.0, 360.0)))
        nm = c.get("name", f"camera {i + 1}")
        if not isinstance(nm, str):
            raise v.err(f"{cf}.name", "expected a string")
        names.append(nm)
    model = OpticalModel(
        k_c=v.number(sen.get("k_c"), f"{sf}.k_c", 0.0, lo_open=True, default=1.0),
        depth_of_field_mm=v.number(sen.get("depth_of_field_mm"), f"{sf}.depth_of_field_mm", 0.0,
                                   lo_open=True, default=math.inf),
        max_magnification_error_pct=v.number(sen.get("max_magnification_error_pct"),
                                             f"{sf}.max_magnification_error_pct", 0.0, lo_open=True,
                                             default=math.inf),
        min_sensitivity=v.number(sen.get("min_sensitivity"), f"{sf}.min_sensitivity", 0.0, default=0.0),
        min_triangulation_deg=v.number(sen.get("min_triangulation_deg"), f"{sf}.min_triangulation_deg",
                                       0.0, 89.0, default=0.0))
    return sd, names, bds, offs, model


def _grid(v: "_V", raw: Any) -> "GridSpec":
    """The grid section of the setup search (half width, step, standoffs, baseline scales),
    refused when it has more than 200000 points."""
    gf = f"{SECTION}.grid"
    gr = v.mapping(raw, gf, {"half_width_deg", "step_deg", "standoffs_mm", "baseline_scales"})

    def num_list(obj, field, default):
        if obj is None:
            return default
        if not isinstance(obj, list) or not obj:
            raise v.err(field, "expected a non-empty list of numbers")
        return tuple(v.number(x, f"{field}[{i}]", 0.0, lo_open=True) for i, x in enumerate(obj))

    grid = GridSpec(half_width_deg=v.number(gr.get("half_width_deg"), f"{gf}.half_width_deg", 0.0, 45.0,
                                            default=6.0),
                    step_deg=v.number(gr.get("step_deg"), f"{gf}.step_deg", 0.0, 45.0, lo_open=True,
                                      default=2.0),
                    standoffs_mm=num_list(gr.get("standoffs_mm"), f"{gf}.standoffs_mm", ()),
                    baseline_scales=num_list(gr.get("baseline_scales"), f"{gf}.baseline_scales", (1.0,)))
    npts = (2 * int(grid.half_width_deg / grid.step_deg + 1e-9) + 1) ** 3 \
        * max(1, len(grid.standoffs_mm)) * len(grid.baseline_scales)
    if npts > 200_000:
        raise v.err(gf, f"{npts} grid points: too many (limit 200000); widen step_deg or narrow the lists")
    return grid


def load(path: str | Path) -> StructuredLightConfig:
    """Read a recipe file (YAML) and validate its structured-light inputs."""
    file = str(path)
    return parse(load_config_file(file, json_suffix=False), file)


def check_map(cfg: StructuredLightConfig) -> GaussianMap:
    """The Gaussian map of the selection, errors reported against the recipe."""
    try:
        return cfg.gaussian_map()
    except GaussianMapError as exc:
        raise ConfigError(cfg.file, f"{SECTION}.surfaces", str(exc)) from None
