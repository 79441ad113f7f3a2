"""viper plan: a plan file for a feasible recipe, a clear report and exit 3 with no plan file
for an infeasible one, ``viper: ...`` and exit 2 for bad input."""
import argparse
import json
from pathlib import Path

import pytest
import yaml

from controller.cli import plan as cmd_plan

ROOT = Path(__file__).resolve().parents[2]

BOX = {"vertices": [[0, 0, 0], [200, 0, 0], [200, 150, 0], [0, 150, 0], [0, 0, 100], [200, 0, 100],
                    [200, 150, 100], [0, 150, 100]],
       "faces": [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5],
                 [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]]}


def _recipe(tmp_path, name, rot_var, threshold):
    doc = {"name": name, "part": BOX,
           "entities": [{"name": "top_front", "endpoints": [[0, 0, 100], [200, 0, 100]], "nominal_mm": 200.0,
                         "tolerance_mm": 0.5}],
           "requirements": {"basis": "relative", "accuracy": 0.98, "probability_threshold": threshold, "min_feature_mm": 1.0},
           "camera": {"pixel_pitch_mm": [0.01, 0.013], "width_px": 512, "height_px": 480, "focal_length_mm": 25,
                      "f_number": 16},
           "robot_error": {"translation_var_mm2": [0.03] * 3, "rotation_var_rad2": [rot_var] * 3},
           "planner": {"model": "default", "measurement_noise": {"model": "pixel"}, "objective": "min_probability",
                       "seed": 0}}
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def _run(argv):
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers()
    cmd_plan.register(sub)
    args = ap.parse_args(["plan"] + argv)
    return args.func(args)


def test_feasible_recipe_writes_a_plan(tmp_path, capsys):
    r = _recipe(tmp_path, "ok", 2e-5, 0.95)
    out = tmp_path / "plan.yaml"
    assert _run([str(r), "-o", str(out), "--json", "--seed", "3"]) == 0
    summ = json.loads(capsys.readouterr().out)
    assert summ["complete"] and summ["n_settings"] == 1 and summ["worst_probability"] >= 0.95
    d = yaml.safe_load(out.read_text())
    assert d["model"]["complete"] and d["model"]["seed"] == 3 and d["model"]["optimizer"] == "default"


def test_infeasible_recipe_exit_3_and_no_plan(tmp_path, capsys):
    r = _recipe(tmp_path, "hopeless", 0.03, 0.9999)
    out = tmp_path / "plan.yaml"
    assert _run([str(r), "-o", str(out)]) == 3
    cap = capsys.readouterr()
    assert "NOT MEASURABLE: top_front" in cap.out and "binding probability" in cap.out
    assert "viper: " in cap.err and "no plan written" in cap.err and "Traceback" not in cap.err
    assert not out.exists()


def test_bad_recipe_exit_2(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\nentities: 3\n")
    assert _run([str(p), "-o", str(tmp_path / "p.yaml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("viper: ") and "bad.yaml" in err
    assert _run([str(tmp_path / "missing.yaml")]) == 2


def test_bad_cell_exit_2(tmp_path, capsys):
    r = _recipe(tmp_path, "ok2", 2e-5, 0.95)
    c = tmp_path / "cell.yaml"
    c.write_text("name: c\n")
    assert _run([str(r), "--cell", str(c), "-o", str(tmp_path / "p.yaml")]) == 2
    assert capsys.readouterr().err.startswith("viper: ")


def test_groups_aspect_optimizes_the_aspect_graphs_candidate_groups(tmp_path, capsys):
    """--groups aspect: the coverage starts from the aspect graph's domains (seed 001 sec. 3.4):
    every candidate group (entities visible together from one domain) is optimized and
    sampled as a unit; the plan records the choice."""
    from controller.recipe import load_recipe
    from planner.aspect_graph import aspect_graph_from_recipe, candidate_groups
    from planner.coverage import plan_recipe
    r = _recipe(tmp_path, "three", 2e-5, 0.95)
    doc = yaml.safe_load(r.read_text())
    # the four edges parallel to x: no viewpoint sees all four (each needs one of its two faces)
    doc["entities"] += [{"name": n, "endpoints": [[0, y, z], [200, y, z]], "nominal_mm": 200.0, "tolerance_mm": 0.5}
                        for n, y, z in (("top_back", 150, 100), ("bottom_back", 150, 0), ("bottom_front", 0, 0))]
    r.write_text(yaml.safe_dump(doc))
    recipe = load_recipe(r)
    names = [e.name for e in recipe.entities]
    groups = [g for g in candidate_groups(aspect_graph_from_recipe(recipe)) if 1 < len(g) < len(names)]
    assert groups                                        # the box has domains seeing two of the three
    seen = []
    plan = plan_recipe(recipe, groups="aspect", progress=lambda f, text: seen.append(text))
    optimized = {t.removeprefix("optimizing ") for t in seen if t.startswith("optimizing ")}
    for g in groups:
        assert "+".join(sorted(g, key=names.index)) in optimized
    assert plan.complete and plan.model["groups"] == "aspect"
    out = tmp_path / "plan.yaml"
    assert _run([str(r), "-o", str(out), "--groups", "none", "--no-cell"]) == 0   # bottom edges: no cell reaches them
    assert yaml.safe_load(out.read_text())["model"]["groups"] == "none"


def test_tolerance_too_small_exit_3_names_entity_u95_and_tolerance(tmp_path, capsys):
    """Tolerance basis: a tolerance no pose can meet -> exit 3, the entity, the best achievable U95
    and the tolerance named, no plan file; the plan JSON of a feasible one carries the capability keys."""
    r = _recipe(tmp_path, "tiny", 2e-5, 0.95)
    doc = yaml.safe_load(r.read_text())
    doc["requirements"] = {"probability_threshold": 0.95, "min_feature_mm": 1.0, "process_sd_mm": {"top_front": 0.2}}
    doc["robot_error"] = {"translation_var_mm2": [0.0025] * 3, "rotation_var_rad2": [1e-8] * 3}
    doc["planner"]["measurement_noise"] = {"model": "subpixel", "sigma_px": 0.1}
    doc["entities"][0]["tolerance_mm"] = 0.002
    r.write_text(yaml.safe_dump(doc))
    out = tmp_path / "plan.yaml"
    assert _run([str(r), "-o", str(out)]) == 3
    cap = capsys.readouterr()
    assert "top_front" in cap.err and "best U95" in cap.err and "tolerance 0.002 mm" in cap.err, cap.err
    assert "NOT MEASURABLE: top_front" in cap.out and "best achievable U95" in cap.out
    assert not out.exists()
    doc["entities"][0]["tolerance_mm"] = 0.5
    r.write_text(yaml.safe_dump(doc))
    assert _run([str(r), "-o", str(out), "--json"]) == 0
    summ = json.loads(capsys.readouterr().out)
    e = summ["settings"][0]["entities"][0]
    assert e["basis"] == "tolerance" and e["k"] == 0.25 and e["tolerance_mm"] == 0.5
    assert e["requirement_mm"] == pytest.approx(0.125) and 0 < e["u95_mm"] <= 0.125
    assert e["tur"] == pytest.approx(0.5 / e["u95_mm"]) and e["probability"] >= 0.95
    assert set(e["budget"]) >= {"robot_repeatability", "robot_systematic", "localisation", "lens", "calibration"}
    assert summ["certified"] is False and 0 < summ["false_reject_rate"] < 0.5 and summ["false_accept_rate"] >= 0
    assert e["false_reject_rate"] == pytest.approx(summ["false_reject_rate"])
    cap_rec = yaml.safe_load(out.read_text())["model"]["capability"]["entities"]["top_front"]
    assert cap_rec["shared_sd_mm"] > 0 and cap_rec["independent_sd_mm"] > 0


def test_plan_without_cell_plans_for_the_default_cell_viper_run_uses(tmp_path, capsys):
    """`viper plan` with no --cell plans for config/cells/sim.yaml, the cell `viper run` uses:
    flange poses and lens commands in every setting (a plan `viper run --plan` accepts);
    --no-cell keeps the optics-only plan, with its note."""
    recipe = str(ROOT / "config" / "recipes" / "shiny_part.yaml")
    out = tmp_path / "p.yaml"
    assert _run([recipe, "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "planning for the default cell config/cells/sim.yaml" in err and "planned without a cell" not in err
    sets = yaml.safe_load(out.read_text())["settings"]
    assert sets and all(s.get("focus_counts") is not None and s.get("base_T_tcp") is not None for s in sets)
    assert _run([recipe, "-o", str(out), "--no-cell"]) == 0
    assert "planned without a cell (--no-cell)" in capsys.readouterr().err
    assert _run([recipe, "-o", str(out), "--no-cell", "--cell", "config/cells/sim.yaml"]) == 2
