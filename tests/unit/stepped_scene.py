"""The stepped block's frames as the truth run renders and measures them, for the tests that
replay a truth-run frame (``from stepped_scene import stepped_scene``; pytest puts tests/unit on
sys.path): the recipe, its simulated part supply, the focus distance at the plan's focus counts
(config/cells/sim.yaml's lens), the intrinsics at that focus and the measurement targets."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.measure.engine import plan_targets
from controller.recipe import load_recipe
from controller.run_setup import part_spread
from drivers.cell_config import load_cell_config
from planner.mesh import mesh_from_recipe
from sim.sim_cell import PartSupply

ROOT = Path(__file__).resolve().parents[2]
RECIPE = ROOT / "config/recipes/stepped_block.yaml"


def stepped_scene(focus_counts: int, entities: list[str], planned, seed: int | None = None):
    """(recipe, part supply of ``seed`` (None: the recipe's planner.seed), focus distance D (mm),
    K at D, the targets of ``entities`` at the ``planned`` cam_T_part); skipped without the recipe."""
    if not RECIPE.exists():
        pytest.skip("example recipe not present")
    r = load_recipe(RECIPE)
    m = mesh_from_recipe(r)
    ents = {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in r.entities}
    sup = PartSupply(np.asarray(m.mesh.vertices), np.asarray(m.mesh.faces), ents,
                     seed=r.planner.seed if seed is None else seed, **part_spread(r, None))
    D = float(load_cell_config(ROOT / "config/cells/sim.yaml").lens.calibration.distance_from_counts(focus_counts))
    f = r.camera.focal_length_mm
    K = r.camera.intrinsics(f * D / (D - f))
    tgs = plan_targets([(e.name, np.asarray(e.a, float), np.asarray(e.b, float)) for e in r.entities],
                       entities, planned, K, (r.camera.height_px, r.camera.width_px), part=m)
    return r, sup, D, K, tgs
