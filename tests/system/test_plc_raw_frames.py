"""A misbehaving PLC on raw Modbus TCP frames (MBAP + PDU built here with ``struct``: neither
pymodbus's client nor the project's driver on this side) against the station's real driver
and the Modbus server as the shared PLC memory (sim/modbus_plc_server.py, no PLC program).
Robot, lens and camera are the unit tests' FAKES (tests/unit/test_cycle_fakes.py): this is
about the PLC boundary.

The PLC-owned signals sit in holding registers 10..14 (as tests/system/test_plc_independent.py
does, so a client can play the PLC); the station-owned ones are config/cells/hil.yaml's.

- The PLC program writes the station's verdict coils itself (pass 1, fail 0 over the
  station's fail) while result_valid is up, then latches what its memory shows and
  acknowledges. The record must say what the PLC latched, and the part must be a fault
  (the cell stops): the station reads its verdict back after the acknowledge."""
from __future__ import annotations

import logging
import socket
import struct
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from controller.measure.records import EntityMeasurement
from controller.plan_model import Plan
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from drivers.cell_config import SignalSpec, load_cell_config
from drivers.modbus_plc import ModbusPlc
from sim.modbus_plc_server import ModbusPlcServer

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "unit"))
from test_cycle_fakes import FakeCell, make_plan_dict  # noqa: E402

CELL = load_cell_config(str(ROOT / "config" / "cells" / "hil.yaml"))
PART_PRESENT, START, ACK, PART_ID = 10, 11, 12, 13                 # PLC-owned, holding registers
BUSY, RESULT_VALID, PASS, FAIL = 0, 1, 2, 3                         # station coils
RESULT_CODE, PART_ID_OUT, INSPECTION_ID = 0, 1, 3                   # station holding registers


def signals() -> dict[str, SignalSpec]:
    sig = dict(CELL.plc.signals)
    for name, address, width in (("part_present", PART_PRESENT, 1), ("start", START, 1), ("ack", ACK, 1),
                                 ("part_id", PART_ID, 2)):
        sig[name] = SignalSpec(name, "holding_register", address, width, flag=name != "part_id")
    return sig


class RawPlc:
    """Modbus TCP by hand: function codes 1 (read coils), 3 (read holding registers),
    5 (write one coil), 16 (write registers); every reply checked (no exception reply)."""

    def __init__(self, port: int):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        self.tid = 0

    def _request(self, pdu: bytes) -> bytes:
        self.tid = (self.tid + 1) & 0xFFFF
        self.sock.sendall(struct.pack(">HHHB", self.tid, 0, len(pdu) + 1, 1) + pdu)
        head = self._recv(7)
        tid, proto, length, _unit = struct.unpack(">HHHB", head)
        body = self._recv(length - 1)
        assert tid == self.tid and proto == 0, (tid, proto)
        assert body[0] == pdu[0], f"exception reply {body.hex()} to {pdu.hex()}"
        return body

    def _recv(self, n: int) -> bytes:
        buf = b""
        while len(buf) < n:
            chunk = self.sock.recv(n - len(buf))
            assert chunk, "the server closed the link"
            buf += chunk
        return buf

    def coils(self, address: int, count: int) -> list[bool]:
        body = self._request(struct.pack(">BHH", 1, address, count))
        bits = int.from_bytes(body[2:2 + body[1]], "little")
        return [bool(bits >> i & 1) for i in range(count)]

    def registers(self, address: int, count: int) -> list[int]:
        body = self._request(struct.pack(">BHH", 3, address, count))
        return list(struct.unpack(f">{count}H", body[2:2 + 2 * count]))

    def write_coil(self, address: int, on: bool) -> None:
        self._request(struct.pack(">BHH", 5, address, 0xFF00 if on else 0))

    def write_registers(self, address: int, values: list[int]) -> None:
        self._request(struct.pack(f">BHHB{len(values)}H", 16, address, len(values), 2 * len(values), *values))

    def station(self) -> dict:
        busy, rv, p, f = self.coils(BUSY, 4)
        code, pid_hi, pid_lo, iid_hi, iid_lo = self.registers(RESULT_CODE, 5)
        return dict(busy=busy, result_valid=rv, passed=p, failed=f, result_code=code,
                    part_id_out=pid_hi << 16 | pid_lo, inspection_id=iid_hi << 16 | iid_lo)

    def close(self) -> None:
        self.sock.close()


def overwriting_plc(port: int, part_id: int, latched: list, timeout_s: float = 60.0) -> None:
    """Presents ``part_id``; on a fresh result_valid writes pass 1, fail 0 into the station's
    coils (a PLC program writing the vision station's outputs), latches what it then reads, acks."""
    plc = RawPlc(port)
    try:
        plc.write_registers(PART_ID, [part_id >> 16, part_id & 0xFFFF])
        plc.write_registers(PART_PRESENT, [1, 1, 0])
        deadline, rv_low = time.monotonic() + timeout_s, False
        while time.monotonic() < deadline:
            s = plc.station()
            if not s["result_valid"]:
                rv_low = True
            elif rv_low:
                plc.write_coil(PASS, True)
                plc.write_coil(FAIL, False)
                s = plc.station()
                latched.append(dict(s, verdict="pass" if s["passed"] and not s["failed"] else "fail"))
                plc.write_registers(ACK, [1])
                while time.monotonic() < deadline and plc.station()["result_valid"]:
                    time.sleep(0.005)
                plc.write_registers(PART_PRESENT, [0, 0, 0])
                return
            time.sleep(0.005)
    finally:
        plc.close()


@pytest.fixture(autouse=True)
def quiet_pymodbus():
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


@pytest.mark.timeout(120)        # a bound for a hang, not a measurement
def test_verdict_coils_written_from_the_plc_side_are_read_back_and_recorded(tmp_path):
    sig = signals()
    with ModbusPlcServer(sig) as srv, ResultsStore(tmp_path / "r.db") as store:
        latched: list = []
        plc_thread = threading.Thread(target=overwriting_plc, args=(srv.port, 1001, latched), daemon=True)
        plc_thread.start()
        cell = FakeCell([], np.random.default_rng(3))
        cell.plc = ModbusPlc("127.0.0.1", srv.port, signals=sig, timeout_s=2.0)
        cell.plc.connect()
        plan = Plan.from_dict(make_plan_dict())
        too_long = lambda frame, s: {n: EntityMeasurement(True, 0.0, plan.entities[n].nominal_mm + 1.0, {})  # noqa: E731
                                     for n in s.entities}
        try:
            s = run_parts(cell, plan, None, store, too_long, 1,
                          config=CycleConfig.from_cell_config(CELL, part_timeout_s=30, ack_timeout_s=10))
        finally:
            plc_thread.join(30)
            cell.plc.close()
        (row,) = store.parts()
    assert [x["verdict"] for x in latched] == ["pass"]                   # the PLC latched its own pass
    assert row["verdict"] == "reject"                                   # the inspection's verdict stands
    assert (row["plc_verdict"], row["plc_acked"]) == ("pass", 1), row   # what the PLC latched, recorded
    assert row["result_code"] == int(RC.FAULT_PLC) and "read back" in row["reason"], row
    assert s.ended_by == "fault" and "FAULT_PLC" in (s.reason or ""), s.reason
