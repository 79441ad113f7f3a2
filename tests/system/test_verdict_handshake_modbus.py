"""Every verdict bound to one inspection, over Modbus TCP (issue 14, the PLC boundary):
the station's real driver (pymodbus) against the Modbus PLC emulator running the PLC
program of sim/sim_plc.py. Robot, lens, camera and measurement are the unit tests'
FAKES (tests/unit/test_cycle_fakes.py): this is about the PLC link.

- a station killed (SIGKILL) just after result_valid = 1: the PLC takes the stale
  result_valid for no later part (issue 14: 1003, 1004, 1005 and 1007 passed with no
  rows); and killed mid-inspection with the PLC's heartbeat watchdog on;
- a PLC link dropped before the acknowledge, then Unhold: an old acknowledge is not
  counted for a verdict told again (issue 14: the PLC latched PASS, the db said it was
  told reject);
- the PLC withdraws a part mid-cycle: no verdict for it, none for the next part."""
from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from controller.measure.records import EntityMeasurement
from controller.plan_model import Plan
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.engine import RunEngine
from controller.sequencer.packml import State
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from drivers.cell_config import load_cell_config
from drivers.modbus_plc import ModbusPlc
from sim.modbus_plc_server import ModbusPlcServer
from sim.sim_plc import PartFeeder

ROOT = Path(__file__).resolve().parents[2]
UNIT = ROOT / "tests" / "unit"
sys.path.insert(0, str(UNIT))
from test_cycle_fakes import FakeCell, make_plan_dict  # noqa: E402
from waits import wait_until  # noqa: E402

CELL = load_cell_config(str(ROOT / "config" / "cells" / "hil.yaml"))
SIGNALS = CELL.plc.signals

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

    port, db, n_parts, kill = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4]
    cfg = load_cell_config("config/cells/hil.yaml")
    cell = FakeCell([], np.random.default_rng(1))
    plc = ModbusPlc("127.0.0.1", port, signals=cfg.plc.signals, timeout_s=1.0)
    cell.plc = plc
    told = {"n": 0}
    write = plc.write
    def killing_write(signal_name, value):
        write(signal_name, value)
        if kill == "after_result_valid" and signal_name == "result_valid" and value:
            told["n"] += 1
            if told["n"] == 2:                        # part 2's verdict is valid: die
                os.kill(os.getpid(), signal.SIGKILL)
    plc.write = killing_write
    if kill == "mid_inspection":
        cell.camera.hook = lambda n: os.kill(os.getpid(), signal.SIGKILL) if n == 3 else None
    plan = Plan.from_dict(make_plan_dict())
    measure = lambda frame, s: {n: EntityMeasurement(True, 0.0, plan.entities[n].nominal_mm, {})
                                for n in s.entities}
    heartbeat = Heartbeat(plc, 0.05)
    store = ResultsStore(db)
    heartbeat.start()
    try:
        s = run_parts(cell, plan, None, store, measure, n_parts,
                      config=CycleConfig.from_cell_config(cfg, part_timeout_s=60, ack_timeout_s=20))
    finally:
        heartbeat.stop()
        plc.close()
    print(s.ended_by, s.reason, flush=True)
    sys.exit(0 if s.ended_by == "done" else 1)
""")


@pytest.fixture(autouse=True)
def quiet_pymodbus():
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


# Bounds, not measurements (a loaded machine, load 9-14, starts a child in tens of seconds): every
# wait below is on a condition; these only bound a hang. The PLC's result timeout is not under
# test and is longer than any child's start; its clear timeout (how long it waits for a dead
# station's result_valid to drop) and heartbeat watchdog are many station poll / heartbeat
# periods, so a live station on a loaded machine is never taken for a dead one.
CHILD_TIMEOUT_S = 600
RESULT_TIMEOUT_S = 600.0
CLEAR_TIMEOUT_S = 5.0
WATCHDOG_S = 3.0
WAIT_S = 120.0


def child(port, db, n_parts, kill="none"):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(UNIT), str(ROOT), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-c", CHILD, str(port), str(db), str(n_parts), kill], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=CHILD_TIMEOUT_S)




def strict_violations(feeder, rows):
    """The invariant with inspection ids (sim.sim_plc.verdict_violations)."""
    from sim.sim_plc import verdict_violations
    return verdict_violations(feeder.results, rows)


def latched_without_a_row(feeder, rows):
    """PLC-latched verdicts that no row of the same part id says it told (works for any
    version of the emulator: by part id and verdict only)."""
    out = []
    for r in feeder.results:
        if not getattr(r, "latched", r.verdict in ("pass", "fail")):
            continue
        want = "pass" if r.verdict == "pass" else "reject"
        if not any(p["part_id"] == str(r.part_id) and (p["plc_verdict"] or p["verdict"]) == want and
                   (p["plc_result_code"] if p["plc_verdict"] else p["result_code"]) == r.result_code
                   for p in rows):
            out.append(r)
    return out


def test_a_killed_stations_result_valid_is_no_verdict_for_any_later_part(tmp_path):
    feeder = PartFeeder(list(range(1001, 1008)), result_timeout_s=RESULT_TIMEOUT_S, ack_timeout_s=CLEAR_TIMEOUT_S,
                        interval_s=0.02)
    with ModbusPlcServer(SIGNALS, feeder=feeder) as srv:
        db = tmp_path / "r.db"
        first = child(srv.port, db, 5, kill="after_result_valid")
        assert first.returncode == -signal.SIGKILL, first.stdout + first.stderr
        assert srv.get("result_valid") is True                 # left valid by the dead station
        # the PLC gives up on 1002's clear (CLEAR_TIMEOUT_S) and presents 1003, result_valid still 1
        wait_until(lambda: feeder.current_part_id == 1003, WAIT_S, "the PLC to present 1003")
        assert srv.get("result_valid") is True
        second = child(srv.port, db, 3)
        with ResultsStore(db) as store:
            rows = store.parts()
        assert latched_without_a_row(feeder, rows) == [], (feeder.results, rows)
        assert second.returncode == 0, second.stdout + second.stderr
        wait_until(lambda: len(feeder.results) >= 5, WAIT_S, "the PLC to book five parts")
        with ResultsStore(db) as store:
            rows = store.parts()
    assert [r["part_id"] for r in rows] == ["1001", "1002", "1003", "1004", "1005"]
    assert [(r.part_id, r.verdict) for r in feeder.results[:5]] == [(p, "pass") for p in range(1001, 1006)]
    assert strict_violations(feeder, rows) == []
    # 1002: finalised and told (recorded before result_valid rose), its acknowledge never seen
    assert rows[1]["verdict"] == "pass" and rows[1]["plc_verdict"] == "pass" and rows[1]["plc_acked"] == 0
    # ... and the row says so: the PLC latched it (as here) or its watchdog rejected the part
    assert "verdict unconfirmed by the PLC" in rows[1]["reason"]
    assert feeder.results[1].inspection_id == rows[1]["id"] and not feeder.results[2].refused


def test_a_station_killed_mid_inspection_is_a_station_fault_for_the_plcs_watchdog(tmp_path):
    feeder = PartFeeder(list(range(1001, 1005)), result_timeout_s=RESULT_TIMEOUT_S, ack_timeout_s=CLEAR_TIMEOUT_S,
                        interval_s=0.02, heartbeat_timeout_s=WATCHDOG_S)
    with ModbusPlcServer(SIGNALS, feeder=feeder) as srv:
        db = tmp_path / "r.db"
        first = child(srv.port, db, 4, kill="mid_inspection")
        assert first.returncode == -signal.SIGKILL, first.stdout + first.stderr
        wait_until(lambda: len(feeder.results) >= 2, WAIT_S, "the watchdog to reject part 1002")
        assert feeder.results[1].verdict == "station_fault" and "heartbeat frozen" in feeder.results[1].note
        time.sleep(0.3)
        assert srv.get("start") is False                       # no part for a dead station
        second = child(srv.port, db, 2)
        assert second.returncode == 0, second.stdout + second.stderr
        wait_until(lambda: len(feeder.results) >= 4, WAIT_S, "the PLC to book four parts")
        with ResultsStore(db) as store:
            rows = store.parts()
    assert [(r["part_id"], r["result_code"]) for r in rows] == \
        [("1001", 0), ("1002", int(RC.ABORTED_RESTART)), ("1003", 0), ("1004", 0)]
    assert rows[1]["plc_verdict"] is None                      # the PLC had withdrawn it: not told
    assert [r.verdict for r in feeder.results] == ["pass", "station_fault", "pass", "pass"]
    assert strict_violations(feeder, rows) == []


def nominal_measure(plan):
    return lambda frame, s: {n: EntityMeasurement(True, 0.0, plan.entities[n].nominal_mm, {}) for n in s.entities}


def station(port, rng):
    cell = FakeCell([], rng)
    cell.plc = ModbusPlc("127.0.0.1", port, signals=SIGNALS, timeout_s=2.0)
    return cell


def test_an_old_acknowledge_is_not_counted_for_a_verdict_told_again(tmp_path, rng):
    """The PLC drops the link when part 1002's verdict arrives, then acknowledges it.
    After Unhold, what the row says the PLC was told is what the PLC latched. The fault is the
    PLC's for its second presentation (1002), fixed when it presents the part: it once was set
    from the station's on_part of 1001, which on a loaded machine came after the PLC had already
    presented 1002 without it (the station's commits outlasted the PLC's 50 ms between parts)."""
    feeder = PartFeeder([1001, 1002, 1003], result_timeout_s=30, ack_timeout_s=5, interval_s=0.05,
                        faults={1: "disconnect_before_ack"})
    with ModbusPlcServer(SIGNALS, feeder=feeder) as srv, ResultsStore(tmp_path / "r.db") as store:
        cell = station(srv.port, rng)
        plan = Plan.from_dict(make_plan_dict())
        eng = RunEngine(cell, measure=nominal_measure(plan))
        cfg = CycleConfig.from_cell_config(CELL, part_timeout_s=30, ack_timeout_s=10)
        s = run_parts(cell, plan, None, store, eng.measure, 3, config=cfg, engine=eng)
        assert s.state is State.HELD and "FAULT_PLC" in s.reason, s.reason
        s2 = run_parts(cell, plan, None, store, eng.measure, 1, config=cfg, engine=eng)     # Unhold
        assert latched_without_a_row(feeder, store.parts()) == [], (feeder.results, store.parts())
        assert s2.ended_by == "done", s2.reason
        wait_until(lambda: len(feeder.results) >= 3, WAIT_S, "the PLC to book three parts")
        rows = store.parts()
        cell.plc.close()
    assert [r["part_id"] for r in rows] == ["1001", "1002", "1003"]
    assert rows[1]["plc_verdict"] == "pass" == feeder.results[1].verdict
    assert [r.fault for r in feeder.results] == [None, "disconnect_before_ack", None]
    assert strict_violations(feeder, rows) == []


def test_the_plc_withdraws_a_part_over_modbus(tmp_path, rng):
    feeder = PartFeeder([1001, 1002, 1003], faults={1: "withdraw"}, withdraw_after_s=0.0, interval_s=0.02)
    with ModbusPlcServer(SIGNALS, feeder=feeder) as srv, ResultsStore(tmp_path / "r.db") as store:
        cell = station(srv.port, rng)
        plan = Plan.from_dict(make_plan_dict())
        cell.camera.hook = lambda n: time.sleep(0.05) if n == 3 else None    # the PLC's scan meanwhile
        s = run_parts(cell, plan, None, store, nominal_measure(plan), 3,
                      config=CycleConfig.from_cell_config(CELL, part_timeout_s=30, ack_timeout_s=10))
        assert s.ended_by == "done", s.reason
        wait_until(lambda: len(feeder.results) >= 3, WAIT_S, "the PLC to book three parts")
        rows = store.parts()
        writes = srv.writes()
        cell.plc.close()
    assert [(r["part_id"], r["result_code"]) for r in rows] == \
        [("1001", 0), ("1002", int(RC.REJECT_WITHDRAWN)), ("1003", 0)]
    assert "withdrawn by the PLC" in rows[1]["reason"] and rows[1]["plc_verdict"] is None
    assert [(r.part_id, r.verdict) for r in feeder.results] == [(1001, "pass"), (1002, "withdrawn"), (1003, "pass")]
    assert strict_violations(feeder, rows) == []
    # on the wire: result_valid rose twice, each time with its own part's id and inspection id
    cur, rises = {}, []
    for _, name, value in writes:
        if name == "result_valid" and value and not cur.get("result_valid"):
            rises.append((cur.get("part_id_out"), cur.get("inspection_id")))
        cur[name] = value
    assert rises == [(1001, rows[0]["id"]), (1003, rows[2]["id"])]
    assert np.all([r.refused == [] for r in feeder.results])
