"""The cycle against the in-process SIMULATED cell backends (sim/: SimRobot,
SimLens over the EF-232 state machine, SimCamera, SimPlc with its PartFeeder),
built by drivers.factory from config/cells/sim.yaml. Checks that the station
handshake matches the feeder's, that what the PLC saw equals the store, and
the fault paths through the sims' own fault injection. The measurement is a
stand-in (nominal + planned error), not the edge measurement."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.engine import RunEngine
from controller.measure.records import EntityMeasurement
from controller.sequencer.packml import Command, State
from controller.plan_model import Plan
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from test_cycle_fakes import make_plan_dict

factory = pytest.importorskip("drivers.factory")
cell_config = pytest.importorskip("drivers.cell_config")

CELL = Path(__file__).resolve().parents[2] / "config" / "cells" / "sim.yaml"


def build(n_parts=4):
    cfg = cell_config.load_cell_config(str(CELL))
    # the sim robot's reached pose carries the seed's positioning error (0.17 mm, 0.017 rad sd),
    # far above the cell's pose tolerance: zero it here, this test is about the sequencing
    cfg = dataclasses.replace(cfg, robot_error={"translation_sd_mm": 0.0, "rotation_sd_rad": 0.0, "seed": 0})
    cell = factory.build_cell(cfg)
    cell.plc.feeder.part_ids = list(range(1001, 1001 + n_parts))
    cell.plc.feeder.interval_s = 0.0
    return cfg, cell


def plan_for_cell():
    d = make_plan_dict()
    for k, s in enumerate(d["settings"]):
        pose = np.array([[0.0, 1.0, 0.0, -480.0 + 20 * k], [1.0, 0.0, 0.0, -130.0],
                         [0.0, 0.0, -1.0, 450.0], [0, 0, 0, 1]])
        s["base_T_tcp"] = pose.tolist()
        s["focus_counts"] = 700 + 50 * k
        s["aperture_step"] = 16 + 8 * k
    return Plan.from_dict(d)


class StandInMeasure:
    def __init__(self, rng):
        self.rng = rng
        self.hook = None

    def __call__(self, frame, setting):
        if self.hook:
            self.hook()
        out = {}
        for name, se in setting.entities.items():
            nominal = {"width": 25.0, "height": 12.0}[name]
            mm = nominal + float(se.error.distribution.sample(self.rng, None))
            out[name] = EntityMeasurement(True, mm * 40, mm, {"source": "stand-in"})
        return out


def plc_saw_equals_store(cell, store):
    seen = {r.part_id: r for r in cell.plc.feeder.results}
    for p in store.parts():
        r = seen.get(int(p["part_id"]))
        if r is None:
            continue
        assert (r.verdict == "pass") == (p["plc_verdict"] == "pass"), (r, p)
        assert r.result_code == p["plc_result_code"]


@pytest.fixture
def store(tmp_path):
    s = ResultsStore(tmp_path / "r.db")
    yield s
    s.close()


def test_sim_cell_runs_parts_and_plc_agrees(store, rng):
    cfg, cell = build(4)
    try:
        s = run_parts(cell, plan_for_cell(), "sha256:recipe-a", store, StandInMeasure(rng), 4,
                      config=CycleConfig.from_cell_config(cfg, part_timeout_s=2.0, ack_timeout_s=2.0))
        assert s.ended_by == "done" and s.state is State.COMPLETE, s.reason
        assert [o.part_id for o in s.outcomes] == ["1001", "1002", "1003", "1004"]
        assert all(o.verdict == "pass" and o.plc_acked for o in s.outcomes)
        assert [r.verdict for r in cell.plc.feeder.results] == ["pass"] * 4
        assert all(r.acknowledged for r in cell.plc.feeder.results)
        plc_saw_equals_store(cell, store)
    finally:
        cell.close()


@pytest.mark.parametrize("inject,code,state", [
    (lambda cell: cell.robot.inject_fault("protective_stop"), RC.FAULT_PROTECTIVE_STOP, State.ABORTED),
    (lambda cell: cell.robot.inject_fault("drop"), RC.FAULT_ROBOT_CONNECTION, State.ABORTED),
    (lambda cell: cell.lens.controller.inject_error(4, "fa"), RC.FAULT_LENS, State.HELD),
    (lambda cell: cell.lens.controller.inject_no_reply("fa"), RC.FAULT_LENS_TIMEOUT, State.HELD),
    (lambda cell: cell.camera.inject("black"), RC.FAULT_BAD_FRAME, State.HELD),
    (lambda cell: cell.plc.inject("disconnect"), RC.FAULT_PLC, State.HELD),
], ids=["protective-stop", "robot-drop", "lens-error", "lens-timeout", "black-frame", "plc-drop"])
def test_sim_cell_faults(store, rng, inject, code, state):
    cfg, cell = build(3)
    meas = StandInMeasure(rng)
    calls = {"n": 0}

    def on_measure():
        calls["n"] += 1
        if calls["n"] == 3:                  # part 2, after its first setting
            inject(cell)
    meas.hook = on_measure
    try:
        eng = RunEngine(cell, measure=meas)
        ccfg = CycleConfig.from_cell_config(cfg, part_timeout_s=2.0, ack_timeout_s=2.0)
        s = run_parts(cell, plan_for_cell(), None, store, meas, 3, config=ccfg, engine=eng)
        assert s.state is state and code.name in s.reason, (s.state, s.reason)
        rows = store.parts()
        assert [r["part_id"] for r in rows] == ["1001", "1002"]
        assert rows[1]["verdict"] == "reject" and rows[1]["result_code"] == int(code)
        plc_saw_equals_store(cell, store)
        meas.hook = None
        cell.camera.inject(None)
        if state is State.ABORTED:
            if code is RC.FAULT_PROTECTIVE_STOP:
                cell.robot.clear_faults()
            eng.command(Command.CLEAR)
        s2 = run_parts(cell, plan_for_cell(), None, store, meas, 1, config=ccfg, engine=eng)
        assert s2.ended_by == "done", s2.reason
        assert s2.outcomes[0].verdict == "pass"
        ids = [r["part_id"] for r in store.parts()]
        assert len(ids) == len(set(ids)) == 3                     # no part inspected twice
        plc_saw_equals_store(cell, store)
        seen = {r.part_id: r for r in cell.plc.feeder.results}
        assert seen[1002].verdict == "fail" and seen[1002].result_code == int(code)
        assert seen[1003].verdict == "pass"
    finally:
        cell.close()
