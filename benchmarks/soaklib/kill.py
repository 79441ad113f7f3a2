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
``kill_mid_ack``           the PLC is slow to acknowledge (slow_ack, 0.8 of the station's
                           acknowledge timeout); the kill comes while result_valid is up
                           and not yet acknowledged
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


def _pg_read(url: str, sql: str) -> list[dict]:
    import psycopg
    from psycopg.rows import dict_row

    try:
        with psycopg.connect(url, autocommit=True, connect_timeout=5, row_factory=dict_row) as con:
            return [dict(r) for r in con.execute(sql)]
    except (psycopg.errors.UndefinedTable, psycopg.OperationalError):   # no schema yet / restarting
        return []


def _sqlite_read(db: Path, sql: str) -> list[dict]:
    if not db.exists():
        return []
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
    try:
        con.row_factory = sqlite3.Row
        return [dict(r) for r in con.execute(sql)]
    except sqlite3.OperationalError:          # schema not created yet
        return []
    finally:
        con.close()


def read(db: str | Path, sql: str) -> list[dict]:
    """Rows of the results store ``db`` (a SQLite path, read-only, or a postgresql:// URL)."""
    return _pg_read(str(db), sql) if str(db).startswith("postgresql://") else _sqlite_read(Path(db), sql)


def db_rows(db: str | Path) -> list[dict]:
    """The parts table (the station may be writing it)."""
    return read(db, "SELECT * FROM parts ORDER BY id")


def lease_log(db: str | Path) -> list[dict]:
    return read(db, "SELECT * FROM lease_log ORDER BY id")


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
                 slow_ack_s: tuple[float, float], db_outage_rate: float = 0.0):
        self.rng, self.feeder_ref, self.slow_ack_s = rng, feeder_ref, slow_ack_s
        self.fault_rate, self.kill_rate, self.plc_faults = fault_rate, kill_rate, tuple(plc_faults)
        self.db_outage_rate = db_outage_rate
        self.injected: collections.Counter = collections.Counter()
        self.pending: dict | None = None
        self.lock = threading.Lock()

    def __call__(self, n: int, part_id: int):
        r = self.rng.random()
        feeder = self.feeder_ref[0]
        if self.db_outage_rate and self.rng.random() < self.db_outage_rate:    # the results server goes away
            with self.lock:                                                    # (no station kill)
                self.pending = dict(kind="db_outage", n=n, part_id=part_id, delay=float(self.rng.uniform(0, 0.1)))
            return None
        if r < self.kill_rate:
            kind = KILL_KINDS[int(self.rng.integers(len(KILL_KINDS)))]
            with self.lock:
                self.pending = dict(kind=kind, n=n, part_id=part_id, delay=float(self.rng.uniform(0, 0.12)))
            if kind == "kill_mid_ack":
                feeder.slow_ack_s = self.slow_ack_s[1] * 0.4   # within the station's wait: the kill comes first
                return "slow_ack"
            return None
        if r < self.kill_rate + self.fault_rate and self.plc_faults:
            f = self.plc_faults[int(self.rng.integers(len(self.plc_faults)))]
            self.injected[f] += 1
            if f == "slow_ack":
                feeder.slow_ack_s = float(self.rng.choice(self.slow_ack_s))   # within / beyond the station's wait
            return f
        return None


def _kill_ready(p: dict, server: ModbusPlcServer, feeder: PartFeeder, moves: set,
                db: str | Path) -> bool | None:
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
    if kind in ("kill_random", "db_outage"):
        return time.monotonic() - p["t_taken"] >= p["delay"]
    if kind == "kill_mid_move":
        return taken[-1] in moves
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


def _moment(db: str | Path, iid: int | None) -> str:
    """Where the killed inspection stood in the store at the kill."""
    row = {r["id"]: r for r in db_rows(db)}.get(iid) if iid else None
    if row is None:
        return "no row yet"
    if row["state"] != "done":
        return "row in progress"
    if row["plc_verdict"] is None:
        return "row final, PLC not told"
    return "verdict told, not acknowledged" if not row["plc_acked"] else "acknowledged"


class _Drive:
    """The station's life: started, killed at the drawn moments, restarted; its events."""

    def __init__(self, argv: list[str], killer: Killer, server: ModbusPlcServer, feeder: PartFeeder, db: str | Path,
                 db_outage=None):
        self.argv, self.killer, self.server, self.feeder, self.db = argv, killer, server, feeder, db
        self.db_outage = db_outage            # () -> None: the results server restarted / its sessions ended
        self.outages: collections.Counter = collections.Counter()
        self.outage_iids: set[int] = set()
        self.log: list[dict] = []
        self.kills: collections.Counter = collections.Counter()
        self.moments: collections.Counter = collections.Counter()
        self.missed: collections.Counter = collections.Counter()
        self.killed_iids: set[int] = set()
        self.unexpected: list[str] = []
        self.moves: set[int] = set()          # inspection ids the station has started a move for
        self.starts = 0
        self.st = self._start()

    def _start(self) -> Station:
        self.starts += 1
        return Station(self.argv, self.log)

    def run(self, max_s: float) -> bool:
        """Until the PLC has presented every part and the station ended by itself (True),
        or ``max_s`` (False)."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < max_s:
            while not self.st.events.empty():
                ev = self.st.events.get()
                if ev["ev"] == "move" and ev.get("iid"):
                    self.moves.add(int(ev["iid"]))
            if self.st.proc.poll() is not None:
                if self.feeder.done and self.st.proc.returncode == 0:
                    return True
                self.unexpected.append(f"station exited {self.st.proc.returncode}: "
                                       f"{''.join(self.st.err[-5:])[-600:]}")
                if len(self.unexpected) > 5:
                    return False
                self.st = self._start()
                continue
            with self.killer.lock:
                p = self.killer.pending
            if p is not None:
                self._pending(p)
            time.sleep(0.003)
        if self.st.proc.poll() is None:
            self.st.kill()
        return False

    def _pending(self, p: dict) -> None:
        ready = _kill_ready(p, self.server, self.feeder, self.moves, self.db)
        if ready is False:
            return
        cur = self.feeder.current_presentation
        iid = cur[2][-1] if cur and cur[2] else None          # the inspection the fault hits
        if ready is None:
            self.missed[p["kind"]] += 1
        elif p["kind"] == "db_outage":
            self.outages[_moment(self.db, iid)] += 1
            if iid:
                self.outage_iids.add(iid)
            self.db_outage()                  # the station lives on: it must bridge it or fault the part
            ready = False                     # (no restart of the station)
        else:
            self.st.kill()
            self.kills[p["kind"]] += 1
            self.moments[_moment(self.db, iid)] += 1
            if iid:
                self.killed_iids.add(iid)
        if p.get("hung"):
            self.server.hang(False)
        with self.killer.lock:
            self.killer.pending = None
        if ready:
            self.st = self._start()


def kill_soak(n_parts: int, *, folder: Path, seed: int = 0, fault_rate: float = 0.1, kill_rate: float = 0.1,
              device_fault_rate: float = 0.1, policy: str = "reinspect", max_s: float = 600.0,
              cell_file: Path | None = None, fakes: bool = True, plan_file: Path | None = None,
              move_s: float = 0.05, cell_overrides: dict | None = None, ack_timeout_s: float = 0.3,
              plc_faults=PLC_FAULTS, part_timeout_s: float = 1.0, db_url: str | None = None,
              db_outage=None, db_outage_rate: float = 0.0) -> dict:
    """Run ``n_parts`` parts through killed and restarted stations; -> the counts (see soak.py).
    ``db_url``: the results store on PostgreSQL (else a SQLite file in ``folder``);
    ``db_outage``: () -> None, the server restarted or its sessions ended, drawn per
    presentation with ``db_outage_rate`` at a random moment of the part (the station is not
    killed: it must bridge the outage or fault the part FAULT_STORE)."""
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    folder.mkdir(parents=True, exist_ok=True)
    db: str | Path = db_url or folder / "soak-kill.db"
    feeder_ref: list = []
    killer = Killer(np.random.default_rng(seed), feeder_ref, fault_rate=fault_rate, kill_rate=kill_rate,
                    plc_faults=plc_faults, slow_ack_s=(0.05, 2.0 * ack_timeout_s),
                    db_outage_rate=db_outage_rate if db_outage is not None else 0.0)
    feeder = PartFeeder(list(range(1001, 1001 + n_parts)), result_timeout_s=10.0, ack_timeout_s=0.5,
                        interval_s=0.005, faults=killer, heartbeat_timeout_s=1.0, withdraw_after_s=0.0,
                        reuse_ids=2, restart_s=0.05)
    feeder_ref.append(feeder)
    cell_file = cell_file or ROOT / "config" / "cells" / "hil.yaml"
    signals = parse_cell_config(yaml.safe_load(cell_file.read_text()), str(cell_file)).plc.signals
    server = ModbusPlcServer(signals, host="127.0.0.1", port=0, feeder=feeder).start()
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
        d = _Drive(argv, killer, server, feeder, db, db_outage)
        finished = d.run(max_s)
    finally:
        server.hang(False)
        server.stop()
    return _summary(d, killer, feeder, db, n_parts=n_parts, elapsed_s=time.monotonic() - t0,
                    finished=finished and feeder.done)


def _summary(d: _Drive, killer: Killer, feeder: PartFeeder, db: str | Path, *, n_parts: int, elapsed_s: float,
             finished: bool) -> dict:
    rows = db_rows(db)
    results = list(feeder.results)
    out = check_record(results, rows)
    fired = [dict(kind=e["kind"], part_id=e["part"], iid=e["iid"] or None) for e in d.log if e["ev"] == "fault"]
    faults = killer.injected + d.kills + collections.Counter(f["kind"] for f in fired)
    if d.outages:
        faults["db_outage"] = sum(d.outages.values())
    llog = lease_log(db)
    # (the cell's state after a device fault is not checked here: a kill may come first)
    out.update(parts=n_parts, elapsed_s=elapsed_s, faults=dict(faults), faults_total=sum(faults.values()),
               kills=dict(d.kills), kill_moments=dict(d.moments), kills_not_reached=dict(d.missed),
               db_outages=dict(d.outages),
               starts=d.starts, lease_takeovers=sum(1 for e in d.log if e["ev"] == "start" and e.get("taken_over")),
               lease_log_takeovers=sum(1 for r in llog if r["event"] == "taken_over"),
               lease_left=_lease_left(db), unexpected_exits=d.unexpected, plc_restarts=feeder.restarts,
               station_faults=len(feeder.station_faults),
               fail_safe=device_fault_violations([f for f in fired if f["kind"] in DEVICE_FAULTS], results, rows,
                                                 None, frozenset(d.killed_iids), frozenset(d.outage_iids)),
               recovered=sum(1 for r in rows if r["recovered"]), unfinished=not finished,
               _results=results, _rows=rows, _log=d.log)          # (_: for debugging)
    return out


def _lease_left(db: str | Path) -> int:
    return len(read(db, "SELECT * FROM lease"))
