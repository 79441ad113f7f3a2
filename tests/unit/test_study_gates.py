"""`viper study` (controller/cli/study.py): viper run's gates before motion (a cell's collision
model, its fiducials), the study's own moves checked on a collision cell, and what it certifies
(review report-newuser findings 1, 4 and 11): no "certified" plan when most entities could not be
certified; a small study said in the certificate."""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from common.errors import ConfigError
from controller.cli import study as study_cmd
from controller.cli.main import main
from controller.measure import study as st
from controller.plan_model import Plan
from controller.recipe import load_recipe
from controller.run_setup import plan_gates
from drivers.cell_config import load_cell_config
from test_plan_gates import PLAN, RECIPE, collision_cell

ROOT = Path(__file__).resolve().parents[2]


def _study_argv(plan, cell, *extra):
    return ["study", str(RECIPE), "--plan", str(plan), "--cell", str(cell), "--repeats", "2", *map(str, extra)]


def test_study_refuses_a_plan_not_checked_against_the_cells_collision_model(tmp_path, capsys):
    cell = collision_cell(tmp_path)
    capsys.readouterr()
    code = main(_study_argv(PLAN, cell, "-o", tmp_path / "out.yaml"))
    err = capsys.readouterr().err
    assert code == 2 and "model.motion" in err and "nothing was moved" in err, err
    assert "study (" not in err and not (tmp_path / "out.yaml").exists()     # never started


def test_study_refuses_a_plan_without_markers_on_a_fiducial_cell(tmp_path, capsys):
    capsys.readouterr()
    code = main(_study_argv(PLAN, ROOT / "config/cells/sim_fiducial.yaml", "-o", tmp_path / "out.yaml"))
    err = capsys.readouterr().err
    assert code == 2 and "model.fiducials_digest" in err and "re-plan it for this cell" in err
    assert "study (" not in err


def test_the_studys_move_away_and_back_is_checked_on_a_collision_cell():
    """The pocket block's sim_motion plan: its tour was checked, but the move 20 mm away from
    setting 0 and back, which the study makes at every setting, is refused by the cell's model
    (the sequencer's re-measure would not make it: controller/sequencer/remeasure.py MoveCheck)."""
    recipe = load_recipe(str(ROOT / "config/recipes/pocket_block.yaml"))
    cell = load_cell_config(str(ROOT / "config/cells/sim_motion.yaml"))
    src = ROOT / "config/plans/sim_motion/pocket_block.yaml"
    plan, _ = plan_gates(Plan.load(src), str(src), recipe, cell, certificate=False)   # run's gates pass
    with pytest.raises(ConfigError, match="20 mm away from setting 0 and back is refused") as e:
        study_cmd.check_study_moves(plan, recipe, cell, str(src))
    assert e.value.field == "settings[0]" and "Nothing was moved" in e.value.reason
    # the stepped block's plan for the same cell: every move away and back is allowed
    step = ROOT / "config/plans/sim_motion/stepped_block.yaml"
    srecipe = load_recipe(str(RECIPE))
    splan, _ = plan_gates(Plan.load(step), str(step), srecipe, cell, certificate=False)
    study_cmd.check_study_moves(splan, srecipe, cell, str(step))


def test_a_plan_with_via_points_is_not_studied_on_a_collision_cell():
    import dataclasses

    recipe = load_recipe(str(RECIPE))
    cell = load_cell_config(str(ROOT / "config/cells/sim_motion.yaml"))
    src = ROOT / "config/plans/sim_motion/stepped_block.yaml"
    plan = Plan.load(src)
    s1 = dataclasses.replace(plan.settings[1], via_base_T_tcp=(np.asarray(plan.settings[1].base_T_tcp),))
    plan = dataclasses.replace(plan, settings=[plan.settings[0], s1, *plan.settings[2:]])
    with pytest.raises(ConfigError, match="straight into every setting") as e:
        study_cmd.check_study_moves(plan, recipe, cell, str(src))
    assert e.value.field == "settings[1].via"


def _stub_study(monkeypatch, repeats: int, certified_entities: set[str]):
    """study.run on PLAN / sim.yaml with the looks stubbed: every entity in
    ``certified_entities`` gets ``repeats`` usable looks at every setting, the others none."""
    plan = Plan.load(PLAN)
    rng = np.random.default_rng(1)

    def measure(args, ctx):
        cells = {}
        for s in ctx.plan.settings:
            for name in s.entities:
                c = st.Cell(s.index, name)
                for _ in range(repeats):
                    for look in st.LOOKS:
                        c.add(look, float(rng.normal(0, 0.01)) if name in certified_entities else math.nan, 0.0)
                cells[(s.index, name)] = c
        return cells, 0

    monkeypatch.setattr(study_cmd, "_measure", measure)
    return plan


def _args(tmp_path, repeats):
    return argparse.Namespace(recipe=str(RECIPE), plan=str(PLAN), cell=str(ROOT / "config/cells/sim.yaml"),
                              repeats=repeats, master=[], output=str(tmp_path / "cert.yaml"), seed=None,
                              scale_sd=None, json=False)


def test_no_certified_plan_when_most_entities_could_not_be_certified(tmp_path, monkeypatch, capsys):
    plan = _stub_study(monkeypatch, 10, {"e3"})
    assert len(plan.entities) == 7
    capsys.readouterr()
    assert study_cmd.run(_args(tmp_path, 10)) == 1
    err = capsys.readouterr().err
    assert "6 of the plan's 7 entities could not be certified" in err and "nothing certified" in err
    for name in set(plan.entities) - {"e3"}:
        assert f"{name} (setting " in err
    assert "only 0 usable look(s)" in err and not (tmp_path / "cert.yaml").exists()


def test_a_few_uncertified_entities_and_a_small_study_are_said_in_the_certificate(tmp_path, monkeypatch, capsys):
    plan = _stub_study(monkeypatch, 3, set(Plan.load(PLAN).entities) - {"e1", "e2"})
    capsys.readouterr()
    assert study_cmd.run(_args(tmp_path, 3)) == 0
    err = capsys.readouterr().err
    assert "only 3 repeats (< 10)" in err and "not certified, decided with the planned distribution: e1" in err
    doc = yaml.safe_load((tmp_path / "cert.yaml").read_text())
    note = doc["certification"]["note"]
    assert doc["certification"]["n"] == 3 and "only 3 repeats" in note and "e2 (setting" in note
    assert Plan.load(tmp_path / "cert.yaml").certified and not plan.certified
    # a study of 10 repeats, every entity certified: no note, no warning
    _stub_study(monkeypatch, 10, set(plan.entities))
    capsys.readouterr()
    assert study_cmd.run(_args(tmp_path, 10)) == 0
    assert "warning" not in capsys.readouterr().err
    assert "note" not in yaml.safe_load((tmp_path / "cert.yaml").read_text())["certification"]
