"""The recipe's structured_light: section and `viper setup` at the command line."""
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from controller.cli import setup as cmd_setup
from drivers.errors import ConfigError
from planner.structured_light import config as slc

ROOT = Path(__file__).resolve().parents[2]
RECIPE = ROOT / "config" / "recipes" / "shiny_part.yaml"
MESH = ROOT / "config" / "parts" / "shiny_ridge.stl"


def _recipe(tmp_path, edit=None, name="r.yaml"):
    data = yaml.safe_load(RECIPE.read_text())
    data["part"]["mesh"] = str(MESH)
    data["structured_light"]["refine"]["perturbations"] = 1
    if edit:
        edit(data)
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def test_example_recipe_loads():
    cfg = slc.load(RECIPE)
    assert cfg.faces.shape[0] == 8032
    assert cfg.selected.sum() == 3840                  # the top only (walls and bottom excluded)
    assert set(np.unique(cfg.kd[cfg.selected])) == {0.05, 1.0}
    assert cfg.camera_names == ("right", "left")
    assert cfg.existing.standoff == 600.0
    np.testing.assert_allclose(np.degrees(cfg.existing.angles()), [70.0, -90.0, 0.0], atol=1e-9)


@pytest.mark.parametrize("edit,field,reason", [
    (lambda d: d.pop("structured_light"), "structured_light", "required"),
    (lambda d: d["structured_light"]["diffuse"]["regions"][0].update(kd=0), "regions[0] (polished_crest).kd",
     "must be > 0, got 0"),
    (lambda d: d["structured_light"]["diffuse"]["regions"][0].update(kd=1.5), "regions[0] (polished_crest).kd",
     "<= 1"),
    (lambda d: d["structured_light"]["diffuse"].update(default=2), "diffuse.default", "<= 1"),
    (lambda d: d["structured_light"]["sensor"].update(focus=3), "sensor.focus", "unknown key"),
    (lambda d: d["structured_light"]["sensor"].update(camera=[]), "sensor.camera",
     "unknown key (did you mean 'cameras'?)"),
    (lambda d: d["structured_light"]["sensor"]["cameras"][1].pop("baseline_mm"),
     "cameras[1] (left).baseline_mm", "missing"),
    (lambda d: d["structured_light"]["surfaces"].update(axis=[0, 0, 0]), "surfaces.axis", "zero"),
    (lambda d: d["structured_light"]["surfaces"].update(axis=[1, 1, 0], half_angle_deg=1),
     "structured_light.surfaces", "no face"),
    (lambda d: d["structured_light"]["surfaces"].update(select="faces", faces=[0, 99999]),
     "surfaces.faces[1]", "out of range"),
    (lambda d: d["part"].update(mesh="nope.stl"), "part.mesh", "no such file"),
    (lambda d: d["part"].update(mesh="part.step"), "part.mesh", "unsupported"),
    (lambda d: d["structured_light"]["existing"].update(elevation_deg=95), "existing.elevation_deg", "<= 90"),
    (lambda d: d["structured_light"]["grid"].update(step_deg=0.01), "structured_light.grid", "too many"),
])
def test_bad_sections_name_file_field_and_reason(tmp_path, edit, field, reason):
    p = _recipe(tmp_path, edit)
    with pytest.raises(ConfigError) as ei:
        slc.load(p)
    assert ei.value.file == str(p)
    assert field in ei.value.field
    assert reason in ei.value.reason


def test_bad_yaml_and_missing_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("part: [unclosed\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        slc.load(p)
    with pytest.raises(ConfigError, match="not found"):
        slc.load(tmp_path / "missing.yaml")


def test_cli_table_json_and_picture(tmp_path, capsys):
    p = _recipe(tmp_path)
    png = tmp_path / "gm.png"
    assert cmd_setup.main(["setup", str(p), "--sensor", "structured-light", "--json", "-o", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["setup"] for r in out["setups"]] == ["existing", "near-optimal", "free-optimal",
                                                   "constrained-optimal"]
    assert out["hull"]["independent_check_agrees"] is True
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert cmd_setup.main(["setup", str(p), "--sensor", "structured-light"]) == 0
    text = capsys.readouterr().out
    for label in ("Elevation", "Azimuth", "Twist", "Dynamic range", "Sensitivity", "Camera 1 angle",
                  "Camera 2 angle", "Laser angle", "Delta DOF", "% Magnification"):
        assert label in text


def test_cli_antipodal_selection_is_a_clear_error(tmp_path, capsys):
    # selecting every face includes the top and the bottom: antipodal normals
    p = _recipe(tmp_path, lambda d: d["structured_light"].update(surfaces={"select": "all"}))
    assert cmd_setup.main(["setup", str(p), "--sensor", "structured-light"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("viper: ") and "antipodal normals" in err and "structured_light.surfaces" in err
    assert "Traceback" not in err


def test_cli_bad_recipe_and_unwritable_picture(tmp_path, capsys):
    p = _recipe(tmp_path, lambda d: d["structured_light"]["sensor"].update(standoff_mm=-1))
    assert cmd_setup.main(["setup", str(p), "--sensor", "structured-light"]) == 2
    assert "sensor.standoff_mm" in capsys.readouterr().err
    good = _recipe(tmp_path, name="g.yaml")
    assert cmd_setup.main(["setup", str(good), "--sensor", "structured-light", "-o",
                           str(tmp_path / "no" / "dir" / "x.png")]) == 1
    assert "cannot write" in capsys.readouterr().err


def test_example_is_also_a_valid_full_recipe():
    from controller.recipe import load_recipe

    r = load_recipe(RECIPE)
    assert r.mesh_path == str(MESH) and "structured_light" in r.extra


def test_viper_check_checks_the_structured_light_section(tmp_path, capsys):
    import shutil

    from controller.cli.main import main

    (tmp_path / "config" / "parts").mkdir(parents=True)
    (tmp_path / "config" / "recipes").mkdir()
    shutil.copy(MESH, tmp_path / "config" / "parts")
    data = yaml.safe_load(RECIPE.read_text())
    ok = tmp_path / "config" / "recipes" / "ok.yaml"
    ok.write_text(yaml.safe_dump(data))
    assert main(["check", str(ok)]) == 0
    data["structured_light"]["sensor"]["standof_mm"] = 400
    p = tmp_path / "config" / "recipes" / "r.yaml"
    p.write_text(yaml.safe_dump(data))
    assert main(["check", str(p)]) == 2
    err = capsys.readouterr().err
    assert f"viper: {p}: structured_light.sensor.standof_mm: unknown key (did you mean 'standoff_mm'?)" in err


def test_every_problem_of_the_section_in_one_pass(tmp_path, capsys):
    """check lists every problem, the mesh's too (faces out of range); load raises the first;
    `viper check` prints them all. Misspelt keys and choices get a did-you-mean."""
    from controller.cli.main import main

    def edit(d):
        sl = d["structured_light"]
        sl["surfaces"] = {"select": "faces", "faces": [0, 99999, 100000]}
        sl["sensor"]["standof_mm"] = sl["sensor"].pop("standoff_mm")
        sl["sensor"]["cameras"][1]["baseline_mm"] = -5
        sl["existing"]["elevation_deg"] = 95
        sl["refine"]["seed"] = 1.5
    p = _recipe(tmp_path, edit)
    cfg, errors = slc.check(p)
    assert cfg is None and all(e.file == str(p) for e in errors)
    assert [(e.field, e.reason) for e in errors] == [
        ("structured_light.sensor.standof_mm", "unknown key (did you mean 'standoff_mm'?) (allowed: cameras, "
         "depth_of_field_mm, k_c, max_magnification_error_pct, min_sensitivity, min_triangulation_deg, standoff_mm)"),
        ("structured_light.sensor.standoff_mm", "missing"),
        ("structured_light.sensor.cameras[1] (left).baseline_mm", "must be > 0, got -5"),
        ("structured_light.existing.elevation_deg", "must be <= 90, got 95"),
        ("structured_light.refine.seed", "must be an integer, got 1.5"),
    ]
    with pytest.raises(ConfigError, match="standof_mm: unknown key"):
        slc.load(p)
    # the rules that need the mesh, all of them, once the section itself is valid
    p = _recipe(tmp_path, lambda d: d["structured_light"].update(
        surfaces={"select": "faces", "faces": [0, 99999, 100000]}))
    _, errors = slc.check(p)
    assert [(e.field, e.reason) for e in errors] == [
        ("structured_light.surfaces.faces[1]", "face 99999 out of range 0..8031"),
        ("structured_light.surfaces.faces[2]", "face 100000 out of range 0..8031")]
    p = _recipe(tmp_path, lambda d: d["structured_light"]["surfaces"].update(select="normal_cne"))
    _, errors = slc.check(p)
    assert [(e.field, e.reason) for e in errors] == [
        ("structured_light.surfaces.select",
         "must be one of all, normal_cone, faces, got 'normal_cne' (did you mean 'normal_cone'?)")]
    import shutil
    (tmp_path / "config" / "parts").mkdir(parents=True)           # viper check: the mesh in the config tree
    (tmp_path / "config" / "recipes").mkdir()
    shutil.copy(MESH, tmp_path / "config" / "parts")
    data = yaml.safe_load(RECIPE.read_text())
    edit(data)
    p = tmp_path / "config" / "recipes" / "r.yaml"
    p.write_text(yaml.safe_dump(data))
    capsys.readouterr()
    assert main(["check", str(p)]) == 2
    err = capsys.readouterr().err
    assert "structured_light.existing.elevation_deg: must be <= 90" in err and "standof_mm: unknown key" in err
    assert "5 problem(s) found" in err
