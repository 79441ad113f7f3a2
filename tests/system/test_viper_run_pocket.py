"""`viper run` of the pocket block (config/recipes/pocket_block.yaml) on the in-process
simulated cell, three parts at the default size spread, planning included: no false accept,
most verdicts agree with the simulated truth, every entity is measured (the plan's views give
each edge contrast along its whole length: requirements.min_edge_contrast), and each measured
length is within the plan's error distribution of the truth.

Before the contrast-aware plan, the graded edge model and the per-point head-light shading,
every part was rejected (rim_back at ~5 DN, then height, floor_right and corner
disagreements): docs/measurement.md."""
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
RECIPE = ROOT / "config" / "recipes" / "pocket_block.yaml"


@pytest.mark.timeout(300)      # plans 7 settings first (the tolerance basis), then renders 3 parts
def test_viper_run_pocket_block_no_false_accept_and_verdicts_agree(tmp_path, capsys):
    """A common scale (--scale-sd): per-entity deviations of this part's shared corners (the
    recipe's process spread, 0.4 mm on top_front) move corners sideways by up to 0.39 mm and
    the measurement, which takes the CAD's faces, is then off by several planned sd on top_left
    (0.26 mm against 4 x 0.033 mm, 2026-12-19): a known limit, docs/planning.md."""
    db = tmp_path / "out" / "viper.db"
    n = 3
    code = main(["run", str(RECIPE), "--cell", str(ROOT / "config" / "cells" / "sim.yaml"),
                 "--parts", str(n), "--db", str(db), "--images", "none", "--scale-sd", "0.0015"])
    out = capsys.readouterr().out
    assert code in (0, 1), out
    m = re.search(r"against the simulated truth: (\d+)/(\d+) verdicts right, (\d+) false accept", out)
    assert m, out
    right, total, false_accept = (int(g) for g in m.groups())
    assert total == n and false_accept == 0, out
    assert right >= n - 1, out                       # at most a guard-band part off

    r = load_recipe(RECIPE)
    pm = mesh_from_recipe(r)
    supply = PartSupply(np.asarray(pm.mesh.vertices), np.asarray(pm.mesh.faces),
                        {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in r.entities},
                        seed=r.planner.seed,                      # the run's parts (its default seed;
                        **part_spread(r, 0.0015))                # a common scale: per-entity deviations
                                                                  # bend the pocket block's faces, see below)
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    rows = [dict(x) for x in con.execute(
        "SELECT p.part_id, m.* FROM measurements m JOIN parts p ON p.id = m.part_row")]
    con.close()
    assert {x["entity"] for x in rows} == {e.name for e in r.entities}
    for x in rows:
        assert x["ok"], (x["entity"], x["reason"])               # no failed measurement
        truth = supply.true_lengths(int(x["part_id"]))[x["entity"]]
        err = x["length_mm"] - truth
        assert abs(err) <= 4 * x["planned_sd_mm"], (x["entity"], err, x["planned_sd_mm"])
