"""`viper run` of the stepped block (config/recipes/stepped_block.yaml) on the in-process
simulated cell, three parts at the default size spread: every entity is measured (corners
from the CAD's visible feature edges), each measured length is within the plan's error
distribution of the simulated truth, and the verdicts agree with the truth."""
from __future__ import annotations

import re
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from controller.cli.main import main
from controller.recipe import load_recipe
from planner.mesh import mesh_from_recipe
from controller.run_setup import part_spread
from sim.sim_cell import PartSupply

ROOT = Path(__file__).resolve().parents[2]
RECIPE = ROOT / "config" / "recipes" / "stepped_block.yaml"


@pytest.mark.timeout(300)      # a bound, not a measurement: a viper run rendering 5 MP frames on a shared machine
def test_viper_run_stepped_block_measures_every_entity_and_agrees_with_the_truth(tmp_path, capsys):
    db = tmp_path / "out" / "viper.db"
    code = main(["run", str(RECIPE), "--cell", str(ROOT / "config" / "cells" / "sim.yaml"),
                 "--parts", "3", "--db", str(db), "--images", "none"])
    out = capsys.readouterr().out
    assert code in (0, 1), out
    m = re.search(r"against the simulated truth: (\d+)/(\d+) verdicts right, (\d+) false accept", out)
    assert m, out
    # no false accept; the plan is not certified, so the rule decides with the planned
    # distribution and, having no split, counts on nothing from a re-measure (the mean of the
    # looks is judged with the full planned sd): a good part near a limit may stay undecided
    # (REJECT_UNDECIDED), never be rejected as out of tolerance
    assert m.group(2) == "3" and m.group(3) == "0", out
    n_fr = 3 - int(m.group(1))
    assert n_fr <= 1, out

    r = load_recipe(RECIPE)
    pm = mesh_from_recipe(r)
    supply = PartSupply(np.asarray(pm.mesh.vertices), np.asarray(pm.mesh.faces),
                        {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in r.entities},
                        seed=r.planner.seed,                      # the run's parts (its default seed
                        **part_spread(r, None))                  # and the recipe's process spread)
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    rows = [dict(x) for x in con.execute(
        "SELECT p.part_id, m.* FROM measurements m JOIN parts p ON p.id = m.part_row")]
    assert {x["entity"] for x in rows} == {e.name for e in r.entities}
    for p in con.execute("SELECT part_id, verdict, result_name FROM parts"):
        if p["verdict"] != "pass" and all(supply.conforms(int(p["part_id"])).values()):
            assert p["result_name"] == "REJECT_UNDECIDED", dict(p)
    for x in rows:
        assert x["ok"], (x["entity"], x["reason"])               # no failed measurement
        truth = supply.true_lengths(int(x["part_id"]))[x["entity"]]
        err = x["length_mm"] - truth
        # the robot's pose error is the planned error budget: within 4 planned sd
        assert abs(err) <= 4 * x["planned_sd_mm"], (x["entity"], err, x["planned_sd_mm"])
