"""RunEngine on FAKE devices: message handling, timeouts, interrupts, state."""
from __future__ import annotations

import numpy as np
import pytest

from controller.sequencer import messages as msgs
from common.transforms import pose_distance
from controller.sequencer.engine import EngineStateError, RunEngine, check_frame
from controller.sequencer.messages import Interrupted, StepFault
from controller.sequencer.packml import Command, State
from controller.sequencer.result_codes import ResultCode as RC
from drivers.errors import DeviceTimeout
from drivers.protocols import Frame
from test_cycle_fakes import FakeCell, make_parts


class FakeClock:
    def __init__(self):
        self.t = 0.0
        self.sleeps = []

    def __call__(self):
        return self.t

    def sleep(self, dt):
        self.sleeps.append(dt)
        self.t += dt


@pytest.fixture
def eng():
    cell = FakeCell(make_parts(1, lambda k: {}))
    clock = FakeClock()
    e = RunEngine(cell, clock=clock, sleep=clock.sleep, poll_s=0.01)
    e.to_execute()
    e.clock_fake = clock
    return e


def test_plan_runs_only_in_execute():
    e = RunEngine(FakeCell([]))
    with pytest.raises(EngineStateError, match="Stopped"):
        e.run(iter([]))


def test_results_are_sent_back_and_returned(eng):
    def plan():
        v = yield msgs.read("part_id")
        yield msgs.write({"busy": 1})
        pose = np.eye(4)
        pose[0, 3] = 10.0
        reached = yield msgs.move(pose, speed=1, acceleration=1, timeout=1, tol_mm=0.1, tol_rad=0.01)
        return v, reached[0, 3]
    assert eng.run(plan()) == (1, 10.0)
    assert eng.cell.plc.sig["busy"] == 1


def test_wait_signal_times_out_on_the_clock(eng):
    def plan():
        ok = yield msgs.wait_signal({"ack": True}, timeout=0.5, on_timeout="return")
        assert ok is False
        yield msgs.wait_signal({"ack": True}, timeout=0.5)
    with pytest.raises(StepFault) as ei:
        eng.run(plan())
    assert ei.value.code is RC.FAULT_PLC_TIMEOUT and "0.5 s" in str(ei.value)
    assert eng.state is State.HELD
    assert abs(sum(eng.clock_fake.sleeps) - 1.0) < 0.05


def test_every_wait_needs_a_timeout():
    with pytest.raises(ValueError, match="timeout"):
        msgs.wait_signal({"ack": True}, timeout=None)
    with pytest.raises(ValueError, match="timeout"):
        msgs.capture(timeout=0)


def test_stop_request_during_wait_interrupts_plan(eng):
    seen = []

    def sleep(dt):
        eng.request(Command.STOP)
    eng.sleep = sleep

    def plan():
        try:
            yield msgs.wait_signal({"ack": True}, timeout=10)
        except Interrupted as e:
            seen.append(e.code)
            yield msgs.write({"fail": 1})        # PLC still reachable after the interrupt
            raise
    with pytest.raises(Interrupted):
        eng.run(plan())
    assert seen == [RC.STOPPED_OPERATOR] and eng.state is State.STOPPED
    assert eng.cell.plc.sig["fail"] == 1


def test_motion_refused_after_fault_and_moved_devices_stopped(eng):
    eng.cell.camera.hook = lambda n: (_ for _ in ()).throw(DeviceTimeout("t", device="camera"))
    log = []

    def plan():
        yield msgs.move(np.eye(4), speed=1, acceleration=1, timeout=1, tol_mm=0.1, tol_rad=0.01)
        try:
            yield msgs.capture(timeout=1)
        except StepFault as f:
            log.append(f.code)
        try:
            yield msgs.move(np.eye(4), speed=1, acceleration=1, timeout=1, tol_mm=0.1, tol_rad=0.01)
        except StepFault as f:
            log.append(f.code)
            raise
    with pytest.raises(StepFault):
        eng.run(plan())
    assert log == [RC.FAULT_CAMERA_TIMEOUT, RC.FAULT_INTERNAL]
    assert eng.cell.robot.calls.count("move") == 1 and "stop" in eng.cell.robot.calls
    # the refusal aborts and its reason carries the original cause
    assert eng.state is State.ABORTED and "FAULT_CAMERA_TIMEOUT" in eng.last_fault


def test_unknown_message_and_plan_bug_abort(eng):
    def plan():
        yield msgs.Msg("teleport")
    with pytest.raises(StepFault, match="unknown plan message"):
        eng.run(plan())
    assert eng.state is State.ABORTED
    eng.command(Command.CLEAR)
    eng.to_execute()

    def buggy():
        yield msgs.read("ack")
        raise ZeroDivisionError("oops")
    with pytest.raises(ZeroDivisionError):
        eng.run(buggy())
    assert eng.state is State.ABORTED and "ZeroDivisionError" in eng.machine.reason


def test_reset_fails_when_robot_not_ready():
    cell = FakeCell([])
    cell.robot.protective_stop = True
    e = RunEngine(cell)
    with pytest.raises(StepFault) as ei:
        e.to_execute()
    assert ei.value.code is RC.FAULT_PROTECTIVE_STOP and e.state is State.ABORTED
    e.command(Command.CLEAR)                    # recovers the protective stop
    assert "recover" in cell.robot.calls
    assert e.to_execute() is State.EXECUTE
    assert cell.robot.calls[-1] == "pose"       # located before anything else


def test_check_frame_and_pose_error():
    img = np.random.default_rng(0).integers(0, 255, (32, 32), dtype=np.uint8)
    check_frame(Frame(img, 0, 1, 0, 1), 2.0, 0.5)
    with pytest.raises(ValueError, match="black"):
        check_frame(Frame(np.zeros((32, 32), np.uint8), 0, 1, 0, 1), 2.0, 0.5)
    with pytest.raises(ValueError, match="flat"):
        check_frame(Frame(np.full((32, 32), 255, np.uint8), 0, 1, 0, 1), 2.0, 0.5)
    a = np.eye(4)
    b = np.eye(4)
    c, s = np.cos(0.01), np.sin(0.01)
    b[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    b[:3, 3] = [0.3, 0.4, 0]
    dt, dr = pose_distance(a, b)
    assert dt == pytest.approx(0.5) and dr == pytest.approx(0.01)


# ----------------------------------------------------------------- delay (timed wait)

def one(msg):
    """A plan of one message, returning its result."""
    return (yield msg)


def _device_calls(cell):
    return (list(cell.robot.calls), list(cell.lens.calls), list(cell.camera.calls), list(cell.plc.calls))


def test_delay_advances_the_fake_clock_by_the_delay_and_touches_no_device(eng):
    eng.delay_slice_s = 0.05
    clock = eng.clock_fake
    before = _device_calls(eng.cell)
    t0 = clock.t

    def plan():
        waited = yield msgs.delay(1.234)
        zero = yield msgs.delay(0)
        return waited, zero
    waited, zero = eng.run(plan())
    assert clock.t - t0 == pytest.approx(1.234, abs=1e-9)        # exactly the delay, no overshoot
    assert waited == pytest.approx(1.234, abs=1e-9) and zero == 0.0
    assert max(clock.sleeps) <= 0.05 + 1e-12                     # in slices
    assert len(clock.sleeps) == 25                               # 24 full slices + the 0.034 s rest
    assert _device_calls(eng.cell) == before                     # no PLC poll, no device at all
    assert eng.state is State.EXECUTE


def test_timed_wait_is_a_delay_and_ignores_poll_signal(eng):
    m = msgs.timed_wait(2.5, poll_signal="part_present")
    assert m.command == "delay" and m.args == (2.5,)
    assert msgs.timed_wait(0.5) == msgs.delay(0.5)
    before = list(eng.cell.plc.calls)
    t0 = eng.clock_fake.t
    eng.run(one(m))
    assert eng.clock_fake.t - t0 == pytest.approx(2.5) and eng.cell.plc.calls == before


def test_stop_during_a_delay_interrupts_it_within_one_slice(eng):
    eng.delay_slice_s = 0.05
    clock = eng.clock_fake
    asked = []
    real_sleep = clock.sleep

    def sleep(dt):
        real_sleep(dt)
        if clock.t >= 3.0 and not asked:            # operator presses Stop 3 s into a 30 s wait
            asked.append(clock.t)
            eng.request(Command.STOP)
    eng.sleep = sleep
    seen = []

    def plan():
        try:
            yield msgs.delay(30.0)
        except Interrupted as e:
            seen.append((e.code, clock.t))
            raise
    with pytest.raises(Interrupted):
        eng.run(plan())
    assert seen and seen[0][0] is RC.STOPPED_OPERATOR
    assert 0.0 <= seen[0][1] - asked[0] <= 0.05                  # within one slice of the request
    assert eng.state is State.STOPPED


def test_abort_during_a_delay_aborts_and_hold_waits_for_the_checkpoint(eng):
    clock = eng.clock_fake
    clock_sleep = clock.sleep

    held = []

    def hold_at_1s(dt):
        clock_sleep(dt)
        if clock.t >= 1.0 and not held:
            held.append(clock.t)
            eng.request(Command.HOLD)
    eng.sleep = hold_at_1s

    def plan():
        yield msgs.delay(2.0)                       # Hold does not cut the wait short ...
        t = clock.t
        pending = yield msgs.checkpoint()           # ... it takes effect here
        return t, pending
    t, pending = eng.run(plan())
    assert held and t == pytest.approx(2.0) and pending == "Hold" and eng.state is State.HELD

    eng.to_execute()
    eng.sleep = lambda dt: (clock_sleep(dt), eng.request(Command.ABORT))
    t0 = clock.t
    with pytest.raises(Interrupted) as ei:
        eng.run(one(msgs.delay(10.0)))
    assert ei.value.code is RC.ABORTED_OPERATOR and eng.state is State.ABORTED
    assert clock.t - t0 <= eng.delay_slice_s + 1e-12


@pytest.mark.parametrize("bad,why", [
    (-0.1, ">= 0"), (float("nan"), "finite"), (float("inf"), "finite"), (-float("inf"), "finite"),
    ("1s", "number"), (None, "number"), (True, "number"), (msgs.MAX_DELAY_S + 1, "limit"),
])
def test_bad_delay_is_refused_clearly(bad, why):
    with pytest.raises(ValueError, match=why) as ei:
        msgs.delay(bad)
    assert str(ei.value).startswith("delay: ")
    with pytest.raises(ValueError, match=why):
        msgs.timed_wait(bad, poll_signal="part_present")


def test_engine_refuses_a_bad_delay_built_by_hand(eng):
    # a plan that builds the Msg itself gets no sleep and a FAULT_INTERNAL naming the value
    with pytest.raises(StepFault) as ei:
        eng.run(one(msgs.Msg("delay", (float("nan"),))))
    assert ei.value.code is RC.FAULT_INTERNAL and "finite" in str(ei.value)
    assert eng.clock_fake.sleeps == [] and eng.state is State.ABORTED


def test_delay_with_a_clock_that_does_not_advance_is_bounded():
    cell = FakeCell(make_parts(1, lambda k: {}))
    sleeps = []
    e = RunEngine(cell, clock=lambda: 5.0, sleep=sleeps.append, delay_slice_s=0.1)
    e.to_execute()
    with pytest.raises(StepFault, match="clock advanced only 0 s") as ei:
        e.run(one(msgs.delay(1.0)))
    assert ei.value.code is RC.FAULT_INTERNAL
    assert len(sleeps) == 2 * 10 + 10                             # bounded, not endless


def test_delay_slice_must_be_positive():
    with pytest.raises(ValueError, match="delay_slice_s"):
        RunEngine(FakeCell([]), delay_slice_s=0)


def test_delay_with_the_real_clock_waits_about_the_delay():
    e = RunEngine(FakeCell(make_parts(1, lambda k: {})), delay_slice_s=0.01)
    e.to_execute()
    import time
    t0 = time.monotonic()
    waited = e.run(one(msgs.delay(0.05)))
    dt = time.monotonic() - t0
    assert 0.05 <= waited <= dt < 2.0                   # about the delay; the upper bound only for load
