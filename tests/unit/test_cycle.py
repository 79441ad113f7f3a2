"""Part cycle and production loop on FAKE devices (tests/unit/test_cycle_fakes.py)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from controller import decision as dc
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.engine import RunEngine
from controller.measure.records import EntityMeasurement
from controller.sequencer.packml import Command, IllegalCommand, State
from controller.plan_model import Plan
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from drivers.errors import ConfigError, DeviceFault, DeviceTimeout
from drivers.protocols import Frame
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict

CFG = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2, max_remeasure=2)


@pytest.fixture
def store(tmp_path):
    s = ResultsStore(tmp_path / "results.db", image_policy="failures")
    yield s
    s.close()


def nominal_parts(n, start_id=1):
    return make_parts(n, lambda k: {"width": 25.0, "height": 12.0}, start_id)


def setup(parts, rng, plan_dict=None):
    cell = FakeCell(parts, rng)
    plan = Plan.from_dict(plan_dict or make_plan_dict())
    meas = FakeMeasure(cell, rng)
    return cell, plan, meas


def assert_store_matches_plc(store, cell):
    parts = store.parts()
    told = {t["part_id"]: t for t in cell.plc.told}
    for p in parts:
        assert p["state"] == "done"
        if p["plc_verdict"] is not None:
            t = told[int(p["plc_part_id"])]
            assert (t["pass_"] == 1) == (p["plc_verdict"] == "pass")
            assert t["result_code"] == p["plc_result_code"]


def test_happy_path_all_pass(rng, store):
    cell, plan, meas = setup(nominal_parts(5), rng)
    seen = []
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 5, on_part=seen.append, config=CFG)
    assert s.ended_by == "done" and s.state is State.COMPLETE
    assert [o.verdict for o in s.outcomes] == ["pass"] * 5 and len(seen) == 5
    assert all(o.settings_run == 2 and o.plc_acked for o in s.outcomes)
    line = s.outcomes[0].line()
    assert line.split()[:4] == ["part", "1", "PASS", "OK"] and "worst" in line and line.endswith("ms")
    txt = s.text()
    assert "5 parts, 5 pass, 0 reject (yield 100.0 %)" in txt and "Complete" in txt
    rows = store.parts()
    assert len(rows) == 5 and all(r["verdict"] == "pass" and r["result_code"] == 0 for r in rows)
    assert all(r["plc_acked"] == 1 and r["plc_verdict"] == "pass" for r in rows)
    assert [t["part_id"] for t in cell.plc.told] == [1, 2, 3, 4, 5]
    assert_store_matches_plc(store, cell)
    ms = store.measurements()
    assert {m["entity"] for m in ms} == {"width", "height"}
    assert all(m["image_ref"] is None for m in ms)           # failures-only policy, no failures
    # arm state and pose asked before every move
    calls = cell.robot.calls
    for i, c in enumerate(calls):
        if c == "move":
            assert calls[i - 2:i] == ["state", "pose"]


def one_fault_run(rng, store, inject, n=3, cfg=CFG):
    """Run n parts with a fault injected on part 2; returns (cell, summary)."""
    cell, plan, meas = setup(nominal_parts(n), rng)
    inject(cell, meas)
    eng = RunEngine(cell, measure=meas)
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, n, config=cfg, engine=eng)
    return cell, plan, meas, eng, s


def check_fault_outcome(store, cell, s, code, state):
    assert s.ended_by == "fault", s
    assert s.state is state, (s.state, s.reason)
    assert code.name in s.reason
    rows = store.parts()
    assert [r["part_id"] for r in rows] == ["1", "2"]             # one row per part, no duplicate
    assert rows[0]["verdict"] == "pass"
    assert rows[1]["verdict"] == "reject" and rows[1]["result_code"] == int(code)
    assert rows[1]["result_name"] == code.name and rows[1]["state"] == "done"
    assert_store_matches_plc(store, cell)


def _robot_drop(cell, meas):
    def hook(n, target):
        if n == 3:                                                # first move of part 2
            cell.robot.connected = False
    cell.robot.move_hook = hook


def _protective(cell, meas):
    def hook(n, target):
        if n == 4:
            cell.robot.protective_stop = True
    cell.robot.move_hook = hook


def _pose_off(cell, meas):
    def hook(n, target):
        cell.robot.reach_offset_mm = 0.5 if n == 3 else 0.0
    cell.robot.move_hook = hook


def _lens_hook(exc, on_call):
    def inject(cell, meas):
        count = {"n": 0}

        def hook(name):
            if name == on_call:
                count["n"] += 1
                if count["n"] == 3:
                    raise exc
        cell.lens.hook = hook
    return inject


def _camera_timeout(cell, meas):
    def hook(n):
        if n == 3:
            raise DeviceTimeout("no frame within 2 s", device="camera")
    cell.camera.hook = hook


def _black_frame(cell, meas):
    def hook(n):
        if n == 3:
            return Frame(np.zeros((48, 64), np.uint8), 0.0, 1000.0, 0.0, n)
    cell.camera.hook = hook


def _measure_raises(cell, meas):
    def hook(entity, setting):
        if meas.calls == 3:
            raise RuntimeError("edge fit diverged")
    meas.hook = hook


@pytest.mark.parametrize("inject,code,state", [
    (_robot_drop, RC.FAULT_ROBOT_CONNECTION, State.ABORTED),
    (_protective, RC.FAULT_PROTECTIVE_STOP, State.ABORTED),
    (_pose_off, RC.FAULT_POSE_VERIFY, State.ABORTED),
    (_lens_hook(DeviceFault("ERR4 distance-stop error", device="lens", code=4), "set_focus"),
     RC.FAULT_LENS, State.HELD),
    (_lens_hook(DeviceTimeout("no reply", device="lens"), "set_aperture"), RC.FAULT_LENS_TIMEOUT, State.HELD),
    (_camera_timeout, RC.FAULT_CAMERA_TIMEOUT, State.HELD),
    (_black_frame, RC.FAULT_BAD_FRAME, State.HELD),
    (_measure_raises, RC.FAULT_MEASUREMENT, State.HELD),
], ids=["robot-drop", "protective-stop", "pose-verify", "lens-error", "lens-timeout",
        "camera-timeout", "black-frame", "measure-raises"])
def test_fault_rejects_part_records_once_and_recovers(rng, store, inject, code, state):
    cell, plan, meas, eng, s = one_fault_run(rng, store, inject)
    check_fault_outcome(store, cell, s, code, state)
    assert cell.plc.told[-1] == dict(part_id=2, pass_=0, fail=1, result_code=int(code))
    if code in (RC.FAULT_ROBOT_CONNECTION, RC.FAULT_PROTECTIVE_STOP, RC.FAULT_POSE_VERIFY):
        assert "stop" in cell.robot.calls                           # what moved was stopped
    # nothing more moved after the fault
    last_stop = max(i for i, c in enumerate(cell.robot.calls) if c in ("stop", "move"))
    assert "move" not in cell.robot.calls[last_stop + 1:]
    # the next part runs after Clear/Reset (Aborted) or Unhold (Held)
    cell.robot.move_hook = None
    cell.robot.reach_offset_mm = 0.0
    cell.lens.hook = cell.camera.hook = meas.hook = None
    if state is State.ABORTED:
        with pytest.raises(IllegalCommand, match="Aborted"):
            run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=CFG, engine=eng)
        eng.command(Command.CLEAR)
        assert eng.state is State.STOPPED
    n_calls = len(cell.robot.calls)
    s2 = run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=CFG, engine=eng)
    assert s2.ended_by == "done" and s2.state is State.COMPLETE
    assert s2.outcomes[0].part_id == "3" and s2.outcomes[0].verdict == "pass"
    after = cell.robot.calls[n_calls:]
    assert after.index("pose") < after.index("move")              # asked where the arm is first
    if code is RC.FAULT_PROTECTIVE_STOP:
        assert "recover" in cell.robot.calls
    # lens start-up at the first Reset, and again after a Clear or a lens fault only
    expect_init = 2 if (state is State.ABORTED or code in (RC.FAULT_LENS, RC.FAULT_LENS_TIMEOUT)) else 1
    assert cell.lens.calls.count("initialize") == expect_init
    assert store.count_parts() == 3


def test_after_a_fault_the_next_run_does_not_take_the_faulted_parts_stale_trigger(rng, store):
    """A slow PLC keeps part 2's part_present and start up for a few reads after its ack
    cycle. The fault ends the run right after that ack; the next run must wait for the
    re-arm, not inspect part 2 again (seen over the emulators as a duplicate row)."""
    def inject(cell, meas):
        cell.plc.start_hold_reads = 3
        _black_frame(cell, meas)
    cell, plan, meas, eng, s = one_fault_run(rng, store, inject)
    check_fault_outcome(store, cell, s, RC.FAULT_BAD_FRAME, State.HELD)
    cell.camera.hook = None
    s2 = run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=CFG, engine=eng)
    assert s2.ended_by == "done", s2.reason
    assert [r["part_id"] for r in store.parts()] == ["1", "2", "3"]
    assert [t["part_id"] for t in cell.plc.told] == [1, 2, 3]


def test_plc_disconnect_before_ack(rng, store):
    cell, plan, meas = setup(nominal_parts(3), rng)

    def on_present(part):
        cell.plc.drop_link_on_result = part.part_id == 2
    cell.plc.on_present = on_present
    on_present(cell.plc.current)
    eng = RunEngine(cell, measure=meas)
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 3, config=CFG, engine=eng)
    assert s.ended_by == "fault" and s.state is State.HELD
    rows = store.parts()
    assert len(rows) == 2
    r = rows[1]
    assert r["verdict"] == "reject" and r["result_code"] == int(RC.FAULT_PLC)
    assert r["plc_acked"] == 0 and r["plc_verdict"] == "pass"      # what the PLC was last told
    assert "no acknowledge" in r["reason"]
    # link back: unhold and go on
    cell.plc.connected = True
    cell.plc.drop_link_on_result = False
    cell.plc.write("result_valid", 0)      # the PLC side resets its handshake after the outage
    cell.plc.sig.update(ack=0, start=0, part_present=0)
    cell.plc._present_next()
    s2 = run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=CFG, engine=eng)
    assert s2.ended_by == "done" and s2.outcomes[0].part_id == "3"
    assert store.count_parts() == 3


def test_ack_timeout_turns_pass_into_reject(rng, store):
    cell, plan, meas = setup(nominal_parts(2), rng)
    cell.plc.auto_ack = False
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 2, config=CFG)
    assert s.state is State.HELD and "FAULT_PLC_TIMEOUT" in s.reason
    (r,) = store.parts()
    assert r["verdict"] == "reject" and r["result_name"] == "FAULT_PLC_TIMEOUT"
    # the pass was withdrawn (result_valid 0), never replaced by another verdict for the same
    # inspection: the PLC's fail-safe default rejects the part; the row says what was raised
    assert len(cell.plc.told) == 1 and cell.plc.told[0]["pass_"] == 1
    assert cell.plc.sig["result_valid"] == 0
    assert r["plc_verdict"] == "pass" and r["plc_acked"] == 0
    assert "withdrawn (result_valid 0), not replaced" in r["reason"]


def test_failed_measurement_never_accepts_and_is_bounded(rng, store):
    cell, plan, meas = setup(nominal_parts(2), rng)
    meas.hook = lambda entity, setting: (EntityMeasurement.failed("endpoint off the sensor")
                                        if entity == "width" else None)
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 2, config=CFG)
    assert s.ended_by == "done"                                     # a reject, not a fault
    assert [o.code for o in s.outcomes] == [RC.REJECT_MEASUREMENT_FAILED] * 2
    ms = [m for m in store.measurements() if m["entity"] == "width"]
    # one look per part: a failed measurement is not re-measured at the view it failed at
    # (width has one setting), where it used to be re-measured max_remeasure times in vain
    assert len(ms) == 2 and CFG.max_remeasure >= 1
    assert all(m["decision"] == "failed" and m["p_conform"] is None for m in ms)
    assert all("not re-measured at the view it failed at" in o.reason for o in s.outcomes)
    finals = [m for m in ms if m["final"]]
    assert len(finals) == 2 and all(m["final_decision"] == "reject" for m in finals)
    assert all(m["image_ref"] for m in ms)                          # failures are imaged
    assert (store.image_dir / ms[0]["image_ref"]).read_bytes().startswith(b"P5\n64 48\n255\n")


def test_a_failed_view_is_not_retried_but_another_setting_is(rng, store):
    """width measured by both settings: failing at setting 0 (the best), it is decided at setting
    1 and never looked at again at 0; failing at both, it gets one look at each and no more."""
    d = make_plan_dict()
    d["settings"][1]["entities"]["width"] = dict(d["settings"][0]["entities"]["width"], p_planned=0.96)
    cell, plan, meas = setup(nominal_parts(2), rng, d)
    meas.hook = lambda entity, setting: (EntityMeasurement.failed("no adjacent edge found for a corner")
                                        if entity == "width" and setting.index == 0 else None)
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 2, config=CFG)
    assert [o.verdict for o in s.outcomes] == ["pass", "pass"]
    ms = [m for m in store.measurements() if m["entity"] == "width"]
    assert [m["setting_index"] for m in ms] == [0, 1, 0, 1]
    cell, plan, meas = setup(nominal_parts(1, start_id=10), rng, d)
    meas.hook = lambda entity, setting: (EntityMeasurement.failed("no adjacent edge found for a corner")
                                        if entity == "width" else None)
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=CFG)
    assert [o.code for o in s.outcomes] == [RC.REJECT_MEASUREMENT_FAILED]
    last = [m for m in store.measurements() if m["entity"] == "width"][4:]
    assert sorted(m["setting_index"] for m in last) == [0, 1]


def test_undecided_remeasures_then_rejects(rng, store):
    cell, plan, meas = setup(make_parts(1, lambda k: {"width": 25.01, "height": 12.0}), rng)
    # measured exactly on the tolerance limit: P conform ~ 0.5 every time
    meas.hook = lambda e, s: EntityMeasurement(True, 0.0, 25.0105, {}) if e == "width" else None
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=CFG)
    (o,) = s.outcomes
    assert o.code is RC.REJECT_UNDECIDED and o.entities["width"].attempts == 1 + CFG.max_remeasure
    assert o.worst_entity.entity == "width"
    assert o.settings_run == 2 + CFG.max_remeasure
    # the plan has no error split: all shared, one setting measures width -> the first
    # re-measure moves back to it (the arm is at the other setting), the second moves away
    # and back (2 moves); each re-look is decided on the mean of the looks, with the full sd
    assert cell.robot.calls.count("move") == 2 + 1 + 2
    ms = [m for m in store.measurements() if m["entity"] == "width"]
    notes = [(m["quality"] or {}).get("remeasure") for m in ms]
    assert notes[0] is None and [n["looks"] for n in notes[1:]] == [2, 3]
    assert all(n["mode"] == "move_away" and n["split"] == "all-shared fallback" for n in notes[1:])
    assert all(n["decision_sd_mm"] == pytest.approx(0.002) for n in notes[1:])


def test_remeasure_accepts_when_second_look_is_clear(rng, store):
    cell, plan, meas = setup(nominal_parts(1), rng)
    seq = iter([25.0105, 25.0])
    meas.hook = lambda e, s: EntityMeasurement(True, 0.0, next(seq), {}) if e == "width" else None
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=CFG)
    (o,) = s.outcomes
    assert o.verdict == "pass" and o.entities["width"].attempts == 2
    ms = [m for m in store.measurements() if m["entity"] == "width"]
    assert [m["decision"] for m in ms] == ["undecided", "accept"]
    assert [m["final"] for m in ms] == [0, 1]


def test_plan_from_other_recipe_refused_before_motion(rng, store):
    cell, plan, meas = setup(nominal_parts(1), rng)
    with pytest.raises(ConfigError) as ei:
        run_parts(cell, plan, {"digest": "sha256:recipe-b"}, store, meas, 1, config=CFG)
    assert ei.value.field == "recipe_digest" and "recipe-b" in ei.value.reason
    assert cell.robot.calls == [] and store.count_parts() == 0


def test_operator_stop_mid_part(rng, store):
    cell, plan, meas = setup(nominal_parts(3), rng)
    eng = RunEngine(cell, measure=meas)
    cell.robot.move_hook = lambda n, t: eng.request(Command.STOP) if n == 3 else None
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 3, config=CFG, engine=eng)
    assert s.ended_by == "stopped" and s.state is State.STOPPED
    rows = store.parts()
    assert len(rows) == 2 and rows[1]["result_name"] == "STOPPED_OPERATOR"
    assert "stop" in cell.robot.calls and cell.plc.told[-1]["fail"] == 1
    cell.robot.move_hook = None
    s2 = run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=CFG, engine=eng)
    assert s2.outcomes[0].verdict == "pass" and s2.state is State.COMPLETE


def test_hold_takes_effect_between_parts(rng, store):
    cell, plan, meas = setup(nominal_parts(4), rng)
    eng = RunEngine(cell, measure=meas)
    cell.robot.move_hook = lambda n, t: eng.request(Command.HOLD) if n == 3 else None
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 4, config=CFG, engine=eng)
    assert s.ended_by == "Hold" and s.state is State.HELD
    assert [o.verdict for o in s.outcomes] == ["pass", "pass"]      # part 2 finished first
    cell.robot.move_hook = None
    s2 = run_parts(cell, plan, "sha256:recipe-a", store, meas, 2, config=CFG, engine=eng)
    assert [o.part_id for o in s2.outcomes] == ["3", "4"]


def test_starved_suspends(rng, store):
    cell, plan, meas = setup(nominal_parts(1), rng)
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 3, config=CFG)
    assert s.ended_by == "starved" and s.state is State.SUSPENDED and len(s.outcomes) == 1
    assert "starved" in s.reason


def test_decisions_agree_with_truth_within_rule_risks(rng, store):
    """200 parts with known true dimensions around nominal, some out of tolerance:
    wrong verdicts bounded by the binomial at the rule's risks."""
    n = 200
    proc = {"width": dc.Gaussian(25.0, 0.006), "height": dc.Gaussian(12.0, 0.01)}
    truths = [{k: float(d.sample(rng, None)) for k, d in proc.items()} for _ in range(n)]
    # width's error splits into a part its looks share and a part per look (the fake draws
    # it so); height's plan has no split: all shared, and so the fake's repeated looks
    plan_dict = make_plan_dict()
    plan_dict["settings"][0]["entities"]["width"].update(shared_sd_mm=0.0012, independent_sd_mm=0.0016)
    cell, plan, meas = setup(make_parts(n, lambda k: truths[k]), rng, plan_dict)
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, n, config=CFG)
    assert s.ended_by == "done" and len(s.outcomes) == n and store.count_parts() == n
    p_fa = p_fr = 0.0          # per part: union bound over the entities
    for name, spec in plan.entities.items():
        se = plan.candidates(name)[0].entities[name]
        r = dc.correlated_rule_risks(spec.nominal_mm, spec.tolerance_mm, spec.threshold, proc[name],
                                     se.decision_split, max_remeasure=CFG.max_remeasure,
                                     single=se.error.distribution)
        p_fa += r.false_accept
        p_fr += r.false_reject
    false_acc = false_rej = n_nonconf = 0
    for o, t in zip(s.outcomes, truths):
        conforms = all(abs(t[k] - plan.entities[k].nominal_mm) <= plan.entities[k].tolerance_mm for k in t)
        n_nonconf += not conforms
        false_acc += o.verdict == "pass" and not conforms
        false_rej += o.verdict != "pass" and conforms
    assert n_nonconf >= 10                                         # the test has teeth
    assert false_acc <= stats.binom.ppf(0.999, n, p_fa), (false_acc, p_fa)
    assert false_rej <= stats.binom.ppf(0.999, n, p_fr), (false_rej, p_fr)
    assert all(o.code in (RC.OK, RC.REJECT_OUT_OF_TOLERANCE, RC.REJECT_UNDECIDED) for o in s.outcomes)
    rows = store.parts()
    assert all(r["state"] == "done" and r["plc_acked"] == 1 for r in rows)
    assert [o.verdict for o in s.outcomes] == [r["verdict"] for r in rows]
    assert_store_matches_plc(store, cell)
    assert len(cell.plc.told) == n


def test_emergency_stop_needs_release_before_reset(rng, store):
    cell, plan, meas = setup(nominal_parts(3), rng)
    eng = RunEngine(cell, measure=meas)

    def hook(n, t):
        if n == 3:
            cell.robot.emergency_stop = True
    cell.robot.move_hook = hook
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 3, config=CFG, engine=eng)
    assert s.state is State.ABORTED and "FAULT_EMERGENCY_STOP" in s.reason
    assert store.parts()[1]["result_name"] == "FAULT_EMERGENCY_STOP"
    cell.robot.move_hook = None
    eng.command(Command.CLEAR)
    with pytest.raises(Exception, match="emergency stop"):       # Reset checks the arm: still e-stopped
        run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=CFG, engine=eng)
    assert eng.state is State.ABORTED
    cell.robot.emergency_stop = False                              # operator releases the e-stop
    eng.command(Command.CLEAR)
    s2 = run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=CFG, engine=eng)
    assert s2.outcomes[0].verdict == "pass" and store.count_parts() == 3


def test_ctrl_c_is_a_clean_stop(rng, store):
    import os
    import signal

    from controller.sequencer.engine import stop_on_sigint
    cell, plan, meas = setup(nominal_parts(3), rng)
    eng = RunEngine(cell, measure=meas)
    cell.robot.move_hook = lambda n, t: os.kill(os.getpid(), signal.SIGINT) if n == 3 else None
    before = signal.getsignal(signal.SIGINT)
    with stop_on_sigint(eng):
        s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 3, config=CFG, engine=eng)
    assert signal.getsignal(signal.SIGINT) is before
    assert s.ended_by == "stopped" and s.state is State.STOPPED
    assert [r["result_name"] for r in store.parts()] == ["OK", "STOPPED_OPERATOR"]


def test_stale_trigger_after_the_acknowledge_is_not_a_new_part(rng, store):
    """A PLC that drops ack first and start/part_present a few polls later (what a torn read
    of three Modbus registers looks like): the station must wait for the trigger to re-arm,
    not take the old part's raised start for a new part and record its id twice."""
    cell, plan, meas = setup(nominal_parts(3), rng)
    plc = cell.plc
    state = {"stale_reads": 0}
    real_write, real_read = plc.write, plc._read

    def write(signal, value):
        if signal == "result_valid" and not value and plc.sig["ack"]:
            # ack drops at once, the old part's trigger stays up for 5 more reads of start
            plc.sig["ack"] = 0
            state["stale_reads"] = 5
            plc.sig[signal] = 0
            return
        real_write(signal, value)

    def read(names):                 # every read and read_many of the fake goes through _read
        if state["stale_reads"] and "start" in names:
            state["stale_reads"] -= 1
            if state["stale_reads"] == 0:
                plc.sig.update(start=0, part_present=0)
                plc._present_next()
        return real_read(names)

    plc.write, plc._read = write, read
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 3, config=CFG)
    assert s.ended_by == "done", s.reason
    assert [p["part_id"] for p in store.parts()] == ["1", "2", "3"]
