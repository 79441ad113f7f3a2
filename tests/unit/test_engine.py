"""RunEngine on FAKE devices: message handling, timeouts, interrupts, state."""
from __future__ import annotations

import numpy as np
import pytest

from controller import messages as msgs
from controller.engine import EngineStateError, RunEngine, check_frame, pose_error
from controller.messages import Interrupted, StepFault
from controller.packml import Command, State
from controller.result_codes import ResultCode as RC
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
    dt, dr = pose_error(a, b)
    assert dt == pytest.approx(0.5) and dr == pytest.approx(0.01)
