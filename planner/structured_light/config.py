"""The recipe's ``structured_light:`` section and the part mesh.

The section's keys, types and ranges are the pydantic models of .schema (common/schema.py);
what needs the mesh (face indices, a selection or region with no face) is checked here. Every
problem is a common.errors.ConfigError(file, field, reason), all of them in one pass
(:func:`check`); :func:`load` raises the first. See docs/structured_light.md for the format.  trimesh is used only to
load the mesh (STL/OBJ/PLY), named by ``part.mesh`` relative to the recipe.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from common.errors import ConfigError
from common.schema import field_name, typos_first, validate
from common.yamlio import load_config_file

from .gaussian_map import GaussianMap, GaussianMapError, gaussian_map_from_mesh
from .intensity import OpticalModel
from .refine import GridSpec
from .rig import Setup, make_setup
from .schema import Section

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


def load_mesh(file: str, mesh_field: Any) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    """Load ``part.mesh`` (STL/OBJ/PLY/OFF, relative to the recipe file): (path, vertices, faces, face normals)."""
    if not isinstance(mesh_field, str) or not mesh_field:
        raise ConfigError(file, "part.mesh", "expected the path of an STL/OBJ/PLY file")
    path = Path(mesh_field)
    if not path.is_absolute():
        path = (Path(file).resolve().parent / path).resolve()
    if path.suffix.lower() not in (".stl", ".obj", ".ply", ".off"):
        raise ConfigError(file, "part.mesh", f"{path.name}: unsupported format (use .stl, .obj, .ply or .off)")
    if not path.is_file():
        raise ConfigError(file, "part.mesh", f"{path}: no such file")
    import trimesh  # mesh loading only

    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types on a bad file
        raise ConfigError(file, "part.mesh", f"{path.name}: cannot read mesh ({exc})") from None
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=int)
    verts = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=float)
    if faces.ndim != 2 or faces.shape[0] == 0:
        raise ConfigError(file, "part.mesh", f"{path.name}: no triangles")
    tri = verts[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nrm = np.linalg.norm(cross, axis=1)
    normals = np.where(nrm[:, None] > 0, cross / np.where(nrm > 0, nrm, 1)[:, None], 0.0)
    return str(path), verts, faces, normals


def _face_ids(ids: list[int], loc: tuple[Any, ...], doc: Any, n_faces: int,
              errors: list[ConfigError], file: str) -> np.ndarray:
    for i, x in enumerate(ids):
        if not x < n_faces:
            errors.append(ConfigError(file, field_name(doc, loc + (i,), SECTION), f"face {x} out of range 0..{n_faces - 1}"))
    return np.asarray([x for x in ids if x < n_faces], dtype=int)


def _cone_mask(axis: tuple[float, float, float], half_deg: float, normals: np.ndarray) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    return np.asarray(normals @ (a / np.linalg.norm(a)) >= np.cos(np.radians(half_deg)) - 1e-12)


def _select(sec: Section, doc: Any, normals: np.ndarray, errors: list[ConfigError], file: str) -> np.ndarray:
    """The inspected faces: ``surfaces`` against the mesh."""
    nf = normals.shape[0]
    s = sec.surfaces
    if s is None or s.select == "all":
        sel = np.ones(nf, dtype=bool)
    elif s.select == "normal_cone":
        assert s.axis is not None and s.half_angle_deg is not None     # Surfaces requires them
        sel = _cone_mask(s.axis, s.half_angle_deg, normals)
    else:
        assert s.faces is not None
        sel = np.zeros(nf, dtype=bool)
        sel[_face_ids(s.faces, ("surfaces", "faces"), doc, nf, errors, file)] = True
    if s is not None and s.exclude_faces is not None:
        sel[_face_ids(s.exclude_faces, ("surfaces", "exclude_faces"), doc, nf, errors, file)] = False
    if not sel.any():
        errors.append(ConfigError(file, f"{SECTION}.surfaces", "the selection contains no face"))
    return sel


def _diffuse(sec: Section, doc: Any, normals: np.ndarray, centroids: np.ndarray, errors: list[ConfigError],
             file: str) -> tuple[np.ndarray, np.ndarray]:
    """kd and the region name of every face: ``diffuse`` against the mesh."""
    nf = normals.shape[0]
    d = sec.diffuse
    kd = np.full(nf, d.default if d is not None else 1.0)
    region = np.full(nf, "", dtype=object)
    for i, r in enumerate(d.regions if d is not None else []):
        loc = ("diffuse", "regions", i)
        if r.box_mm is not None:
            lo, hi = np.asarray(r.box_mm.min), np.asarray(r.box_mm.max)
            mask = np.all((centroids >= lo) & (centroids <= hi), axis=1)
        elif r.faces is not None:
            mask = np.zeros(nf, dtype=bool)
            mask[_face_ids(r.faces, loc + ("faces",), doc, nf, errors, file)] = True
        else:
            assert r.normal_cone is not None                            # Region requires one shape
            mask = _cone_mask(r.normal_cone.axis, r.normal_cone.half_angle_deg, normals)
        if not mask.any():
            errors.append(ConfigError(file, field_name(doc, loc, SECTION), "the region contains no face"))
        kd[mask] = r.kd
        region[mask] = r.name if r.name is not None else f"region{i}"
    return kd, region


def _build(sec: Section, doc: Any, file: str, mesh: tuple[str, np.ndarray, np.ndarray, np.ndarray]
           ) -> tuple[StructuredLightConfig | None, list[ConfigError]]:
    path, verts, faces, normals = mesh
    errors: list[ConfigError] = []
    selected = _select(sec, doc, normals, errors, file)
    kd, region = _diffuse(sec, doc, normals, verts[faces].mean(axis=1), errors, file)
    if errors:
        return None, errors
    sen, ex = sec.sensor, sec.existing
    names = tuple(c.name if c.name is not None else f"camera {i + 1}" for i, c in enumerate(sen.cameras))
    existing = make_setup(math.radians(ex.elevation_deg), math.radians(ex.azimuth_deg), math.radians(ex.twist_deg),
                          sen.standoff_mm, [c.baseline_mm for c in sen.cameras],
                          [math.radians(c.twist_offset_deg) for c in sen.cameras])
    model = OpticalModel(k_c=sen.k_c, depth_of_field_mm=sen.depth_of_field_mm,
                         max_magnification_error_pct=sen.max_magnification_error_pct,
                         min_sensitivity=sen.min_sensitivity, min_triangulation_deg=sen.min_triangulation_deg)
    g = sec.grid
    grid = GridSpec(half_width_deg=g.half_width_deg, step_deg=g.step_deg, standoffs_mm=g.standoffs_mm,
                    baseline_scales=g.baseline_scales)
    return StructuredLightConfig(
        file=file, mesh_path=path, vertices=verts, faces=faces, selected=selected, kd=kd, region=region,
        camera_names=names, existing=existing, model=model, grid=grid, perturbations=sec.refine.perturbations,
        perturbation_deg=sec.refine.perturbation_deg, seed=sec.refine.seed), []


def check_dict(recipe: Any, file: str) -> tuple[StructuredLightConfig | None, list[ConfigError]]:
    """Validate a loaded recipe's structured-light inputs and load its mesh: (config or
    None, every problem found in one pass)."""
    if not isinstance(recipe, dict):
        return None, [ConfigError(file, "(top level)", "expected a mapping")]
    part = recipe.get("part")
    if not isinstance(part, dict) or "mesh" not in part:
        return None, [ConfigError(file, "part.mesh", "required")]
    if SECTION not in recipe:
        return None, [ConfigError(file, SECTION, "required for --sensor structured-light")]
    doc = recipe[SECTION]
    sec, errors = validate(Section, doc, file, prefix=SECTION)
    # the order: the section's own unknown and missing keys, the mesh, the subsections' problems
    top = [e for e in errors if e.field.count(".") == 1 and e.reason.split(" (")[0] in ("missing", "unknown key")]
    rest = typos_first([e for e in errors if e not in top])
    try:
        mesh = load_mesh(file, part["mesh"])
    except ConfigError as exc:
        return None, typos_first(top) + [exc] + rest
    if sec is None:
        return None, typos_first(top) + rest
    return _build(sec, doc, file, mesh)


def parse(recipe: dict[str, Any], file: str) -> StructuredLightConfig:
    """Validate a loaded recipe (dict) and load its mesh; raises the first problem
    (:func:`check_dict` lists them all)."""
    cfg, errors = check_dict(recipe, file)
    if errors:
        raise errors[0]
    assert cfg is not None                      # a config whenever there is no problem
    return cfg


def check(path: str | Path) -> tuple[StructuredLightConfig | None, list[ConfigError]]:
    """Read a recipe file (YAML) and validate its structured-light inputs: (config or None,
    every problem found)."""
    file = str(path)
    try:
        recipe = load_config_file(file, json_suffix=False)
    except ConfigError as exc:
        return None, [exc]
    return check_dict(recipe, file)


def load(path: str | Path) -> StructuredLightConfig:
    """Read a recipe file (YAML) and validate its structured-light inputs; raises the first
    problem (:func:`check` lists them all)."""
    cfg, errors = check(path)
    if errors:
        raise errors[0]
    assert cfg is not None
    return cfg


def check_map(cfg: StructuredLightConfig) -> GaussianMap:
    """The Gaussian map of the selection, errors reported against the recipe."""
    try:
        return cfg.gaussian_map()
    except GaussianMapError as exc:
        raise ConfigError(cfg.file, f"{SECTION}.surfaces", str(exc)) from None
