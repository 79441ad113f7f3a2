"""The in-process sim robot checks its own moves on a cell with a collision: section, as the UR
emulator does (sim/sim_robot.py use_motion_check, sim/sim_robot_check.py; docs/motion.md "The
emulator's contact stop"): the arm `viper run` builds for config/cells/sim_motion.yaml
(controller/run_setup.py build_run_cell, sim/sim_cell.py wire_run) gets the planner's contact
check by its entry point and starts in the plan's home joints; the committed plan runs clean, a
forged plan driving the camera into the part ends in the cycle's protective-stop fault (part
rejected, recorded once). The camera is a FAKE (no rendering) and the measurement a stand-in at
the nominal: the robot, its check, the sequencer and the store are the real ones."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.measure.records import EntityMeasurement
from controller.plan_model import Plan
from controller.recipe import load_recipe
from controller.run_setup import build_run_cell, gate_plan
from controller.sequencer.cycle import run_parts
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from drivers.cell_config import load_cell_config
from drivers.errors import DeviceFault, SetpointOutOfRange
from sim.sim_robot import SimRobot
from forged_plans import TOP, forged_plan
from test_cycle_fakes import FakeCamera

ROOT = Path(__file__).resolve().parents[2]
CELL = ROOT / "config" / "cells" / "sim_motion.yaml"
PLAN = ROOT / "config" / "plans" / "sim_motion" / "stepped_block.yaml"
RECIPE = ROOT / "config" / "recipes" / "stepped_block.yaml"


class Walk:
    def __init__(self, clear, where, q, reason="", contact=False):
        self.clear, self.where, self.q, self.reason, self.contact = clear, where, np.asarray(q, float), reason, contact


class TableCheck:
    """A fake check: the next walk is the one queued."""

    def __init__(self):
        self.walks, self.asked = [], []

    def movel(self, q, Ta, Tb):
        self.asked.append((np.array(q), np.array(Ta), np.array(Tb)))
        return self.walks.pop(0)


def test_the_sim_robot_stops_at_a_contact_and_refuses_a_line_it_cannot_follow():
    """With a check: a clear move ends in the walk's joints; a contact stops at its fraction in a
    protective stop naming the pair (recover() clears it); a line the check cannot follow is
    refused with no motion. Without one: no joints, nothing asked."""
    home = np.eye(4)
    home[:3, 3] = [400.0, 0.0, 300.0]
    r = SimRobot(home=home)
    r.connect()
    assert r.joints is None
    check = TableCheck()
    r.use_motion_check(check, np.zeros(6))
    assert np.array_equal(r.joints(), np.zeros(6))
    A, B = home.copy(), home.copy()
    A[0, 3], B[0, 3] = 500.0, 300.0
    check.walks.append(Walk(True, 1.0, np.full(6, 0.1)))
    r.move_to(A, 100, 1000)
    assert np.allclose(r.joints(), 0.1) and np.allclose(check.asked[0][1], home)   # walked from the home pose
    check.walks.append(Walk(False, 0.25, np.full(6, 0.2), "camera / post 0.4 mm apart", contact=True))
    with pytest.raises(DeviceFault) as ei:
        r.move_to(B, 100, 1000)
    assert ei.value.code == "PROTECTIVE_STOP" and "camera / post" in str(ei.value)
    assert r.state().protective_stop and np.allclose(r.pose()[:3, 3], [450.0, 0.0, 300.0])   # 25 % of 500 -> 300
    assert np.allclose(r.joints(), 0.2)
    r.recover()
    check.walks.append(Walk(False, 0.0, np.full(6, 0.2), "no inverse kinematics on the line"))
    with pytest.raises(SetpointOutOfRange, match="cannot be followed"):
        r.move_to(A, 100, 1000)
    assert np.allclose(r.pose()[:3, 3], [450.0, 0.0, 300.0]) and r.moves == 1 and not r.state().protective_stop
    free = SimRobot(home=home)
    free.connect()
    free.move_to(B, 100, 1000)
    assert free.joints is None and free.q is None


def _run(tmp_path, name, plan_file):
    cfg = load_cell_config(str(CELL))
    recipe = load_recipe(str(RECIPE))
    plan = Plan.load(str(plan_file))
    gate_plan(plan, str(plan_file), recipe, cfg)                 # viper run's checks before motion pass
    built = build_run_cell(cfg, recipe, seed=0, parts=1, plan=plan)
    built.cell.camera = FakeCamera(np.random.default_rng(0))
    store = ResultsStore(tmp_path / f"{name}.db")
    try:
        s = run_parts(built.cell, plan, recipe, store, lambda frame, setting: {
            n: EntityMeasurement(True, 0.0, plan.entities[n].nominal_mm) for n in setting.entities}, 1,
            config=built.config)
        rows = [(p["part_id"], p["verdict"], p["result_code"]) for p in store.parts()]
        stopped = built.cell.robot.state().protective_stop
    finally:
        store.close()
        built.cell.close()
    return cfg, plan, built.cell.robot, s, rows, stopped


def test_in_process_a_forged_colliding_plan_faults_and_the_checked_plan_runs_clean(tmp_path):
    cfg, plan, robot, ok, rows, stopped = _run(tmp_path, "ok", PLAN)
    assert ok.ended_by == "done" and [o.verdict for o in ok.outcomes] == ["pass"], ok.reason
    assert robot.motion_check.digest == plan.model["motion"]["model_digest"]      # the plan's model
    assert not stopped and rows == [("1001", "pass", int(RC.OK))]
    last = plan.settings[-1].index
    assert np.allclose(robot.q, plan.model["settings"][last]["joints_rad"], atol=1e-6)   # the checked branch

    cfg, _, robot, bad, rows, stopped = _run(tmp_path, "bad", forged_plan(tmp_path, cfg.base_T_part, keep_motion=True))
    assert bad.ended_by == "fault" and [o.code for o in bad.outcomes] == [RC.FAULT_PROTECTIVE_STOP]
    assert rows == [("1001", "reject", int(RC.FAULT_PROTECTIVE_STOP))]                   # recorded once
    assert "camera / part" in bad.outcomes[0].reason and stopped
    top_z = cfg.base_T_part[2] + TOP[2]             # stopped where the camera's front meets the top face
    assert abs(robot.commanded_pose()[2, 3] - (top_z + 60.0)) < 3.0, robot.commanded_pose()
