"""Issue 17's "example parts": the pocket block on its fiducial cell
(config/cells/sim_fiducial_pocket.yaml, markers ringing its 400 x 300 mm footprint on the plate and
on posts at its rim height) has a complete committed plan
(config/plans/sim_fiducial/pocket_block.sim_fiducial_pocket.yaml), image-referenced at every
setting. Checked against the cell as it is now, with the planner's own marker test at the plan's
poses (planner/fiducial_view.py usable_markers): a change to the layout that leaves a setting short
of ``min_corners`` fails here, not at `viper run`."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from controller.recipe import load_recipe
from controller.run_setup import cell_fiducials
from drivers.cell_config import load_cell_config
from planner.fiducial_assess import entity_depths
from planner.fiducial_view import usable_markers
from planner.geometry import invert, matrix_from_pose6
from planner.mesh import mesh_from_recipe

ROOT = Path(__file__).resolve().parents[2]
PLAN = ROOT / "config/plans/sim_fiducial/pocket_block.sim_fiducial_pocket.yaml"


def test_the_pocket_plan_is_complete_and_every_setting_sees_enough_markers():
    recipe = load_recipe(str(ROOT / "config/recipes/pocket_block.yaml"))
    cfg = load_cell_config(str(ROOT / "config/cells/sim_fiducial_pocket.yaml"))
    layout = cell_fiducials(cfg).layout()
    plan = yaml.safe_load(PLAN.read_text())
    planned = {n for s in plan["settings"] for n in s["entities"]}
    assert planned == {e.name for e in recipe.entities}
    X, Y = (matrix_from_pose6(np.asarray(v, float)) for v in (cfg.tcp_T_cam, cfg.base_T_part))
    T = np.array([invert(np.array(s["base_T_tcp"]) @ X) @ Y for s in plan["settings"]])
    A, B = recipe.endpoints
    names = [e.name for e in recipe.entities]
    ok = np.array([[n in s["entities"] for n in names] for s in plan["settings"]])
    usable = usable_markers(T, layout, recipe.camera, part=mesh_from_recipe(recipe),
                            entity_depths=entity_depths(T, A, B, ok))
    assert np.all(4 * usable.sum(axis=1) >= layout.min_corners), usable.sum(axis=1)
    for s in plan["settings"]:
        for n, e in s["entities"].items():
            assert e["p_planned"] >= 0.95, (s["index"], n)
    cap = plan["model"]["capability"]["entities"]
    assert set(cap) == planned and all(c["budget"]["fiducial_pose"] > 0 for c in cap.values())
