"""Real PLC driver (pymodbus client) against the pymodbus server emulator on 127.0.0.1."""
from __future__ import annotations

import logging
import time

import pytest

from drivers.cell_config import load_cell_config
from drivers.errors import DeviceConnectionError, DeviceFault, DeviceTimeout, SetpointOutOfRange
from drivers.modbus_plc import ModbusPlc
from sim.modbus_plc_server import ModbusPlcServer
from sim.sim_plc import PartFeeder

SIGNALS = load_cell_config("config/cells/hil.yaml").plc.signals
TIMEOUT = 0.3


@pytest.fixture(autouse=True)
def quiet_pymodbus():
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


def make_server(feeder=None):
    return ModbusPlcServer(SIGNALS, host="127.0.0.1", port=0, feeder=feeder)


@pytest.fixture
def server():
    with make_server() as srv:
        yield srv


@pytest.fixture
def plc(server):
    p = ModbusPlc("127.0.0.1", server.port, signals=SIGNALS, timeout_s=TIMEOUT)
    p.connect()
    yield p
    p.close()


def wait_for(plc, signal, value, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if plc.read(signal) == value:
            return
        time.sleep(0.005)
    raise DeviceTimeout(f"{signal} did not become {value} within {timeout} s", device="plc")


def test_read_write_every_table(plc, server):
    server.set("part_id", 0x12345678)
    server.set("part_present", True)
    assert plc.read("part_id") == 0x12345678 and plc.read("part_present") is True
    plc.write("result_code", 4321)
    plc.write("pass", True)
    assert server.get("result_code") == 4321 and server.get("pass") is True
    assert plc.read("result_code") == 4321 and plc.read("pass") is True
    assert set(plc.read_all()) == set(SIGNALS)


def test_refusals_without_io(plc):
    with pytest.raises(SetpointOutOfRange, match=r"65536 outside \[0, 65535\]"):
        plc.write("result_code", 65536)
    with pytest.raises(ValueError, match="cannot write"):
        plc.write("ack", True)
    with pytest.raises(KeyError):
        plc.read("no_such_signal")


def test_full_handshake_with_feeder():
    feeder = PartFeeder([1001, 1002], interval_s=0.02, result_timeout_s=5)
    with make_server(feeder) as srv:
        plc = ModbusPlc("127.0.0.1", srv.port, signals=SIGNALS, timeout_s=TIMEOUT)
        plc.connect()
        try:
            for verdict in (True, False):
                wait_for(plc, "start", True, 2.0)
                wait_for(plc, "ack", False, 2.0)
                pid = plc.read("part_id")
                plc.write("busy", True)
                plc.write("pass", verdict); plc.write("fail", not verdict)
                plc.write("result_code", pid % 1000)
                plc.write("result_valid", True); plc.write("busy", False)
                wait_for(plc, "ack", True, 2.0)
                plc.write("result_valid", False)
                wait_for(plc, "ack", False, 2.0)
        finally:
            plc.close()
    assert [(r.part_id, r.verdict, r.result_code) for r in feeder.results] == [(1001, "pass", 1), (1002, "fail", 2)]


def test_no_answer_is_timeout_within_timeout(plc, server):
    server.hang(True)
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout):
        plc.read("start")
    assert time.monotonic() - t0 < TIMEOUT + 0.5
    server.hang(False)
    assert plc.read("start") is False         # the late reply is discarded, the link recovers


@pytest.mark.parametrize("code", [2, 4, 6])
def test_exception_reply_is_device_fault_with_code(plc, server, code):
    server.exception_reply(code)
    with pytest.raises(DeviceFault) as ei:
        plc.write("busy", True)
    assert ei.value.code == code
    server.exception_reply(None)
    plc.write("busy", True)


def test_dropped_connection_is_connection_error(plc, server):
    assert plc.read("start") is False          # the server has accepted the link
    server.drop_connections()
    time.sleep(0.05)
    with pytest.raises(DeviceConnectionError):
        plc.read("start")
    assert plc.read("start") is False         # reconnect on demand


def test_disconnect_before_ack():
    feeder = PartFeeder([7], fault="disconnect_before_ack", interval_s=0.0)
    with make_server(feeder) as srv:
        plc = ModbusPlc("127.0.0.1", srv.port, signals=SIGNALS, timeout_s=TIMEOUT)
        plc.connect()
        try:
            wait_for(plc, "start", True, 2.0)
            plc.write("pass", True); plc.write("result_valid", True)
            with pytest.raises(DeviceConnectionError):
                wait_for(plc, "ack", True, 2.0)
        finally:
            plc.close()


def test_no_ack_ends_in_timeout():
    feeder = PartFeeder([7], fault="no_ack", interval_s=0.0, ack_timeout_s=5.0)
    with make_server(feeder) as srv:
        plc = ModbusPlc("127.0.0.1", srv.port, signals=SIGNALS, timeout_s=TIMEOUT)
        plc.connect()
        try:
            wait_for(plc, "start", True, 2.0)
            plc.write("fail", True); plc.write("result_valid", True)
            t0 = time.monotonic()
            with pytest.raises(DeviceTimeout):
                wait_for(plc, "ack", True, 0.3)
            assert time.monotonic() - t0 < 0.8
        finally:
            plc.close()


def test_nothing_listening():
    with make_server() as srv:
        port = srv.port
    plc = ModbusPlc("127.0.0.1", port, signals=SIGNALS, timeout_s=TIMEOUT)
    with pytest.raises(DeviceConnectionError, match=str(port)):
        plc.connect()
    with pytest.raises(DeviceConnectionError, match="not connected"):
        plc.read("start")
