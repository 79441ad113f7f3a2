"""The planned localisation floor (planner.measurement_noise.floor_px) comes from the edge
fitter's measured localisation on rendered frames of the sim cell (benchmarks/localisation_floor.py,
benchmarks/data/localisation_floor.json): the calibration reproduces from the committed data,
the example recipes state that figure, and the rule itself does what it says on small inputs."""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from controller.recipe import load_recipe
from planner.error_model.measurement_noise import FLOOR_MARGIN, floor_from_calibration

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "benchmarks" / "data" / "localisation_floor.json"
RECIPES = ("stepped_block", "pocket_block", "shiny_part")
CALIBRATED = ("shiny_part",)     # stepped_block (0.2 px) and pocket_block (0.1 px) keep more: their recipes say why


def test_recipes_state_the_calibrated_floor():
    cal = floor_from_calibration(json.loads(DATA.read_text()))
    assert cal["entities"] >= 20 and cal["lengths"] >= 100           # every committed plan's settings
    for name in RECIPES:
        floor = load_recipe(ROOT / "config" / "recipes" / f"{name}.yaml").planner.measurement_noise.floor_px
        assert floor >= cal["floor_px"], (name, floor, cal["floor_px"])      # never below the measurement
        if name in CALIBRATED:      # the calibrated figure rounded up to 0.005 px
            assert floor < cal["floor_px"] + 0.005, (name, floor, cal["floor_px"])


def test_floor_covers_every_calibrated_setting():
    """With the floor, the planned sd per endpoint coordinate, hypot(bound, floor), is at least
    the observed RMS (bias included) of every calibrated (setting, entity), by the margin."""
    data = json.loads(DATA.read_text())
    floor = floor_from_calibration(data)["floor_px"]
    for r in data["records"]:
        if not r["length_err_px"]:
            continue
        obs = math.sqrt(sum(e * e for e in r["length_err_px"]) / len(r["length_err_px"]) / 2.0)
        assert math.hypot(r["bound_px"], floor) >= obs, (r["plan"], r["entity"], obs, floor)


def _rec(bound, errs):
    return {"plan": "p", "setting": 0, "entity": "e", "bound_px": bound, "length_err_px": errs, "fails": []}


def test_rule_on_small_inputs():
    # observed at the bound: no floor needed; a record without lengths is skipped
    assert floor_from_calibration({"records": [_rec(0.1, [0.1 * math.sqrt(2)] * 4), _rec(0.1, [])]})["floor_px"] \
        == pytest.approx(0.0, abs=1e-6)
    # a pure bias of b px per coordinate (length error b sqrt 2) over a negligible bound: floor = margin x b
    cal = floor_from_calibration({"records": [_rec(1e-9, [0.04 * math.sqrt(2)] * 3), _rec(1e-9, [0.01 * math.sqrt(2)])]})
    assert cal["floor_px"] == pytest.approx(FLOOR_MARGIN * 0.04) and cal["quantile_px"] == pytest.approx(0.04)
    assert cal["lengths"] == 4 and cal["entities"] == 2
    # observed 0.5 per coordinate over a bound 0.3: implied floor 0.4 (in quadrature, not subtracted)
    assert floor_from_calibration({"records": [_rec(0.3, [0.5 * math.sqrt(2)])]}, margin=1.0)["floor_px"] \
        == pytest.approx(0.4)
    with pytest.raises(ValueError, match="margin"):
        floor_from_calibration({"records": [_rec(0.1, [0.2])]}, margin=0.9)
    with pytest.raises(ValueError, match="no record"):
        floor_from_calibration({"records": [_rec(0.1, [])]})
