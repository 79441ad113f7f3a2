"""Kill/restart soak (issue 14, item 7): the station is a child process
(benchmarks/soaklib/station.py) that this process SIGKILLs at chosen moments and starts again
on the same results store and the same PLC; the PLC lives here: the Modbus TCP server of
sim/modbus_plc_server.py on loopback running the PLC program of sim/sim_plc.py
(PartFeeder, with its heartbeat watchdog), as tests/system/test_restart_hil.py does.

Kill moments (drawn per presentation with probability ``kill_rate``):

=========================  ==============================================================
``kill_mid_move``          as the station starts a move for the part (its ``move`` event;
                           a fake move takes ``move_s``)
``kill_durable_not_told``  the PLC server stops answering once the station took the part,
                           so its verdict write hangs; the kill comes once the part's row is
                           final in the store ("durable before the PLC is told")
``kill_mid_ack``           the PLC is slow to acknowledge (slow_ack); the kill comes while
                           result_valid is up and not yet acknowledged
``kill_random``            a uniform random delay (0-0.12 s, about one fake cycle) after the station took the part
=========================  ==============================================================

Each kill is followed at once by a restart, which must take over the stale lease, reject
the killed in-progress part ABORTED_RESTART (or tell the stored verdict of a final one)
and go on. PLC-boundary faults (``plc_faults``) and, with the fakes, device faults (drawn
in the child) come in between. The same checks as the in-process soak, from the PLC side.
"""
from __future__ import annotations

import collections
import json
import logging
import os
import queue
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from drivers.cell_config import parse_cell_config                   # noqa: E402
from sim.modbus_plc_server import ModbusPlcServer                   # noqa: E402
from sim.sim_plc import PartFeeder                                  # noqa: E402
from soaklib.checks import DEVICE_FAULTS, PLC_FAULTS, check_record, device_fault_violations  # noqa: E402

KILL_KINDS = ("kill_mid_move", "kill_durable_not_told", "kill_mid_ack", "kill_random")
STATION = ROOT / "benchmarks" / "soaklib" / "station.py"


def db_rows(db: Path) -> list[dict]:
    """The parts table, read-only (the station may be writing it)."""
    if not db.exists():
        return []
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
    try:
        con.row_factory = sqlite3.Row
        return [dict(r) for r in con.execute("SELECT * FROM parts ORDER BY id")]
    except sqlite3.OperationalError:          # schema not created yet
        return []
    finally:
        con.close()


def lease_log(db: Path) -> list[dict]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
    try:
        con.row_factory = sqlite3.Row
        return [dict(r) for r in con.execute("SELECT * FROM lease_log ORDER BY id")]
    finally:
        con.close()


class Station:
    """One station child process and its JSON events (read by a thread)."""

    def __init__(self, argv: list[str], log: list[dict]):
        self.proc = subprocess.Popen([sys.executable, str(STATION), *argv], cwd=str(ROOT),
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.events: queue.Queue = queue.Queue()
        self.log = log
        self.err: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        threading.Thread(target=self._read_err, daemon=True).start()

    def _read(self):
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            if line.startswith("{"):
                ev = json.loads(line)
                ev["t"] = time.monotonic()
                self.log.append(ev)
                self.events.put(ev)

    def _read_err(self):
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.err.append(line)
            del self.err[:-40]

    def kill(self) -> None:
        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10)


def write_cell(folder: Path, port: int, cell_file: Path, overrides: dict | None = None) -> Path:
    raw = yaml.safe_load(cell_file.read_text())
    raw["plc"].update(port=port, heartbeat_period_s=0.05, timeout_s=3.0, retries=0)
    for section, values in (overrides or {}).items():
        raw.setdefault(section, {}).update(values)
    path = folder / "soak-cell.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


class Killer:
    """Draws the faults per presentation (called by the PLC program in the server's loop)
    and carries out the kill drawn for the current presentation."""

    def __init__(self, rng, feeder_ref: list, *, fault_rate: float, kill_rate: float, plc_faults,
                 slow_ack_s: tuple[float, float]):
        self.rng, self.feeder_ref, self.slow_ack_s = rng, feeder_ref, slow_ack_s
        self.fault_rate, self.kill_rate, self.plc_faults = fault_rate, kill_rate, tuple(plc_faults)
        self.injected: collections.Counter = collections.Counter()
        self.pending: dict | None = None
        self.lock = threading.Lock()

    def __call__(self, n: int, part_id: int):
        r = self.rng.random()
        feeder = self.feeder_ref[0]
        if r < self.kill_rate:
            kind = KILL_KINDS[int(self.rng.integers(len(KILL_KINDS)))]
            with self.lock:
                self.pending = dict(kind=kind, n=n, part_id=part_id, delay=float(self.rng.uniform(0, 0.12)))
            if kind == "kill_mid_ack":
                feeder.slow_ack_s = 5.0         # the station withdraws it first, unless killed
                return "slow_ack"
            return None
        if r < self.kill_rate + self.fault_rate and self.plc_faults:
            f = self.plc_faults[int(self.rng.integers(len(self.plc_faults)))]
            self.injected[f] += 1
            if f == "slow_ack":
                feeder.slow_ack_s = float(self.rng.choice(self.slow_ack_s))   # within / beyond the station's wait
            return f
        return None


def _kill_ready(p: dict, server: ModbusPlcServer, feeder: PartFeeder, moves: set, db: Path) -> bool | None:
    """Is the moment of the pending kill ``p`` here? None: it passed (the part is gone)."""
    cur = feeder.current_presentation
    if cur is None or cur[0] != p["n"]:
        done = any(r.n == p["n"] for r in list(feeder.results))
        return None if done else False
    _, pid, taken = cur
    if not taken:
        return False
    p.setdefault("t_taken", time.monotonic())
    kind = p["kind"]
    if kind == "kill_mid_move":
        return taken[-1] in moves
    if kind == "kill_random":
        return time.monotonic() - p["t_taken"] >= p["delay"]
    if kind == "kill_mid_ack":
        return bool(server.get("result_valid"))
    # kill_durable_not_told
    if not p.get("hung"):
        server.hang(True)
        p["hung"] = time.monotonic()
    rows = {r["id"]: r for r in db_rows(db)}
    row = rows.get(taken[-1])
    if row is not None and row["state"] == "done":
        return True
    return False if time.monotonic() - p["hung"] < 2.5 else None


def _moment(db: Path, iid: int | None) -> str:
    """Where the killed inspection stood in the store at the kill."""
    row = {r["id"]: r for r in db_rows(db)}.get(iid) if iid else None
    if row is None:
        return "no row yet"
    if row["state"] != "done":
        return "row in progress"
    if row["plc_verdict"] is None:
        return "row final, PLC not told"
    return "verdict told, not acknowledged" if not row["plc_acked"] else "acknowledged"


def kill_soak(n_parts: int, *, folder: Path, seed: int = 0, fault_rate: float = 0.1, kill_rate: float = 0.1,
              device_fault_rate: float = 0.1, policy: str = "reinspect", max_s: float = 600.0,
              cell_file: Path | None = None, fakes: bool = True, plan_file: Path | None = None,
              move_s: float = 0.05, cell_overrides: dict | None = None, ack_timeout_s: float = 0.3,
              plc_faults=PLC_FAULTS, part_timeout_s: float = 1.0) -> dict:
    """Run ``n_parts`` parts through killed and restarted stations; -> the counts (see soak.py)."""
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    db = folder / "soak-kill.db"
    feeder_ref: list = []
    killer = Killer(rng, feeder_ref, fault_rate=fault_rate, kill_rate=kill_rate, plc_faults=plc_faults,
                    slow_ack_s=(0.05, 2.0 * ack_timeout_s))
    feeder = PartFeeder(list(range(1001, 1001 + n_parts)), result_timeout_s=20.0, ack_timeout_s=0.5,
                        interval_s=0.005, faults=killer, heartbeat_timeout_s=1.0, withdraw_after_s=0.0,
                        reuse_ids=2, restart_s=0.05)
    feeder_ref.append(feeder)
    cell_file = cell_file or ROOT / "config" / "cells" / "hil.yaml"
    raw = yaml.safe_load(cell_file.read_text())
    signals = parse_cell_config(raw, str(cell_file)).plc.signals
    server = ModbusPlcServer(signals, host="127.0.0.1", port=0, feeder=feeder).start()
    log: list[dict] = []
    kills: collections.Counter = collections.Counter()
    moments: collections.Counter = collections.Counter()
    killed_iids: set[int] = set()
    missed: collections.Counter = collections.Counter()
    unexpected: list[str] = []
    t0 = time.monotonic()
    try:
        cell_path = write_cell(folder, server.port, cell_file, cell_overrides)
        if plan_file is None:
            sys.path.insert(0, str(ROOT / "tests" / "unit"))
            from test_cycle_fakes import make_plan_dict
            plan_file = folder / "soak-plan.yaml"
            plan_file.write_text(yaml.safe_dump(make_plan_dict()))
        argv = ["--cell", str(cell_path), "--db", str(db), "--plan", str(plan_file), "--seed", str(seed),
                "--device-fault-rate", str(device_fault_rate if fakes else 0.0), "--move-s", str(move_s),
                "--policy", policy, "--ack-timeout-s", str(ack_timeout_s),
                "--part-timeout-s", str(part_timeout_s)] + (["--fakes"] if fakes else [])
        st = Station(argv, log)
        starts = 1
        moves: set[int] = set()
        while time.monotonic() - t0 < max_s:
            while not st.events.empty():
                ev = st.events.get()
                if ev["ev"] == "move" and ev.get("iid"):
                    moves.add(int(ev["iid"]))
            if st.proc.poll() is not None:
                if feeder.done and st.proc.returncode == 0:
                    break
                unexpected.append(f"station exited {st.proc.returncode}: {''.join(st.err[-5:])[-600:]}")
                if len(unexpected) > 5:
                    break
                st, starts = Station(argv, log), starts + 1
                continue
            with killer.lock:
                p = killer.pending
            if p is not None:
                ready = _kill_ready(p, server, feeder, moves, db)
                if ready is None:
                    missed[p["kind"]] += 1
                if ready is not None and ready:
                    cur = feeder.current_presentation
                    iid = cur[2][-1] if cur and cur[2] else None
                    st.kill()
                    kills[p["kind"]] += 1
                    moments[_moment(db, iid)] += 1
                    if iid:
                        killed_iids.add(iid)
                if ready is None or ready:
                    if p.get("hung"):
                        server.hang(False)
                    with killer.lock:
                        killer.pending = None
                    if ready:
                        st, starts = Station(argv, log), starts + 1
            time.sleep(0.003)
        finished = st.proc.poll() is not None and feeder.done
        if st.proc.poll() is None:
            st.kill()
    finally:
        server.hang(False)
        server.stop()
    elapsed = time.monotonic() - t0
    rows = db_rows(db)
    results = list(feeder.results)
    out = check_record(results, rows)
    fired = [dict(kind=e["kind"], part_id=e["part"], iid=e["iid"] or None) for e in log if e["ev"] == "fault"]
    device = collections.Counter(f["kind"] for f in fired)
    fault_states: dict | None = None        # a kill can come between a fault and its run's end: not checked
    takeovers = sum(1 for e in log if e["ev"] == "start" and e.get("taken_over"))
    llog = lease_log(db) if db.exists() else []
    out.update(parts=n_parts, elapsed_s=elapsed, faults=dict(killer.injected + kills + device),
               faults_total=sum((killer.injected + kills + device).values()), kills=dict(kills),
               kill_moments=dict(moments), kills_not_reached=dict(missed), starts=starts,
               lease_takeovers=takeovers, lease_log_takeovers=sum(1 for r in llog if r["event"] == "taken_over"),
               lease_left=_lease_left(db), unexpected_exits=unexpected, plc_restarts=feeder.restarts,
               station_faults=len(feeder.station_faults),
               fail_safe=device_fault_violations([f for f in fired if f["kind"] in DEVICE_FAULTS], results, rows,
                                                 fault_states, frozenset(killed_iids)),
               recovered=sum(1 for r in rows if r["recovered"]),
               unfinished=not finished, _results=results, _rows=rows, _log=log)  # (_: for debugging)
    return out


def _lease_left(db: Path) -> int:
    if not db.exists():
        return 0
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
    try:
        return int(con.execute("SELECT COUNT(*) FROM lease").fetchone()[0])
    finally:
        con.close()
