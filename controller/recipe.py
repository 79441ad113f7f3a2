"""Recipe files (config/recipes/*.yaml): load, validate, turn into planner.model.Recipe.

The file's schema is controller/recipe_schema.py (pydantic models on common.schema): every
problem is reported as ``ConfigError(file, field, reason)``, all of them in one pass
(``check_recipe``), unknown keys and choices with a did-you-mean. YAML is read by
common.yamlio (safe loader; duplicate keys, non-UTF-8 text, alias bombs and oversized files
are refused naming the file). The digest is the raw document's.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from common.errors import ConfigError
from common.schema import validate
from common.yamlio import load_config_file
from controller.recipe_schema import EntityDoc, Noise, RecipeDoc
from planner.camera import CameraModel
from planner.model import Entity, MeasurementNoise, PlannerOptions, Recipe, Requirements


def _digest(doc: Any) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def check_recipe(path: str | Path, config_root: str | Path | None = None, *,
                 check_mesh: bool = True) -> tuple[Recipe | None, list[ConfigError]]:
    """Validate a recipe file; return (recipe or None, every problem found).

    ``config_root``: mesh paths must resolve inside this folder (default: the recipe's
    ``config/`` ancestor if there is one, else the recipe's own folder). ``check_mesh``:
    also load the part mesh and check every entity endpoint lies on it (mesh problems that
    were worked around land in ``recipe.extra["mesh_warnings"]``).
    """
    path = Path(path)
    try:
        doc = load_config_file(path, json_suffix=False)
    except ConfigError as exc:
        return None, [exc]
    root = Path(config_root).resolve() if config_root else _default_root(path)
    context = {"dir": path.parent, "root": root}
    checked, errors = validate(RecipeDoc, doc, str(path), context=context)
    if checked is None:
        return None, errors
    recipe = _recipe(checked, doc, path, context)
    if check_mesh and (recipe.mesh_path or recipe.mesh_vertices is not None):
        # the part mesh itself: loadable, and every entity endpoint on its surface
        from planner.mesh import check_recipe_mesh

        mesh_errors, mesh_warnings = check_recipe_mesh(recipe)
        if mesh_errors:
            return None, [ConfigError(str(path), f, r) for f, r in mesh_errors]
        recipe.extra["mesh_warnings"] = list(mesh_warnings)
    elif not (recipe.mesh_path or recipe.mesh_vertices is not None):
        recipe.extra["mesh_warnings"] = [NO_MESH_WARNING]
    return recipe, []


NO_MESH_WARNING = ("none given: the planner has no occlusion model and no check that the endpoints lie on "
                   "the part, so a plan can look at an edge through the part; give part.mesh (or vertices "
                   "and faces)")


def _recipe(d: RecipeDoc, doc: dict[str, Any], path: Path, context: dict[str, Any]) -> Recipe:
    """The checked document as the planner's Recipe."""
    camera = d.camera.camera_model()
    r = d.requirements
    requirements = Requirements(r.accuracy, r.probability_threshold, r.min_feature_mm, r.min_image_length_mm,
                                r.min_edge_contrast, r.basis, r.capability, r.process_sd_mm, r.process_relative_sd)
    p = d.planner
    options = PlannerOptions(p.model, _noise(p.measurement_noise, camera), p.objective, p.optimizer, p.seed,
                             p.stop_down)
    verts, faces = d.part.arrays()
    extra = {"structured_light": doc["structured_light"]} if "structured_light" in doc else {}
    return Recipe(name=d.name, entities=tuple(_entity(e) for e in d.entities), camera=camera,
                  pose_error=d.robot_error.pose_error(), requirements=requirements, planner=options,
                  mesh_path=d.part.mesh_file(context), mesh_vertices=verts, mesh_faces=faces,
                  source=str(path.resolve()), digest=_digest(doc), extra=extra)


def _entity(e: EntityDoc) -> Entity:
    a, b = (np.array(x, float) for x in e.endpoints)
    return Entity(e.name, a, b, e.nominal_mm, e.tolerance_mm)


def _noise(n: Noise, camera: CameraModel) -> MeasurementNoise:
    """The measurement noise; the edge model's nominal sigma from the recipe's camera."""
    noise = MeasurementNoise(n.model, n.sigma_px, **n.edge_parameters())
    if n.model == "edge":
        from planner.error_model.measurement_noise import nominal_edge_sigma_px
        noise = MeasurementNoise(n.model, nominal_edge_sigma_px(noise, camera), **n.edge_parameters())
    return noise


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
