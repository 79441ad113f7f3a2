"""Every verdict bound to one inspection (issue 14, the PLC boundary), in process:
the station's side on the FAKE PLC (tests/unit/test_cycle_fakes.py), and the station
against the PLC program of sim/sim_plc.py through the in-process SimPlc.

Each scenario was seen as a real failure (issue 14, "Why"): a withdrawn part's verdict
booked for the next part, a stale result_valid taken for later parts' verdicts after an
acknowledge-timeout retraction and Unhold, station outputs not cleared before waiting
for a part, repeated part ids recorded again without a word."""
from __future__ import annotations

import time

import pytest

from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.engine import RunEngine
from controller.measure.records import EntityMeasurement
from controller.sequencer.packml import State
from controller.plan_model import Plan
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from drivers.cell_config import load_cell_config
from sim.sim_plc import PartFeeder, SimPlc
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict

CFG = CycleConfig(part_timeout_s=0.5, ack_timeout_s=0.3, max_remeasure=2)
SIGNALS = load_cell_config("config/cells/sim.yaml").plc.signals


@pytest.fixture
def store(tmp_path):
    s = ResultsStore(tmp_path / "results.db")
    yield s
    s.close()


def nominal(n, start_id=1):
    return make_parts(n, lambda k: {"width": 25.0, "height": 12.0}, start_id)


class Nominal:
    """Stand-in measurement: every entity at its nominal length (not under test here)."""

    def __init__(self, plan):
        self.plan = plan
        self.calls = 0

    def __call__(self, frame, setting):
        self.calls += 1
        return {n: EntityMeasurement(True, 0.0, self.plan.entities[n].nominal_mm, {}) for n in setting.entities}


def sim_cell(rng, feeder):
    """FAKE robot, lens and camera; the PLC is SimPlc running the PLC program."""
    cell = FakeCell([], rng)
    cell.plc = SimPlc(SIGNALS, feeder=feeder)
    return cell


def check_plc_latched_matches_rows(feeder, store):
    """The invariant, from the PLC's side: every verdict the PLC latched belongs to exactly
    one row with the same part id and inspection id, and what that row says it told the
    PLC is what the PLC latched."""
    rows = {r["id"]: r for r in store.parts()}
    latched = [r for r in feeder.results if getattr(r, "latched", r.verdict in ("pass", "fail"))]
    assert latched, feeder.results
    for r in latched:
        mine = [p for p in rows.values() if p["part_id"] == str(r.part_id)
                and (p["plc_verdict"] or p["verdict"]) == ("pass" if r.verdict == "pass" else "reject")
                and (p["plc_result_code"] if p["plc_verdict"] else p["result_code"]) == r.result_code]
        assert mine, f"the PLC latched {r} and no row says so: {list(rows.values())}"
    for r in latched:
        iid = getattr(r, "inspection_id", None)
        assert iid in rows and rows[iid]["part_id"] == str(r.part_id), (r, rows.get(iid))
        assert sum(1 for x in latched if getattr(x, "inspection_id", None) == iid) == 1, r


# ----------------------------------------------------------------------------- withdrawn part
def test_a_part_withdrawn_mid_cycle_gets_no_verdict_never_the_next_parts(rng, store):
    """The PLC takes part 2 away during its inspection and presents part 3 at once: part 2
    gets no verdict (its row says so) and part 3 is inspected and told on its own."""
    cell = FakeCell(nominal(3), rng)
    plan = Plan.from_dict(make_plan_dict())
    meas = FakeMeasure(cell, rng)
    plc = cell.plc

    def hook(n):
        if n == 3:                               # part 2's first capture
            plc.sig.update(start=0, part_present=0)
            plc._present_next()
    cell.camera.hook = hook
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 3, config=CFG)
    rows = store.parts()
    assert [r["part_id"] for r in rows] == ["1", "2", "3"], (s.ended_by, s.reason, rows)
    assert s.ended_by == "done", s.reason
    r2 = rows[1]
    assert r2["result_code"] == int(RC.REJECT_WITHDRAWN) and r2["verdict"] == "reject"
    assert r2["plc_verdict"] is None and "withdrawn by the PLC before its verdict was told" in r2["reason"]
    assert "part id 3 presented" in r2["reason"]
    assert [t["part_id"] for t in plc.told] == [1, 3]            # one verdict each, for its own part
    assert store.measurements(part_row=rows[2]["id"])             # part 3 inspected on its own
    assert [o.code for o in s.outcomes] == [RC.OK, RC.REJECT_WITHDRAWN, RC.OK]
    assert "withdrawn by the PLC" in s.outcomes[1].line()
    # every verdict on the wire carried its part's id and its own inspection id
    assert plc.told_ids == [(1, rows[0]["id"]), (3, rows[2]["id"])]


def test_the_plc_program_withdraws_a_part_and_takes_no_verdict_for_it(rng, store):
    feeder = PartFeeder([1001, 1002, 1003], faults={1: "withdraw"}, withdraw_after_s=0.0, interval_s=0.0)
    cell = sim_cell(rng, feeder)
    plan = Plan.from_dict(make_plan_dict())
    s = run_parts(cell, plan, None, store, Nominal(plan), 3, config=CFG)
    assert s.ended_by == "done", s.reason
    rows = store.parts()
    assert [(r["part_id"], r["result_code"]) for r in rows] == \
        [("1001", 0), ("1002", int(RC.REJECT_WITHDRAWN)), ("1003", 0)]
    assert [(r.part_id, r.verdict, r.latched) for r in feeder.results] == \
        [(1001, "pass", True), (1002, "withdrawn", False), (1003, "pass", True)]
    check_plc_latched_matches_rows(feeder, store)


# ----------------------------------------------------------------------------- outputs at rest
def first(calls, pred):
    return next(i for i, c in enumerate(calls) if pred(c))


def reads_start(c):
    return (c[0] == "read" and c[1] == "start") or (c[0] == "read_many" and "start" in c[1])


def test_station_outputs_are_cleared_before_anything_waits_for_a_part(rng, store):
    """A killed station left result_valid = 1 with a verdict: a restarted station clears
    every output before it reads the trigger; the same after Unhold, and before every part."""
    cell = FakeCell(nominal(4), rng)
    plan = Plan.from_dict(make_plan_dict())
    meas = FakeMeasure(cell, rng)
    plc = cell.plc
    plc.sig.update(result_valid=1, busy=1, result_code=0)
    plc.sig["pass"] = 1
    eng = RunEngine(cell, measure=meas)
    plc.auto_ack = False                          # part 1: no acknowledge -> Held
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 2, config=CFG, engine=eng)
    assert s.state is State.HELD
    calls = list(plc.calls)
    assert first(calls, lambda c: c == ("write", "result_valid", 0)) < first(calls, reads_start)
    mark = len(plc.calls)
    plc.auto_ack = True
    plc.sig.update(result_valid=1)                # left high again (as by a fault)
    s2 = run_parts(cell, plan, "sha256:recipe-a", store, meas, 2, config=CFG, engine=eng)
    assert s2.ended_by == "done", s2.reason
    after = plc.calls[mark:]
    assert first(after, lambda c: c == ("write", "result_valid", 0)) < first(after, reads_start)
    # before arming for every trigger: every output at rest, result_valid first
    n_parts = len(s2.outcomes)
    assert sum(1 for c in after if c == ("write", "inspection_id", 0)) >= n_parts + 1
    assert sum(1 for c in after if c == ("write", "part_id_out", 0)) >= n_parts + 1


# ----------------------------------------------------------------------------- ack timeout, Unhold
def test_ack_timeout_retraction_then_unhold_tells_no_later_part_a_stale_verdict(rng, store):
    """Part 1002 is never acknowledged (the station's acknowledge timeout): the station
    withdraws its verdict and holds; after Unhold the next parts each get their own
    verdict -- none takes a verdict left on the outputs (issue 14: 1002-1006 told
    'fail 51' with no rows)."""
    feeder = PartFeeder([1001, 1002, 1003, 1004, 1005], result_timeout_s=5.0, ack_timeout_s=0.8,
                        interval_s=0.05)
    cell = sim_cell(rng, feeder)
    plan = Plan.from_dict(make_plan_dict())
    eng = RunEngine(cell, measure=Nominal(plan))

    def on_part(o):                               # part 1002 is presented with the fault on
        feeder.fault = "no_ack" if o.part_id == "1001" else None
    s = run_parts(cell, plan, None, store, eng.measure, 5, config=CFG, engine=eng, on_part=on_part)
    assert s.state is State.HELD and "FAULT_PLC_TIMEOUT" in s.reason, s.reason
    time.sleep(1.0)                               # the PLC gives up on the acknowledge meanwhile
    s2 = run_parts(cell, plan, None, store, eng.measure, 3, config=CFG, engine=eng)
    check_plc_latched_matches_rows(feeder, store)
    assert s2.ended_by == "done", s2.reason
    rows = store.parts()
    assert [r["part_id"] for r in rows] == ["1001", "1002", "1003", "1004", "1005"]
    assert [r.part_id for r in feeder.results] == [1001, 1002, 1003, 1004, 1005]
    assert [r.verdict for r in feeder.results[2:]] == ["pass"] * 3
    check_plc_latched_matches_rows(feeder, store)


# ----------------------------------------------------------------------------- repeated part ids
def test_repeated_part_ids_are_reinspected_and_the_rows_say_why(rng, store):
    """The in-process feeder after a kill starts at its first id again: every repeated id
    is found before the part is inspected; policy reinspect (the default) inspects it as
    a new attempt and the row says so."""
    plan = Plan.from_dict(make_plan_dict())
    for _ in range(2):
        cell = FakeCell(nominal(2, start_id=1001), rng)
        s = run_parts(cell, plan, "sha256:recipe-a", store, FakeMeasure(cell, rng), 2, config=CFG)
        assert s.ended_by == "done", s.reason
    rows = store.parts()
    assert [r["part_id"] for r in rows] == ["1001", "1002", "1001", "1002"]
    assert all("repeated part id" not in (r["reason"] or "") for r in rows[:2])
    for r, before in zip(rows[2:], rows[:2]):
        assert f"repeated part id {r['part_id']}: inspected again as attempt 2" in r["reason"], r
        assert "plc.repeated_part_id: reinspect" in r["reason"] and f"rows before: {before['id']}" in r["reason"]
        assert store.measurements(part_row=r["id"])
    assert [o.note.split(":")[0] for o in s.outcomes] == ["repeated part id 1001", "repeated part id 1002"]


def test_repeated_part_ids_report_the_stored_verdict(rng, store):
    """A PLC restarted at its first id; policy report_stored: the stored verdict goes to
    the PLC under a new row (and inspection id) that says why; nothing moves."""
    feeder = PartFeeder([1001, 1002, 1003], faults={1: "restart_reuse_ids"}, reuse_ids=2, restart_s=0.05,
                        interval_s=0.0)
    cell = sim_cell(rng, feeder)
    plan = Plan.from_dict(make_plan_dict())
    meas = Nominal(plan)
    cfg = CycleConfig(part_timeout_s=1.0, ack_timeout_s=0.3, repeated_part_id="report_stored")
    moves = []
    cell.robot.move_hook = lambda n, t: moves.append(feeder.current_part_id)
    s = run_parts(cell, plan, None, store, meas, 5, config=cfg)
    assert s.ended_by == "done", s.reason
    rows = store.parts()
    assert [r["part_id"] for r in rows] == ["1001", "1002", "1001", "1002", "1003"]
    assert sorted(set(moves)) == [1001, 1002, 1003]
    assert moves.count(1001) == moves.count(1002) == 2       # the repeats moved nothing
    for r, stored in zip(rows[2:4], rows[:2]):
        assert r["verdict"] == stored["verdict"] and r["result_code"] == stored["result_code"]
        assert f"reported the stored verdict of row {stored['id']}" in r["reason"]
        assert "report_stored" in r["reason"] and not store.measurements(part_row=r["id"])
        assert r["plc_acked"] == 1
    assert feeder.restarts == 1
    check_plc_latched_matches_rows(feeder, store)


def test_duplicate_trigger_is_a_repeated_id(rng, store):
    """The PLC presents 1001 again after its handshake. The station takes a new trigger only
    after it has seen start 0 (the same id again is no new part otherwise), so the PLC's start-low
    time between the two presentations must outlast the station's way from the acknowledge to its
    re-arm poll: two store commits (report, stop), which a loaded machine (load 9-14) makes
    slow. With the 50 ms this test once gave, the run starved (reproduced: each of the two
    commits 40 ms slower). The PLC holds start low for START_LOW_S (a PLC's hold, generous);
    the station's waits are bounds for a hang."""
    START_LOW_S = 1.0
    feeder = PartFeeder([1001, 1002], faults={0: "duplicate_trigger"}, interval_s=START_LOW_S)
    cell = sim_cell(rng, feeder)
    plan = Plan.from_dict(make_plan_dict())
    cfg = CycleConfig(part_timeout_s=30.0, ack_timeout_s=10.0, max_remeasure=2)
    s = run_parts(cell, plan, None, store, Nominal(plan), 3, config=cfg)
    assert s.ended_by == "done", s.reason
    rows = store.parts()
    assert [r["part_id"] for r in rows] == ["1001", "1001", "1002"]
    assert "repeated part id 1001" in rows[1]["reason"]
    check_plc_latched_matches_rows(feeder, store)


def test_cycle_config_policy_is_checked():
    from drivers.errors import ConfigError
    assert CycleConfig.from_dict({"repeated_part_id": "report_stored"}).repeated_part_id == "report_stored"
    with pytest.raises(ConfigError, match="repeated_part_id: must be one of reinspect, report_stored, got 'skip'"):
        CycleConfig.from_dict({"repeated_part_id": "skip"})
    cfg = CycleConfig.from_cell_config(load_cell_config("config/cells/sim.yaml"))
    assert cfg.repeated_part_id == "reinspect"
