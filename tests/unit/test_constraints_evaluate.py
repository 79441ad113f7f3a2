"""evaluate_constraints (what ``viper evaluate`` prints) and ``viper view`` on the shipped recipes."""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest

from controller.cli import view as cmd_view
from controller.recipe import load_recipe
from planner.constraints import all_margins, evaluate_constraints
from planner.geometry import invert, seed_pose_from_cam_T_world
from planner.mesh import mesh_from_recipe
from planner.visibility import VisibilityModel

ROOT = Path(__file__).resolve().parents[2]
RECIPES = ROOT / "config" / "recipes"
LENS = {"focus": [[0, 150.0], [500, 200.0], [1200, 300.0], [2000, 600.0], [2600, 1500.0], [3000, math.inf]],
        "aperture": [[0, 1.4], [56, 16.0]]}


@pytest.fixture(scope="module")
def pocket():
    return load_recipe(RECIPES / "pocket_block.yaml")


def test_both_recipes_load_with_entities_on_their_meshes():
    for name, k in (("pocket_block", 10), ("stepped_block", 7)):
        r = load_recipe(RECIPES / f"{name}.yaml")
        assert len(r.entities) == k
        pm = mesh_from_recipe(r)
        A, B = r.endpoints
        VisibilityModel(pm, A, B, [e.name for e in r.entities])      # raises if any is off the mesh


def test_evaluate_constraints_matches_all_margins(pocket):
    T = cmd_view.look_at([200, 150, 1100], [200, 150, 100], up=(0, 1, 0))
    out = evaluate_constraints(T, pocket, lens_table=LENS)
    json.dumps(out, allow_nan=False)                                # JSON-ready
    names = [e.name for e in pocket.entities]
    A, B = pocket.endpoints
    vm = VisibilityModel(mesh_from_recipe(pocket), A, B, names)
    m = all_margins(T, A, B, pocket.camera, 1.0, visibility_model=vm, visibility="both")
    cons = out["constraints"]
    assert set(cons) >= {"resolution", "focus_near", "focus_far", "fov_cone", "sensor", "visible",
                         "visibility", "satisfied"}
    for j, n in enumerate(names):
        assert cons["resolution"][n] == pytest.approx(m["resolution"][0, j])
        assert cons["sensor"][n] == pytest.approx(m["sensor"][0, j])
        assert cons["visible"][n] == bool(m["visible"][0, j])
    assert cons["focus_near"] == pytest.approx(m["focus_near"][0])
    assert cons["satisfied"] == bool(m["satisfied"][0])
    # straight above the pocket: its floor edges are seen, the outer vertical edge is not
    assert cons["visible"]["floor_front"] and cons["visible"]["floor_back"]
    assert not cons["visible"]["height"] and not cons["satisfied"]
    assert out["constraint_satisfied"]["visible"] is False
    lens = out["lens"]
    for key in ("focus_distance_mm", "image_distance_mm", "f_number", "focus_counts", "aperture_setting"):
        assert lens[key] is not None
    assert lens["f_number"] >= out["optics"]["f_number_min"] - 1e-9
    assert lens["near_slack_mm"] >= 0 and lens["far_slack_mm"] >= 0


def test_evaluate_constraints_without_lens_table_or_mesh(pocket):
    from dataclasses import replace
    r = replace(pocket, mesh_path=None)
    T = cmd_view.look_at([200, 150, 1100], [200, 150, 100], up=(0, 1, 0))
    out = evaluate_constraints(T, r)
    assert "visible" not in out["constraints"]
    assert out["lens"]["focus_counts"] is None and out["lens"]["aperture_setting"] is None
    assert out["lens"]["image_distance_mm"] == pytest.approx(out["optics"]["d_optimal_mm"])


def _cli(argv):
    p = argparse.ArgumentParser(prog="viper")
    cmd_view.register(p.add_subparsers())
    a = p.parse_args(argv)
    return a.func(a)


def test_view_writes_a_png_for_each_convention(tmp_path, pocket):
    from planner.geometry import pose6_from_matrix
    T = cmd_view.look_at([500, -700, 900], [200, 150, 100])
    seed = seed_pose_from_cam_T_world(T, pocket.camera.d)
    # the three conventions of ``viper evaluate`` give the same cam_T_part
    tvec_rvec = pose6_from_matrix(T)                 # cam_T_part as solvePnP returns it
    base_T_tcp = pose6_from_matrix(invert(T))        # no cell: identity hand-eye and fixture
    for conv, vals in (("seed", seed), ("opencv", tvec_rvec), ("ur", base_T_tcp)):
        args = argparse.Namespace(pose=[",".join(repr(float(v)) for v in vals)], convention=conv, look_at=None,
                                  look_from=None, cell=None)
        np.testing.assert_allclose(cmd_view.cam_T_part_of(args, pocket), T, atol=1e-8)
    out = tmp_path / "view.png"
    assert _cli(["view", str(RECIPES / "pocket_block.yaml"), "--pose", *(repr(float(v)) for v in seed), "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000
    out2 = tmp_path / "v2.png"
    assert _cli(["view", str(RECIPES / "stepped_block.yaml"), "--look-at", "700", "-500", "600", "150", "100",
                 "75", "--entities", "e3,e2", "-o", str(out2)]) == 0
    assert out2.exists()
    out3 = tmp_path / "v3.png"
    assert _cli(["view", str(RECIPES / "stepped_block.yaml"), "--look-from", "700,-500,600", "-o", str(out3)]) == 0
    assert out3.exists()


def test_view_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    assert _cli(["view", str(bad), "--look-at", "0", "0", "1", "0", "0", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("viper: ") and "Traceback" not in err
    assert _cli(["view", str(RECIPES / "pocket_block.yaml"), "--look-at", "0", "0", "1", "0", "0", "0",
                 "--entities", "nope", "-o", str(tmp_path / "x.png")]) == 2
    assert "unknown nope" in capsys.readouterr().err


def test_lens_out_of_reach_is_reported_not_raised(pocket):
    T = cmd_view.look_at([200, 150, 1100], [200, 150, 100], up=(0, 1, 0))
    short = {"focus": [[0, 150.0], [1000, 400.0]], "aperture": LENS["aperture"]}
    out = evaluate_constraints(T, pocket, lens_table=short)
    assert "outside the calibrated range" in out["lens"]["error"]
    assert out["lens"]["focus_counts"] is None
    from planner.lens_calibration import LensTableError
    with pytest.raises(LensTableError, match=r"focus\[1\]"):
        evaluate_constraints(T, pocket, lens_table={"focus": [[0, 150.0], [0, 400.0]], "aperture": LENS["aperture"]})


def test_fixed_focus_recipe_uses_the_camera_image_distance(pocket):
    from dataclasses import replace
    cam = replace(pocket.camera, image_distance_mm=16.2)
    r = replace(pocket, camera=cam)
    T = cmd_view.look_at([200, 150, 1100], [200, 150, 100], up=(0, 1, 0))
    out = evaluate_constraints(T, r)
    A, B = r.endpoints
    m = all_margins(T, A, B, cam, 1.0, image_distance="camera")
    assert out["constraints"]["sensor"]["top_front"] == pytest.approx(m["sensor"][0, 7])
    assert out["constraints"]["focus_near"] == pytest.approx(m["focus_near"][0])


def test_lens_table_from_the_cell_config_objects(pocket):
    from types import SimpleNamespace
    from planner.constraints import lens_tables_of
    from common.lens_table import LensTable
    cal = LensTable.from_tables([[0, 150.0], [3000, 5000.0]], [[0, 1.4], [56, 16.0]])
    cell = SimpleNamespace(lens=SimpleNamespace(calibration=cal))
    want = cal.as_tables()
    for obj in (want, cal, cell.lens, cell, {"calibration": want}):
        assert lens_tables_of(obj) == want
    assert lens_tables_of(None) is None
    with pytest.raises(ValueError, match="lens_table"):
        lens_tables_of(42)
    T = cmd_view.look_at([200, 150, 1100], [200, 150, 100], up=(0, 1, 0))
    out = evaluate_constraints(T, pocket, lens_table=cell)
    assert isinstance(out["lens"]["focus_counts"], int)
