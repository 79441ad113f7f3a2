"""Issue 20 end to end: the plan's model.motion record (via-points, digest, minimum clearance
per move), the part cycle sending the via-points, `viper run`'s refusal of a plan whose moves
were not checked against the cell's collision model (the emulated UR controller's protective
stop on contact: test_ur_motion_check.py)."""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from common.errors import ConfigError
from controller.plan_checks import cell_kinematics
from controller.plan_model import Plan
from controller.recipe import load_recipe
from controller.run_setup import check_plan_motion
from controller.sequencer.cycle import CycleConfig, run_parts
from drivers.cell_config import load_cell_config
from planner.collision.plan_motion import model_for_cell
from planner.mesh import mesh_from_recipe
from planner.plan import content_digest
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "config" / "cells" / "sim_motion.yaml"     # sim.yaml with a collision: section
RECIPE = ROOT / "config" / "recipes" / "stepped_block.yaml"
PLAN = ROOT / "config" / "plans" / "stepped_block.yaml"            # made on sim.yaml: no motion record
CHECKED = ROOT / "config" / "plans" / "sim_motion" / "stepped_block.yaml"


@pytest.fixture(scope="module")
def sim_model():
    cfg = load_cell_config(str(SIM))
    recipe = load_recipe(str(RECIPE))
    return cfg, recipe, model_for_cell(cell_kinematics(cfg), mesh_from_recipe(recipe).mesh)


@pytest.fixture(scope="module")
def checked_doc():
    """The example plan for the sim cell with a collision model (config/plans/sim_motion/, made by
    `viper plan ... --cell config/cells/sim_motion.yaml`; its moves are re-walked in
    test_collision_examples.py)."""
    return yaml.safe_load(CHECKED.read_text())


def test_viper_run_refuses_a_plan_not_checked_against_the_cells_collision_model(sim_model, checked_doc, tmp_path):
    cfg, recipe, _ = sim_model
    doc = checked_doc
    check_plan_motion(Plan.from_dict(doc), recipe, cfg, "plan.yaml")            # checked: passes
    unchecked = yaml.safe_load(PLAN.read_text())                               # the committed plan: unchecked
    with pytest.raises(ConfigError, match="not checked against this cell's collision model.*nothing was moved"):
        check_plan_motion(Plan.from_dict(unchecked), recipe, cfg, "plan.yaml")
    check_plan_motion(Plan.from_dict(unchecked), recipe, load_cell_config(str(SIM.parent / "sim.yaml")),
                      "plan.yaml")                                             # a cell without a model: not asked
    other = copy.deepcopy(doc)
    other["model"]["motion"]["model_digest"] = "sha256:another-cell"
    other["plan_digest"] = content_digest({k: v for k, v in other.items() if k != "plan_digest"})
    with pytest.raises(ConfigError, match="another-cell.*this cell's is") as e:
        check_plan_motion(Plan.from_dict(other), recipe, cfg, "plan.yaml")
    assert e.value.field == "model.motion"
    # a cell that moved its fixture has another model: the checked plan is refused there
    raw = copy.deepcopy(cfg.raw)
    raw["collision"]["fixtures"] = [{"name": "clamp", "size_mm": [50, 50, 50], "pose": [300, 300, 25, 0, 0, 0]}]
    p = tmp_path / "cell.yaml"
    p.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match="another cell, fixture"):
        check_plan_motion(Plan.from_dict(doc), recipe, load_cell_config(str(p)), "plan.yaml")


def test_the_part_cycle_sends_the_planned_via_points_before_the_setting(rng, tmp_path):
    d = make_plan_dict(n_settings=2)
    via = np.eye(4)
    via[:3, 3] = [150.0, -50.0, 600.0]
    d["model"] = {"motion": {"model_digest": "sha256:x", "moves": [{"to": 1, "via": [via.tolist()]}]}}
    plan = Plan.from_dict(d)
    assert plan.settings[0].via_base_T_tcp == () and len(plan.settings[1].via_base_T_tcp) == 1
    cell = FakeCell(make_parts(1, lambda k: {"width": 25.0, "height": 12.0}), rng)
    targets = []
    cell.robot.move_hook = lambda n, T: targets.append(np.asarray(T, float))
    s = run_parts(cell, plan, "sha256:recipe-a", None, FakeMeasure(cell, rng), 1,
                  config=CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2))
    assert s.ended_by == "done"
    got = [tuple(np.round(T[:3, 3], 6)) for T in targets]
    assert got[:3] == [(100.0, -50.0, 400.0), (150.0, -50.0, 600.0), (110.0, -50.0, 400.0)]


def test_the_plan_schema_checks_the_via_points():
    d = make_plan_dict(n_settings=1)
    d["model"] = {"motion": {"model_digest": "sha256:x", "moves": [{"to": 0, "via": [[[1, 0, 0], [0, 1, 0]]]}]}}
    with pytest.raises(ConfigError) as e:
        Plan.from_dict(d)
    assert e.value.field.startswith("model.motion.moves[0].via[0]")


def test_viper_view_draws_the_arm_at_each_setting_and_each_moves_clearance(sim_model, checked_doc, tmp_path):
    from controller.cli.main import main
    from controller.cli.view_motion import draw_motion

    cfg, recipe, _ = sim_model
    fig = draw_motion(Plan.from_dict(checked_doc), recipe, cfg, n_path=5)
    title = fig.axes[0].get_title()
    for mv in checked_doc["model"]["motion"]["moves"]:
        assert f"{mv['to']}: {mv['min_clearance_mm']:.0f} mm" in title
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["home"] + [f"setting {s['index']}" for s in checked_doc["settings"]]
    unchecked = draw_motion(Plan.load(str(PLAN)), recipe, cfg, n_path=5)
    assert "not checked" in unchecked.axes[0].get_title()
    p = tmp_path / "plan.yaml"
    p.write_text(yaml.safe_dump(checked_doc))
    out = tmp_path / "arm.png"
    assert main(["view", str(RECIPE), "--plan", str(p), "--cell", str(SIM), "-o", str(out)]) == 0
    assert out.stat().st_size > 10_000


def test_the_run_refuses_a_robot_that_does_not_start_where_the_moves_were_checked(rng, checked_doc, tmp_path):
    """A robot reporting its joints must start at the plan's home joints or the last setting's
    (both starts of the first move were checked); at the home pose in another IK branch, or
    elsewhere, the run is refused before any motion."""
    plan = Plan.from_dict(checked_doc)
    motion = checked_doc["model"]["motion"]
    home_q = np.asarray(motion["home_joints_rad"])
    last_q = np.asarray(checked_doc["model"]["settings"][-1]["joints_rad"])

    def cell_at(q):
        cell = FakeCell(make_parts(1, lambda k: {"width": 25.0, "height": 12.0}), rng)
        cell.robot.joints = lambda: np.asarray(q, float)
        return cell

    def run(cell, parts):
        return run_parts(cell, plan, None, None, FakeMeasure(cell, rng), parts,
                         config=CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2))

    for q in (home_q + 0.01, last_q):                  # at home (within 0.05 rad), at the last setting
        assert run(cell_at(q), 0).ended_by == "done"
    other = home_q.copy()
    other[2] = -other[2]                                # the elbow's other branch
    cell = cell_at(other)
    with pytest.raises(ConfigError, match="not a start the plan's moves were checked from.*nothing was moved") as e:
        run(cell, 1)
    assert e.value.field == "model.motion.home_joints_rad" and cell.robot.n_moves == 0
    assert e.value.file == "<plan>"                     # a plan from a document; from a file, its path:
    p = tmp_path / "checked.yaml"
    p.write_text(yaml.safe_dump(checked_doc))
    with pytest.raises(ConfigError) as e:
        run_parts(cell, Plan.load(str(p)), None, None, FakeMeasure(cell, rng), 1,
                  config=CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2))
    assert e.value.file == str(p)


def test_an_unreachable_robot_is_the_runs_cannot_start_fault_before_the_joint_check(rng, checked_doc):
    """The start-joint check connects the robot to read its joints: a robot that cannot be reached is
    a StepFault (FAULT_ROBOT_CONNECTION; `viper run` says "cannot start ... Nothing was moved"),
    not an exception past the run's handlers."""
    from drivers.errors import DeviceConnectionError
    from controller.sequencer.messages import StepFault
    from controller.sequencer.result_codes import ResultCode

    cell = FakeCell(make_parts(1, lambda k: {"width": 25.0, "height": 12.0}), rng)
    cell.robot.joints = lambda: np.zeros(6)

    def refuse():
        raise DeviceConnectionError("no controller at 127.0.0.9:30004", device="robot")
    cell.robot.connect = refuse
    with pytest.raises(StepFault) as e:
        run_parts(cell, Plan.from_dict(checked_doc), None, None, FakeMeasure(cell, rng), 1,
                  config=CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2))
    assert e.value.code == ResultCode.FAULT_ROBOT_CONNECTION and "127.0.0.9" in str(e.value)
    assert cell.robot.n_moves == 0


def test_a_robot_parked_at_another_setting_starts_if_its_move_to_the_first_setting_is_allowed(rng, checked_doc):
    """A part can end parked at a setting other than the last (its move on to the next part's
    first setting checked and allowed); the next run starts there on a cell with a move checker
    when the checker allows that move, and is refused, naming the setting, when it does not
    (or with no checker)."""
    plan = Plan.from_dict(checked_doc)
    rec = checked_doc["model"]["settings"]
    assert len(rec) >= 2
    k = int(rec[0].get("index", 0))                     # parked at the first setting: not home, not the last
    q = np.asarray(rec[0]["joints_rad"], float)

    class Moves:
        def __init__(self, ok):
            self.ok, self.asked = ok, []

        def allowed(self, plan, a, s, away_mm=None):
            self.asked.append((a, s, away_mm))
            return self.ok, "" if self.ok else "forearm / post at 3 mm"

    def run(moves, parts):
        cell = FakeCell(make_parts(max(parts, 1), lambda _: {"width": 25.0, "height": 12.0}), rng)
        cell.robot.joints = lambda: q
        cfg = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2)
        cfg.moves = moves
        return cell, run_parts(cell, plan, None, None, FakeMeasure(cell, rng), parts, config=cfg)

    yes = Moves(True)
    _, s = run(yes, 0)
    assert s.ended_by == "done" and yes.asked == [(k, plan.settings[0].index, 0.0)]
    for moves in (Moves(False), None):
        with pytest.raises(ConfigError, match="not a start the plan's moves were checked from") as e:
            run(moves, 1)
        if moves is not None:
            assert f"setting {k}'s, whose move to the first setting" in str(e.value) and "forearm / post" in str(e.value)
