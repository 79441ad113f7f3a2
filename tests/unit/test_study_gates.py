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
    """The pocket block's sim_motion plan: its tour was checked, but the move 20 mm away and
    back, which the study makes at every setting, is refused by the cell's model at settings 0
    and 2 (the sequencer's re-measure would not make it: controller/sequencer/remeasure.py
    MoveCheck): those settings are studied without their away look (the study was refused)."""
    recipe = load_recipe(str(ROOT / "config/recipes/pocket_block.yaml"))
    cell = load_cell_config(str(ROOT / "config/cells/sim_motion.yaml"))
    src = ROOT / "config/plans/sim_motion/pocket_block.yaml"
    plan, _ = plan_gates(Plan.load(src), str(src), recipe, cell, certificate=False)   # run's gates pass
    refused = study_cmd.check_study_moves(plan, recipe, cell, str(src))
    assert sorted(refused) == [0, 2]
    assert "20 mm away from setting 0 and back is refused" in refused[0] and "inverse kinematics" in refused[0]
    # the stepped block's plan for the same cell: every move away and back is allowed
    step = ROOT / "config/plans/sim_motion/stepped_block.yaml"
    srecipe = load_recipe(str(RECIPE))
    splan, _ = plan_gates(Plan.load(step), str(step), srecipe, cell, certificate=False)
    assert study_cmd.check_study_moves(splan, srecipe, cell, str(step)) == {}


def test_the_study_makes_no_away_look_where_the_move_is_refused(monkeypatch):
    """controller/sequencer/study.py: at a setting in no_away the arm neither retracts nor comes
    back and no away look is reported; every other setting has its three looks."""
    from controller.sequencer import study as seq_study
    from controller.sequencer.cycle import CycleConfig

    class Trig:
        part_id = "1"

    def handshake(*a):                                          # no PLC: a generator, as the real ones
        return Trig()
        yield

    monkeypatch.setattr(seq_study, "_handshake_in", handshake)
    monkeypatch.setattr(seq_study, "_handshake_out", handshake)
    plan = Plan.load(PLAN)
    looks, moves = [], []

    def drive(no_away):
        looks.clear(), moves.clear()
        gen = seq_study.study(plan, CycleConfig(), 2, new_part_each_repeat=False, inspection_ids=[1, 2],
                              no_away=no_away, on_look=lambda r, pid, s, look, res: looks.append((r, s.index, look)))
        reply = None
        try:
            while True:
                m = gen.send(reply)
                moves.append(np.asarray(m.args[0])) if m.command == "move" else None
                reply = {} if m.command == "measure" else None
        except StopIteration as e:
            return e.value

    idx = [s.index for s in plan.settings]
    assert drive(frozenset()) == 2 and len(moves) == 2 * 3 * len(idx)       # in, away, back per setting
    assert looks == [(r, i, k) for r in range(2) for i in idx for k in ("tour", "in_place", "away")]
    skip = idx[1]
    assert drive(frozenset({skip})) == 2 and len(moves) == 2 * (3 * len(idx) - 2)
    assert looks == [(r, i, k) for r in range(2) for i in idx for k in ("tour", "in_place", "away")
                     if not (i == skip and k == "away")]


def test_a_setting_without_its_away_look_is_said_in_the_certificate(tmp_path, monkeypatch, capsys):
    """The certificate of a study whose away look was refused at a setting: the setting's block
    says so (away_look), the note and a warning name it, and its entities get no credit for
    moving away (move_sd_mm 0: no away pairs), so the decision never counts on that move."""
    plan = Plan.load(PLAN)
    skip = plan.settings[0].index
    monkeypatch.setattr(study_cmd, "check_study_moves", lambda *a: {skip: f"the move 20 mm away from setting "
                                                                            f"{skip} and back is refused (test)"})
    rng = np.random.default_rng(3)

    def measure(args, ctx):
        assert ctx.no_away == {skip: f"the move 20 mm away from setting {skip} and back is refused (test)"}
        cells = {}
        for s in ctx.plan.settings:
            for name in s.entities:
                c = st.Cell(s.index, name)
                for _ in range(10):
                    shared = float(rng.normal(0, 0.01))
                    for look in st.LOOKS:
                        e = math.nan if (look == "away" and s.index == skip) else shared + float(rng.normal(0, 0.002))
                        c.add(look, e, 0.0)
                cells[(s.index, name)] = c
        return cells, 0

    monkeypatch.setattr(study_cmd, "_measure", measure)
    capsys.readouterr()
    assert study_cmd.run(_args(tmp_path, 10)) == 0
    err = capsys.readouterr().err
    assert f"warning: setting {skip}: no away look" in err
    cert = yaml.safe_load((tmp_path / "cert.yaml").read_text())["certification"]
    blocks = {b["index"]: b for b in cert["settings"]}
    assert blocks[skip]["away_look"].startswith("not made: the move 20 mm away")
    assert all(e["move_sd_mm"] == 0.0 for e in blocks[skip]["entities"].values())
    assert f"setting {skip}: no away look" in cert["note"]
    others = [b for i, b in blocks.items() if i != skip]
    assert others and all("away_look" not in b for b in others)
    assert Plan.load(tmp_path / "cert.yaml").certified          # the schema takes the block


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
