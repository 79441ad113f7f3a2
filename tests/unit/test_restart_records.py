"""The record after a restart, two findings of the kill/restart soak (benchmarks/soak.py,
soaklib/kill.py), each failing before its fix:

- a repeated part id's new attempt killed mid-inspection was recovered ABORTED_RESTART with
  the reason "controller restarted while the part was in progress" only -- a second final
  verdict for the part id with no row saying why (issue 14, item 4). The row now says why
  it exists from its start, and the recovery appends to that;
- a station killed after its row was final (pass) but before the PLC acknowledged it,
  restarted after the PLC's watchdog had rejected the part: the row still said pass for a
  part the PLC rejected. It now becomes a reject saying why (never told: the PLC cannot
  have latched it). A row told but not acknowledged keeps its verdict and says that the PLC
  has not confirmed it (it may have latched it: tests/system/test_verdict_handshake_modbus.py)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from controller.plan_model import Plan
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from test_cycle_fakes import FakeCell, FakeMeasure, FakePart, make_plan_dict

HERE = Path(__file__).resolve().parent
TRUTH = {"width": 25.0, "height": 12.0}

CHILD = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    from controller.sequencer.cycle import CycleConfig, run_parts
    from controller.plan_model import Plan
    from controller.store import ResultsStore
    from test_cycle_fakes import FakeCell, FakeMeasure, FakePart, make_plan_dict
    rng = np.random.default_rng(5)
    truth = {"width": 25.0, "height": 12.0}
    cell = FakeCell([FakePart(7, truth), FakePart(7, truth)], rng)     # part 7 presented twice
    def hook(n):
        if n == 3:                       # first capture of the second presentation
            os.kill(os.getpid(), signal.SIGKILL)
    cell.camera.hook = hook
    store = ResultsStore(sys.argv[1])
    run_parts(cell, Plan.from_dict(make_plan_dict()), None, store, FakeMeasure(cell, rng), 2,
              config=CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2))
    print("not killed")
""")


def _restart(cell, store, rng, n_parts: int):
    """The restarted station: run_parts on ``cell`` with the fakes' plan, ``n_parts`` new parts."""
    return run_parts(cell, Plan.from_dict(make_plan_dict()), None, store, FakeMeasure(cell, rng), n_parts,
                     config=CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2))


@pytest.fixture
def db(store_target):
    return store_target


def test_a_killed_attempt_of_a_repeated_part_id_still_says_why(db, rng):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", CHILD, str(db)], env=env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    with ResultsStore(db) as store:
        rows = store.parts()
        assert [(r["part_id"], r["state"]) for r in rows] == [("7", "done"), ("7", "in_progress")]
        assert "repeated part id 7" in rows[1]["reason"]          # said from the row's start
        # restart: the PLC still presents part 7 (its second presentation)
        cell = FakeCell([FakePart(7, TRUTH)], rng)
        s = _restart(cell, store, rng, 1)
        assert [r["id"] for r in s.recovered] == [rows[1]["id"]]
        r1, r2 = store.parts()
    assert (r2["verdict"], r2["result_code"], r2["recovered"]) == ("reject", int(RC.ABORTED_RESTART), 1)
    assert "repeated part id 7: inspected again as attempt 2" in r2["reason"]
    assert "controller restarted while the part was in progress" in r2["reason"]
    assert r1["reason"] in (None, "")                             # the first row needs no why
    # the PLC was told the recovered row's reject under its own inspection id, nothing re-inspected
    assert cell.plc.told_ids == [(7, r2["id"])] and cell.plc.told[0]["result_code"] == int(RC.ABORTED_RESTART)


def _died_after_durable(store: ResultsStore, part_id: str) -> int:
    """The record a station leaves when killed after finalising a passing part, before telling
    the PLC (what tests/system/test_restart_hil.py's ``durable_not_told`` kill leaves)."""
    plan = Plan.from_dict(make_plan_dict())
    row = store.begin_part(part_id, recipe_digest=plan.recipe_digest, plan_digest=plan.plan_digest, run_id="dead")
    store.finalise_part(row, verdict="pass", code=RC.OK, reason="")
    return row


def _still_waiting(part_id: int, row: int, rng) -> FakeCell:
    """The PLC of the dead station, not restarted, still presenting ``part_id``: its memory holds
    the station's echo of the inspection (part_id_out, inspection_id and busy, written when the
    part was armed). A restarted PLC's memory would be zero (tests/system/test_plc_restart_reused_id.py)."""
    cell = FakeCell([FakePart(part_id, TRUTH)], rng)
    cell.plc.sig.update(part_id_out=part_id, inspection_id=row, busy=1)
    return cell


def test_a_final_pass_the_plc_gave_up_on_is_recorded_rejected(db, rng):
    with ResultsStore(db) as store:
        row = _died_after_durable(store, "7")
        cell = FakeCell([FakePart(8, TRUTH)], rng)               # the PLC's watchdog rejected 7: next part
        s = _restart(cell, store, rng, 1)
        assert s.ended_by == "done" and s.recovered == []
        r7, r8 = store.parts()
    assert r7["id"] == row and (r7["verdict"], r7["result_code"]) == ("reject", int(RC.ABORTED_RESTART))
    assert "never told" in r7["reason"] and "no longer presents part 7" in r7["reason"]
    assert r7["plc_verdict"] is None and not r7["plc_acked"]     # what the PLC was told: nothing
    assert cell.plc.told_ids == [(8, r8["id"])] and r8["part_id"] == "8" and r8["plc_acked"] == 1


def test_a_final_pass_still_presented_is_told_not_amended(db, rng):
    with ResultsStore(db) as store:
        row = _died_after_durable(store, "7")
        cell = _still_waiting(7, row, rng)                       # the PLC still waits for 7's verdict
        _restart(cell, store, rng, 0)
        (r7,) = store.parts()
    assert (r7["verdict"], r7["result_code"], r7["plc_verdict"], r7["plc_acked"]) == ("pass", 0, "pass", 1)
    assert cell.plc.told_ids == [(7, row)] and cell.plc.told[0]["pass_"] == 1


def test_a_told_pass_never_acknowledged_keeps_its_verdict_and_says_unconfirmed(db, rng):
    from controller.sequencer.cycle import UNCONFIRMED
    with ResultsStore(db) as store:
        row = _died_after_durable(store, "7")
        store.record_plc(row, verdict="pass", code=RC.OK, part_id="7", acked=False)   # told, then killed
        cell = FakeCell([FakePart(8, TRUTH)], rng)               # the PLC has moved on
        s = _restart(cell, store, rng, 1)
        assert s.ended_by == "done"
        r7, r8 = store.parts()
    assert (r7["verdict"], r7["result_code"], r7["plc_verdict"], r7["plc_acked"]) == ("pass", 0, "pass", 0)
    assert UNCONFIRMED in r7["reason"] and "no longer presents part 7" in r7["reason"]
    assert cell.plc.told_ids == [(8, r8["id"])]


def test_a_retold_pass_the_plc_never_acknowledges_is_recorded_rejected(db, rng):
    """The restart tells the stored pass to the PLC that still presents the part, and the
    PLC never acknowledges it (found by the kill soak under load: a slow acknowledge missed):
    as a live run does with an unacknowledged verdict, the row becomes a reject saying why.
    Before the fix the row still said pass for a part the PLC's fail-safe default rejected."""
    with ResultsStore(db) as store:
        row = _died_after_durable(store, "7")
        cell = _still_waiting(7, row, rng)                       # the PLC still waits for 7's verdict
        cell.plc.auto_ack = False                                # ... and never acknowledges it
        _restart(cell, store, rng, 0)
        (r7,) = store.parts()
    assert cell.plc.told_ids == [(7, row)] and cell.plc.told[0]["pass_"] == 1
    assert (r7["verdict"], r7["result_code"]) == ("reject", int(RC.FAULT_PLC_TIMEOUT))
    assert "no acknowledge from the PLC" in r7["reason"] and "restart" in r7["reason"]
    assert (r7["plc_verdict"], r7["plc_acked"]) == ("pass", 0)  # what the PLC was told, unconfirmed


def test_a_pass_told_before_the_kill_whose_retelling_is_withdrawn_says_unconfirmed(db, rng):
    """Told pass before the kill; on restart the PLC still presents the part but takes it away
    before the re-told verdict is raised (withdrawn): the PLC may have latched the first
    telling or rejected the part; the row keeps its verdict and says it is unconfirmed."""
    from controller.sequencer.cycle import UNCONFIRMED
    with ResultsStore(db) as store:
        row = _died_after_durable(store, "7")
        store.record_plc(row, verdict="pass", code=RC.OK, part_id="7", acked=False)   # told, then killed
        cell = _still_waiting(7, row, rng)
        cell.plc.withdraw_before_result = True
        _restart(cell, store, rng, 0)
        (r7,) = store.parts()
    assert (r7["verdict"], r7["plc_verdict"], r7["plc_acked"]) == ("pass", "pass", 0)
    assert UNCONFIRMED in (r7["reason"] or "")


def test_a_retold_pass_withdrawn_before_its_acknowledge_is_recorded_rejected(db, rng):
    """The kill soak's case: the restarted station tells the stored pass again, and the PLC's
    heartbeat watchdog (the station was dead for a while) takes the part away while result_valid
    is up: the row becomes REJECT_WITHDRAWN, as in a live run; before the fix it stayed pass."""
    with ResultsStore(db) as store:
        row = _died_after_durable(store, "7")
        cell = _still_waiting(7, row, rng)
        cell.plc.withdraw_on_result = True
        _restart(cell, store, rng, 0)
        (r7,) = store.parts()
    assert cell.plc.told_ids == [(7, row)] and cell.plc.told[0]["pass_"] == 1
    assert (r7["verdict"], r7["result_code"]) == ("reject", int(RC.REJECT_WITHDRAWN))
    assert "withdrawn by the PLC before acknowledging it" in r7["reason"] and "restart" in r7["reason"]


def test_a_final_pass_is_not_told_to_a_restarted_plc_presenting_its_id_again(db, rng):
    """The same id presented again by a PLC whose memory no longer holds the station's echo of
    the inspection (restarted, or cleared): possibly another part (a reused id). The stored pass
    does not reach it; the part is inspected anew and the old row is a reject saying why.
    Before the fix the restarted PLC was told the stored pass under the old inspection id."""
    with ResultsStore(db) as store:
        row = _died_after_durable(store, "7")
        cell = FakeCell([FakePart(7, TRUTH)], rng)               # a fresh PLC memory: echo 0, 0
        s = _restart(cell, store, rng, 1)
        assert s.ended_by == "done", s.reason
        r7, again = store.parts()
    assert (r7["verdict"], r7["result_code"], r7["plc_verdict"]) == ("reject", int(RC.ABORTED_RESTART), None)
    assert "no longer holds this inspection's echo" in r7["reason"] and "never told" in r7["reason"]
    assert cell.plc.told_ids == [(7, again["id"])] and again["id"] != row
    assert "repeated part id 7" in again["reason"] and again["plc_acked"] == 1
