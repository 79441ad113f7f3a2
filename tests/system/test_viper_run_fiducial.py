"""Issue 17 item 5: `viper run` of the stepped block on the fiducial cell (config/cells/sim_fiducial.yaml:
markers on the fixture, the arm's per-pose systematic error 10 x a UR5e's repeatability) with its
committed plan (config/plans/sim_fiducial/stepped_block.yaml, planned on that cell: every setting sees
enough markers, and e6's is one of the views framed with the markers of its side,
planner/fiducial_candidates.py). One part: all 7 entities are measured and decided (accept or
reject, none failed or undecided; e6 failed on every part with the earlier plan), the part gets a
verdict, and every length took its camera pose from the markers in its image (the record says so,
with its PnP length sd) and is within the plan's bound (k x tolerance) and 4 planned sd of the
simulated truth; the arm's error would move lengths by up to ~0.1 mm
(benchmarks/fiducial_run_errors.py)."""
from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from controller.cli.main import main
from controller.recipe import load_recipe
from controller.run_setup import part_spread
from planner.mesh import mesh_from_recipe
from sim.sim_cell import PartSupply

ROOT = Path(__file__).resolve().parents[2]
RECIPE = ROOT / "config" / "recipes" / "stepped_block.yaml"


@pytest.mark.timeout(300)      # a bound, not a measurement: a viper run rendering 5 MP frames on a shared machine
def test_a_run_on_the_fiducial_cell_measures_within_the_bound_with_10x_arm_error(tmp_path, capsys):
    db = tmp_path / "viper.db"
    code = main(["run", str(RECIPE), "--cell", str(ROOT / "config/cells/sim_fiducial.yaml"),
                 "--plan", str(ROOT / "config/plans/sim_fiducial/stepped_block.yaml"),
                 "--parts", "1", "--db", str(db), "--images", "none", "--seed", "0"])
    out = capsys.readouterr().out
    assert code in (0, 1), out
    r = load_recipe(RECIPE)
    pm = mesh_from_recipe(r)
    supply = PartSupply(np.asarray(pm.mesh.vertices), np.asarray(pm.mesh.faces),
                        {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in r.entities}, seed=0,
                        **part_spread(r, None))
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    rows = [dict(x) for x in con.execute("SELECT p.part_id, m.* FROM measurements m JOIN parts p ON p.id = m.part_row")]
    ok = [x for x in rows if x["ok"]]
    assert {x["entity"] for x in ok} == {e.name for e in r.entities}, [(x["entity"], x["reason"]) for x in rows]
    final = {x["entity"]: x["final_decision"] for x in rows if x["final"]}
    assert sorted(final) == sorted(e.name for e in r.entities), final
    assert set(final.values()) <= {"accept", "reject"}, final
    part = con.execute("SELECT verdict, result_name FROM parts").fetchone()
    assert part["result_name"] != "REJECT_MEASUREMENT_FAILED" and part["verdict"] in ("pass", "reject"), dict(part)
    k = r.requirements.capability
    for x in ok:
        q = json.loads(x["quality"])
        assert q["pose_source"] == "fiducials" and q["fiducial_corners"] >= 8, (x["entity"], q)
        assert 0 < q["pose_length_sd_mm"] < 0.02
        err = x["length_mm"] - supply.true_lengths(int(x["part_id"]))[x["entity"]]
        assert abs(err) <= min(k * x["tolerance_mm"], 4 * x["planned_sd_mm"]), (x["entity"], err, x["planned_sd_mm"])
