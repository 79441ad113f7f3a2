"""One owner per results store (controller/lease.py): a lease row held for the whole run,
refused to a second owner with a message naming the first, taken over when stale (owner
process gone on this host, or expired on another host), fenced on every write, and
released at the end. Also the latched fault kept in the store (viper run --clear).
Every test runs on both backends (``db``: a SQLite file, then a PostgreSQL database, where
the lease is the cell's: the store's default cell here)."""
from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from controller import lease as lease_mod
from controller.lease import LeaseHeld, process_start
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore, StoreError

ROOT = Path(__file__).resolve().parents[2]


def raw(db, sql, args=()):
    """``sql`` on a connection of its own (another process's view of the database)."""
    if str(db).startswith("postgresql://"):
        import psycopg

        with psycopg.connect(str(db), autocommit=True, connect_timeout=10) as con:
            cur = con.execute(sql.replace("?", "%s"), args or None)
            return cur.fetchall() if cur.description else []
    con = sqlite3.connect(db, isolation_level=None)
    try:
        return con.execute(sql, args).fetchall()
    finally:
        con.close()


@pytest.fixture
def db(store_target):
    return store_target


def test_second_owner_is_refused_with_host_pid_and_run_id(db):
    with ResultsStore(db) as a, ResultsStore(db) as b:
        la = a.acquire_lease("run-A")
        with pytest.raises(LeaseHeld) as ei:
            b.acquire_lease("run-B")
        msg = str(ei.value)
        assert "run run-A" in msg and f"pid {os.getpid()}" in msg and f"host {socket.gethostname()}" in msg
        assert ei.value.owner["token"] == la.token
        # the refused store may not write either: nothing of run A's is touched
        row = a.begin_part("1001", recipe_digest="r", plan_digest="p", run_id="run-A")
        with pytest.raises(StoreError, match="run run-A"):
            b.recover_in_progress()
        with pytest.raises(StoreError, match="run run-A"):
            b.begin_part("1002", recipe_digest="r", plan_digest="p", run_id="run-B")
        a.finalise_part(row, verdict="pass", code=RC.OK, reason="")       # run A's pass is kept
        assert [(r["part_id"], r["state"], r["verdict"]) for r in a.parts()] == [("1001", "done", "pass")]
        events = [(e["event"], e["run_id"], e["prev_run_id"]) for e in a.lease_log()]
        assert events == [("acquired", "run-A", None), ("refused", "run-B", "run-A")]
    # closed: released, and logged
    with ResultsStore(db) as c:
        assert c.lease_owner() is None
        assert c.lease_log()[-1]["event"] == "released"
        c.acquire_lease("run-C")
        assert c.lease_owner()["run_id"] == "run-C"


def test_the_issue_scenario_at_the_store_two_runs_one_db(db):
    """Before the lease: the second run's recover_in_progress rejected the first run's live
    part ABORTED_RESTART, and the first run's finalise then failed (FAULT_STORE)."""
    with ResultsStore(db) as first, ResultsStore(db) as second:
        first.acquire_lease("first")
        row = first.begin_part("1001", recipe_digest="r", plan_digest="p", run_id="first")
        with pytest.raises(LeaseHeld):
            second.acquire_lease("second")
        with pytest.raises(StoreError):
            second.recover_in_progress()
        first.finalise_part(row, verdict="pass", code=RC.OK, reason="")
        assert first.part(row)["verdict"] == "pass" and first.part(row)["recovered"] == 0


CHILD_HOLDS_LEASE = textwrap.dedent("""
    import sys, time
    from controller.store import ResultsStore
    s = ResultsStore(sys.argv[1])
    s.acquire_lease(sys.argv[2])
    print("held", flush=True)
    time.sleep(120)
""")


def start_holder(db, run_id):
    p = subprocess.Popen([sys.executable, "-c", CHILD_HOLDS_LEASE, str(db), run_id], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "held", p.stderr.read()
    return p


def test_a_killed_owner_on_this_host_is_taken_over_and_the_take_over_recorded(db):
    holder = start_holder(db, "killed-run")
    try:
        with ResultsStore(db) as s:
            with pytest.raises(LeaseHeld, match=f"pid {holder.pid}"):     # alive: refused
                s.acquire_lease("too-early")
            holder.send_signal(signal.SIGKILL)
            holder.wait(10)
            lease = s.acquire_lease("next-run")           # dead (reaped): taken over at once
            owner, why = lease.taken_over
            assert owner["pid"] == holder.pid and owner["run_id"] == "killed-run"
            assert "gone (no process)" in why
            log = s.lease_log()[-1]
            assert (log["event"], log["run_id"], log["prev_run_id"], log["prev_pid"]) == (
                "taken_over", "next-run", "killed-run", holder.pid)
            assert s.lease_owner()["token"] == lease.token
    finally:
        if holder.poll() is None:
            holder.kill()
            holder.wait()
        holder.stdout.close()
        holder.stderr.close()


def test_a_zombie_or_a_reused_pid_is_not_an_owner(db):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        with ResultsStore(db) as s:
            s.acquire_lease("x", keep_alive=False)
            start = process_start(sleeper.pid)
            assert start is not None
            # the owner row names the live sleeper: alive, refused
            raw(db, "UPDATE lease SET pid=?, pid_start=?", (sleeper.pid, start))
            s.lease = None
            with pytest.raises(LeaseHeld):
                s.acquire_lease("y", keep_alive=False)
            # same pid, another start time: the pid was reused by another process
            raw(db, "UPDATE lease SET pid_start=?", (str(int(start) + 1),))
            lease = s.acquire_lease("y", keep_alive=False)
            assert "pid reused" in lease.taken_over[1]
            # a zombie (dead, not yet reaped) is gone too
            raw(db, "UPDATE lease SET pid=?, pid_start=?", (sleeper.pid, start))
            s.lease = None
            sleeper.kill()
            time.sleep(0.2)                                  # not reaped: a zombie
            assert lease_mod.pid_state(sleeper.pid, start) == "zombie"
            lease = s.acquire_lease("z", keep_alive=False)
            assert "zombie" in lease.taken_over[1]
    finally:
        sleeper.kill()
        sleeper.wait()


def test_another_host_owns_until_its_lease_expires(db):
    with ResultsStore(db) as s:
        s.acquire_lease("mine", keep_alive=False)
        s.lease = None                         # forget it: the row now stands for another host's run
        now = time.time()
        raw(db, "UPDATE lease SET host='cell-pc-2', local_key='other', pid=1, run_id='remote', expires_at=?",
            (now + 60,))
        with pytest.raises(LeaseHeld, match="host cell-pc-2, pid 1"):
            s.acquire_lease("local", keep_alive=False)
        raw(db, "UPDATE lease SET expires_at=?", (now - 1,))
        lease = s.acquire_lease("local", keep_alive=False)
        assert lease.taken_over[0]["run_id"] == "remote" and "expired" in lease.taken_over[1]


def test_an_alive_owner_here_is_not_taken_over_even_when_its_lease_expired(db):
    """It may be hung and resume: refused, and the message says so."""
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        with ResultsStore(db) as s:
            s.acquire_lease("x", keep_alive=False)
            s.lease = None
            raw(db, "UPDATE lease SET pid=?, pid_start=?, expires_at=?",
                (sleeper.pid, process_start(sleeper.pid), time.time() - 100))
            with pytest.raises(LeaseHeld, match="may be hung"):
                s.acquire_lease("y", keep_alive=False)
    finally:
        sleeper.kill()
        sleeper.wait()


def test_a_run_whose_lease_was_taken_over_cannot_write_any_more(db):
    """Fencing: the old owner resumes after its lease expired and another host took the
    store over; its next write fails (its part: FAULT_STORE), nothing is written."""
    with ResultsStore(db) as old, ResultsStore(db) as new:
        lease = old.acquire_lease("old", keep_alive=False)
        row = old.begin_part("1001", recipe_digest="r", plan_digest="p", run_id="old")
        raw(db, "UPDATE lease SET host='elsewhere', local_key='?', expires_at=0")   # as seen from here
        taken = new.acquire_lease("new", keep_alive=False)
        assert taken.taken_over[0]["run_id"] == "old"
        with pytest.raises(StoreError, match="lease was lost"):
            old.finalise_part(row, verdict="pass", code=RC.OK, reason="")
        assert lease.lost and "run new" in lease.lost
        with pytest.raises(StoreError, match="lease was lost"):
            old.begin_part("1002", recipe_digest="r", plan_digest="p", run_id="old")
        con = old.backend.lease_connect()
        assert lease.renew(con) is False
        con.close()
        assert [r["state"] for r in new.parts()] == ["in_progress"]
        assert [r["part_id"] for r in new.recover_in_progress()] == ["1001"]      # the new owner may


def test_the_lease_is_renewed_while_the_run_lives(db):
    with ResultsStore(db) as s:
        lease = s.acquire_lease("r", ttl_s=0.3)
        first = s.lease_owner()["expires_at"]
        deadline = time.monotonic() + 10
        while lease.renewals < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert lease.renewals >= 3
        assert s.lease_owner()["expires_at"] > first
        assert s.lease_owner()["token"] == lease.token
    assert lease.lost == "released"


CHILD_RACE = textwrap.dedent("""
    import sys, time, pathlib
    from controller.lease import LeaseHeld
    from controller.store import ResultsStore
    s = ResultsStore(sys.argv[1])
    go = pathlib.Path(sys.argv[2])
    while not go.exists():
        time.sleep(0.001)
    try:
        s.acquire_lease(sys.argv[3], keep_alive=False)
        print("won", flush=True)
        time.sleep(3)                   # hold it while the others try
    except LeaseHeld:
        print("refused", flush=True)
""")


def test_concurrent_acquirers_exactly_one_wins(db, tmp_path):
    ResultsStore(db).close()                              # schema in place
    go = tmp_path / "go"
    kids = [subprocess.Popen([sys.executable, "-c", CHILD_RACE, str(db), str(go), f"run-{k}"], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for k in range(4)]
    time.sleep(1.5)                                       # all imported and waiting
    go.touch()
    outs = [k.communicate(timeout=60) for k in kids]
    assert sorted(o.strip() for o, _ in outs) == ["refused"] * 3 + ["won"], outs


def test_latched_fault_until_cleared_with_history(db):
    with ResultsStore(db) as s:
        assert s.latched_fault() is None
        fid = s.latch_fault(run_id="r1", reason="FAULT_ROBOT_CONNECTION: robot connect failed",
                            code=RC.FAULT_ROBOT_CONNECTION, device="robot")
        assert s.latch_fault(run_id="r2", reason="later", code=RC.FAULT_INTERNAL) == fid   # the first stays
        f = s.latched_fault()
        assert (f["code_name"], f["device"], f["run_id"]) == ("FAULT_ROBOT_CONNECTION", "robot", "r1")
        cleared = s.clear_fault(run_id="r3")
        assert [c["id"] for c in cleared] == [fid] and s.latched_fault() is None
        assert s.station_faults()[0]["cleared_by_run"] == "r3"
        assert s.clear_fault(run_id="r4") == []
