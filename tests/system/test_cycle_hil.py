"""The part cycle through the REAL drivers (ur_rtde, pyserial, pymodbus) against
the wire-level emulators: UR controller (subprocess), EF-232 (TCP), Modbus PLC
with its part feeder. The camera is the in-process sim (no camera wire
protocol) and the measurement a stand-in (nominal + planned error): this is
about sequencing, faults and the PLC record over real sockets."""
from __future__ import annotations

import os
import socket
import time

import numpy as np
import pytest
import yaml

from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.engine import RunEngine
from controller.measure.records import EntityMeasurement
from controller.sequencer.packml import Command, State
from controller.plan_model import Plan
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from drivers.cell_config import parse_cell_config
from drivers.factory import build_cell
from sim.ef232_emulator import EF232Emulator
from sim.modbus_plc_server import ModbusPlcServer
from sim.sim_lens import EF232Controller
from sim.sim_plc import PartFeeder
from ur_fixtures import ur_emulator  # noqa: F401  (fixture)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ENTS = {"width": dict(nominal_mm=25.0, tolerance_mm=0.01, threshold=0.95, mean_mm=0.0005, sd_mm=0.002),
        "height": dict(nominal_mm=12.0, tolerance_mm=0.02, threshold=0.9, mean_mm=0.0, sd_mm=0.003)}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class HilCell:
    """Emulators + the cell built by the factory from config/cells/hil.yaml."""

    def __init__(self, ur, n_parts: int, feeder_fault=None):
        with open(os.path.join(ROOT, "config", "cells", "hil.yaml")) as fh:
            raw = yaml.safe_load(fh)
        self.ur = ur("--time-scale", "0", "--unlock-delay", "0")
        raw["robot"]["host"] = self.ur.host
        with open(os.path.join(ROOT, "config", "cells", "sim.yaml")) as fh:   # hil.yaml's camera is GigE: the sim's
            raw["camera"] = yaml.safe_load(fh)["camera"]
        raw["robot_error"] = {"translation_sd_mm": 0.0, "rotation_sd_rad": 0.0, "seed": 0}
        lens_port, plc_port = free_port(), free_port()
        raw["lens"]["port"] = f"socket://127.0.0.1:{lens_port}"
        raw["plc"]["port"] = plc_port
        self.cfg = parse_cell_config(raw, os.path.join(ROOT, "config", "cells", "hil.yaml"))
        self.lens_emu = EF232Emulator(EF232Controller.from_lens_config(self.cfg.lens), tcp_host="127.0.0.1",
                                      tcp_port=lens_port, pty=False).start()
        self.feeder = PartFeeder(list(range(1001, 1001 + n_parts)), result_timeout_s=180, ack_timeout_s=5,
                                 interval_s=0.0, fault=feeder_fault)
        self.plc_srv = ModbusPlcServer(self.cfg.plc.signals, host="127.0.0.1", port=plc_port,
                                       device_id=self.cfg.plc.device_id, feeder=self.feeder)
        self.plc_srv.start()
        self.cell = build_cell(self.cfg)

    def close(self):
        try:
            self.cell.close()
        finally:
            self.plc_srv.stop()
            self.lens_emu.stop()


@pytest.fixture
def hil(ur_emulator):
    made = []

    def make(n_parts, feeder_fault=None):
        h = HilCell(ur_emulator, n_parts, feeder_fault)
        made.append(h)
        return h
    yield make
    for h in made:
        h.close()


def plan_near(home: np.ndarray) -> Plan:
    settings = []
    for k, names in enumerate((["width"], ["height"])):
        pose = home.copy()
        pose[:3, 3] += [30.0 * k, -20.0, -40.0]
        settings.append(dict(index=k, base_T_tcp=pose.tolist(), focus_counts=600 + 100 * k,
                             aperture_step=16 + 8 * k,
                             entities={n: dict(mean_mm=ENTS[n]["mean_mm"], sd_mm=ENTS[n]["sd_mm"],
                                               p_planned=0.97) for n in names}))
    return Plan.from_dict(dict(recipe_digest="sha256:hil",
                               entities={n: {k: v for k, v in e.items() if k in ("nominal_mm", "tolerance_mm",
                                                                                  "threshold")}
                                         for n, e in ENTS.items()},
                               settings=settings))


class StandInMeasure:
    def __init__(self, rng):
        self.rng, self.hook = rng, None

    def __call__(self, frame, setting):
        if self.hook:
            self.hook()
        return {n: EntityMeasurement(True, 0.0, ENTS[n]["nominal_mm"] +
                                     float(se.error.distribution.sample(self.rng, None)), {})
                for n, se in setting.entities.items()}


def prepare(h):
    h.cell.robot.connect()
    return plan_near(np.asarray(h.cell.robot.pose()))


def wait_results(feeder, n, timeout=3.0):
    """The feeder books a part when its handshake ends (a server task, a moment later)."""
    deadline = time.monotonic() + timeout
    while len(feeder.results) < n and time.monotonic() < deadline:
        time.sleep(0.01)
    return feeder.results


def plc_saw_equals_store(feeder, store):
    seen = {r.part_id: r for r in feeder.results}
    for p in store.parts():
        r = seen.get(int(p["part_id"]))
        if r is not None and p["plc_verdict"] is not None:
            assert (r.verdict == "pass") == (p["plc_verdict"] == "pass"), (r, p)
            assert r.result_code == p["plc_result_code"]


def test_hil_parts_run_and_plc_agrees(hil, tmp_path, rng):
    h = hil(3)
    plan = prepare(h)
    with ResultsStore(tmp_path / "r.db") as store:
        s = run_parts(h.cell, plan, "sha256:hil", store, StandInMeasure(rng), 3,
                      config=CycleConfig.from_cell_config(h.cfg, part_timeout_s=5, ack_timeout_s=5))
        assert s.ended_by == "done" and s.state is State.COMPLETE, s.reason
        assert [o.part_id for o in s.outcomes] == ["1001", "1002", "1003"]
        assert all(o.verdict == "pass" for o in s.outcomes)
        assert [(r.part_id, r.verdict, r.acknowledged) for r in wait_results(h.feeder, 3)] == \
               [(1001, "pass", True), (1002, "pass", True), (1003, "pass", True)]
        plc_saw_equals_store(h.feeder, store)


@pytest.mark.parametrize("fault,code,state", [
    ("protective_stop", RC.FAULT_PROTECTIVE_STOP, State.ABORTED),
    ("drop", RC.FAULT_ROBOT_CONNECTION, State.ABORTED),
    ("lens_error", RC.FAULT_LENS, State.HELD),
    ("lens_timeout", RC.FAULT_LENS_TIMEOUT, State.HELD),
    ("black_frame", RC.FAULT_BAD_FRAME, State.HELD),
])
def test_hil_device_faults(hil, tmp_path, rng, fault, code, state):
    h = hil(3)
    plan = prepare(h)
    meas = StandInMeasure(rng)
    n = {"calls": 0}

    def inject():
        n["calls"] += 1
        if n["calls"] != 3:                     # part 2, after its first setting
            return
        if fault in ("protective_stop", "drop"):
            h.ur.control(f"fault {fault}" + (" 0.2" if fault == "drop" else ""))
        elif fault == "lens_error":
            h.lens_emu.controller.inject_error(4, "fa")
        elif fault == "lens_timeout":
            h.lens_emu.controller.inject_no_reply("fa", count=3)
        else:
            h.cell.camera.inject("black")
    meas.hook = inject
    ccfg = CycleConfig.from_cell_config(h.cfg, part_timeout_s=5, ack_timeout_s=5)
    with ResultsStore(tmp_path / "r.db") as store:
        eng = RunEngine(h.cell, measure=meas)
        s = run_parts(h.cell, plan, None, store, meas, 3, config=ccfg, engine=eng)
        assert s.state is state and code.name in s.reason, (s.state, s.reason)
        rows = store.parts()
        assert [r["part_id"] for r in rows] == ["1001", "1002"]
        assert rows[1]["verdict"] == "reject" and rows[1]["result_code"] == int(code)
        meas.hook = None
        h.cell.camera.inject(None)
        h.lens_emu.controller.clear_faults()
        if state is State.ABORTED:
            eng.command(Command.CLEAR)
        s2 = run_parts(h.cell, plan, None, store, meas, 1, config=ccfg, engine=eng)
        assert s2.ended_by == "done", s2.reason
        ids = [r["part_id"] for r in store.parts()]
        assert ids == ["1001", "1002", "1003"]                      # recorded once, next part ran
        assert store.parts()[2]["verdict"] == "pass"
        wait_results(h.feeder, 3)
        plc_saw_equals_store(h.feeder, store)
        seen = {r.part_id: r for r in h.feeder.results}
        assert seen[1002].verdict == "fail" and seen[1002].result_code == int(code)


def test_hil_plc_disconnect_before_ack(hil, tmp_path, rng):
    h = hil(2, feeder_fault="disconnect_before_ack")
    plan = prepare(h)
    ccfg = CycleConfig.from_cell_config(h.cfg, part_timeout_s=5, ack_timeout_s=2)
    with ResultsStore(tmp_path / "r.db") as store:
        s = run_parts(h.cell, plan, None, store, StandInMeasure(rng), 2, config=ccfg)
        assert s.state is State.HELD and "FAULT_PLC" in s.reason, s.reason
        (r,) = store.parts()
        # the PLC latched the pass it was told; the row says it told pass, and whether the
        # acknowledge was seen (re-read after the link came back) or not (then rejected)
        (latched,) = [x for x in wait_results(h.feeder, 1) if x.latched]
        assert (latched.part_id, latched.verdict, latched.inspection_id) == (1001, "pass", r["id"])
        assert r["plc_verdict"] == "pass"
        if r["plc_acked"] == 1:
            assert r["verdict"] == "pass"
        else:
            assert r["verdict"] == "reject" and r["result_name"].startswith("FAULT_PLC")
