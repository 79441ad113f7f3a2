"""``viper calibrate robot`` on the simulated cell: the arm's repeatability and accuracy measured
through the camera against the sim arm's own error model (config/cells/sim.yaml robot_error:
random 0.01 mm / 3.3e-5 rad, per-pose systematic 0.049 mm / 9.4e-5 rad per axis, applied in the
camera frame), written into a recipe's robot_error, and the refusals."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from common.charuco import load_target
from common.transforms import matrix_from_pose6, pose6_from_matrix
from controller.calibrate.hand_eye_run import DEFAULT_FIXTURE_T_TARGET, PoseSpec, planned_poses
from controller.calibrate.robot_accuracy import differential
from controller.cli.main import main
from controller.recipe import load_recipe
from drivers.cell_config import load_cell_config

TARGET = "config/targets/charuco_9x7_10mm.yaml"
CELL = "config/cells/sim.yaml"


def _poses(tmp_path, shift=(0.0, 0.0, 0.0), name: str = "poses.yaml") -> str:
    cfg = load_cell_config(CELL)
    poses, _ = planned_poses(cfg, load_target(TARGET), matrix_from_pose6(DEFAULT_FIXTURE_T_TARGET),
                             PoseSpec(5, tilt_deg=12.0))
    rows = [(pose6_from_matrix(p) + np.r_[shift, 0, 0, 0]).tolist() for p in poses[1:]]    # the tilted ones
    (tmp_path / name).write_text(yaml.safe_dump({"poses": rows}))
    return str(tmp_path / name)


def test_the_differential_about_a_point_moves_only_the_translation():
    D = matrix_from_pose6([0.1, -0.2, 0.05, 1e-3, -2e-3, 5e-4])
    E = matrix_from_pose6([10, 20, 500, 0.1, 0.2, 0.3])
    p = np.array([5.0, -3.0, 500.0])
    a, b = differential(D @ E, E), differential(D @ E, E, p)
    assert np.allclose(a, [0.1, -0.2, 0.05, 1e-3, -2e-3, 5e-4])
    assert np.allclose(b[3:], a[3:])
    R = D[:3, :3]
    assert np.allclose(b[:3], (R @ p + D[:3, 3]) - p)          # the point's own displacement


def test_repeatability_and_accuracy_match_the_sim_arms_error_model(tmp_path, capsys):
    recipe = tmp_path / "recipe.yaml"
    (tmp_path / "stepped_block.stl").write_bytes(Path("config/parts/stepped_block.stl").read_bytes())
    recipe.write_text(open("config/recipes/stepped_block.yaml").read().replace("../parts/", ""))
    out = tmp_path / "ra.yaml"
    code = main(["calibrate", "robot", "--cell", CELL, "--target", TARGET, "--poses", _poses(tmp_path),
                 "--visits", "6", "-o", str(out), "--write-recipe", str(recipe)])
    assert code == 0, capsys.readouterr().err
    rec = yaml.safe_load(out.read_text())["robot_accuracy"]
    # predicted at the target (~500 mm in front of the camera): sideways the translation plus the
    # rotation's lever, along the axis the translation alone
    z = 500.0
    rnd = np.array([np.hypot(0.01, z * 3.3e-5)] * 2 + [0.01])
    tot = np.array([np.hypot(np.hypot(0.049, z * 9.4e-5), rnd[0])] * 2 + [np.hypot(0.049, 0.01)])
    got_rnd = np.sqrt(rec["robot_error"]["repeatability"]["translation_var_mm2"])
    got_tot = np.sqrt(rec["robot_error"]["translation_var_mm2"])
    assert np.all((got_rnd > 0.4 * rnd) & (got_rnd < 2.5 * rnd)), (got_rnd, rnd)
    assert np.all((got_tot > 0.4 * tot) & (got_tot < 2.5 * tot)), (got_tot, tot)
    assert len(rec["settings"]) == 4 and all(s["visits"] == 6 for s in rec["settings"])
    r = load_recipe(str(recipe))                              # the budget's variances are now the measured ones
    assert r.pose_error.translation_var_mm2 == pytest.approx(rec["robot_error"]["translation_var_mm2"])
    assert r.pose_error.rotation_var_rad2 == (1e-8, 1e-8, 1e-8)                     # kept


def test_a_target_not_in_view_and_too_few_visits_are_refused(tmp_path, capsys):
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(open("config/recipes/stepped_block.yaml").read())
    before = recipe.read_text()
    for extra, reason in ((["--poses", _poses(tmp_path, (0.0, 400.0, 0.0), "away.yaml")], "the target was not seen at any setting"),
                          (["--poses", _poses(tmp_path), "--visits", "2"], "need >= 3 visits")):
        out = tmp_path / "ra.yaml"
        code = main(["calibrate", "robot", "--cell", CELL, "--target", TARGET, "-o", str(out),
                     "--write-recipe", str(recipe), *extra])
        err = capsys.readouterr().err
        assert code == 2 and reason in err and "nothing written" in err, err
        assert not out.exists() and recipe.read_text() == before
