"""One owner per results store: a lease row held for the whole run.

Two ``viper run`` on one database used to interleave: the second marked the first's
live part ``ABORTED_RESTART``, the first then failed ``FAULT_STORE`` and its measured
verdict was lost. A run now owns the store through a lease; a second run is refused
before anything moves, with a message naming the owner.

The lease is data in the store, not an OS file lock, so the same protocol works for
SQLite now and for a server database (PostgreSQL) later, where the owners are on
other hosts. Two tables (created with the store's schema, :data:`LEASE_SCHEMA`):

``lease``
    at most one row per store (``name = 'results'``): the owner's ``token`` (random,
    new at every acquisition), ``host``, ``local_key`` (boot id and PID namespace),
    ``pid``, ``pid_start`` (the process's start time, against PID reuse), ``run_id``,
    ``acquired_at``, ``renewed_at``, ``expires_at`` (Unix seconds).
``lease_log``
    every acquisition, release, refusal, take-over and loss, with the previous owner
    and the reason: the record of who owned the store when.

Protocol (each step one transaction):

- **acquire**: read the row. None: insert it (the primary key makes a concurrent
  insert fail: one winner). A live owner: refused (:class:`LeaseHeld`, naming host,
  pid and run id). A stale owner: replaced by a compare-and-swap on its token
  (``UPDATE ... WHERE token = <stale token>``: of two runs taking over the same stale
  lease, exactly one changes the row) and the take-over is logged.
- **stale** means: on this host (same host name, boot id and PID namespace) the
  owner's process is gone (no such pid, a zombie, or a pid now used by a process
  started at another time); on another host, ``expires_at`` has passed. A process on
  this host that is alive but has let its lease expire is *not* taken over (it may be
  hung and resume): the refusal says so.
- **renew**: every ``ttl_s / 3`` a thread with its own connection moves
  ``expires_at`` to now + ``ttl_s`` (``UPDATE ... WHERE token = <mine>``); no row
  changed means the lease was lost (taken over after an expiry).
- **fencing**: every write transaction of the store checks, inside the transaction,
  that the row's token is still its own (:meth:`Lease.check`); a store without a lease
  may write only while no live owner holds one. A run whose lease was taken over
  therefore cannot write another row: its part fails ``FAULT_STORE`` (rejected).
- **release**: ``DELETE ... WHERE token = <mine>`` at the end of the run.

The SQL differences are a :class:`LeaseDialect`. SQLite takes ``BEGIN IMMEDIATE`` (the
write lock) for each transaction, so the read and the write of an acquisition are not
interleaved with another writer's; one lease per file (``name = 'results'``). On
PostgreSQL (controller/store/backends.py) the lease is per cell (``name`` = the cell's
name: several cells write one database, one owner each), the transactions are READ
COMMITTED and every read of the lease row in a write transaction is ``SELECT ... FOR
UPDATE``: the row stays locked until the transaction ends, so a take-over waits for the
write it fences and two acquirers cannot both see "no owner" and both win (the insert is
``ON CONFLICT DO NOTHING``; the loser reads the winner's row). The time there is the
server's (``clock_timestamp()``), so that the hosts' clocks do not matter.
"""
from __future__ import annotations

import os
import secrets
import socket
import sqlite3
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

LEASE_NAME = "results"
DEFAULT_TTL_S = 30.0

LEASE_SCHEMA = """
CREATE TABLE IF NOT EXISTS lease (
    name TEXT PRIMARY KEY,
    token TEXT NOT NULL,
    host TEXT NOT NULL,
    local_key TEXT NOT NULL,
    pid INTEGER NOT NULL,
    pid_start TEXT,
    run_id TEXT NOT NULL,
    acquired_at REAL NOT NULL,
    renewed_at REAL NOT NULL,
    expires_at REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS lease_log (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    at REAL NOT NULL,
    event TEXT NOT NULL CHECK (event IN ('acquired', 'released', 'refused', 'taken_over', 'lost')),
    run_id TEXT NOT NULL,
    host TEXT NOT NULL,
    pid INTEGER NOT NULL,
    token TEXT,
    prev_run_id TEXT,
    prev_host TEXT,
    prev_pid INTEGER,
    prev_token TEXT,
    reason TEXT NOT NULL DEFAULT ''
)
"""


@dataclass(frozen=True)
class LeaseDialect:
    """How one backend's SQL takes the lease (module doc): SQLite's by default."""
    name: str = LEASE_NAME                  # the lease row's key: 'results' (SQLite), the cell (PostgreSQL)
    for_update: str = ""                    # appended to every read of the row in a write transaction
    begin: str = "BEGIN IMMEDIATE"
    errors: tuple[type[BaseException], ...] = (sqlite3.Error,)
    server_clock: bool = False              # the time is the database server's

    def select(self) -> str:
        return "SELECT * FROM lease WHERE name=?" + self.for_update

    def now(self, db: Any, clock: Callable[[], float]) -> float:
        if not self.server_clock:
            return clock()
        row = _row(db.execute("SELECT EXTRACT(EPOCH FROM clock_timestamp()) AS t"))
        assert row is not None
        return float(row["t"])


SQLITE = LeaseDialect()


class LeaseError(RuntimeError):
    """The lease could not be taken, kept or checked."""


class LeaseHeld(LeaseError):
    """Another live run owns the store. ``owner``: its lease row (dict)."""

    def __init__(self, store: str, owner: dict, why: str = ""):
        self.store = store
        self.owner = dict(owner)
        super().__init__(f"{store} is in use by another run: {describe_owner(owner)}"
                         + (f"; {why}" if why else ""))


class LeaseLost(LeaseError):
    """This run's lease is no longer its own (taken over after it expired)."""


# ----------------------------------------------------------------- who am I, is it alive

def _read(path: str) -> str | None:
    try:
        return Path(path).read_text().strip()
    except OSError:
        return None


def local_key() -> str:
    """Boot id and PID namespace: pids can be compared only when both are equal."""
    boot = _read("/proc/sys/kernel/random/boot_id") or "-"
    try:
        ns = os.readlink("/proc/self/ns/pid")
    except OSError:
        ns = "-"
    return f"{boot}/{ns}"


def process_start(pid: int) -> str | None:
    """The process's start time (clock ticks after boot, /proc/PID/stat field 22); None
    where /proc is not available. With the pid it names one process (pids are reused)."""
    stat = _read(f"/proc/{pid}/stat")
    if stat is None:
        return None
    try:
        return stat.rsplit(")", 1)[1].split()[19]
    except IndexError:
        return None


def pid_state(pid: int, start: str | None) -> str:
    """'alive', or why the process of this host is gone ('no process', 'zombie', 'pid reused')."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return "no process"
    except PermissionError:
        pass                                  # exists, owned by someone else
    except OSError:
        return "no process"
    stat = _read(f"/proc/{pid}/stat")
    if stat is not None:
        fields = stat.rsplit(")", 1)[-1].split()
        if fields and fields[0] in ("Z", "X"):
            return "zombie"
        if start is not None and len(fields) > 19 and fields[19] != start:
            return "pid reused"
    return "alive"


def _fmt_time(t: float | None) -> str:
    if t is None:
        return "?"
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(t))


def describe_owner(owner: dict) -> str:
    return (f"run {owner.get('run_id')} (host {owner.get('host')}, pid {owner.get('pid')}, "
            f"since {_fmt_time(owner.get('acquired_at'))}, lease renewed {_fmt_time(owner.get('renewed_at'))}, "
            f"expires {_fmt_time(owner.get('expires_at'))})")


def staleness(owner: dict, *, now: float, host: str, key: str) -> str | None:
    """None if the owner is alive, else why its lease is stale (the take-over reason)."""
    if owner["host"] == host and owner["local_key"] == key:
        st = pid_state(int(owner["pid"]), owner.get("pid_start"))
        if st != "alive":
            return f"its process {owner['pid']} on this host is gone ({st})"
        return None                            # alive here: never taken over, even if expired
    if float(owner["expires_at"]) < now:
        return f"its lease expired at {_fmt_time(owner['expires_at'])} without renewal"
    return None


def alive_but_expired(owner: dict, *, now: float) -> bool:
    return float(owner["expires_at"]) < now


# ----------------------------------------------------------------- the lease

@dataclass
class Identity:
    host: str
    local_key: str
    pid: int
    pid_start: str | None

    @classmethod
    def here(cls) -> "Identity":
        pid = os.getpid()
        return cls(socket.gethostname(), local_key(), pid, process_start(pid))


def _row(cur) -> dict | None:
    r = cur.fetchone()
    if r is None:
        return None
    if isinstance(r, (tuple, list)):
        return dict(zip([d[0] for d in cur.description], r))
    return dict(r)                          # sqlite3.Row, or psycopg's dict row


class Lease:
    """The lease this process holds on one store (returned by :meth:`acquire`).

    ``taken_over``: the previous owner's row and the reason, when acquiring replaced a
    stale lease (None otherwise). ``lost``: why the lease is no longer held, once a
    renewal or a check found another token (None while held)."""

    def __init__(self, path: str, token: str, ident: Identity, run_id: str, ttl_s: float,
                 taken_over: tuple[dict, str] | None, on_lost: Callable[[str], None] | None,
                 clock: Callable[[], float], dialect: LeaseDialect = SQLITE,
                 connect: Callable[[], Any] | None = None):
        self.path = path
        self.dialect = dialect
        self.connect = connect or (lambda: sqlite3.connect(path, timeout=max(1.0, ttl_s / 3),
                                                           isolation_level=None))
        self.token = token
        self.identity = ident
        self.run_id = run_id
        self.ttl_s = ttl_s
        self.taken_over = taken_over
        self.lost: str | None = None
        self.on_lost = on_lost
        self.clock = clock
        self.renewals = 0
        self.renew_failures = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ---- acquiring
    @classmethod
    def acquire(cls, db: Any, tx, path: str, run_id: str, *, ttl_s: float = DEFAULT_TTL_S,
                ident: Identity | None = None, on_lost: Callable[[str], None] | None = None,
                clock: Callable[[], float] = time.time, keep_alive: bool = True,
                dialect: LeaseDialect = SQLITE, connect: Callable[[], Any] | None = None) -> "Lease":
        """Take the lease in one transaction (``tx()``: the store's transaction context) on
        ``db``; raise :class:`LeaseHeld` naming the live owner. ``keep_alive``: renew it
        from a thread (on its own connection, ``connect()``) until :meth:`release`."""
        if not (ttl_s > 0):
            raise ValueError(f"lease ttl_s must be > 0, got {ttl_s!r}")
        ident = ident or Identity.here()
        token = secrets.token_hex(16)
        refused: LeaseHeld | None = None
        taken: tuple[dict, str] | None = None
        d = dialect
        with tx():
            now = d.now(db, clock)
            owner = _row(db.execute(d.select(), (d.name,)))
            values = (token, ident.host, ident.local_key, ident.pid, ident.pid_start, run_id, now, now,
                      now + ttl_s)
            if owner is None:
                n = db.execute("INSERT INTO lease (name, token, host, local_key, pid, pid_start, run_id, "
                               "acquired_at, renewed_at, expires_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?) "
                               "ON CONFLICT (name) DO NOTHING", (d.name, *values)).rowcount
                if n != 1:                           # another run inserted it first: it is the owner
                    owner = _row(db.execute(d.select(), (d.name,)))
                    if owner is None:
                        raise LeaseError(f"{path}: the lease row appeared and vanished meanwhile; start again")
                else:
                    cls._log(db, d, now, "acquired", run_id, ident, token)
            if owner is not None:
                why = staleness(owner, now=now, host=ident.host, key=ident.local_key)
                if why is None:
                    hint = ("it is alive on this host but its lease expired without renewal: it may be "
                            "hung; stop it, then start again") if alive_but_expired(owner, now=now) else \
                        "stop that run first, or use another database"
                    refused = LeaseHeld(path, owner, hint)
                    cls._log(db, d, now, "refused", run_id, ident, None, owner, hint)
                else:
                    n = db.execute("UPDATE lease SET token=?, host=?, local_key=?, pid=?, pid_start=?, run_id=?, "
                                   "acquired_at=?, renewed_at=?, expires_at=? WHERE name=? AND token=?",
                                   (*values, d.name, owner["token"])).rowcount
                    if n != 1:                       # another run took it first (server DB race)
                        raise LeaseError(f"{path}: the stale lease of {describe_owner(owner)} was taken "
                                         f"over by another run at the same time; start again")
                    taken = (owner, why)
                    cls._log(db, d, now, "taken_over", run_id, ident, token, owner, why)
        if refused is not None:
            raise refused
        lease = cls(path, token, ident, run_id, float(ttl_s), taken, on_lost, clock, d, connect)
        if keep_alive:
            lease._start_keeper()
        return lease

    @staticmethod
    def _log(db, d: LeaseDialect, now, event, run_id, ident: Identity, token, prev: dict | None = None,
             reason: str = ""):
        prev = prev or {}
        db.execute("INSERT INTO lease_log (name, at, event, run_id, host, pid, token, prev_run_id, prev_host, "
                   "prev_pid, prev_token, reason) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                   (d.name, now, event, run_id, ident.host, ident.pid, token, prev.get("run_id"),
                    prev.get("host"), prev.get("pid"), prev.get("token"), reason))

    # ---- holding
    def check(self, db: Any) -> None:
        """Inside a write transaction: raise LeaseLost unless the row is still ours (on
        PostgreSQL the row stays locked until the transaction ends: no take-over between
        this check and the commit)."""
        if self.lost is not None:
            raise LeaseLost(f"{self.path}: this run's lease was lost: {self.lost}")
        owner = _row(db.execute(self.dialect.select(), (self.dialect.name,)))
        if owner is None or owner["token"] != self.token:
            self._mark_lost("taken over by " + describe_owner(owner) if owner else "the lease row is gone")
            raise LeaseLost(f"{self.path}: this run's lease was lost: {self.lost}")

    def renew(self, db: Any) -> bool:
        """Move the expiry on (one transaction on ``db``); False once the lease is lost."""
        if self.lost is not None:
            return False
        d = self.dialect
        db.execute(d.begin)
        try:
            now = d.now(db, self.clock)
            n = db.execute("UPDATE lease SET renewed_at=?, expires_at=? WHERE name=? AND token=?",
                           (now, now + self.ttl_s, d.name, self.token)).rowcount
            if n != 1:
                owner = _row(db.execute(d.select(), (d.name,)))
                why = ("taken over by " + describe_owner(owner)) if owner else "the lease row is gone"
                self._log(db, d, now, "lost", self.run_id, self.identity, self.token, owner, why)
                db.execute("COMMIT")
                self._mark_lost(why)
                return False
            db.execute("COMMIT")
        except BaseException:
            db.execute("ROLLBACK")
            raise
        self.renewals += 1
        return True

    def _mark_lost(self, why: str) -> None:
        if self.lost is None:
            self.lost = why
            if self.on_lost is not None:
                try:
                    self.on_lost(why)
                except Exception:
                    pass

    def _start_keeper(self) -> None:
        self._thread = threading.Thread(target=self._keep, name="viper-store-lease", daemon=True)
        self._thread.start()

    def _keep(self) -> None:
        db = None
        try:
            period = self.ttl_s / 3.0
            while not self._stop.wait(period):
                try:
                    db = db or self.connect()
                    if not self.renew(db):
                        return
                except self.dialect.errors + (OSError, RuntimeError):   # RuntimeError: cannot connect
                    self.renew_failures += 1   # busy, I/O, server away: try again next period
                    if self.dialect.server_clock and db is not None:
                        db.close()             # the connection may be broken: a new one next period
                        db = None
        finally:
            if db is not None:
                db.close()

    def release(self, db: Any, tx) -> None:
        """Stop renewing and delete the row if it is still ours (logged)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=max(2.0, self.ttl_s))
            self._thread = None
        if self.lost is not None:
            return
        with tx():
            d = self.dialect
            n = db.execute("DELETE FROM lease WHERE name=? AND token=?", (d.name, self.token)).rowcount
            if n == 1:
                self._log(db, d, d.now(db, self.clock), "released", self.run_id, self.identity, self.token)
        self.lost = "released"


def check_unowned(db: Any, path: str, *, clock: Callable[[], float] = time.time,
                  dialect: LeaseDialect = SQLITE) -> None:
    """Inside a write transaction of a store that holds no lease: raise LeaseHeld if a live
    run owns the store (a lease-less writer may not touch another run's rows)."""
    owner = _row(db.execute(dialect.select(), (dialect.name,)))
    if owner is None:
        return
    ident = Identity(socket.gethostname(), local_key(), os.getpid(), None)
    if staleness(owner, now=dialect.now(db, clock), host=ident.host, key=ident.local_key) is None:
        raise LeaseHeld(path, owner, "this store was opened without a lease and may not write")
