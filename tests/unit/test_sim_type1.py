"""The sim feeder's type-1 mode (one master part presented every time) and the rendering
sensor's noise scale: what the report's drift-flag proof runs on (issue 13)."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from sim.render import SensorModel, _sensor_readout

ROOT = Path(__file__).resolve().parents[2]


def _cell(tmp_path, **edit):
    raw = yaml.safe_load((ROOT / "config" / "cells" / "sim.yaml").read_text())
    raw["plc"]["sim"]["feeder"].update(edit.get("feeder", {}))
    raw["camera"]["sim"].update(edit.get("camera_sim", {}))
    p = tmp_path / "cell.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def _wire(cell_path, parts=4):
    from controller.recipe import load_recipe
    from controller.run_setup import wire_sim_cell
    from drivers.cell_config import load_cell_config
    from drivers.factory import build_cell

    recipe = load_recipe(ROOT / "config" / "recipes" / "stepped_block.yaml")
    cfg = load_cell_config(cell_path)
    cell = build_cell(cfg)
    supply = wire_sim_cell(cell, cfg, recipe, cfg.lens.calibration, 0, parts, None)
    return cell, supply


def test_same_part_presents_the_master_every_time(tmp_path):
    cell, supply = _wire(_cell(tmp_path, feeder={"same_part": True, "first_part_id": 2001}))
    try:
        assert cell.plc.feeder.part_ids == [2001] * 4
        assert supply.entity_sd      # the master is one draw of the per-entity process spread
    finally:
        cell.close()
    cell, _ = _wire(_cell(tmp_path))
    try:
        assert cell.plc.feeder.part_ids == [1001, 1002, 1003, 1004]      # the default: a new part each time
    finally:
        cell.close()


def test_feeder_from_config_same_part():
    from sim.plc_program import PartFeeder
    assert PartFeeder.from_config({"parts": 3, "first_part_id": 7, "same_part": True}).part_ids == [7, 7, 7]
    assert PartFeeder.from_config({"parts": 3, "first_part_id": 7}).part_ids == [7, 8, 9]


def test_bad_noise_scale_is_refused(tmp_path):
    from common.schema import ConfigError
    from drivers.cell_config import load_cell_config
    with pytest.raises(ConfigError, match="noise_scale"):
        load_cell_config(_cell(tmp_path, camera_sim={"noise_scale": 0}))
    with pytest.raises(ValueError, match="noise_scale"):
        SensorModel(noise_scale=float("nan"))


@pytest.mark.parametrize("k", [1.0, 2.0])
def test_noise_scale_multiplies_the_sensor_noise_sd(k):
    """A flat radiance read out: the DN sd is k x sqrt(shot + read^2) / (e- per DN) in
    quadrature with the rounding's 1/12 DN^2 (the closed form of the readout)."""
    s = SensorModel(noise_scale=k)
    radiance, exposure, N = 0.5, 2000.0, 8.0
    img = _sensor_readout(np.full((400, 400), radiance, np.float32), s, exposure, 1.0, N, True,
                          np.random.default_rng(3)).astype(float)
    e = radiance * s.e_per_us_f1 * exposure / N ** 2
    want = np.hypot(k * np.sqrt(e + s.read_noise_e ** 2) / s.e_per_dn, np.sqrt(1 / 12))
    assert img.std() == pytest.approx(want, rel=0.02)
    assert img.mean() == pytest.approx(e / s.e_per_dn, abs=0.05)


def test_noise_scale_one_renders_as_before():
    flat = np.full((64, 64), 0.4, np.float32)
    a = _sensor_readout(flat, SensorModel(), 2000.0, 1.0, 8.0, True, np.random.default_rng(5))
    b = _sensor_readout(flat, SensorModel(noise_scale=1.0), 2000.0, 1.0, 8.0, True, np.random.default_rng(5))
    assert np.array_equal(a, b)
