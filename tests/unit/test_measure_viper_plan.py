"""`viper measure IMAGE --plan <viper plan output> --recipe RECIPE --setting N`."""
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from controller.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
RECIPE = str(ROOT / "config" / "recipes" / "stepped_block.yaml")


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    d = tmp_path_factory.mktemp("mv")
    plan = d / "plan.yaml"
    assert main(["plan", RECIPE, "--cell", str(ROOT / "config" / "cells" / "sim.yaml"), "-o", str(plan)]) == 0
    from controller.recipe import load_recipe
    from planner.mesh import mesh_from_recipe
    from controller.plan_model import Plan
    from sim.render import Scene, render

    r = load_recipe(RECIPE)
    s = Plan.load(plan).settings[0]
    m = mesh_from_recipe(r)
    img = render(Scene(m.mesh.vertices, m.mesh.faces), r.camera, s.cam_T_part, focus_distance_mm=s.focus_distance_mm,
                 f_number=8.0, exposure_us=2000, rng=np.random.default_rng(1)).image
    png = d / "frame.png"
    cv2.imwrite(str(png), img)
    return plan, png, list(s.entities), r


def test_measures_a_viper_plan_setting_with_its_recipe(planned, capsys):
    plan, png, names, recipe = planned
    code = main(["measure", str(png), "--plan", str(plan), "--recipe", RECIPE, "--setting", "0", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0, out
    for n in names:
        e = out["entities"][n]
        assert e["ok"] and abs(e["length_mm"] - recipe.entity(n).nominal_mm) < 0.05


def test_a_viper_plan_without_its_recipe_is_a_clear_error(planned, capsys):
    plan, png, _, _ = planned
    assert main(["measure", str(png), "--plan", str(plan), "--setting", "0"]) == 2
    err = capsys.readouterr().err
    assert "--recipe" in err and "Traceback" not in err
