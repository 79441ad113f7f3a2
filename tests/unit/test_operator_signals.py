"""controller.engine.OperatorSignals on FAKE devices (tests/unit/test_cycle_fakes.py): what a
first and a second SIGINT/SIGTERM/SIGHUP do at each moment of a run. The handler is called
as the interpreter would call it (the real signals, sent to a real `viper run`, are in
tests/system/test_viper_run_signals.py)."""
from __future__ import annotations

import signal

import pytest

from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.engine import OperatorSignals, RunEngine
from controller.sequencer.packml import Command, State
from controller.plan_model import Plan
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict

CFG = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2)


@pytest.fixture
def store(tmp_path):
    s = ResultsStore(tmp_path / "results.db", image_policy="none")
    yield s
    s.close()


def setup(rng, n=3):
    cell = FakeCell(make_parts(n, lambda k: {"width": 25.0, "height": 12.0}), rng)
    return cell, Plan.from_dict(make_plan_dict()), FakeMeasure(cell, rng)


def quiet_signals(engine=None):
    said = []
    return OperatorSignals(engine, signals=(), say=said.append), said


def test_before_the_engine_is_attached_a_signal_ends_the_set_up():
    sig, _ = quiet_signals()
    with pytest.raises(KeyboardInterrupt):
        sig._handle(signal.SIGTERM, None)
    sig.detach()                                   # cleaning up: noted, not raised
    sig._handle(signal.SIGHUP, None)
    assert sig.received == ["SIGTERM", "SIGHUP"]


def test_first_signal_is_a_clean_stop_of_the_part_in_progress(rng, store):
    cell, plan, meas = setup(rng)
    eng = RunEngine(cell, measure=meas)
    sig, said = quiet_signals(eng)
    cell.robot.move_hook = lambda n, t: sig._handle(signal.SIGTERM, None) if n == 3 else None
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 3, config=CFG, engine=eng)
    assert s.ended_by == "stopped" and s.state is State.STOPPED
    assert [r["result_name"] for r in store.parts()] == ["OK", "STOPPED_OPERATOR"]
    r = store.parts()[1]
    assert r["plc_verdict"] == "reject" and r["plc_acked"] == 1
    assert "SIGTERM: stopping" in said[0]


def test_a_stop_during_reset_is_not_lost(rng, store):
    """A signal while the devices are connected/initialised (Reset) used to be cleared by
    the Reset itself, and the run went on; now the Stop reaches the first plan."""
    cell, plan, meas = setup(rng)
    eng = RunEngine(cell, measure=meas)
    sig, _ = quiet_signals(eng)
    real_init = cell.lens.initialize

    def init():
        assert eng.step == "reset"                 # a blocking start-up step
        sig._handle(signal.SIGINT, None)
        return real_init()
    cell.lens.initialize = init
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 3, config=CFG, engine=eng)
    assert s.ended_by == "stopped" and store.parts() == [] and cell.robot.n_moves == 0


def test_second_signal_inside_a_move_aborts_at_once_and_leaves_the_row_in_progress(rng, store):
    cell, plan, meas = setup(rng)
    eng = RunEngine(cell, measure=meas)
    sig, said = quiet_signals(eng)

    def hook(n, target):
        if n == 3:
            assert eng.step == "move"
            sig._handle(signal.SIGINT, None)        # Stop, taken after the move ...
            sig._handle(signal.SIGINT, None)        # ... but the second aborts inside it
    cell.robot.move_hook = hook
    with pytest.raises(KeyboardInterrupt):
        run_parts(cell, plan, "sha256:recipe-a", store, meas, 3, config=CFG, engine=eng)
    assert eng.state is State.ABORTED and "ABORTED_OPERATOR" in eng.last_fault
    assert [(r["part_id"], r["state"]) for r in store.parts()] == [("1", "done"), ("2", "in_progress")]
    assert cell.robot.calls[-1] == "stop"                         # the engine stopped the arm
    assert "aborting now, during move" in said[-1]
    # the next start rejects it and tells the PLC, which still presents part 2
    cell2 = FakeCell(make_parts(2, lambda k: {"width": 25.0, "height": 12.0}, start_id=2), rng)
    s = run_parts(cell2, plan, "sha256:recipe-a", store, FakeMeasure(cell2, rng), 1, config=CFG)
    assert [r["part_id"] for r in s.recovered] == ["2"]
    assert cell2.plc.told[0] == dict(part_id=2, pass_=0, fail=1, result_code=int(RC.ABORTED_RESTART))
    assert all(r["state"] == "done" and r["plc_acked"] == 1 for r in store.parts())


def test_second_signal_outside_a_device_step_aborts_through_the_plan(rng, store):
    """Between device steps (here: while the part's verdict is decided) the Abort goes
    through the plan: the part is rejected, finalised and the PLC told; nothing raised."""
    cell, plan, meas = setup(rng)
    sig, _ = quiet_signals()
    calls = {"n": 0}

    def measure(frame, setting):
        calls["n"] += 1
        if calls["n"] == 3:
            assert eng.step is None
            sig._handle(signal.SIGTERM, None)
            sig._handle(signal.SIGTERM, None)
        return meas(frame, setting)
    eng = RunEngine(cell, measure=measure)
    sig.attach(eng)
    s = run_parts(cell, plan, "sha256:recipe-a", store, measure, 3, config=CFG, engine=eng)
    assert s.ended_by == "aborted" and s.state is State.ABORTED
    rows = store.parts()
    assert [(r["part_id"], r["state"]) for r in rows] == [("1", "done"), ("2", "done")]
    assert rows[1]["verdict"] == "reject" and rows[1]["plc_verdict"] == "reject"
    assert eng.shutdown_requested is Command.ABORT
