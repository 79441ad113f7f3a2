"""Sim PLC signal table and the part feeder's handshake (stepped with an explicit clock)."""
from __future__ import annotations

import pytest

from drivers.cell_config import SignalSpec
from drivers.errors import DeviceConnectionError, DeviceTimeout, SetpointOutOfRange
from sim.sim_plc import PartFeeder, SignalTable, SimPlc

SIGNALS = {
    "part_present": SignalSpec("part_present", "discrete_input", 0),
    "start": SignalSpec("start", "discrete_input", 1),
    "ack": SignalSpec("ack", "discrete_input", 2),
    "part_id": SignalSpec("part_id", "input_register", 0, 2),
    "busy": SignalSpec("busy", "coil", 0),
    "result_valid": SignalSpec("result_valid", "coil", 1),
    "pass": SignalSpec("pass", "coil", 2),
    "fail": SignalSpec("fail", "coil", 3),
    "result_code": SignalSpec("result_code", "holding_register", 0),
}


def station_result(t: SignalTable, passed: bool, code: int) -> None:
    t.set("pass", passed)
    t.set("fail", not passed)
    t.set("result_code", code)
    t.set("result_valid", True)


def test_handshake_pass_then_fail():
    t = SignalTable(SIGNALS)
    f = PartFeeder([70000, 12], interval_s=0.0)
    f.step(t, 0.0)
    assert (t.get("part_present"), t.get("start"), t.get("part_id")) == (True, True, 70000)
    f.step(t, 0.1)
    assert f.state == "wait_result"
    station_result(t, True, 0)
    f.step(t, 0.2)
    assert t.get("ack") is True and f.state == "wait_clear"
    t.set("result_valid", False)
    f.step(t, 0.3)
    assert (t.get("start"), t.get("ack"), t.get("part_present")) == (False, False, False)
    assert f.results[0].verdict == "pass" and f.results[0].acknowledged
    f.step(t, 0.4)
    assert t.get("part_id") == 12
    station_result(t, False, 17)
    f.step(t, 0.5)
    t.set("result_valid", False)
    f.step(t, 0.6)
    assert [(r.part_id, r.verdict, r.result_code) for r in f.results] == [(70000, "pass", 0), (12, "fail", 17)]
    assert f.done


def test_no_result_is_reject():
    t = SignalTable(SIGNALS)
    f = PartFeeder([5], result_timeout_s=2.0)
    f.step(t, 0.0)
    f.step(t, 1.9)
    assert not f.results
    f.step(t, 2.1)
    assert f.results[0].verdict == "no_result" and "fail safe" in f.results[0].note
    assert t.get("start") is False


def test_inconsistent_verdict_is_reject():
    t = SignalTable(SIGNALS)
    f = PartFeeder([5])
    f.step(t, 0.0)
    t.set("pass", True); t.set("fail", True); t.set("result_valid", True)
    f.step(t, 0.1)
    t.set("result_valid", False)
    f.step(t, 0.2)
    assert f.results[0].verdict == "fail" and "both" in f.results[0].note


def test_no_ack_fault():
    t = SignalTable(SIGNALS)
    f = PartFeeder([5], fault="no_ack", ack_timeout_s=1.0)
    f.step(t, 0.0)
    station_result(t, True, 0)
    f.step(t, 0.1)
    f.step(t, 0.9)
    assert t.get("ack") is False and not f.results
    f.step(t, 1.2)
    assert f.results[0].acknowledged is False


def test_disconnect_hook_called_before_ack():
    calls = []
    t = SignalTable(SIGNALS)
    f = PartFeeder([5], fault="disconnect_before_ack", disconnect_hook=lambda: calls.append(t.get("ack")))
    f.step(t, 0.0)
    station_result(t, True, 0)
    f.step(t, 0.1)
    assert calls == [False] and t.get("ack") is True


def test_unknown_fault_rejected():
    with pytest.raises(ValueError, match="unknown feeder fault"):
        PartFeeder([1], fault="explode")


def test_sim_plc_semantics():
    plc = SimPlc(SIGNALS)
    with pytest.raises(DeviceConnectionError):
        plc.read("busy")
    plc.connect()
    plc.write("busy", True)
    assert plc.read("busy") is True
    plc.write("result_code", 65535)
    with pytest.raises(SetpointOutOfRange, match=r"65536 outside \[0, 65535\]"):
        plc.write("result_code", 65536)
    with pytest.raises(ValueError, match="cannot write"):
        plc.write("start", True)
    with pytest.raises(KeyError, match="unknown PLC signal"):
        plc.read("nope")
    plc.inject("no_answer")
    with pytest.raises(DeviceTimeout):
        plc.read("busy")
    plc.inject("disconnect")
    with pytest.raises(DeviceConnectionError):
        plc.read("busy")
    assert not plc.connected
    plc.connect()
    assert plc.read("busy") is True
    plc.close()


def test_sim_plc_feeder_runs_on_access():
    plc = SimPlc(SIGNALS, feeder=PartFeeder([42], interval_s=0.0))
    plc.connect()
    assert plc.read("start") and plc.read("part_id") == 42
    plc.write("pass", True); plc.write("result_code", 3); plc.write("result_valid", True)
    assert plc.read("ack") is True
    plc.write("result_valid", False)
    assert plc.read("ack") is False and plc.feeder.results[0].verdict == "pass"


def test_sim_plc_disconnect_before_ack():
    plc = SimPlc(SIGNALS, feeder=PartFeeder([42], interval_s=0.0, fault="disconnect_before_ack"))
    plc.connect()
    assert plc.read("start")
    plc.write("pass", True)
    plc.write("result_valid", True)       # the feeder sees the result and drops the link
    with pytest.raises(DeviceConnectionError, match="connection lost"):
        plc.read("ack")
    plc.connect()
    assert plc.read("ack") is True
