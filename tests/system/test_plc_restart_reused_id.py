"""A station killed between the store's commit and the PLC write, and a PLC that restarted
meanwhile and presents the same part id again (a reused id: another part), over Modbus TCP.

The station's real driver (pymodbus) against the Modbus PLC emulator running the PLC program
of sim/plc_program.py; robot, lens, camera are the unit tests' FAKES
(tests/unit/test_cycle_fakes.py). The first station dies right after part 1002's pass is
durable, before the PLC heard of it. The PLC restarts (a new server: its memory, the
station's outputs in it included, is zero) and presents part id 1002 again, a part this
station never inspected, out of tolerance. The stored pass must not reach it: the verdict
the PLC latches for it comes from an inspection of it (a new row), and it is a reject."""
from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from drivers.cell_config import load_cell_config
from sim.modbus_plc_server import ModbusPlcServer
from sim.sim_plc import PartFeeder, verdict_violations
from waits import wait_until  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
UNIT = ROOT / "tests" / "unit"
SIGNALS = load_cell_config(str(ROOT / "config" / "cells" / "hil.yaml")).plc.signals

# a station on the real driver; argv: port, db, parts, offset_mm (measured - nominal), kill after commit N
CHILD = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    from controller.measure.records import EntityMeasurement
    from controller.plan_model import Plan
    from controller.sequencer.cycle import CycleConfig, run_parts
    from controller.sequencer.heartbeat import Heartbeat
    from controller.store import ResultsStore
    from drivers.cell_config import load_cell_config
    from drivers.modbus_plc import ModbusPlc
    from test_cycle_fakes import FakeCell, make_plan_dict

    port, db, n_parts, offset, kill_at = (int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), float(sys.argv[4]),
                                          int(sys.argv[5]))
    cfg = load_cell_config("config/cells/hil.yaml")
    cell = FakeCell([], np.random.default_rng(1))
    cell.plc = plc = ModbusPlc("127.0.0.1", port, signals=cfg.plc.signals, timeout_s=1.0)
    plan = Plan.from_dict(make_plan_dict())
    measure = lambda frame, s: {n: EntityMeasurement(True, 0.0, plan.entities[n].nominal_mm + offset, {})
                                for n in s.entities}
    store = ResultsStore(db)
    finalise, commits = store.finalise_part, []
    def finalise_then_die(*a, **kw):                 # killed between the commit and the PLC write
        finalise(*a, **kw)
        commits.append(1)
        if len(commits) == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
    store.finalise_part = finalise_then_die
    heartbeat = Heartbeat(plc, 0.05)
    heartbeat.start()
    try:
        s = run_parts(cell, plan, None, store, measure, n_parts,
                      config=CycleConfig.from_cell_config(cfg, part_timeout_s=10, ack_timeout_s=5))
    finally:
        heartbeat.stop()
        plc.close()
    print(s.ended_by, s.reason, flush=True)
    sys.exit(0 if s.ended_by == "done" else 1)
""")


@pytest.fixture(autouse=True)
def quiet_pymodbus():
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


def station(port, db, n_parts, offset_mm=0.0, kill_at=0):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(UNIT), str(ROOT), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-c", CHILD, str(port), str(db), str(n_parts), str(offset_mm),
                           str(kill_at)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)




@pytest.mark.timeout(300)        # a bound for a hang, not a measurement
def test_a_stored_pass_is_not_told_to_another_part_under_its_id_after_a_plc_restart(tmp_path):
    db = tmp_path / "r.db"
    first = PartFeeder([1001, 1002], result_timeout_s=60, ack_timeout_s=5, interval_s=0.02)
    with ModbusPlcServer(SIGNALS, feeder=first) as srv:
        dead = station(srv.port, db, 2, kill_at=2)
        assert dead.returncode == -signal.SIGKILL, dead.stdout + dead.stderr
    with ResultsStore(db) as store:
        rows = store.parts()
    assert [(r["part_id"], r["verdict"], r["plc_verdict"], r["plc_acked"]) for r in rows] == \
        [("1001", "pass", "pass", 1), ("1002", "pass", None, None)]      # durable, never told
    # the PLC restarted: new memory, the station's outputs in it zero; it presents id 1002 again
    second = PartFeeder([1002, 1003], result_timeout_s=60, ack_timeout_s=5, interval_s=0.02)
    with ModbusPlcServer(SIGNALS, feeder=second) as srv:
        assert srv.get("inspection_id") == 0 and srv.get("part_id_out") == 0
        run = station(srv.port, db, 2, offset_mm=1.0)                      # both parts 1 mm too long
        wait_until(lambda: len(second.results) >= 2, 10, "the PLC to book both parts")
    with ResultsStore(db) as store:
        rows = store.parts()
    latched = {r.part_id: r for r in second.results if r.latched}
    assert set(latched) == {1002, 1003}, second.results
    # what the restarted PLC latched for its part 1002 is an inspection of THAT part
    assert latched[1002].inspection_id != rows[1]["id"], (second.results, rows)
    assert latched[1002].verdict == "fail", second.results
    told = {r["id"]: r for r in rows}[latched[1002].inspection_id]
    assert told["part_id"] == "1002" and told["verdict"] == "reject" and told["plc_acked"] == 1
    assert verdict_violations(second.results, rows[2:]) == []
    assert run.returncode == 0, (run.stdout + run.stderr, second.results, rows)
    # the first 1002's pass was never told, and its part is not the PLC's any more: a reject
    assert rows[1]["verdict"] == "reject" and rows[1]["result_code"] == int(RC.ABORTED_RESTART), rows[1]
    assert rows[1]["plc_verdict"] is None


@pytest.mark.timeout(300)        # a bound for a hang, not a measurement
def test_a_plc_restarted_during_the_inspection_gets_no_verdict_for_the_inspection_it_lost(tmp_path, rng):
    """The PLC restarts while part 1001 is inspected and presents 1001 again. The heartbeat
    thread (which shares the driver, as in ``viper run``) meets the dropped link first, and the
    driver reconnects on its next request, so the station sees no link fault; the PLC's
    memory no longer holds busy and the inspection's echo. The station must raise no verdict
    under the inspection id the PLC never took: the part gets none (withdrawn) and is
    inspected again under a new id, which the PLC latches. Before the fix result_valid rose
    with inspection id 1 on the restarted PLC, and the emulated PLC program latched that
    verdict, of an inspection begun before its restart, for the part it presented after it."""
    import numpy as np

    from controller.measure.records import EntityMeasurement
    from controller.plan_model import Plan
    from controller.sequencer.cycle import CycleConfig, run_parts
    from controller.sequencer.heartbeat import Heartbeat
    from drivers.modbus_plc import ModbusPlc

    sys.path.insert(0, str(UNIT))
    from test_cycle_fakes import FakeCell, make_plan_dict

    cfg = load_cell_config(str(ROOT / "config" / "cells" / "hil.yaml"))
    first = PartFeeder([1001], result_timeout_s=60, ack_timeout_s=5, interval_s=0.02)
    again = PartFeeder([1001, 1002], result_timeout_s=60, ack_timeout_s=5, interval_s=0.02)
    servers = [ModbusPlcServer(SIGNALS, feeder=first).start()]

    def restart_plc(n):                      # first capture of part 1001: the PLC power-cycles
        if n == 1:
            port = servers[0].port
            servers[0].stop()
            servers.append(ModbusPlcServer(SIGNALS, feeder=again, port=port).start())
            wait_until(lambda: servers[1].get("start"), 10, "the restarted PLC to present a part")
            wait_until(lambda: heartbeat.failures >= 1, 10, "the heartbeat to meet the dropped link")

    try:
        cell = FakeCell([], np.random.default_rng(2))
        cell.plc = ModbusPlc("127.0.0.1", servers[0].port, signals=SIGNALS, timeout_s=1.0)
        cell.plc.connect()
        heartbeat = Heartbeat(cell.plc, 0.05)
        cell.camera.hook = restart_plc
        plan = Plan.from_dict(make_plan_dict())
        nominal = lambda frame, s: {n: EntityMeasurement(True, 0.0, plan.entities[n].nominal_mm, {})  # noqa: E731
                                    for n in s.entities}
        heartbeat.start()
        try:
            with ResultsStore(tmp_path / "r.db") as store:
                s = run_parts(cell, plan, None, store, nominal, 3,
                              config=CycleConfig.from_cell_config(cfg, part_timeout_s=10, ack_timeout_s=3))
                rows = store.parts()
        finally:
            heartbeat.stop()
        wait_until(lambda: len(again.results) >= 2, 10, "the restarted PLC to book two parts")
        writes = servers[1].writes()
        cell.plc.close()
    finally:
        for srv in servers:
            srv.stop()
    cur, rises = {}, []
    for _, name, value in writes:               # result_valid's rises on the restarted PLC
        if name == "result_valid" and value and not cur.get("result_valid"):
            rises.append((cur.get("part_id_out"), cur.get("inspection_id")))
        cur[name] = value
    assert (1001, rows[0]["id"]) not in rises, (rises, rows)
    assert s.ended_by == "done", s.reason
    assert [(r["part_id"], r["result_code"]) for r in rows] == \
        [("1001", int(RC.REJECT_WITHDRAWN)), ("1001", 0), ("1002", 0)], rows
    assert "no longer holds this inspection" in rows[0]["reason"] and rows[0]["plc_verdict"] is None
    assert rises == [(1001, rows[1]["id"]), (1002, rows[2]["id"])]
    assert verdict_violations(again.results, rows[1:]) == []
