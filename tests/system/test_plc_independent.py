"""An independent PLC plays the verdict handshake against ``viper sim up`` + ``viper run
--cell`` (a copy of config/cells/hil.yaml): plain pymodbus, written here from the timing
diagram in docs/drivers.md, not the project's driver or its emulated PLC program.

The emulated PLC of ``sim up`` feeds no part (``--parts 0``); its Modbus server is only the
memory the station and this PLC share. So that a Modbus client can play the PLC, the
PLC-owned signals of this cell copy sit in holding registers (one block, 10..14), written
by this client and read by the station in one request; the station-owned signals are
hil.yaml's. Part 1002 is withdrawn once the station has taken it: it must get no
verdict, and part 1003 must get its own."""
from __future__ import annotations

import random
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
VIPER = [sys.executable, "-m", "controller.cli.main"]

# the PLC's view of the register map (this cell copy): PLC-owned in holding registers
PART_PRESENT, START, ACK, PART_ID = 10, 11, 12, 13           # part_id: 13-14, high word first
BUSY, RESULT_VALID, PASS, FAIL, HEARTBEAT = 0, 1, 2, 3, 4    # station coils
RESULT_CODE, PART_ID_OUT, INSPECTION_ID = 0, 1, 3            # station holding registers (ids 32-bit)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def small_recipe(tmp_path: Path) -> Path:
    """The pocket block with three entities and a 2x-binned sensor (as tests/system/test_viper_run.py):
    quick to plan and to render."""
    import shutil

    cfg = tmp_path / "config"
    (cfg / "parts").mkdir(parents=True)
    (cfg / "recipes").mkdir()
    shutil.copy(ROOT / "config" / "parts" / "pocket_block.stl", cfg / "parts")
    doc = yaml.safe_load((ROOT / "config" / "recipes" / "pocket_block.yaml").read_text())
    doc["entities"] = [e for e in doc["entities"] if e["name"] in ("floor_front", "floor_left", "rim_back")]
    doc["camera"].update(pixel_pitch_mm=[0.0069, 0.0069], width_px=1224, height_px=1024)
    p = cfg / "recipes" / "small.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


@pytest.fixture
def cell_file(tmp_path):
    raw = yaml.safe_load((ROOT / "config" / "cells" / "hil.yaml").read_text())
    raw["robot"]["host"] = f"127.78.{random.randint(1, 250)}.{random.randint(2, 250)}"
    raw["camera"] = yaml.safe_load((ROOT / "config" / "cells" / "sim.yaml").read_text())["camera"]   # not GigE here
    raw["lens"]["port"] = f"socket://127.0.0.1:{free_port()}"
    raw["lens"]["sim"].update(move_s_per_1000_counts=0.0, learn_s=0.0)
    raw["plc"]["port"] = free_port()
    raw["robot_error"] = {"translation_sd_mm": 0.0, "rotation_sd_rad": 0.0, "seed": 0}
    sig = raw["plc"]["signals"]
    sig.update(part_present={"table": "holding_register", "address": PART_PRESENT},
               start={"table": "holding_register", "address": START},
               ack={"table": "holding_register", "address": ACK},
               part_id={"table": "holding_register", "address": PART_ID, "width": 2})
    raw["plc"]["sim"]["feeder"]["parts"] = 0
    p = tmp_path / "hil_plc_client.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p, raw


class IndependentPlc:
    """The PLC program of docs/drivers.md ("Station <-> PLC handshake"), on pymodbus."""

    def __init__(self, port: int):
        from pymodbus.client import ModbusTcpClient

        self.c = ModbusTcpClient("127.0.0.1", port=port, timeout=2, retries=1)
        assert self.c.connect()
        self.latched: list[dict] = []
        self.withdrawn: list[int] = []
        self.refused: list[str] = []
        self.taken: set[int] = set()        # inspection ids taken with busy
        self.heartbeat_changes = 0
        self._hb = None

    def _ok(self, rr):
        assert not rr.isError(), rr
        return rr

    def write(self, address: int, values: list[int]) -> None:
        self._ok(self.c.write_registers(address, values))

    def station(self) -> dict:
        bits = self._ok(self.c.read_coils(BUSY, count=5)).bits
        regs = self._ok(self.c.read_holding_registers(RESULT_CODE, count=5)).registers
        out = dict(busy=bits[BUSY], result_valid=bits[RESULT_VALID], passed=bits[PASS], failed=bits[FAIL],
                   heartbeat=bits[HEARTBEAT], result_code=regs[0], part_id_out=(regs[1] << 16) | regs[2],
                   inspection_id=(regs[3] << 16) | regs[4])
        if self._hb is not None and out["heartbeat"] != self._hb:
            self.heartbeat_changes += 1
        self._hb = out["heartbeat"]
        return out

    def present(self, part_id: int) -> None:
        self.write(PART_ID, [part_id >> 16, part_id & 0xFFFF])
        self.write(PART_PRESENT, [1, 1, 0])                     # part_present, start, ack (one request)

    def clear(self) -> None:
        self.write(PART_PRESENT, [0, 0, 0])

    def run_part(self, part_id: int, *, withdraw: bool = False, timeout_s: float = 120.0) -> None:
        self.present(part_id)
        deadline = time.monotonic() + timeout_s
        busy_was, rv_low, iid_busy = self.station()["busy"], False, None   # an edge, not a level
        while time.monotonic() < deadline:
            s = self.station()
            echo = s["busy"] and iid_busy is None and s["part_id_out"] == part_id and \
                s["inspection_id"] != 0 and s["inspection_id"] not in self.taken
            if (s["busy"] and not busy_was) or echo:   # echo: busy's low after a withdrawn part was shorter than our poll
                iid_busy = s["inspection_id"]
                self.taken.add(iid_busy)
                if withdraw:                                     # take the part away mid-cycle
                    self.clear()
                    self.withdrawn.append(part_id)
                    time.sleep(0.3)
                    return
            busy_was = s["busy"]
            if not s["result_valid"]:
                rv_low = True
            elif rv_low:                                         # a fresh toggle: check, latch, ack
                rv_low = False
                iid = s["inspection_id"]
                if s["part_id_out"] != part_id or iid == 0 or iid != iid_busy or \
                        iid in {v["inspection_id"] for v in self.latched}:
                    self.refused.append(f"{part_id}: {s}")
                    continue
                verdict = "pass" if s["passed"] and not s["failed"] else "fail"
                self.latched.append(dict(part_id=part_id, verdict=verdict, result_code=s["result_code"],
                                         inspection_id=iid))
                self.write(ACK, [1])
                while time.monotonic() < deadline and self.station()["result_valid"]:
                    time.sleep(0.01)
                self.clear()
                time.sleep(0.1)                                  # start low for a while
                return
            time.sleep(0.01)
        raise AssertionError(f"part {part_id}: no valid verdict within {timeout_s} s (fail safe: reject); "
                             f"refused: {self.refused}")

    def close(self) -> None:
        self.c.close()


def start_sim_up(cell):
    proc = subprocess.Popen([sys.executable, "-m", "sim.cli", "up", "--cell", str(cell), "--parts", "0"], cwd=ROOT,
                            text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    out = []
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        out.append(line)
        if line.startswith("Ctrl-C stops"):
            return proc
    proc.kill()
    raise AssertionError("sim up did not come up: " + "".join(out) + proc.stderr.read())


@pytest.mark.timeout(600)      # a bound, not a measurement: real-time arm motion on a shared machine
def test_an_independent_plc_plays_the_handshake_against_viper_run_over_the_emulators(cell_file, tmp_path):
    cell, raw = cell_file
    emu = start_sim_up(cell)
    plc = run = None
    try:
        plc = IndependentPlc(raw["plc"]["port"])
        plc.clear()
        db = tmp_path / "out" / "viper.db"
        run = subprocess.Popen(VIPER + ["run", str(small_recipe(tmp_path)),
                                        "--cell", str(cell), "--parts", "3", "--db", str(db), "--seed", "3"],
                               cwd=ROOT, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        plc.run_part(1001, timeout_s=360.0)     # a bound for a hang; it includes viper run's planning
        plc.run_part(1002, withdraw=True)
        plc.run_part(1003)
        out, err = run.communicate(timeout=120)
        assert run.returncode == 0, out + err
        assert plc.heartbeat_changes >= 2                         # the station's heartbeat ran
    finally:
        if run is not None and run.poll() is None:
            run.kill()
            run.communicate()
        if plc is not None:
            plc.close()
        emu.send_signal(signal.SIGINT)
        try:
            emu.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            emu.kill()
            emu.communicate()
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    rows = {r["id"]: dict(r) for r in con.execute("SELECT * FROM parts ORDER BY id")}
    con.close()
    assert [r["part_id"] for r in rows.values()] == ["1001", "1002", "1003"], out
    # every verdict this PLC latched belongs to exactly one inspection of the same part, and is
    # what that row says it told the PLC; the withdrawn part got none
    assert [v["part_id"] for v in plc.latched] == [1001, 1003] and plc.refused == []
    for v in plc.latched:
        row = rows[v["inspection_id"]]
        assert row["part_id"] == str(v["part_id"])
        assert row["plc_verdict"] == ("pass" if v["verdict"] == "pass" else "reject")
        assert row["plc_result_code"] == v["result_code"] and row["plc_acked"] == 1
    r2 = next(r for r in rows.values() if r["part_id"] == "1002")
    assert r2["result_name"] == "REJECT_WITHDRAWN" and r2["plc_verdict"] is None
    assert "withdrawn by the PLC" in r2["reason"]
    assert "1002" in out and "withdrawn by the PLC" in out
