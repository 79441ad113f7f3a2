"""`viper evaluate`, `viper curve` and `viper check` as a user runs them."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from controller.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
RECIPE = str(ROOT / "config" / "recipes" / "pocket_block.yaml")


def test_evaluate_json_has_the_documented_keys(capsys):
    assert main(["evaluate", RECIPE, "--look-from", "200,150,900", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"entities", "total_mse_mm2"} <= set(out)
    e = out["entities"][0]
    assert {"name", "image_length_mm", "dl_sensor_mm", "mean_mm", "mse_mm2", "probability", "meets_threshold"} <= set(e)
    assert 0.0 <= e["probability"] <= 1.0
    # the optics the printed lens setting comes from: the largest aperture and its f-number
    opt = out["optics"]
    assert opt["a_max_mm"] > 0 and opt["f_number"] == out["lens"]["f_number"]


def test_evaluate_table_and_seed_convention(capsys):
    assert main(["evaluate", RECIPE, "--pose", "200,150,1100,0,3.14159,0", "--convention", "seed"]) == 0
    out = capsys.readouterr().out
    assert "total MSE" in out and "floor_front" in out


def test_evaluate_montecarlo_reports_a_confidence_interval(capsys):
    assert main(["evaluate", RECIPE, "--look-from", "200,150,900", "--model", "montecarlo", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    e = out["entities"][0]
    lo, hi = e["probability_ci95"]
    assert lo <= e["probability"] <= hi
    # six entities are off the sensor here (lost 1): no total MSE (EntityErrors.total_mse_mm2)
    assert sum(x["p_lost"] == 1.0 for x in out["entities"]) == 6 and out["total_mse_mm2"] is None
    # the Monte Carlo reports the set's total MSE like every model (issue 19: it was null) where
    # every entity is on the sensor
    assert main(["evaluate", RECIPE, "--look-from", "100,100,1200", "--model", "montecarlo", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert all(x["p_lost"] < 0.01 for x in out["entities"])
    assert out["total_mse_mm2"] is not None and 0 < out["total_mse_mm2"] < 1


@pytest.mark.parametrize("model", ["default", "paper"])
def test_nothing_measurable_gives_no_total_mse_not_zero(model):
    """A pose that sees nothing (looking away from the part): total MSE null (JSON) / n/a, never
    0.0, which a total-MSE objective would take for a perfect pose (issue 19)."""
    from controller.cli.main import evaluate_pose
    from controller.recipe import load_recipe
    from planner.geometry import cam_T_world_look_at
    out = evaluate_pose(load_recipe(RECIPE), cam_T_world_look_at([200.0, 150.0, 900.0], [200.0, 150.0, 2000.0]), model)
    assert not any(e["measurable"] for e in out["entities"])
    assert out["total_mse_mm2"] is None


@pytest.mark.parametrize("argv,needle", [
    (["evaluate", RECIPE, "--pose", "1,2,3"], "expected 6"),
    (["evaluate", RECIPE], "give --pose"),
    (["evaluate", "/nonexistent.yaml", "--look-from", "0,0,900"], "not found"),
    (["evaluate", RECIPE, "--pose", "150,100,700,0,0,0", "--look-from", "1,2,3"], "not both"),
])
def test_bad_arguments_give_a_clear_error_and_no_traceback(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("viper: ") and needle in err and "Traceback" not in err


def test_check_lists_problems(tmp_path, capsys):
    bad = tmp_path / "config" / "bad.yaml"
    bad.parent.mkdir()
    bad.write_text("name: x\nrequirements: {basis: relative, accuracy: 1.5, probability_threshold: 0.95}\n")
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "requirements.accuracy" in err and "camera" in err
    assert main(["check", RECIPE]) == 0


def test_curve_writes_a_png(tmp_path):
    out = tmp_path / "curve.png"
    assert main(["curve", RECIPE, "--look-from", "200,150,900", "-o", str(out), "--samples", "20000"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_console_script_runs():
    exe = Path(sys.executable).with_name("viper")
    r = subprocess.run([str(exe), "evaluate", RECIPE, "--look-from", "200,150,900"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "verdict" in r.stdout


def test_evaluate_verdict_weighs_every_constraint(capsys):
    """An occluded, out-of-focus pose is never 'every entity meets the threshold' (the old verdict
    looked only at P): from below the table the part hides every edge."""
    assert main(["evaluate", RECIPE, "--look-from", "200,150,-900", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["all_constraints_met"] is False and out["verdict_ok"] is False
    assert main(["evaluate", RECIPE, "--look-from", "200,150,-900"]) == 0
    assert "some constraint is not met" in capsys.readouterr().out


def test_internal_error_has_its_own_exit_code(monkeypatch, capsys):
    """A bug is exit 4 (not 3, which is viper plan's 'incomplete plan'), with a crash log."""
    import controller.cli.main as m

    def boom(*a, **k):
        raise RuntimeError("planted bug")
    monkeypatch.setattr(m, "evaluate_pose", boom)
    assert main(["evaluate", RECIPE, "--look-from", "200,150,900"]) == m.EXIT_INTERNAL == 4
    err = capsys.readouterr().err
    assert "internal error" in err and "planted bug" in err and "Traceback" not in err


def test_negative_numbers_are_values(capsys):
    """`--pose -1,...` and `--look-from -200,...` are values, not options."""
    assert main(["evaluate", RECIPE, "--look-from", "-200,-150,900", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["entities"]


def test_pose_has_one_form_everywhere(capsys):
    """--pose takes six numbers comma- or space-separated, negative ones too, in evaluate as in view."""
    assert main(["evaluate", RECIPE, "--pose", "200,150,1100,0,3.14159,0", "--json"]) == 0
    a = json.loads(capsys.readouterr().out)["pose"]
    assert main(["evaluate", RECIPE, "--pose", "200", "150", "1100", "0", "3.14159", "0", "--json"]) == 0
    b = json.loads(capsys.readouterr().out)["pose"]
    assert a == b
    assert main(["evaluate", RECIPE, "--pose", "-200,150,1100,0,3.14159,0", "--json"]) == 0
    assert main(["evaluate", RECIPE, "--pose", "-200", "150", "1100", "0", "3.14159", "0", "--json"]) == 0


def test_entities_behind_the_camera_are_not_visible():
    """The visible column is "in front of the camera and unoccluded": a camera above the part
    looking up, away from it, sees nothing (the sight lines alone are clear)."""
    from controller.recipe import load_recipe
    from planner.constraints import evaluate_constraints
    from planner.geometry import cam_T_world_look_at

    recipe = load_recipe(RECIPE)
    away = cam_T_world_look_at([200.0, 150.0, 900.0], [200.0, 150.0, 2000.0])
    cons = evaluate_constraints(away, recipe)["constraints"]
    assert not any(cons["visible"].values()) and cons["satisfied"] is False
    toward = cam_T_world_look_at([200.0, 150.0, 900.0], [200.0, 150.0, 100.0])
    vis = evaluate_constraints(toward, recipe)["constraints"]["visible"]
    assert vis["floor_front"] and vis["top_front"]


def _stop_down_recipe(tmp_path) -> str:
    """The pocket recipe with ``planner.stop_down: true``, beside a copy of its mesh."""
    import shutil

    import yaml
    raw = yaml.safe_load(Path(RECIPE).read_text())
    raw.setdefault("planner", {})["stop_down"] = True
    root = tmp_path / "config"          # mesh paths resolve inside the nearest config/ folder
    (root / "recipes").mkdir(parents=True)
    (root / "parts").mkdir()
    shutil.copy(ROOT / "config" / "parts" / "pocket_block.stl", root / "parts")
    p = root / "recipes" / "pocket_stop_down.yaml"
    p.write_text(yaml.safe_dump(raw))
    return str(p)


def test_a_pose_whose_depth_range_needs_a_smaller_aperture_says_so(capsys, tmp_path):
    """Focus is checked at the stop evaluate prints (issue 19). By default (and without a lens
    table) the lens stays at the recipe's f/8: the depth range needs f/28.3, focus fails and the
    output says why, also with the cell's lens. With the recipe's planner.stop_down and the sim
    cell's lens it is stopped down to f/29.1, its first stop past f / a_max (seed 002 eq. 12):
    focus holds there, and --json gives a_max, the stop and the reason."""
    cell = str(ROOT / "config" / "cells" / "sim.yaml")
    for extra in ([], ["--cell", cell]):
        assert main(["evaluate", RECIPE, "--look-from=200,800,200.2", "--json", *extra]) == 0
        d = json.loads(capsys.readouterr().out)
        stop = d["optics"]["stop"]
        assert d["lens"]["f_number"] == stop["f_number"] == 8.0 and d["constraints"]["focus_far"] > 0
        assert stop["in_focus"] is False and stop["f_number_needed"] == pytest.approx(28.3, abs=0.05)
        assert not stop["stopped_down"] and stop["lens_stops"] is None
        assert d["lens"]["focus_counts"] is None and ("error" in d["lens"]) == bool(extra)   # no command
    assert main(["evaluate", RECIPE, "--look-from=200,800,200.2", "--cell", cell]) == 0
    assert "beyond the recipe's f/8: out of focus at the recipe's stop" in capsys.readouterr().out
    recipe = _stop_down_recipe(tmp_path)
    assert main(["evaluate", recipe, "--look-from=200,800,200.2", "--cell", cell, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    stop = d["optics"]["stop"]
    assert stop["stopped_down"] and stop["in_focus"] and stop["a_max_mm"] == d["optics"]["a_max_mm"] > 0
    assert stop["f_number"] == d["optics"]["f_number"] == d["lens"]["f_number"] == pytest.approx(29.14, abs=0.01)
    assert 16.0 / stop["a_max_mm"] <= stop["f_number"]
    assert d["constraints"]["focus_near"] <= 0 and d["constraints"]["focus_far"] <= 0
    assert main(["evaluate", recipe, "--look-from=200,800,200.2", "--cell", cell]) == 0
    assert "stopped down from the recipe's f/8 to f/29.1" in capsys.readouterr().out


def test_evaluate_takes_the_edge_model_at_the_printed_stop(capsys, tmp_path):
    """The edge model's sd behind P is the one at the lens setting evaluate prints: at the stop the
    sim lens is stopped down to (less light at the cell's fixed exposure) the localisation term is
    larger than the same pose's at the recipe's f/8 (equal only where the sd is capped)."""
    cell = str(ROOT / "config" / "cells" / "sim.yaml")
    recipe = _stop_down_recipe(tmp_path)
    got = {}
    for extra in ([], ["--cell", cell]):
        assert main(["evaluate", recipe, "--look-from=200,800,200.2", "--json", *extra]) == 0
        d = json.loads(capsys.readouterr().out)
        got[bool(extra)] = {e["name"]: e["budget"]["localisation"] for e in d["entities"] if "budget" in e}
    assert got[True] and set(got[True]) == set(got[False])
    assert all(got[True][n] >= got[False][n] for n in got[True])     # equal only where capped (no contrast)
    assert sum(got[True][n] > got[False][n] * 1.001 for n in got[True]) >= 5


def test_n_a_cells_keep_the_columns_apart(capsys):
    """A pose where nothing is measurable: the mean and MSE columns say n/a, each in its column."""
    assert main(["evaluate", RECIPE, "--pose", "150,100,700,0,0,0"]) == 0
    lines = capsys.readouterr().out.splitlines()
    row = lines[next(i for i, line in enumerate(lines) if line.startswith("---")) + 1]
    assert "n/an/a" not in row and row.split()[4:6] == ["n/a", "n/a"], row
