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
from waits import wait_until  # noqa: E402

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


def take_trigger(plc, iid):
    """The station's side: wait for the trigger, post the echo and the inspection id, busy."""
    wait_for(plc, "start", True, 2.0)
    wait_for(plc, "ack", False, 2.0)
    pid = plc.read_many(["part_present", "start", "ack", "part_id"])["part_id"]
    plc.write("part_id_out", pid); plc.write("inspection_id", iid); plc.write("busy", True)
    return pid


def test_full_handshake_with_feeder():
    feeder = PartFeeder([1001, 1002], interval_s=0.02, result_timeout_s=5)
    with make_server(feeder) as srv:
        plc = ModbusPlc("127.0.0.1", srv.port, signals=SIGNALS, timeout_s=TIMEOUT)
        plc.connect()
        try:
            for iid, verdict in ((41, True), (42, False)):
                pid = take_trigger(plc, iid)
                plc.write("pass", verdict); plc.write("fail", not verdict)
                plc.write("result_code", pid % 1000)
                plc.write("result_valid", True); plc.write("busy", False)
                wait_for(plc, "ack", True, 2.0)
                plc.write("result_valid", False)
                wait_for(plc, "ack", False, 2.0)
        finally:
            plc.close()
    assert [(r.part_id, r.verdict, r.result_code, r.inspection_id) for r in feeder.results] == \
        [(1001, "pass", 1, 41), (1002, "fail", 2, 42)]


def test_only_mapped_addresses_answer():
    """The coil and discrete-input tables used to answer beyond the map (pymodbus pads bit
    blocks to 16): every table answers only the addresses a signal holds, exception 2 else."""
    from pymodbus.client import ModbusTcpClient

    with make_server() as srv:
        c = ModbusTcpClient("127.0.0.1", port=srv.port, timeout=TIMEOUT, retries=0)
        assert c.connect()
        try:
            ok = [("read_coils", 0, 5), ("read_holding_registers", 0, 5), ("read_input_registers", 0, 5),
                  ("read_coils", 4, 1), ("read_input_registers", 3, 2)]
            for fn, addr, n in ok:
                assert not getattr(c, fn)(addr, count=n).isError(), (fn, addr, n)
            bad = [("read_coils", 5, 1), ("read_coils", 0, 6), ("read_coils", 15, 1),
                   ("read_discrete_inputs", 0, 1), ("read_discrete_inputs", 3, 1),
                   ("read_holding_registers", 5, 1), ("read_holding_registers", 4, 2),
                   ("read_input_registers", 5, 1), ("read_input_registers", 0, 6)]
            for fn, addr, n in bad:
                rr = getattr(c, fn)(addr, count=n)
                assert rr.isError() and rr.exception_code == 2, (fn, addr, n, rr)
            for rr in (c.write_coil(5, True), c.write_coils(3, [True, True, True]), c.write_register(5, 1),
                       c.write_registers(4, [1, 2])):
                assert rr.isError() and rr.exception_code == 2, rr
            assert srv.writes() == []                               # nothing refused was written
            assert not c.write_coils(0, [True, False, True, False, True]).isError()
        finally:
            c.close()


def test_read_many_is_one_request_for_a_block_and_consistent_across_tables(plc, server):
    server.set("part_id", 0xDEADBEEF)
    server.set("start", True)
    server.set("part_present", True)
    assert plc.read_many(["part_present", "start", "ack", "part_id"]) == \
        {"part_present": True, "start": True, "ack": False, "part_id": 0xDEADBEEF}
    plc.write("result_valid", True)
    assert plc.read_many(["result_valid", "part_id", "busy"]) == \
        {"result_valid": True, "part_id": 0xDEADBEEF, "busy": False}
    from drivers.modbus_plc import signal_runs
    runs = signal_runs([SIGNALS[n] for n in ("part_present", "start", "ack", "part_id")])
    assert [[s.name for s in r] for r in runs] == [["part_present", "start", "ack", "part_id"]]


def test_a_flag_register_holding_another_value_is_a_protocol_error(plc, server):
    from drivers.errors import ProtocolError

    async def poke():
        await server._server.async_setValues(server.device_id, 4, SIGNALS["start"].address, [2])
    server._call(poke())
    with pytest.raises(ProtocolError, match="start: the flag register input_register 1 holds 2"):
        plc.read("start")
    with pytest.raises(ProtocolError, match="holds 2"):
        plc.read_many(["part_present", "start"])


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
            take_trigger(plc, 1)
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
            take_trigger(plc, 1)
            plc.write("fail", True); plc.write("result_valid", True)
            t0 = time.monotonic()
            with pytest.raises(DeviceTimeout):
                wait_for(plc, "ack", True, 0.3)
            assert time.monotonic() - t0 < 2.0                 # bounded by the 0.3 s wait (a bound, not a speed check)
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




def test_a_verdict_with_an_inspection_id_never_posted_with_busy_is_not_latched():
    """On the wire, a plain pymodbus client (not the project's driver) posts a verdict for the
    presented part with its echo and an inspection id never latched, but never raised busy: the
    PLC program refuses it (no inspection was posted for this part) and does not acknowledge.
    The same id then posted with busy is taken, so the refusal is the missing busy alone."""
    from pymodbus.client import ModbusTcpClient

    feeder = PartFeeder([1001], interval_s=0.0, result_timeout_s=30)
    with make_server(feeder) as srv:
        c = ModbusTcpClient("127.0.0.1", port=srv.port, timeout=2, retries=1)
        assert c.connect()
        try:
            wait_until(lambda: srv.get("start") is True, 10, "the PLC to present a part")
            regs = c.read_input_registers(0, count=5)
            assert not regs.isError() and regs.registers[:2] == [1, 1]
            pid = (regs.registers[3] << 16) | regs.registers[4]
            assert pid == 1001
            iid = 77
            # holding 0: result_code; 1-2: part_id_out; 3-4: inspection_id (high word first)
            assert not c.write_registers(0, [0, pid >> 16, pid & 0xFFFF, iid >> 16, iid & 0xFFFF]).isError()
            assert not c.write_coils(2, [True, False]).isError()        # pass, fail
            assert not c.write_coil(1, True).isError()                  # result_valid, busy never raised
            wait_until(lambda: feeder.current_refused, 10, "the PLC to refuse the verdict")
            assert "inspection id 77 was never posted with busy for this part" in feeder.current_refused[0]
            assert srv.get("ack") is False and feeder.latched() == [] and srv.get("start") is True
            assert [w[1] for w in srv.writes()] and "busy" not in {w[1] for w in srv.writes()}
            # now as the handshake says: result_valid 0, the echo and id with busy, then the verdict
            assert not c.write_coil(1, False).isError()
            assert not c.write_coil(0, True).isError()                  # busy
            wait_until(lambda: feeder.current_presentation[2] == [iid], 10, "the PLC to take the id with busy")
            assert not c.write_coils(0, [False, True]).isError()        # busy 0, result_valid 1
            wait_until(lambda: srv.get("ack") is True, 10, "the acknowledge")
            assert not c.write_coils(1, [False, False]).isError()
            wait_until(lambda: feeder.results, 10, "the PLC to book the part")
        finally:
            c.close()
    (r,) = feeder.results
    assert (r.part_id, r.verdict, r.latched, r.inspection_id, r.taken) == (1001, "pass", True, iid, [iid])
    assert len(r.refused) == 1
