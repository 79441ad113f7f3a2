"""`viper run` end to end on the in-process simulated cell: plan, render, measure, decide,
record, tell the PLC. A reduced recipe (2x-binned sensor, three entities) keeps it quick."""
from __future__ import annotations

import re
import shutil
import sqlite3
from pathlib import Path

import yaml

from controller.cli.main import main

ROOT = Path(__file__).resolve().parents[2]


def small_recipe(tmp_path: Path) -> Path:
    cfg = tmp_path / "config"
    (cfg / "parts").mkdir(parents=True)
    (cfg / "recipes").mkdir()
    shutil.copy(ROOT / "config" / "parts" / "pocket_block.stl", cfg / "parts")
    doc = yaml.safe_load((ROOT / "config" / "recipes" / "pocket_block.yaml").read_text())
    doc["entities"] = [e for e in doc["entities"] if e["name"] in ("floor_front", "floor_left", "rim_back")]
    doc["camera"].update(pixel_pitch_mm=[0.0069, 0.0069], width_px=1224, height_px=1024)
    p = cfg / "recipes" / "small.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def test_viper_run_records_every_part_and_tells_the_plc_what_it_stored(tmp_path, capsys):
    recipe = small_recipe(tmp_path)
    db = tmp_path / "out" / "viper.db"
    code = main(["run", str(recipe), "--cell", str(ROOT / "config" / "cells" / "sim.yaml"),
                 "--parts", "3", "--db", str(db), "--images", "failures"])
    out = capsys.readouterr().out
    assert code in (0, 1), out
    assert "against the simulated truth" in out
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    parts = [dict(r) for r in con.execute("SELECT * FROM parts ORDER BY id")]
    assert [p["part_id"] for p in parts] == ["1001", "1002", "1003"]        # each part once
    for p in parts:
        assert p["state"] == "done" and p["verdict"] in ("pass", "reject")
        assert p["plc_verdict"] == p["verdict"]                     # the PLC was told what was stored
        assert p["plc_result_code"] == p["result_code"]
        finals = [dict(r) for r in con.execute(
            "SELECT * FROM measurements WHERE part_row=? AND final=1", (p["id"],))]
        assert {m["entity"] for m in finals} == {"floor_front", "floor_left", "rim_back"}
        if p["verdict"] == "pass":             # a pass needs every entity accepted on a good measurement
            assert all(m["final_decision"] == "accept" and m["ok"] for m in finals)
        for m in finals:
            if not m["ok"]:                       # a failed measurement is never an accept
                assert m["final_decision"] != "accept"
    written = sorted((tmp_path / "out").glob("plan-*.yaml"))     # named by recipe and content, never plan.yaml
    assert len(written) == 1 and not (tmp_path / "out" / "plan.yaml").exists()
    digest = yaml.safe_load(written[0].read_text())["plan_digest"]
    name = yaml.safe_load(recipe.read_text())["name"]
    assert written[0].name == f"plan-{name}-{digest.removeprefix('sha256:')[:12]}.yaml", written[0].name
    assert re.fullmatch(rf"plan-{name}-[0-9a-f]{{12}}\.yaml", written[0].name)
    assert {r[0] for r in con.execute("SELECT plan_digest FROM parts")} == {digest}


def test_viper_run_refuses_a_plan_from_another_recipe(tmp_path, capsys):
    recipe = small_recipe(tmp_path)
    plan = tmp_path / "plan.yaml"
    doc = {"recipe_digest": "0" * 64, "entities": {}, "settings": []}
    plan.write_text(yaml.safe_dump(doc))
    code = main(["run", str(recipe), "--plan", str(plan), "--parts", "1", "--db", str(tmp_path / "r.db")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("viper: ") and "Traceback" not in err


def test_viper_run_refuses_a_plan_for_another_cell_geometry(tmp_path, capsys):
    """The flange poses of a plan hold only for its hand-eye and fixture: another cell's plan
    is refused before anything moves (exit 2, nothing recorded)."""
    recipe = small_recipe(tmp_path)
    plan = tmp_path / "plan.yaml"
    sim = ROOT / "config" / "cells" / "sim.yaml"
    assert main(["plan", str(recipe), "--cell", str(sim), "-o", str(plan)]) == 0
    doc = yaml.safe_load(sim.read_text())
    doc["tcp_T_cam"] = [0.0, 0.0, 75.0, 0.0, 0.0, 0.0]          # another hand-eye
    other = tmp_path / "other_cell.yaml"
    other.write_text(yaml.safe_dump(doc))
    capsys.readouterr()
    db = tmp_path / "r.db"
    code = main(["run", str(recipe), "--cell", str(other), "--plan", str(plan), "--parts", "1", "--db", str(db)])
    err = capsys.readouterr().err
    assert code == 2 and "tcp_T_cam" in err and "planned for another cell" in err and "15.000 mm" in err, err
    assert "Traceback" not in err and not db.exists()
    # the same plan on its own cell is accepted
    code = main(["run", str(recipe), "--cell", str(sim), "--plan", str(plan), "--parts", "1", "--db", str(db)])
    assert code in (0, 1), capsys.readouterr().err
