"""A real ``viper run`` (the installed command, a child process) on the simulated cell:
one owner per results store, signals, start-up device faults and ``--clear``.

The cell is config/cells/sim.yaml (in-process arm, lens and rendering camera) with the
arm moving in real time (``robot.options.time_scale``), so that a part's first move takes
seconds: the moment the test acts in is a device step, not a race. Where the test must see
what the PLC was told, the PLC is the Modbus emulator (sim/modbus_plc_server.py with its
part feeder) in this test process, reached by the real pymodbus driver; it outlives the
controller, as a PLC does.
"""
from __future__ import annotations

import logging
import os
import re
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from controller.sequencer.result_codes import ResultCode as RC
from drivers.cell_config import parse_cell_config
from sim.modbus_plc_server import ModbusPlcServer
from sim.sim_plc import PartFeeder
from waits import wait_until  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
VIPER = str(Path(sys.executable).with_name("viper"))
SIM_CELL = ROOT / "config" / "cells" / "sim.yaml"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]




def query(db, sql, args=()) -> list[dict]:
    """Read-only (the controller may be writing)."""
    if not os.path.exists(db):
        return []
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
    try:
        con.row_factory = sqlite3.Row
        return [dict(r) for r in con.execute(sql, args)]
    except sqlite3.OperationalError:          # schema not created yet
        return []
    finally:
        con.close()


def parts(db) -> list[dict]:
    return query(db, "SELECT * FROM parts ORDER BY id")


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """A two-entity stepped-block recipe (one setting) and its plan for the sim cell."""
    base = tmp_path_factory.mktemp("signals")
    (base / "config" / "parts").mkdir(parents=True)
    (base / "config" / "recipes").mkdir()
    shutil.copy(ROOT / "config" / "parts" / "stepped_block.stl", base / "config" / "parts")
    doc = yaml.safe_load((ROOT / "config" / "recipes" / "stepped_block.yaml").read_text())
    doc["entities"] = [e for e in doc["entities"] if e["name"] in ("e1", "e2")]
    recipe = base / "config" / "recipes" / "small.yaml"
    recipe.write_text(yaml.safe_dump(doc))
    plan = base / "plan.yaml"
    r = subprocess.run([VIPER, "plan", str(recipe), "--cell", str(SIM_CELL), "-o", str(plan)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return recipe, plan


def write_cell(path: Path, *, time_scale: float = 0.0, plc_port: int | None = None, lens_port: int | None = None):
    raw = yaml.safe_load(SIM_CELL.read_text())
    raw["robot"]["options"] = {"time_scale": time_scale}        # real-time moves (x time_scale)
    if plc_port is not None:
        raw["plc"].update(backend="modbus", host="127.0.0.1", port=plc_port, device_id=1, timeout_s=1.0,
                          retries=0, heartbeat_period_s=0.1)
    if lens_port is not None:
        raw["lens"].update(backend="ef232", port=f"socket://127.0.0.1:{lens_port}", timeout_s=1.0)
    path.write_text(yaml.safe_dump(raw))
    return path


def run_args(planned, cell, db, n, *extra):
    recipe, plan = planned
    return [VIPER, "run", str(recipe), "--cell", str(cell), "--plan", str(plan), "--parts", str(n),
            "--db", str(db), "--images", "none", *extra]


def start(args, **kw):
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def finish(child, timeout=120):
    try:
        return child.communicate(timeout=timeout)
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()


def alive(child):
    if child.poll() is not None:
        out, err = child.communicate()
        raise AssertionError(f"viper run ended early ({child.returncode}):\n{out}\n{err}")
    return True


@pytest.fixture
def emulated_plc(tmp_path):
    """The Modbus PLC emulator with a feeder presenting ``ids``: (server, feeder, port)."""
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    servers = []

    def make(ids):
        port = free_port()
        raw = yaml.safe_load(SIM_CELL.read_text())
        cfg = parse_cell_config(raw, str(SIM_CELL))
        feeder = PartFeeder(list(ids), result_timeout_s=120, ack_timeout_s=5, interval_s=0.0)
        server = ModbusPlcServer(cfg.plc.signals, host="127.0.0.1", port=port, device_id=1, feeder=feeder)
        server.start()
        servers.append(server)
        return server, feeder, port
    yield make
    for s in servers:
        s.stop()


def told(feeder) -> list[tuple]:
    return [(r.part_id, r.verdict, r.result_code, r.acknowledged) for r in feeder.results]


def assert_db_is_what_the_plc_latched(rows, feeder):
    """Every finalised part was told, and the PLC latched what the database says."""
    assert all(r["state"] == "done" for r in rows), rows
    assert [(int(r["part_id"]), "pass" if r["verdict"] == "pass" else "fail", r["result_code"], True)
            for r in rows] == told(feeder)
    for r in rows:
        assert (r["plc_verdict"], r["plc_result_code"], r["plc_acked"]) == (r["verdict"], r["result_code"], 1), r


# ---------------------------------------------------------------- one owner per store

def test_a_second_run_on_the_same_db_is_refused_and_the_first_loses_nothing(planned, tmp_path):
    """The issue: the second run marked the first's live part ABORTED_RESTART and the first
    then failed FAULT_STORE, its measured pass lost. Now the second is refused, naming the
    owner, before anything moves, and the first run records every part it measured."""
    db = tmp_path / "r.db"
    first = start(run_args(planned, write_cell(tmp_path / "slow.yaml", time_scale=2.0), db, 2))
    try:
        wait_until(lambda: alive(first) and [r["state"] for r in parts(db)] == ["in_progress"], 120,
                   "the first run's part 1001 in progress")
        owner = (query(db, "SELECT * FROM lease") or [{}])[0]
        second = subprocess.run(run_args(planned, write_cell(tmp_path / "fast.yaml"), db, 1),
                                capture_output=True, text=True, timeout=120)
        out1, err1 = finish(first)
    finally:
        if first.poll() is None:
            first.kill()
            first.communicate()
    # the first run: every part it measured is recorded as measured, in its own run
    rows = parts(db)
    codes = [(r["part_id"], r["run_id"], r["result_name"]) for r in rows]
    assert not {"ABORTED_RESTART", "FAULT_STORE"} & {r["result_name"] for r in rows}, codes
    assert first.returncode == 0, out1 + err1
    assert [(r["part_id"], r["state"], r["recovered"], r["run_id"]) for r in rows] == [
        ("1001", "done", 0, owner.get("run_id")), ("1002", "done", 0, owner.get("run_id"))], codes
    printed = re.findall(r"part\s+(\d+)\s+(PASS|REJECT)", out1)
    assert [(r["part_id"], r["verdict"].upper()) for r in rows] == printed   # what it measured is stored
    assert all(r["plc_verdict"] == r["verdict"] and r["plc_acked"] == 1 for r in rows)
    # the second: refused before anything moved, naming the owner
    assert second.returncode == 1, second.stdout + second.stderr
    err = second.stderr
    assert f"run {owner['run_id']}" in err and f"pid {first.pid}" in err and f"host {socket.gethostname()}" in err
    assert "Nothing was moved" in err and "Traceback" not in err and "internal error" not in err
    assert "running" not in second.stdout                                  # it never started
    log = query(db, "SELECT * FROM lease_log ORDER BY id")
    assert [e["event"] for e in log] == ["acquired", "refused", "released"]
    assert log[0]["pid"] == log[2]["pid"] == first.pid != log[1]["pid"] and log[1]["prev_pid"] == first.pid
    assert query(db, "SELECT * FROM lease") == []


def test_the_lease_of_a_killed_run_is_taken_over_and_recorded(planned, tmp_path, emulated_plc):
    server, feeder, port = emulated_plc([1001, 1002, 1003])
    db = tmp_path / "r.db"
    first = start(run_args(planned, write_cell(tmp_path / "slow.yaml", time_scale=2.0, plc_port=port), db, 2))
    try:
        wait_until(lambda: alive(first) and [r["state"] for r in parts(db)] == ["in_progress"], 120,
                   "part 1001 in progress")
        run_id = query(db, "SELECT run_id FROM lease")[0]["run_id"]
        first.send_signal(signal.SIGKILL)
        finish(first)
    finally:
        if first.poll() is None:
            first.kill()
            first.communicate()
    second = subprocess.run(run_args(planned, write_cell(tmp_path / "fast.yaml", plc_port=port), db, 1),
                            capture_output=True, text=True, timeout=120)
    assert second.returncode == 0, second.stdout + second.stderr
    assert f"took over the results store from run {run_id}" in second.stderr
    assert f"pid {first.pid}" in second.stderr and "gone" in second.stderr
    took = [e for e in query(db, "SELECT * FROM lease_log ORDER BY id") if e["event"] == "taken_over"]
    assert [(e["prev_run_id"], e["prev_pid"]) for e in took] == [(run_id, first.pid)]
    rows = parts(db)
    assert [(r["part_id"], r["result_code"], r["recovered"]) for r in rows] == [
        ("1001", int(RC.ABORTED_RESTART), 1), ("1002", rows[1]["result_code"], 0)]
    wait_until(lambda: len(feeder.results) >= 2, 10, "the PLC to book parts 1001 and 1002")
    assert_db_is_what_the_plc_latched(rows, feeder)


# ---------------------------------------------------------------- signals

@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_a_signal_is_a_clean_stop(planned, tmp_path, emulated_plc, sig):
    """SIGTERM and SIGHUP as Ctrl-C: the part in progress is rejected STOPPED_OPERATOR, its
    row final, the PLC told and acknowledged; no further part; exit 1 (a stopped run)."""
    server, feeder, port = emulated_plc([1001, 1002, 1003])
    db = tmp_path / "r.db"
    child = start(run_args(planned, write_cell(tmp_path / "cell.yaml", time_scale=1.0, plc_port=port), db, 3))
    try:
        wait_until(lambda: alive(child) and server.get("busy") and [r["state"] for r in parts(db)] == ["in_progress"],
                   120, "part 1001 being inspected")
        child.send_signal(sig)
        out, err = finish(child)
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    assert child.returncode == 1, out + err
    assert "ended: stopped; machine state Stopped" in out, out
    assert sig.name in err and "Traceback" not in err
    rows = parts(db)
    assert [(r["part_id"], r["verdict"], r["result_code"]) for r in rows] == [
        ("1001", "reject", int(RC.STOPPED_OPERATOR))]
    wait_until(lambda: feeder.results, 10, "the PLC to book part 1001")
    assert_db_is_what_the_plc_latched(rows, feeder)
    assert server.get("busy") is False and server.get("result_valid") is False
    assert server.get("heartbeat") is False
    assert query(db, "SELECT * FROM lease") == []                          # released


def test_a_second_ctrl_c_leaves_what_the_next_start_recovers_and_tells_the_plc(planned, tmp_path, emulated_plc):
    """Ctrl-C twice during a move: out at once (exit 130, no traceback); the part's row is left
    in progress (never finalised untold); the next start rejects it ABORTED_RESTART, tells the
    PLC, which still waits for it, and goes on with the next part."""
    server, feeder, port = emulated_plc([1001, 1002, 1003])
    db = tmp_path / "r.db"
    child = start(run_args(planned, write_cell(tmp_path / "slow.yaml", time_scale=2.0, plc_port=port), db, 3))
    try:
        wait_until(lambda: alive(child) and server.get("busy") and [r["state"] for r in parts(db)] == ["in_progress"],
                   120, "part 1001 being inspected")
        time.sleep(0.3)                           # the arm is on its first move (about 8 s)
        child.send_signal(signal.SIGINT)
        time.sleep(0.3)
        child.send_signal(signal.SIGINT)
        out, err = finish(child, timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    assert child.returncode == 130, out + err
    assert "aborting now, during move" in err and "Traceback" not in err
    assert [(r["part_id"], r["state"]) for r in parts(db)] == [("1001", "in_progress")]
    assert feeder.results == [] and server.get("part_id") == 1001          # the PLC still waits for it
    assert query(db, "SELECT * FROM lease") == []
    assert query(db, "SELECT * FROM station_fault") == []                  # an operator abort latches nothing

    again = subprocess.run(run_args(planned, write_cell(tmp_path / "fast.yaml", plc_port=port), db, 1),
                           capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stdout + again.stderr
    assert "recovered at start (ABORTED_RESTART): 1001" in again.stdout
    rows = parts(db)
    assert [(r["part_id"], r["result_code"], r["recovered"]) for r in rows][0] == ("1001", int(RC.ABORTED_RESTART), 1)
    assert [r["part_id"] for r in rows] == ["1001", "1002"]
    wait_until(lambda: len(feeder.results) >= 2, 10, "the PLC to book parts 1001 and 1002")
    assert_db_is_what_the_plc_latched(rows, feeder)


# ---------------------------------------------------------------- start-up faults, --clear

@pytest.mark.parametrize("device", ["plc", "lens"])
def test_a_start_up_device_fault_names_the_device_exit_1_no_crash_log(planned, tmp_path, device):
    port = free_port()                                                      # nothing listens there
    db = tmp_path / "r.db"
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))
    r = subprocess.run(run_args(planned, write_cell(tmp_path / "bad.yaml", **{f"{device}_port": port}), db, 1),
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 1, r.stdout + r.stderr
    err = r.stderr
    assert f"viper: cannot start: {device} connect failed" in err and f"127.0.0.1:{port}" in err, err
    assert "Nothing was moved" in err and "--clear" in err
    assert "Traceback" not in err and "internal error" not in err and list(tmp.iterdir()) == []   # no crash log
    assert parts(db) == []
    latched = query(db, "SELECT * FROM station_fault")
    assert [(f["device"], f["cleared_at"]) for f in latched] == [(device, None)]


def test_a_latched_fault_refuses_the_next_run_until_clear(planned, tmp_path):
    db = tmp_path / "r.db"
    bad = write_cell(tmp_path / "bad.yaml", plc_port=free_port())
    good = write_cell(tmp_path / "good.yaml")
    r = subprocess.run(run_args(planned, bad, db, 1), capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "cannot start: plc" in r.stderr, r.stderr
    # the devices are fine now, but the fault is latched: refused until the operator clears it
    r = subprocess.run(run_args(planned, good, db, 1), capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "latched in Aborted" in r.stderr and "plc connect failed" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and parts(db) == []
    r = subprocess.run(run_args(planned, good, db, 1, "--clear"), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "cleared: FAULT_PLC: plc connect failed" in r.stdout
    assert [p["state"] for p in parts(db)] == ["done"]
    f = query(db, "SELECT * FROM station_fault")[0]
    assert f["cleared_at"] is not None and f["cleared_by_run"]
    # cleared once: a plain run starts again
    r = subprocess.run(run_args(planned, good, db, 1), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
