"""The controller process killed (SIGKILL) mid-cycle, then restarted, over the wire-level
emulators: UR controller (subprocess, RTDE + dashboard), EF-232 (TCP), Modbus TCP PLC with
its part feeder. The emulators belong to this test process and outlive the controller.

The controller is a child process running ``controller.sequencer.cycle.run_parts`` with the REAL
drivers built by ``drivers.factory.build_cell`` from a cell file, and the heartbeat exactly
as ``viper run`` wires it (``Heartbeat.for_cell``). The camera is the in-process sim and
the measurement a stand-in (nominal lengths): this is about the record, the PLC and the arm.

Two kill points, both in part 1002 of 1001..1003:

- ``mid_move``: while the arm moves for the part's first setting (the row is in
  progress): the restart rejects the part ABORTED_RESTART and tells the PLC so;
- ``durable_not_told``: the PLC server stops answering while the part is inspected, so
  the station's verdict write hangs; the kill comes once the row is final in the
  database, before the PLC has the verdict ("results are durable before the PLC is
  told"): the restart tells the PLC the stored verdict, without inspecting again.
The child logs every robot call as a JSON line on stdout (a recording wrapper around the
real driver), so the test can see that the restarted controller asks the arm where it is
before it moves, and never re-issues the killed part's moves.
"""
from __future__ import annotations

import json
import logging
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import yaml

from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from drivers.cell_config import parse_cell_config
from sim.ef232_emulator import EF232Emulator
from sim.modbus_plc_server import ModbusPlcServer
from sim.sim_lens import EF232Controller
from sim.sim_plc import PartFeeder
from sim.ur_kinematics import matrix_from_pose_vector
from ur_fixtures import ur_emulator  # noqa: F401  (fixture)
from waits import wait_until  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HEARTBEAT_S = 0.05
ENTITIES = {"width": dict(nominal_mm=25.0, tolerance_mm=0.01, threshold=0.95),
            "height": dict(nominal_mm=12.0, tolerance_mm=0.02, threshold=0.9)}

CHILD = textwrap.dedent("""
    import json, sys
    import numpy as np
    from controller.sequencer.cycle import CycleConfig, run_parts
    from controller.sequencer.heartbeat import Heartbeat
    from controller.measure.records import EntityMeasurement
    from controller.plan_model import Plan
    from controller.store import ResultsStore
    from drivers.cell_config import load_cell_config
    from drivers.factory import build_cell

    cell_path, plan_path, db, n_parts = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])

    def emit(**kw):
        print(json.dumps(kw), flush=True)

    class Recorder:
        '''The real robot driver, every call logged (name, pose or target in mm).'''
        def __init__(self, robot):
            self._r = robot
        def __getattr__(self, name):
            return getattr(self._r, name)
        def connect(self):
            self._r.connect()
            host = getattr(self._r, "_host", None)
            emit(call="connect", host_pid=host.proc.pid if host is not None and host.proc else None)
        def state(self):
            st = self._r.state()
            emit(call="state", connected=st.connected, protective_stop=st.protective_stop)
            return st
        def pose(self):
            p = np.asarray(self._r.pose())
            emit(call="pose", pose=p.tolist())
            return p
        def move_to(self, target, speed, acceleration, timeout=None):
            emit(call="move_to", target=np.asarray(target).tolist())
            reached = self._r.move_to(target, speed, acceleration, timeout)
            emit(call="reached", pose=np.asarray(reached).tolist())
            return reached

    plan = Plan.load(plan_path)
    ents = {n: e.nominal_mm for n, e in plan.entities.items()}
    measure = lambda frame, s: {n: EntityMeasurement(True, 0.0, ents[n], {}) for n in s.entities}
    cfg = load_cell_config(cell_path)
    cell = build_cell(cfg)
    cell.robot = Recorder(cell.robot)
    heartbeat = Heartbeat.for_cell(cell)            # as viper run does
    store = ResultsStore(db)
    try:
        heartbeat.start()
        s = run_parts(cell, plan, None, store, measure, n_parts,
                      on_part=lambda o: emit(part=o.part_id, verdict=o.verdict, code=int(o.code)),
                      config=CycleConfig.from_cell_config(cfg, part_timeout_s=10, ack_timeout_s=5))
    finally:
        heartbeat.stop()
        cell.close()
        store.close()
    emit(ended_by=s.ended_by, state=str(s.state), reason=s.reason,
         recovered=[r["part_id"] for r in s.recovered])
    sys.exit(0 if s.ended_by == "done" else 1)
""")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]




def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:                                   # a zombie (not yet reaped by its new parent) is dead
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def ur_status(ur) -> dict:
    return json.loads(ur.control("status"))


def mm_matrix(pose_m) -> np.ndarray:
    t = matrix_from_pose_vector(pose_m)
    t[:3, 3] *= 1000.0
    return t


@pytest.fixture(autouse=True)
def quiet_pymodbus():
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


def db_rows(db) -> list[dict]:
    """The parts table, read-only (the controller may be writing it)."""
    if not os.path.exists(db):
        return []
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
    try:
        con.row_factory = sqlite3.Row
        return [dict(r) for r in con.execute("SELECT * FROM parts ORDER BY id")]
    except sqlite3.OperationalError:          # schema not created yet
        return []
    finally:
        con.close()


@pytest.fixture
def emulators(ur_emulator, tmp_path):
    """UR emulator (real-time motion), EF-232 over TCP, Modbus PLC feeding 1001..1003;
    and the cell file pointing at them."""
    ur = ur_emulator("--time-scale", "1", "--unlock-delay", "0")
    with open(os.path.join(ROOT, "config", "cells", "hil.yaml")) as fh:
        raw = yaml.safe_load(fh)
    lens_port, plc_port = free_port(), free_port()
    raw["robot"]["host"] = ur.host
    with open(os.path.join(ROOT, "config", "cells", "sim.yaml")) as fh:   # hil.yaml's camera is GigE: the sim's
        raw["camera"] = yaml.safe_load(fh)["camera"]
    raw["robot_error"] = {"translation_sd_mm": 0.0, "rotation_sd_rad": 0.0, "seed": 0}
    raw["lens"]["port"] = f"socket://127.0.0.1:{lens_port}"
    raw["plc"]["port"] = plc_port
    raw["plc"]["heartbeat_period_s"] = HEARTBEAT_S
    raw["plc"]["timeout_s"] = 10.0            # a hung PLC write outlasts the kill (durable_not_told)
    cell_path = tmp_path / "cell.yaml"
    cell_path.write_text(yaml.safe_dump(raw))
    cfg = parse_cell_config(raw, str(cell_path))
    lens = EF232Emulator(EF232Controller.from_lens_config(cfg.lens), tcp_host="127.0.0.1",
                         tcp_port=lens_port, pty=False).start()
    feeder = PartFeeder([1001, 1002, 1003], result_timeout_s=180, ack_timeout_s=5, interval_s=0.0)
    plc = ModbusPlcServer(cfg.plc.signals, host="127.0.0.1", port=plc_port, device_id=cfg.plc.device_id,
                          feeder=feeder)
    plc.start()
    try:
        yield ur, lens, plc, feeder, cell_path
    finally:
        plc.stop()
        lens.stop()


def write_plan(path, home: np.ndarray) -> list[np.ndarray]:
    """Two settings 40-60 mm from home (moves of ~0.4 s at 250 mm/s in real time)."""
    settings, poses = [], []
    for k, name in enumerate(ENTITIES):
        pose = home.copy()
        pose[:3, 3] += [40.0 * k, -30.0, -40.0]
        poses.append(pose)
        settings.append(dict(index=k, base_T_tcp=pose.tolist(), focus_counts=600 + 100 * k,
                             aperture_step=16 + 8 * k,
                             entities={name: dict(mean_mm=0.0, sd_mm=0.001, p_planned=0.99)}))
    path.write_text(yaml.safe_dump(dict(recipe_digest="sha256:restart", entities=ENTITIES, settings=settings)))
    return poses


def verdicts_on_the_wire(writes) -> list[tuple]:
    """(part_id_out, inspection_id, result_code) as they stood at each rising edge of
    result_valid in the server's write log."""
    cur = {"part_id_out": 0, "inspection_id": 0, "result_code": 0, "result_valid": False}
    out = []
    for _, name, value in writes:
        if name == "result_valid" and value and not cur["result_valid"]:
            out.append((cur["part_id_out"], cur["inspection_id"], cur["result_code"]))
        if name in cur:
            cur[name] = value
    return out


def start_child(cell_path, plan_path, db, n_parts):
    return subprocess.Popen([sys.executable, "-c", CHILD, str(cell_path), str(plan_path), str(db), str(n_parts)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def events(stdout: str) -> list[dict]:
    return [json.loads(line) for line in stdout.splitlines() if line.startswith("{")]


@pytest.mark.parametrize("kill_point", ["mid_move", "durable_not_told"])
def test_sigkill_then_restart_over_the_emulators(emulators, tmp_path, kill_point):
    ur, lens, plc, feeder, cell_path = emulators
    home = mm_matrix(ur_status(ur)["pose"])
    plan_path, db = tmp_path / "plan.yaml", tmp_path / "r.db"
    targets = write_plan(plan_path, home)
    mid_move = kill_point == "mid_move"

    # ---- first controller: part 1001 runs; part 1002 is killed
    child = start_child(cell_path, plan_path, db, 3)
    try:
        def alive():
            if child.poll() is not None:
                raise AssertionError(f"controller ended before the kill: {child.communicate()}")
            return True

        def moving_for_1002():
            return alive() and plc.get("part_id") == 1002 and plc.get("busy") and ur_status(ur)["moving"]
        wait_until(moving_for_1002, 45, "the arm moving for part 1002")
        if not mid_move:
            plc.hang(True)                        # no PLC I/O until the verdict: it will hang there
            wait_until(lambda: alive() and [r["state"] for r in db_rows(db)] == ["done", "done"], 30,
                       "part 1002's row to be final")
        child.send_signal(signal.SIGKILL)
        t_kill = time.monotonic()
        out1, err1 = child.communicate(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
        plc.hang(False)
    assert child.returncode == -signal.SIGKILL
    ev1 = events(out1)
    assert [e["part"] for e in ev1 if "part" in e] == ["1001"], err1[-2000:]
    host_pid = next(e["host_pid"] for e in ev1 if e.get("call") == "connect")
    moves1 = [np.array(e["target"]) for e in ev1 if e.get("call") == "move_to"]
    assert len(moves1) == (3 if mid_move else 4)      # 1001: both settings; 1002: killed in the 1st / done
    for got, want in zip(moves1, targets + targets):
        np.testing.assert_allclose(got, want, atol=1e-6)

    # the dead controller: the PLC still waits for 1002's verdict
    rows = db_rows(db)
    if mid_move:
        assert [(r["part_id"], r["state"]) for r in rows] == [("1001", "done"), ("1002", "in_progress")]
    else:                                     # durable, never told: no PLC verdict recorded for it
        assert [(r["part_id"], r["state"], r["verdict"]) for r in rows] == [
            ("1001", "done", "pass"), ("1002", "done", "pass")]
        assert rows[1]["plc_verdict"] is None and not rows[1]["plc_acked"]
    assert [r.part_id for r in feeder.results] == [1001]
    assert plc.get("busy") is True and plc.get("result_valid") is False
    # the orphaned ur_rtde host process ends with its current call, not later
    if host_pid is not None:
        wait_until(lambda: not pid_alive(host_pid), 15, f"the orphaned ur_rtde host {host_pid} to exit")
    # a move the dead controller started runs out on the controller; where did it end?
    wait_until(lambda: not ur_status(ur)["moving"], 10, "the arm to come to rest")
    rest = mm_matrix(ur_status(ur)["pose"])
    time.sleep(6 * HEARTBEAT_S)
    t_restart = time.monotonic()
    if mid_move:
        # the heartbeat stopped with the process: the PLC's watchdog sees a frozen bit. (With
        # the hung server, a write in flight at the kill may still land after it.)
        assert plc.writes("heartbeat") and [w for w in plc.writes("heartbeat") if w[0] > t_kill + 0.05] == []

    # ---- restarted controller over the same emulators and database: one more part
    child = start_child(cell_path, plan_path, db, 1)
    try:
        out2, err2 = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    assert child.returncode == 0, err2[-3000:]
    ev2 = events(out2)
    end = ev2[-1]
    assert end["ended_by"] == "done" and end["recovered"] == (["1002"] if mid_move else []), end
    assert [(e["part"], e["code"]) for e in ev2 if "part" in e] == [("1003", int(RC.OK))]

    # the arm was asked where it is before any move, and found where the kill left it
    calls = [e["call"] for e in ev2 if "call" in e]
    first_move = calls.index("move_to")
    assert "pose" in calls[:first_move] and "state" in calls[:first_move], calls
    first_pose = np.array(next(e["pose"] for e in ev2 if e.get("call") == "pose"))
    np.testing.assert_allclose(first_pose, rest, atol=1e-3)
    # no blind replay: the only moves are part 1003's, in the plan's order
    moves2 = [np.array(e["target"]) for e in ev2 if e.get("call") == "move_to"]
    assert len(moves2) == len(targets)
    for got, want in zip(moves2, targets):
        np.testing.assert_allclose(got, want, atol=1e-6)

    # ---- the record: every part exactly once
    with ResultsStore(db) as store:
        rows = store.parts()
        assert store.recover_in_progress() == []
    assert [r["part_id"] for r in rows] == ["1001", "1002", "1003"]
    assert all(r["state"] == "done" for r in rows)
    code2 = RC.ABORTED_RESTART if mid_move else RC.OK
    verdict2 = "reject" if mid_move else "pass"
    r1, r2, r3 = rows
    assert (r1["verdict"], r1["result_code"], r1["recovered"]) == ("pass", int(RC.OK), 0)
    assert (r2["verdict"], r2["result_code"], r2["recovered"]) == (verdict2, int(code2), int(mid_move))
    assert (r3["verdict"], r3["result_code"], r3["recovered"]) == ("pass", int(RC.OK), 0)
    assert all(r["plc_acked"] == 1 for r in rows)

    # ---- what the PLC saw equals the database
    wait_until(lambda: len(feeder.results) >= 3, 5, "the feeder to book part 1003")
    assert [(r.part_id, r.verdict, r.result_code, r.acknowledged) for r in feeder.results] == [
        (1001, "pass", int(RC.OK), True), (1002, "pass" if verdict2 == "pass" else "fail", int(code2), True),
        (1003, "pass", int(RC.OK), True)]
    for r, p in zip(feeder.results, rows):
        assert str(r.part_id) == p["part_id"] and r.result_code == p["result_code"] == p["plc_result_code"]
        assert (r.verdict == "pass") == (p["verdict"] == "pass") == (p["plc_verdict"] == "pass")
    # one verdict per part on the wire, each bound to its inspection (part id echo and
    # inspection id = the row's id), in order
    assert verdicts_on_the_wire(plc.writes()) == [(int(p["part_id"]), p["id"], p["result_code"]) for p in rows]

    # the heartbeat ran again while the restarted controller was alive, and rests at 0 after it
    assert len([w for w in plc.writes("heartbeat") if w[0] > t_restart]) >= 3
    assert plc.get("heartbeat") is False and plc.get("busy") is False
