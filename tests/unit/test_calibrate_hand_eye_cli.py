"""``viper calibrate hand-eye`` on the simulated cell, through its drivers: the sim cell's true
hand-eye and fixture (camera.sim.true_tcp_T_cam / true_base_T_part, a few mm and degrees off the
config's nominal values) recovered within 3 sd of the calibration's own reported uncertainty,
written into the cell with its provenance, and each bad input refused with the reason and the
cell file left as it was. (20 seeds: benchmarks/hand_eye_calibration.py.)"""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from common.charuco import load_target
from common.transforms import matrix_from_pose6
from controller.calibrate.acquire import AcquisitionRefused, acquire
from controller.calibrate.hand_eye import local_deviation
from controller.cli.main import main
from drivers.cell_config import load_cell_config
from drivers.factory import build_cell
from sim.sim_camera import SimCamera
from sim.sim_cell import true_frames

TARGET = "config/targets/charuco_9x7_10mm.yaml"
# the sim cell's truth: the config's nominal tcp_T_cam [0, 0, 60, 0, 0, 0] and base_T_part
# [-130, -490, 0, 0, 0, 0] moved by a few mm and 0.6 to 1.7 degrees
TRUE_TCP_T_CAM = [1.5, -2.0, 63.0, 0.02, -0.015, 0.03]
TRUE_BASE_T_PART = [-132.5, -488.2, 1.0, 0.01, 0.012, -0.02]


def sim_cell_file(tmp_path, seed: int, name: str = "cell.yaml") -> str:
    text = open("config/cells/sim.yaml").read()
    text = text.replace("    seed: 7\n", f"    seed: {seed}\n    true_tcp_T_cam: {TRUE_TCP_T_CAM}\n"
                                          f"    true_base_T_part: {TRUE_BASE_T_PART}\n", 1)
    text = text.replace("  seed: 0\nobstacles", f"  seed: {seed}\nobstacles", 1)
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _z(rec: dict, cell: str) -> tuple[np.ndarray, np.ndarray]:
    cfg = load_cell_config(cell)
    X, Y = true_frames(cfg.camera.sim, matrix_from_pose6(cfg.tcp_T_cam), matrix_from_pose6(cfg.base_T_part))
    zx = local_deviation(matrix_from_pose6(rec["tcp_T_cam"]), X) / np.asarray(rec["tcp_T_cam_sd"])
    zy = local_deviation(matrix_from_pose6(rec["base_T_part"]), Y) / np.asarray(rec["base_T_part_sd"])
    return zx, zy


@pytest.mark.parametrize("seed", [1, 2])
def test_the_sim_cells_hand_eye_and_fixture_are_recovered_within_3_sd(tmp_path, seed, capsys):
    cell = sim_cell_file(tmp_path, seed)
    before = open(cell).read()
    out = tmp_path / "he.yaml"
    assert main(["calibrate", "hand-eye", "--cell", cell, "--target", TARGET, "-o", str(out), "--seed", "3",
                 "--views", "15"]) == 0     # the estimator at 15 views (the default 45 takes 3x as long)
    assert open(cell).read() == before                   # no --write-cell: the cell untouched
    rec = yaml.safe_load(out.read_text())["hand_eye_calibration"]
    zx, zy = _z(rec, cell)
    assert np.all(np.abs(zx) < 3) and np.all(np.abs(zy) < 3), (zx, zy)
    # a few mm off nominal, recovered to a fraction of a mm
    assert abs(rec["tcp_T_cam"][2] - 63.0) < 1.0 and np.all(np.asarray(rec["tcp_T_cam_sd"][:3]) < 0.5)
    assert len(rec["provenance"]["views"]) >= 8
    text = capsys.readouterr().out
    assert "used" in text and "tcp_T_cam" in text and "base_T_part" in text


def test_write_cell_sets_the_frames_and_the_provenance_and_keeps_the_rest(tmp_path):
    cell = sim_cell_file(tmp_path, 4)
    before = open(cell).read()
    for _ in range(2):                                   # a second calibration replaces the first
        assert main(["calibrate", "hand-eye", "--cell", cell, "--target", TARGET, "-o", str(tmp_path / "o.yaml"),
                     "--write-cell", "--views", "15"]) == 0
    after = open(cell).read()
    assert after.count("hand_eye_calibration:") == 1
    assert "# hand-eye (camera in the tool frame)" in after and "# fixture pose in the base frame" in after
    kept = [ln for ln in before.splitlines() if not ln.startswith(("tcp_T_cam", "base_T_part"))]
    assert all(ln in after.splitlines() for ln in kept)
    doc = yaml.safe_load(after)
    rec = yaml.safe_load((tmp_path / "o.yaml").read_text())["hand_eye_calibration"]
    assert doc["tcp_T_cam"] == pytest.approx(rec["tcp_T_cam"], rel=1e-5, abs=1e-6)
    assert doc["hand_eye_calibration"]["provenance"]["method"].startswith("ChArUco PnP")
    cfg = load_cell_config(cell)                          # the calibrated cell is a valid cell
    assert cfg.tcp_T_cam[2] == pytest.approx(63.0, abs=1.0)


def _refused(tmp_path, capsys, extra, reason):
    cell = sim_cell_file(tmp_path, 5)
    before = open(cell).read()
    out = tmp_path / "he.yaml"
    code = main(["calibrate", "hand-eye", "--cell", cell, "--target", TARGET, "-o", str(out), "--write-cell", "--views", "15",
                 *extra])
    err = capsys.readouterr().err
    assert code == 2 and reason in err and "nothing written" in err, err
    assert open(cell).read() == before and not out.exists()


def test_a_degenerate_pose_set_is_refused(tmp_path, capsys):
    """Poses turning only about the flange's z (the optical axis): refused before anything moves."""
    base = matrix_from_pose6([-85, -525, 646, np.pi, 0, 0])
    from common.transforms import pose6_from_matrix
    rows = [pose6_from_matrix(base @ matrix_from_pose6([0, 0, 0, 0, 0, a])).tolist() for a in np.linspace(-1, 1, 10)]
    (tmp_path / "poses.yaml").write_text(yaml.safe_dump({"poses": rows}))
    _refused(tmp_path, capsys, ["--poses", str(tmp_path / "poses.yaml")], "degenerate pose set")


def test_too_few_views_are_refused(tmp_path, capsys, monkeypatch):
    """Fewer poses than --min-views: refused before the arm moves (the acquisition is never called)."""
    import controller.calibrate.hand_eye_run as run

    def moved(*a, **k):
        raise AssertionError("the arm was moved")
    monkeypatch.setattr(run, "run_hand_eye", moved)
    _refused(tmp_path, capsys, ["--views", "5"], "--views 5: fewer than the 8 usable views the calibration needs")


def test_a_target_not_in_view_is_refused(tmp_path, capsys):
    """Good poses, but 400 mm beside the fixture: no corner in any image."""
    from controller.calibrate.hand_eye_run import planned_poses
    from controller.calibrate.hand_eye_run import DEFAULT_FIXTURE_T_TARGET, PoseSpec
    from common.transforms import pose6_from_matrix
    cfg = load_cell_config(sim_cell_file(tmp_path, 5, "probe.yaml"))
    poses, _ = planned_poses(cfg, load_target(TARGET), matrix_from_pose6(DEFAULT_FIXTURE_T_TARGET), PoseSpec(10))
    rows = [(pose6_from_matrix(p) + np.r_[0, 400, 0, 0, 0, 0]).tolist() for p in poses]
    (tmp_path / "poses.yaml").write_text(yaml.safe_dump({"poses": rows}))
    _refused(tmp_path, capsys, ["--poses", str(tmp_path / "poses.yaml")], "the target was not detected in any view")


def test_frames_of_the_wrong_size_are_refused(tmp_path):
    cfg = load_cell_config(sim_cell_file(tmp_path, 6))
    cell = build_cell(cfg)
    cell.camera = SimCamera(640, 480)                     # another camera than the cell's 512 x 480 px one
    for dev in (cell.robot, cell.camera):
        dev.connect()
    try:
        with pytest.raises(AcquisitionRefused, match="frame is 640 x 480 px.*512 x 480 px"):
            acquire(cell, [matrix_from_pose6(cfg.home_pose)], load_target(TARGET), focus_distance_mm=580.0)
    finally:
        cell.close()
