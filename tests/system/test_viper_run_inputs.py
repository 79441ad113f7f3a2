"""`viper run --plan` on the simulated cell: a plan that does not match its recipe, its own
digest or the cell's limits is refused before anything moves (exit 2, the plan file and the
field named, no results store opened), and a recipe's threshold range is checked at the recipe."""
from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import pytest
import yaml

from controller.cli.main import main
from planner.plan import content_digest
from test_viper_run import small_recipe

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "config" / "cells" / "sim.yaml"


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("planned")
    recipe = small_recipe(tmp)
    plan = tmp / "plan.yaml"
    assert main(["plan", str(recipe), "--cell", str(SIM), "-o", str(plan)]) == 0
    return recipe, yaml.safe_load(plan.read_text())


def run(tmp_path, recipe, doc, capsys, *, redigest=False):
    if redigest:
        doc["plan_digest"] = content_digest(doc)
    plan = tmp_path / "edited_plan.yaml"
    plan.write_text(yaml.safe_dump(doc, sort_keys=False))
    db = tmp_path / "r.db"
    capsys.readouterr()
    code = main(["run", str(recipe), "--cell", str(SIM), "--plan", str(plan), "--parts", "1", "--db", str(db)])
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "internal error" not in err
    assert not db.exists() and "running" not in out         # refused before the cell ran
    return code, err, str(plan)


def test_loosened_tolerance_is_refused_by_the_digest(tmp_path, planned, capsys):
    recipe, doc = planned
    doc = yaml.safe_load(yaml.safe_dump(doc))
    for e in doc["entities"].values():
        e["tolerance_mm"] = 25.0
    code, err, plan = run(tmp_path, recipe, doc, capsys)
    assert code == 2 and f"viper: {plan}: plan_digest: " in err and "does not match" in err, err


def test_loosened_tolerance_with_a_recomputed_digest_is_refused_by_the_recipe(tmp_path, planned, capsys):
    recipe, doc = planned
    doc = yaml.safe_load(yaml.safe_dump(doc))
    name = next(iter(doc["entities"]))
    doc["entities"][name]["tolerance_mm"] = 25.0
    code, err, plan = run(tmp_path, recipe, doc, capsys, redigest=True)
    assert code == 2 and f"viper: {plan}: entities.{name}.tolerance_mm: 25 differs from the recipe's" in err, err


@pytest.mark.parametrize("key,value,field", [
    ("focus_counts", 99999, "settings[0].focus_counts"),
    ("aperture_step", 999, "settings[0].aperture_step"),
])
def test_lens_setpoint_outside_the_cell_is_refused_before_motion(tmp_path, planned, capsys, key, value, field):
    recipe, doc = planned
    doc = yaml.safe_load(yaml.safe_dump(doc))
    doc["settings"][0][key] = value
    code, err, plan = run(tmp_path, recipe, doc, capsys, redigest=True)
    assert code == 2 and f"viper: {plan}: {field}: {value} outside the lens" in err, err


def test_unreachable_pose_is_refused_before_motion(tmp_path, planned, capsys):
    recipe, doc = planned
    doc = yaml.safe_load(yaml.safe_dump(doc))
    doc["settings"][-1]["base_T_tcp"][0][3] += 4000.0
    code, err, plan = run(tmp_path, recipe, doc, capsys, redigest=True)
    n = len(doc["settings"]) - 1
    assert code == 2 and f"viper: {plan}: settings[{n}].base_T_tcp: " in err and "not reachable" in err, err


def test_a_plan_for_another_recipe_names_the_plan_file(tmp_path, planned, capsys):
    recipe, doc = planned
    doc = yaml.safe_load(yaml.safe_dump(doc))
    doc["recipe_digest"] = "0" * 64
    code, err, plan = run(tmp_path, recipe, doc, capsys, redigest=True)
    assert code == 2 and f"viper: {plan}: recipe_digest: plan was made for recipe 'pocket_block'" in err, err


def test_a_2x3_base_T_part_is_a_clear_error(tmp_path, planned, capsys):
    recipe, doc = planned
    doc = yaml.safe_load(yaml.safe_dump(doc))
    doc["model"]["base_T_part"] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    code, err, plan = run(tmp_path, recipe, doc, capsys, redigest=True)
    assert code == 2 and f"viper: {plan}: model.base_T_part: expected a 4x4 matrix" in err, err


def test_threshold_range_is_checked_once_at_the_recipe(tmp_path, capsys):
    recipe = small_recipe(tmp_path)
    doc = yaml.safe_load(recipe.read_text())
    doc["requirements"]["probability_threshold"] = 0.4
    recipe.write_text(yaml.safe_dump(doc))
    field = f"viper: {recipe}: requirements.probability_threshold: must be > 0.5"
    assert main(["check", str(recipe)]) == 2
    assert field in capsys.readouterr().err
    # viper run stops at the recipe, before planning
    assert main(["run", str(recipe), "--cell", str(SIM), "--parts", "1", "--db", str(tmp_path / "r.db")]) == 2
    out, err = capsys.readouterr()
    assert field in err and "planning" not in err and not (tmp_path / "r.db").exists()


def test_a_misspelt_optimizer_is_refused_not_replaced(tmp_path, capsys):
    recipe = small_recipe(tmp_path)
    with pytest.raises(SystemExit) as ei:            # argparse: exit 2, the choices listed
        main(["run", str(recipe), "--optimizer", "defualt", "--parts", "1", "--db", str(tmp_path / "r.db")])
    assert ei.value.code == 2 and "invalid choice: 'defualt'" in capsys.readouterr().err
    doc = yaml.safe_load(recipe.read_text())
    doc.setdefault("planner", {})["optimizer"] = "defualt"
    recipe.write_text(yaml.safe_dump(doc))
    assert main(["run", str(recipe), "--parts", "1", "--db", str(tmp_path / "r.db")]) == 2
    err = capsys.readouterr().err
    assert f"viper: {recipe}: planner.optimizer: " in err and "did you mean 'default'?" in err
    assert not (tmp_path / "r.db").exists()


def test_viper_check_makes_the_checks_viper_run_makes(tmp_path, planned, capsys):
    recipe, doc = planned
    good = tmp_path / "plan.yaml"
    good.write_text(yaml.safe_dump(doc, sort_keys=False))
    capsys.readouterr()
    assert main(["check", str(recipe), "--cell", str(SIM), "--plan", str(good)]) == 0
    assert f"{good}: ok" in capsys.readouterr().out
    doc = yaml.safe_load(yaml.safe_dump(doc))
    doc["settings"][0]["focus_counts"] = 99999
    doc["plan_digest"] = content_digest(doc)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(doc, sort_keys=False))
    assert main(["check", str(recipe), "--cell", str(SIM), "--plan", str(bad)]) == 2
    assert f"viper: {bad}: settings[0].focus_counts: 99999 outside the lens" in capsys.readouterr().err


def test_viper_check_lists_every_bad_setting_of_a_plan(tmp_path, planned, capsys):
    recipe, doc = planned
    doc = yaml.safe_load(yaml.safe_dump(doc))
    if len(doc["settings"]) == 1:       # one setting covers this recipe: give the plan a second one
        doc["settings"].append(dict(copy.deepcopy(doc["settings"][0]), index=1))
    doc["settings"][0]["focus_counts"] = 1.5
    doc["settings"][-1]["aperture_step"] = -3
    doc["plan_digest"] = content_digest(doc)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(doc, sort_keys=False))
    capsys.readouterr()
    assert main(["check", str(recipe), "--cell", str(SIM), "--plan", str(bad)]) == 2
    err = capsys.readouterr().err
    n = len(doc["settings"]) - 1
    assert f"viper: {bad}: settings[0].focus_counts: " in err and f"viper: {bad}: settings[{n}].aperture_step: " in err
    assert "2 problem(s) found" in err


@pytest.fixture(scope="module")
def planned_now(tmp_path_factory):
    """What `viper run` plans for the small recipe when it is given no --plan (same call)."""
    from controller.cli.plan import load_cell
    from controller.recipe import load_recipe
    from planner.coverage import plan_recipe

    recipe = small_recipe(tmp_path_factory.mktemp("now"))
    r = load_recipe(recipe)
    kin, tables = load_cell(str(SIM))
    return recipe, plan_recipe(r, cell=kin, optimizer=r.planner.optimizer, lens_tables=tables)


def _run_planning_now(tmp_path, monkeypatch, capsys, planned_plan, recipe):
    """`viper run` without --plan, planning returning ``planned_plan``; the plan file it writes
    is poisoned the moment it is written and Plan.load fails the test: the run must use the
    plan in memory. -> (exit code, stdout, stderr, the file's text as written, its path)."""
    from controller import plan_model
    from planner import coverage, plan as planner_plan

    written = {}
    real_dump = planner_plan.PlanBuilder.dump

    def dump_then_poison(self, path):
        real_dump(self, path)
        written[str(path)] = Path(path).read_text()
        Path(path).write_text("settings: [unclosed\n")          # a re-read would be a YAML error

    def no_load(cls, *a, **k):
        raise AssertionError(f"viper run read a plan file back: {a}")

    monkeypatch.setattr(coverage, "plan_recipe", lambda *a, **k: copy.deepcopy(planned_plan))
    monkeypatch.setattr(planner_plan.PlanBuilder, "dump", dump_then_poison)
    monkeypatch.setattr(plan_model.Plan, "load", classmethod(no_load))
    db = tmp_path / "out" / "r.db"
    code = main(["run", str(recipe), "--cell", str(SIM), "--parts", "1", "--db", str(db)])
    out, err = capsys.readouterr()
    names = [p for p in written if Path(p).name.startswith("plan-")]
    path = names[0] if names else str(db.with_name("plan.yaml"))
    return code, out, err, written.get(path), path


def test_viper_run_planning_now_hands_the_plan_on_in_memory(tmp_path, monkeypatch, planned_now, capsys):
    import sqlite3

    recipe, planned_plan = planned_now
    code, out, err, text, path = _run_planning_now(tmp_path, monkeypatch, capsys, planned_plan, recipe)
    assert code in (0, 1) and "running 1 part(s)" in out and "Traceback" not in err, err
    assert text is not None, "the plan file for the record was not written"
    digest = yaml.safe_load(text)["plan_digest"]
    assert digest == planned_plan.to_dict()["plan_digest"]
    rows = sqlite3.connect(Path(path).with_name("r.db")).execute("SELECT plan_digest FROM parts").fetchall()
    assert rows == [(digest,)]          # the part records the digest of the file written for the record


@pytest.mark.parametrize("edit, field, words", [
    (lambda p: p.entities.__setitem__(0, dataclasses.replace(p.entities[0], tolerance_mm=25.0)),
     "entities.{e0}.tolerance_mm", "differs from the recipe's"),
    (lambda p: setattr(p.settings[0], "focus_counts", 99999), "settings[0].focus_counts", "outside the lens"),
    (lambda p: setattr(p, "recipe_digest", "sha256:" + "0" * 64), "recipe_digest", "plan was made for recipe"),
], ids=["tolerance", "focus_counts", "recipe_digest"])
def test_the_gate_checks_the_plan_in_memory_before_motion(tmp_path, monkeypatch, planned_now, capsys, edit, field,
                                                          words):
    recipe, planned_plan = planned_now
    bad = copy.deepcopy(planned_plan)
    edit(bad)
    code, out, err, text, path = _run_planning_now(tmp_path, monkeypatch, capsys, bad, recipe)
    field = field.format(e0=bad.entities[0].name)
    assert code == 2 and f"viper: {path}: {field}: " in err and words in err, err
    assert "running" not in out and "Traceback" not in err


def test_viper_run_never_overwrites_the_plan_file_it_writes_beside_the_store(tmp_path, monkeypatch, planned_now,
                                                                            capsys):
    """Two runs planning two different plans into one folder leave two files, named by the
    recipe and the plan's content, and each run says on stderr where it wrote its plan."""
    recipe, planned_plan = planned_now
    other = copy.deepcopy(planned_plan)
    other.entities[0] = dataclasses.replace(other.entities[0], tolerance_mm=25.0)   # another plan (refused later)
    _, _, err1, text1, path1 = _run_planning_now(tmp_path, monkeypatch, capsys, planned_plan, recipe)
    _, _, err2, text2, path2 = _run_planning_now(tmp_path, monkeypatch, capsys, other, recipe)
    assert path1 != path2 and Path(path1).is_file() and Path(path2).is_file()
    assert Path(path1).parent == Path(path2).parent and not (Path(path1).parent / "plan.yaml").exists()
    for path, err, plan in ((path1, err1, planned_plan), (path2, err2, other)):
        hex12 = plan.to_dict()["plan_digest"].removeprefix("sha256:")[:12]
        assert Path(path).name == f"plan-{plan.recipe_name}-{hex12}.yaml"
        assert all(c in "0123456789abcdef" for c in hex12) and len(hex12) == 12
        assert f"-> {path}" in err


def _no_planning(monkeypatch):
    from planner import coverage

    def plan_recipe(*a, **k):
        raise AssertionError("viper run planned for a recipe its cell cannot run")
    monkeypatch.setattr(coverage, "plan_recipe", plan_recipe)


def test_a_structured_light_recipe_is_refused_before_planning(tmp_path, monkeypatch, capsys):
    """config/recipes/shiny_part.yaml is a laser-line (structured-light) example: `viper run`
    refuses it with the reason before planning, opening the store or moving anything."""
    _no_planning(monkeypatch)
    recipe = ROOT / "config" / "recipes" / "shiny_part.yaml"
    db = tmp_path / "r.db"
    code = main(["run", str(recipe), "--cell", str(SIM), "--parts", "1", "--db", str(db)])
    out, err = capsys.readouterr()
    assert code == 2 and f"viper: {recipe.resolve()}: structured_light: a structured-light recipe" in err, err
    assert "--sensor structured-light" in err and "planning" not in err and "Traceback" not in err
    assert "running" not in out and not db.exists()


def test_a_recipe_for_another_camera_is_refused_before_planning(tmp_path, monkeypatch, capsys):
    """A real camera that is not the recipe's sensor: refused naming the cell's field, before planning."""
    _no_planning(monkeypatch)
    recipe = small_recipe(tmp_path)
    doc = yaml.safe_load(SIM.read_text())
    doc["camera"].update(backend="opencv", source=0)           # a real camera: 512 x 480 px, not the recipe's
    cell = tmp_path / "real.yaml"
    cell.write_text(yaml.safe_dump(doc))
    db = tmp_path / "r.db"
    code = main(["run", str(recipe), "--cell", str(cell), "--parts", "1", "--db", str(db)])
    err = capsys.readouterr().err
    assert code == 2 and f"viper: {cell}: camera.intrinsics.width_px: " in err and "another camera" in err, err
    assert "planning" not in err and not db.exists()
