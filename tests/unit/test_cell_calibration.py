"""The camera calibration in the cell config: ``camera.calibration`` in the schema
(drivers/cell_schema.py), written into a cell file by ``viper calibrate intrinsics --write-cell``
(controller/calibrate/cell_write.py: the rest of the file kept, nothing written when refused),
and the age warning of ``viper run`` / ``viper check --cell`` (controller/calibrate/age.py)."""
from __future__ import annotations

import copy
import datetime as dt
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from controller.calibrate.age import MAX_AGE_DAYS, calibration_warning
from controller.calibrate.cell_write import CellWriteRefused, with_calibration, write_cell_calibration
from controller.cli.main import main
from drivers.cell_config import check_cell_config_dict, load_cell_config

ROOT = Path(__file__).resolve().parents[2]
SIM_CELL = ROOT / "config/cells/sim.yaml"
TARGET = str(ROOT / "config/targets/charuco_9x7_10mm.yaml")
RECIPE = str(ROOT / "config/recipes/pocket_block.yaml")


def record(date="2026-12-01T09:00:00+00:00", **over):
    rec = {"intrinsics": {"fx_px": 2510.0, "fy_px": 1930.0, "cx_px": 258.5, "cy_px": 237.0,
                          "distortion": [-0.3, 0.5, 0.0005, -0.0003, 0.0], "width_px": 512, "height_px": 480},
           "focus_distance_mm": "inf",
           "sd": {"fx": 10.0, "fy": 8.0, "cx": 15.0, "cy": 13.0, "k1": 0.03},
           "provenance": {"date": date, "method": "ChArUco, cv2.calibrateCameraExtended", "rms_px": 0.12,
                          "coverage": 0.9, "views": [{"name": "view_000.png", "corners": 40}], "dropped": []}}
    rec.update(over)
    return rec


def cell_with(cal) -> dict:
    raw = yaml.safe_load(SIM_CELL.read_text())
    raw["camera"]["calibration"] = cal
    return raw


def recipe_sensor_cell(tmp_path) -> Path:
    """The sim cell with the example recipes' sensor (2448 x 2048 px, 3.45 um, 16 mm)."""
    text = SIM_CELL.read_text().replace("pixel_pitch_mm: [0.01, 0.013]", "pixel_pitch_mm: [0.00345, 0.00345]") \
        .replace("width_px: 512", "width_px: 2448").replace("height_px: 480", "height_px: 2048") \
        .replace("focal_length_mm: 25.0", "focal_length_mm: 16.0")
    cell = tmp_path / "cell.yaml"
    cell.write_text(text)
    return cell


def errors_of(cal) -> list[str]:
    cfg, errors = check_cell_config_dict(cell_with(cal), "cell.yaml")
    assert (cfg is None) == bool(errors)
    return [f"{e.field}: {e.reason}" for e in errors]


def test_a_calibration_section_becomes_the_cameras_calibration():
    cfg, errors = check_cell_config_dict(cell_with(record()), "cell.yaml")
    assert errors == []
    c = cfg.camera.calibration
    assert (c.fx_px, c.cy_px, c.distortion[0], c.width_px) == (2510.0, 237.0, -0.3, 512)
    assert c.focus_distance_mm == math.inf and c.date == dt.datetime(2026, 12, 1, 9, tzinfo=dt.timezone.utc)
    assert c.sd["cx"] == 15.0 and "k2" not in c.sd and c.provenance["rms_px"] == 0.12
    # a date YAML parsed itself, a finite focus
    cfg, errors = check_cell_config_dict(cell_with(record(date=dt.date(2026, 11, 3), focus_distance_mm=500)), "c")
    assert errors == [] and cfg.camera.calibration.focus_distance_mm == 500.0
    # without a calibration: the nominal pinhole
    assert load_cell_config(SIM_CELL).camera.calibration is None


@pytest.mark.parametrize("edit, expect", [
    (lambda r: r.pop("provenance"), "camera.calibration.provenance: missing"),
    (lambda r: r["provenance"].pop("date"), "camera.calibration.provenance.date: missing"),
    (lambda r: r["provenance"].update(date="last week"), "camera.calibration.provenance.date: not an ISO 8601"),
    (lambda r: r["provenance"].update(views=[]), "camera.calibration.provenance.views"),
    (lambda r: r.pop("focus_distance_mm"), "camera.calibration.focus_distance_mm: missing"),
    (lambda r: r.update(focus_distance_mm=10), "camera.calibration.focus_distance_mm: 10 mm is not beyond"),
    (lambda r: r["intrinsics"].update(width_px=640), "camera.calibration.intrinsics.width_px: the calibration's "
                                                     "images are 640 x 480 px, the camera's 512 x 480 px"),
    (lambda r: r["intrinsics"].update(distortion=[0.1, 0.2]), "camera.calibration.intrinsics.distortion"),
    (lambda r: r["sd"].update(fx=-1), "camera.calibration.sd.fx"),
    (lambda r: r.update(extra=1), "camera.calibration.extra: unknown key"),
])
def test_a_bad_calibration_names_the_field(edit, expect):
    rec = record()
    edit(rec)
    errs = errors_of(rec)
    assert any(e.startswith(expect) for e in errs), errs


def test_writing_into_the_cell_keeps_the_rest_of_the_file(tmp_path):
    cell = tmp_path / "cell.yaml"
    text = SIM_CELL.read_text()
    cell.write_text(text)
    write_cell_calibration(cell, record())
    new = cell.read_text()
    old_lines, new_lines = text.splitlines(), new.splitlines()
    added = [ln for ln in new_lines if ln not in old_lines]
    assert [ln for ln in new_lines if ln in old_lines] == old_lines      # every line, comments too, in order
    assert added[0] == "  calibration:" and all(ln.startswith("    ") for ln in added[1:])
    assert load_cell_config(cell).camera.calibration.fx_px == 2510.0
    # again, with a new calibration: replaced, not added twice; the file otherwise unchanged
    write_cell_calibration(cell, record(date="2026-12-20T10:00:00+00:00"))
    again = cell.read_text()
    assert again.count("calibration:\n") == new.count("calibration:\n")
    assert load_cell_config(cell).camera.calibration.date.day == 20
    assert [ln for ln in again.splitlines() if ln in old_lines] == old_lines


def test_a_calibration_section_in_the_middle_of_the_camera_is_replaced_in_place():
    text = ("name: x   # the cell\ncamera:\n  backend: sim\n  calibration:   # old\n    intrinsics: {fx_px: 1}\n"
            "    # a comment of the old section\n\n  exposure_us: 10   # kept\nplc: {}\n")
    out = with_calibration(text, {"a": [1, 2]}, "x.yaml")
    assert out == ("name: x   # the cell\ncamera:\n  backend: sim\n  calibration:\n    a: [1, 2]\n\n"
                   "  exposure_us: 10   # kept\nplc: {}\n")


def test_the_cell_file_is_untouched_when_writing_is_refused(tmp_path):
    cell = tmp_path / "cell.yaml"
    raw = yaml.safe_load(SIM_CELL.read_text())
    flow = copy.deepcopy(raw)
    cell.write_text(yaml.safe_dump(flow, default_flow_style=True))       # camera: {...} on one line
    before = cell.read_bytes()
    with pytest.raises(CellWriteRefused, match="flow style"):
        write_cell_calibration(cell, record())
    assert cell.read_bytes() == before
    cell.write_text(SIM_CELL.read_text())
    before = cell.read_bytes()
    bad = record()
    bad["intrinsics"]["height_px"] = 400                                  # not this camera
    with pytest.raises(CellWriteRefused, match="would not be valid.*400 px"):
        write_cell_calibration(cell, bad)
    assert cell.read_bytes() == before and not list(tmp_path.glob(".viper-cell-*"))


def test_calibrate_write_cell_as_a_technician_runs_it(tmp_path, capsys):
    imgs = tmp_path / "imgs"
    assert main(["sim", "charuco", "--target", TARGET, "-o", str(imgs), "--views", "9", "--seed", "3"]) == 0
    cell = tmp_path / "cell.yaml"
    cell.write_text(SIM_CELL.read_text())
    before = cell.read_bytes()
    # refused calibration (too few views): neither the cell nor the calibration file written
    few = sorted(imgs.glob("*.png"))[:4]
    code = main(["calibrate", "intrinsics", *map(str, few), "--target", TARGET, "-o", str(tmp_path / "c.yaml"),
                 "--write-cell", str(cell), "--focus-distance-mm", "inf"])
    assert code == 2 and cell.read_bytes() == before and not (tmp_path / "c.yaml").exists()
    assert "nothing written" in capsys.readouterr().err
    # --write-cell without the focus the images were taken at: refused, nothing written
    code = main(["calibrate", "intrinsics", str(imgs), "--target", TARGET, "-o", str(tmp_path / "c.yaml"),
                 "--write-cell", str(cell)])
    assert code == 2 and cell.read_bytes() == before and "--focus-distance-mm" in capsys.readouterr().err
    code = main(["calibrate", "intrinsics", str(imgs), "--target", TARGET, "-o", str(tmp_path / "c.yaml"),
                 "--write-cell", str(cell), "--focus-distance-mm", "inf"])
    assert code == 0 and "camera.calibration" in capsys.readouterr().err
    cal = load_cell_config(cell).camera.calibration
    truth = yaml.safe_load((imgs / "truth.yaml").read_text())
    assert abs(cal.fx_px - truth["camera_matrix"][0][0]) < 4 * cal.sd["fx"]
    assert abs(cal.distortion[0] - truth["distortion"][0]) < 4 * cal.sd["k1"]
    assert len(cal.provenance["views"]) == 9 and cal.focus_distance_mm == math.inf


def test_an_old_calibration_is_warned_about(tmp_path, capsys):
    now = dt.datetime(2026, 12, 24, 18, 0, tzinfo=dt.timezone.utc)
    fresh, _ = check_cell_config_dict(cell_with(record(date="2026-12-01")), "cell.yaml")
    assert "camera.calibration" not in (calibration_warning(fresh, now) or "")   # (its frames are warned about)
    assert calibration_warning(load_cell_config(SIM_CELL), now) is None          # no calibration: nominal
    old, _ = check_cell_config_dict(cell_with(record(date="2026-05-01T00:00:00+02:00")), "cell.yaml")
    w = calibration_warning(old, now)
    w = "\n".join(ln for ln in (w or "").splitlines() if "camera.calibration" in ln)
    assert w is not None and "\n" not in w and "cell.yaml: camera.calibration is 237 days old" in w
    assert f"due after {MAX_AGE_DAYS} days" in w
    ahead, _ = check_cell_config_dict(cell_with(record(date="2027-03-01")), "cell.yaml")
    assert "in the future" in (calibration_warning(ahead, now) or "")
    # viper check --cell reports it (and still passes: a warning, not a problem)
    cell = recipe_sensor_cell(tmp_path)
    rec = record(date="2025-01-02T00:00:00+00:00")
    rec["intrinsics"].update(width_px=2448, height_px=2048)
    write_cell_calibration(cell, rec)
    assert main(["check", RECIPE, "--cell", str(cell)]) == 0
    err = capsys.readouterr().err
    assert "camera.calibration is" in err and "days old (from 2025-01-02" in err


def test_a_calibration_of_another_sensor_than_the_recipes_is_refused_before_motion(tmp_path, capsys):
    from common.errors import ConfigError
    from controller.measure.engine import make_measure
    from controller.plan_checks import check_camera
    from controller.recipe import load_recipe

    recipe = load_recipe(RECIPE)                                    # 2448 x 2048 px
    cfg, _ = check_cell_config_dict(cell_with(record()), "cell.yaml")   # calibrated at 512 x 480 px
    with pytest.raises(ConfigError) as exc:
        check_camera(recipe, cfg)
    assert exc.value.field == "camera.calibration.intrinsics.width_px" and "2448 x 2048" in exc.value.reason
    check_camera(recipe, load_cell_config(SIM_CELL))                # no calibration: the sim renders the recipe's
    cell = tmp_path / "cell.yaml"                                   # viper check --cell lists it too
    cell.write_text(SIM_CELL.read_text())
    write_cell_calibration(cell, record())
    assert main(["check", RECIPE, "--cell", str(cell)]) == 2
    assert "camera.calibration.intrinsics.width_px: calibrated at 512 x 480 px" in capsys.readouterr().err
    with pytest.raises(ValueError, match="calibrated at 512 x 480 px"):
        make_measure({}, recipe.camera, np.eye(4), np.eye(4), calibration=cfg.camera.calibration)


def test_viper_run_warns_of_an_old_calibration_on_one_line(tmp_path, capsys):
    cell = recipe_sensor_cell(tmp_path)
    rec = record(date="2025-03-01T00:00:00+00:00")
    rec["intrinsics"].update(width_px=2448, height_px=2048)
    write_cell_calibration(cell, rec)
    bad_plan = tmp_path / "plan.yaml"
    bad_plan.write_text("not: a plan\n")
    # stops at the plan (nothing moves), after the warning
    assert main(["run", RECIPE, "--cell", str(cell), "--plan", str(bad_plan), "--db", str(tmp_path / "r.db")]) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "camera.calibration" in ln]
    assert len(lines) == 1 and "days old (from 2025-03-01" in lines[0] and "recalibrate" in lines[0]


def test_the_simulated_lens_is_set_in_camera_sim():
    raw = yaml.safe_load(SIM_CELL.read_text())
    raw["camera"]["sim"].update(distortion=[-0.1, 0, 0, 0, 0], principal_offset_px=[2.0, -1.5])
    cfg, errors = check_cell_config_dict(raw, "cell.yaml")
    assert errors == [] and cfg.camera.sim["principal_offset_px"] == [2.0, -1.5]
    raw["camera"]["sim"]["distortion"] = [-0.1, 0]
    _, errors = check_cell_config_dict(raw, "cell.yaml")
    assert [e.field for e in errors] == ["camera.sim.distortion"]


def test_the_hand_eye_calibration_is_warned_about_when_old_future_or_missing(capsys):
    from controller.calibrate.age import HAND_EYE_MAX_AGE_DAYS, hand_eye_warning

    now = dt.datetime(2026, 12, 24, 18, 0, tzinfo=dt.timezone.utc)

    def cell(date=None, camera=False):
        raw = cell_with(record()) if camera else yaml.safe_load(SIM_CELL.read_text())
        if date is not None:
            raw["hand_eye_calibration"] = {"tcp_T_cam_sd": [0.1] * 3 + [1e-4] * 3,
                                           "base_T_part_sd": [0.05] * 3 + [1e-4] * 3,
                                           "provenance": {"date": date, "method": "TSAI + SHAH", "views": [{}],
                                                          "residual_rms_mm": 0.15}}
        cfg, errors = check_cell_config_dict(raw, "cell.yaml")
        assert errors == []
        return cfg

    assert hand_eye_warning(cell(), now) is None                       # nothing calibrated: the nominal cell
    assert hand_eye_warning(cell("2026-12-01T08:00:00Z"), now) is None
    old = hand_eye_warning(cell("2026-08-01"), now)
    assert old is not None and "cell.yaml: hand_eye_calibration is 145 days old (from 2026-08-01" in old
    assert f"due after {HAND_EYE_MAX_AGE_DAYS} days" in old and "viper calibrate hand-eye" in old
    assert "in the future" in (hand_eye_warning(cell("2027-02-01"), now) or "")
    # the camera calibrated and the frames typed: they have no provenance
    missing = hand_eye_warning(cell(camera=True), now)
    assert missing is not None and "no hand_eye_calibration" in missing
    # both calibrations old: one line each
    both = calibration_warning(cell("2026-08-01", camera=True), dt.datetime(2027, 12, 1, tzinfo=dt.timezone.utc))
    assert both is not None and len(both.splitlines()) == 2
    # a hand-eye calibration without provenance is refused by the schema, the field named
    raw = yaml.safe_load(SIM_CELL.read_text())
    raw["hand_eye_calibration"] = {"tcp_T_cam_sd": [0.1] * 6, "base_T_part_sd": [0.1] * 6}
    _, errors = check_cell_config_dict(raw, "cell.yaml")
    assert [e.field for e in errors] == ["hand_eye_calibration.provenance"]
