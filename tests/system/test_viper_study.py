"""`viper study` end to end on the in-process simulated cell (a virtual gauge study), then
`viper run` with the certified plan; the refusals before motion. Reduced recipe as in
test_viper_run (2x-binned sensor, three entities), two repeats."""
from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest
import yaml

from controller.cli.main import main
from controller.plan_model import Plan
from test_viper_run import small_recipe

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "config" / "cells" / "sim.yaml"
KEYS = {"planned_sd_mm", "observed_sd_mm", "ratio", "bias_mm", "cg", "cgk", "n"}


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("study")
    recipe = small_recipe(tmp)
    plan = tmp / "plan.yaml"
    assert main(["plan", str(recipe), "--cell", str(SIM), "-o", str(plan)]) == 0
    return tmp, recipe, plan


def test_virtual_study_certifies_the_plan_and_run_decides_with_it(planned, capsys):
    tmp, recipe, plan = planned
    capsys.readouterr()
    cert = tmp / "certified.yaml"
    code = main(["study", str(recipe), "--plan", str(plan), "--cell", str(SIM), "--repeats", "2",
                 "-o", str(cert), "--json"])
    out = capsys.readouterr().out
    assert code == 0, out
    doc = json.loads(out)
    assert set(doc["entities"]) == {"floor_front", "floor_left", "rim_back"}
    # An entity whose every look failed is not certified, and the study says so (on the
    # tolerance-basis plan of this binned recipe rim_back shares the overhead setting, where
    # its corners fail: docs/planning.md, what is not done); every other one is.
    certified = set()
    for name, e in doc["entities"].items():
        assert KEYS <= set(e), name
        if e["n"] == 0:
            assert f"{name}@{e['setting']}" in doc["uncertified"] and e["observed_sd_mm"] is None
            continue
        certified.add(name)
        assert e["n"] == 2 and e["planned_sd_mm"] > 0 and e["observed_sd_mm"] >= 0
        assert e["ratio"] == pytest.approx(e["observed_sd_mm"] / e["planned_sd_mm"])
        assert abs(e["bias_mm"]) < 1.0                    # rendered and measured, not a planned number
    assert len(certified) >= 2 and len(doc["uncertified"]) == 3 - len(certified)
    p = Plan.load(cert)
    assert p.certified and p.certification["kind"] == "virtual" and p.certification["n"] == 2
    assert p.certification["cell"] == str(SIM) and p.certification["date"].endswith("Z")
    from controller.run_setup import cell_measurement_digest
    from drivers.cell_config import load_cell_config
    assert p.certification["cell_digest"] == cell_measurement_digest(load_cell_config(str(SIM)))
    assert p.certification["certifies"] == Plan.load(plan).uncertified_digest()
    for s in p.settings:
        for name, se in s.entities.items():
            if name in certified:
                assert se.decision_error is se.certified and se.decision_split.source == "certified"
            else:
                assert se.certified is None and se.decision_error is not None
    assert not Plan.load(plan).certified                    # -o: the input plan is unchanged

    # viper run: no warning with the certified plan; the rows carry the certified sd
    db = tmp / "cert.db"
    code = main(["run", str(recipe), "--cell", str(SIM), "--plan", str(cert), "--parts", "1", "--db", str(db)])
    err = capsys.readouterr().err
    assert code in (0, 1) and "not certified" not in err and "changed since the study" not in err
    con = sqlite3.connect(db)
    rows = con.execute("SELECT entity, setting_index, planned_sd_mm FROM measurements").fetchall()
    assert rows
    for entity, idx, sd in rows:
        se = next(s for s in p.settings if s.index == idx).entities[entity]
        assert sd == pytest.approx((se.certified or se.decision_error).sd_mm)


def test_run_warns_once_on_an_uncertified_plan(planned, capsys):
    tmp, recipe, plan = planned
    capsys.readouterr()
    code = main(["run", str(recipe), "--cell", str(SIM), "--plan", str(plan), "--parts", "1",
                 "--db", str(tmp / "uncert.db")])
    err = capsys.readouterr().err
    assert code in (0, 1)
    assert err.count("is not certified by a gauge study") == 1


def _fails_before_motion(capsys, argv):
    capsys.readouterr()
    code = main(argv)
    cap = capsys.readouterr()
    assert code == 2 and cap.err.startswith("viper: ") and "Traceback" not in cap.err, cap.err
    assert "study (" not in cap.err                  # the study never started
    return cap.err


def test_study_refuses_a_plan_for_another_recipe(planned, capsys, tmp_path):
    tmp, recipe, plan = planned
    other = tmp_path / "config" / "recipes" / "other.yaml"
    small_recipe(tmp_path)
    doc = yaml.safe_load((tmp_path / "config" / "recipes" / "small.yaml").read_text())
    doc["entities"][0]["tolerance_mm"] = 0.123
    other.write_text(yaml.safe_dump(doc))
    err = _fails_before_motion(capsys, ["study", str(other), "--plan", str(plan), "--cell", str(SIM),
                                        "--repeats", "2"])
    assert "recipe_digest" in err


def test_study_refuses_a_plan_for_another_cell(planned, capsys, tmp_path):
    tmp, recipe, plan = planned
    doc = yaml.safe_load(SIM.read_text())
    doc["tcp_T_cam"] = [0.0, 0.0, 75.0, 0.0, 0.0, 0.0]
    other = tmp_path / "other_cell.yaml"
    other.write_text(yaml.safe_dump(doc))
    err = _fails_before_motion(capsys, ["study", str(recipe), "--plan", str(plan), "--cell", str(other),
                                        "--repeats", "2"])
    assert "tcp_T_cam" in err and "another cell" in err


def test_type1_study_on_a_real_camera_needs_the_master_sizes(planned, capsys, tmp_path):
    tmp, recipe, plan = planned
    doc = yaml.safe_load(SIM.read_text())
    rc = yaml.safe_load(recipe.read_text())["camera"]
    doc["camera"]["backend"] = "replay"
    doc["camera"]["source"] = str(tmp_path)
    doc["camera"]["intrinsics"] = {"pixel_pitch_mm": rc["pixel_pitch_mm"], "width_px": rc["width_px"],
                                   "height_px": rc["height_px"], "focal_length_mm": rc["focal_length_mm"]}
    doc["camera"].pop("sim", None)
    real = tmp_path / "real_cell.yaml"
    real.write_text(yaml.safe_dump(doc))
    err = _fails_before_motion(capsys, ["study", str(recipe), "--plan", str(plan), "--cell", str(real),
                                        "--repeats", "2", "--master", "floor_front=200.0"])
    assert "--master" in err and "floor_left" in err and "Nothing was moved" in err
    err = _fails_before_motion(capsys, ["study", str(recipe), "--plan", str(plan), "--cell", str(SIM),
                                        "--repeats", "1"])
    assert "--repeats" in err
