"""The recipe is the authority over a plan, and a plan's set-points are checked against the
cell before any part is taken (controller/plan_checks.py)."""
from __future__ import annotations

import copy
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from common.errors import ConfigError
from controller.plan_checks import cell_kinematics, check_camera, check_plan
from controller.plan_model import Plan
from controller.recipe import load_recipe
from drivers.cell_config import load_cell_config, parse_cell_config
from drivers.factory import build_cell
from planner.geometry import matrix_from_pose6
from planner.plan import content_digest
from test_cycle_fakes import make_plan_dict

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "config" / "cells" / "sim.yaml"

RECIPE = """
name: two_lengths
entities:
  - {name: width, endpoints: [[0, 0, 0], [25, 0, 0]], nominal_mm: 25, tolerance_mm: 0.01}
  - {name: height, endpoints: [[0, 0, 0], [0, 12, 0]], nominal_mm: 12, tolerance_mm: 0.02}
requirements: {basis: relative, accuracy: 0.98, probability_threshold: 0.95}
camera: {pixel_pitch_mm: [0.01, 0.013], width_px: 512, height_px: 480, focal_length_mm: 25}
robot_error: {translation_var_mm2: [0.03, 0.03, 0.03], rotation_var_rad2: [0.0003, 0.0003, 0.0003]}
"""


@pytest.fixture
def recipe(tmp_path):
    p = tmp_path / "config" / "recipes" / "r.yaml"
    p.parent.mkdir(parents=True)
    p.write_text(textwrap.dedent(RECIPE))
    return load_recipe(p)


@pytest.fixture(scope="module")
def cell():
    return load_cell_config(SIM)


def plan_doc(recipe, cell, *, digest=True, **over):
    """A plan the sim cell can run: every flange pose at the cell's (reachable) home pose."""
    d = make_plan_dict(recipe_digest=recipe.digest)
    d["entities"]["width"]["threshold"] = d["entities"]["height"]["threshold"] = 0.95
    home = matrix_from_pose6(np.asarray(cell.home_pose, float))
    for s in d["settings"]:
        s["base_T_tcp"] = home.tolist()
    d["model"] = {"recipe_name": recipe.name}
    for path, value in over.items():
        cur = d
        keys = path.split("/")
        for k in keys[:-1]:
            cur = cur[int(k)] if isinstance(cur, list) else cur[k]
        cur[keys[-1]] = value
    if digest:
        d["plan_digest"] = content_digest(d)
    return d


def write(tmp_path, d) -> Path:
    p = tmp_path / "plan.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_a_good_plan_passes_and_carries_the_recipes_values(tmp_path, recipe, cell):
    p = write(tmp_path, plan_doc(recipe, cell))
    plan = check_plan(Plan.load(p), recipe, cell, str(p))
    assert {n: (e.nominal_mm, e.tolerance_mm, e.threshold) for n, e in plan.entities.items()} == \
        {"width": (25.0, 0.01, 0.95), "height": (12.0, 0.02, 0.95)}


def test_a_hand_edited_plan_is_refused_by_its_digest(tmp_path, recipe, cell):
    d = plan_doc(recipe, cell)
    d["entities"]["width"]["tolerance_mm"] = 25.0            # loosened after planning
    p = write(tmp_path, d)
    with pytest.raises(ConfigError) as ei:
        Plan.load(p)
    assert ei.value.file == str(p) and ei.value.field == "plan_digest"
    assert "does not match the plan's content" in ei.value.reason


@pytest.mark.parametrize("field,value,recipe_field", [
    ("entities/width/tolerance_mm", 25.0, "tolerance_mm"),
    ("entities/height/nominal_mm", 12.5, "nominal_mm"),
    ("entities/width/threshold", 0.6, "requirements.probability_threshold"),
])
def test_a_plan_that_states_other_tolerances_is_refused_even_with_a_fresh_digest(
        tmp_path, recipe, cell, field, value, recipe_field):
    p = write(tmp_path, plan_doc(recipe, cell, **{field: value}))
    with pytest.raises(ConfigError) as ei:
        check_plan(Plan.load(p), recipe, cell, str(p))
    assert ei.value.file == str(p) and ei.value.field == field.replace("/", ".")
    assert f"differs from the recipe's {recipe_field}" in ei.value.reason and recipe.source in ei.value.reason


def test_the_entity_list_is_the_recipes(tmp_path, recipe, cell):
    d = plan_doc(recipe, cell, digest=False)
    d["entities"]["depth"] = dict(nominal_mm=5.0, tolerance_mm=0.1, threshold=0.95)
    d["settings"][0]["entities"]["depth"] = copy.deepcopy(d["settings"][0]["entities"]["width"])
    d["plan_digest"] = content_digest(d)
    p = write(tmp_path, d)
    with pytest.raises(ConfigError, match="not an entity of the recipe") as ei:
        check_plan(Plan.load(p), recipe, cell, str(p))
    assert ei.value.field == "entities.depth"


def test_a_plan_without_digest_or_for_another_recipe_is_refused(tmp_path, recipe, cell):
    p = write(tmp_path, plan_doc(recipe, cell, digest=False))
    with pytest.raises(ConfigError) as ei:
        check_plan(Plan.load(p), recipe, cell, str(p))
    assert (ei.value.file, ei.value.field) == (str(p), "plan_digest") and "missing" in ei.value.reason
    d = plan_doc(recipe, cell, digest=False, recipe_digest="0" * 64)
    d["model"]["recipe_name"] = "pocket_block"
    d["plan_digest"] = content_digest(d)
    p = write(tmp_path, d)
    with pytest.raises(ConfigError) as ei:
        check_plan(Plan.load(p), recipe, cell, str(p))
    assert (ei.value.file, ei.value.field) == (str(p), "recipe_digest")
    assert "'pocket_block'" in ei.value.reason and recipe.source in ei.value.reason


@pytest.mark.parametrize("path,value,field,limit", [
    ("settings/1/focus_counts", 99999, "settings[1].focus_counts", "[0, 1520]"),
    ("settings/0/focus_counts", -5, "settings[0].focus_counts", "[0, 1520]"),
    ("settings/1/aperture_step", 65, "settings[1].aperture_step", "[0, 64]"),
    ("settings/0/base_T_tcp", [[1, 0, 0, 5000.0], [0, 1, 0, 0], [0, 0, 1, 400.0], [0, 0, 0, 1]],
     "settings[0].base_T_tcp", "no inverse-kinematics solution within the joint limits"),
])
def test_setpoints_outside_the_cell_are_refused_at_load(tmp_path, recipe, cell, path, value, field, limit):
    p = write(tmp_path, plan_doc(recipe, cell, **{path: value}))
    with pytest.raises(ConfigError) as ei:
        check_plan(Plan.load(p), recipe, cell, str(p))
    assert (ei.value.file, ei.value.field) == (str(p), field)
    assert limit in ei.value.reason and str(SIM) in ei.value.reason


def test_f_number_outside_the_lens(tmp_path, recipe, cell):
    d = plan_doc(recipe, cell, digest=False)
    del d["settings"][0]["aperture_step"]
    d["settings"][0]["f_number"] = 1.4
    d["plan_digest"] = content_digest(d)
    p = write(tmp_path, d)
    with pytest.raises(ConfigError) as ei:
        check_plan(Plan.load(p), recipe, cell, str(p))
    assert ei.value.field == "settings[0].f_number" and "[f/2.8, f/32]" in ei.value.reason


def test_unreachable_home_pose_is_refused_naming_the_cell(tmp_path):
    doc = yaml.safe_load(SIM.read_text())
    doc["home_pose"] = [3000.0, 0.0, 480.0, 0.0, 3.14159, 0.0]
    cfg = parse_cell_config(doc, str(tmp_path / "far.yaml"))
    with pytest.raises(ConfigError) as ei:
        cell_kinematics(cfg)
    assert ei.value.file == str(tmp_path / "far.yaml") and ei.value.field == "home_pose"
    assert "not reachable" in ei.value.reason
    assert len(cell_kinematics(load_cell_config(SIM)).arm.q_min) == 6


def test_viper_plan_refuses_an_unreachable_home_pose_before_planning(tmp_path, recipe, capsys):
    from controller.cli.main import main

    doc = yaml.safe_load(SIM.read_text())
    doc["home_pose"] = [3000.0, 0.0, 480.0, 0.0, 3.14159, 0.0]
    far = tmp_path / "far.yaml"
    far.write_text(yaml.safe_dump(doc))
    assert main(["plan", recipe.source, "--cell", str(far), "-o", str(tmp_path / "p.yaml")]) == 2
    err = capsys.readouterr().err
    assert f"viper: {far}: home_pose: " in err and "not reachable" in err and not (tmp_path / "p.yaml").exists()


def test_camera_mismatch_names_the_cell_file_and_field(tmp_path, recipe):
    doc = yaml.safe_load(SIM.read_text())
    doc["camera"]["backend"] = "opencv"
    doc["camera"]["source"] = 0
    doc["camera"]["intrinsics"]["width_px"] = 640
    cfg = parse_cell_config(doc, str(tmp_path / "real.yaml"))
    with pytest.raises(ConfigError) as ei:
        check_camera(recipe, cfg)
    assert ei.value.file == str(tmp_path / "real.yaml") and ei.value.field == "camera.intrinsics.width_px"
    assert "recipe's camera.width_px 512" in ei.value.reason


@pytest.mark.parametrize("value", [[[1, 0, 0], [0, 1, 0]], "fixture", [[1, 0, 0, 0]] * 4])
def test_plan_model_base_T_part_is_checked(recipe, cell, value):
    d = plan_doc(recipe, cell, digest=False)
    d["model"]["base_T_part"] = value
    with pytest.raises(ConfigError) as ei:
        Plan.from_dict(d, source="p.yaml")
    assert (ei.value.file, ei.value.field) == ("p.yaml", "model.base_T_part")


def test_bad_robot_option_value_names_the_field(tmp_path):
    doc = yaml.safe_load(SIM.read_text())
    doc["robot"]["options"] = {"report": "sometimes"}
    cfg = parse_cell_config(doc, str(tmp_path / "c.yaml"))
    with pytest.raises(ConfigError) as ei:
        build_cell(cfg)
    assert (ei.value.file, ei.value.field) == (str(tmp_path / "c.yaml"), "robot.options")
    assert "commanded" in ei.value.reason


def test_viper_measure_refuses_an_edited_plan(tmp_path, recipe):
    from controller.measure.plan import measure_plan_from_viper_plan
    from planner import plan as pp

    setting = pp.PlannedSetting(index=0, cam_T_part=np.eye(4), focus_distance_mm=400.0, image_distance_mm=26.7,
                                f_number=8.0, entities=[pp.PlannedEntity("width", 0.97, 0.0, 0.002, 4e-6, 0.005,
                                                                         480.0)])
    plan = pp.PlanBuilder("two_lengths", recipe.digest, [setting], [pp.EntityRequirement("width", 25.0, 0.01, 0.95)])
    p = tmp_path / "plan.yaml"
    plan.dump(p)
    assert measure_plan_from_viper_plan(p, recipe).settings[0].entities == ("width",)
    d = yaml.safe_load(p.read_text())
    d["model"]["settings"][0]["cam_T_part"][0][3] = 30.0          # the camera pose moved by hand
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError) as ei:
        measure_plan_from_viper_plan(p, recipe)
    assert (ei.value.file, ei.value.field) == (str(p), "plan_digest")
