"""Results store: SQLite, durable before the PLC is told.

WAL journal and ``synchronous=FULL``: every method that writes commits before
it returns, so a row that exists after a crash is a row that was written.

Life of a part row:
  1. :meth:`ResultsStore.begin_part` at cycle start: state ``in_progress``.
  2. :meth:`ResultsStore.finalise_part`: verdict, result code, measurements and
     image references in one transaction (all or nothing): state ``done``.
     Called before the PLC is told.
  3. :meth:`ResultsStore.record_plc`: what the PLC was told and whether it
     acknowledged. If the acknowledge never came the part is re-finalised as a
     reject (:meth:`ResultsStore.amend_fault`), the same row, never a new one.
  On restart, :meth:`ResultsStore.recover_in_progress` marks every row still
  ``in_progress`` as rejected ``ABORTED_RESTART``; a row is recovered once only
  (the update is conditional on the state).

One owner: ``viper run`` takes the store's lease (:meth:`ResultsStore.acquire_lease`,
controller/lease.py) before anything moves and holds it for the whole run; every write
transaction checks it (a run whose lease was taken over cannot write; a store opened
without a lease cannot write while a live run owns it).

Latched fault: a run that ends Aborted by a fault latches it in the store
(:meth:`ResultsStore.latch_fault`); the next ``viper run`` refuses to start until
``viper run --clear`` (:meth:`ResultsStore.clear_fault`). Every latch and clear is kept.

Images (policy ``all``, ``failures`` or ``none``) are written as PGM/PPM files
(8- or 16-bit, lossless, readable by common image tools) under ``image_dir``
before the rows that reference them are committed.
"""
from __future__ import annotations

import json
import math
import os
import sqlite3
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from controller.lease import DEFAULT_TTL_S, LEASE_SCHEMA, Lease, LeaseError, check_unowned
from controller.sequencer.result_codes import ResultCode

SCHEMA_VERSION = 1
IMAGE_POLICIES = ("all", "failures", "none")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS parts (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    part_id TEXT NOT NULL,
    run_id TEXT NOT NULL,
    recipe_digest TEXT NOT NULL,
    plan_digest TEXT NOT NULL,
    started_at REAL NOT NULL,
    ended_at REAL,
    state TEXT NOT NULL CHECK (state IN ('in_progress', 'done')),
    verdict TEXT CHECK (verdict IN ('pass', 'reject')),
    result_code INTEGER,
    result_name TEXT,
    reason TEXT,
    recovered INTEGER NOT NULL DEFAULT 0,
    plc_verdict TEXT,
    plc_result_code INTEGER,
    plc_part_id TEXT,
    plc_acked INTEGER
);
CREATE INDEX IF NOT EXISTS parts_started ON parts (started_at);
CREATE INDEX IF NOT EXISTS parts_state ON parts (state);
CREATE TABLE IF NOT EXISTS measurements (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    part_row INTEGER NOT NULL REFERENCES parts (id),
    entity TEXT NOT NULL,
    setting_index INTEGER NOT NULL,
    attempt INTEGER NOT NULL,
    ok INTEGER NOT NULL,
    length_px REAL,
    length_mm REAL,
    quality TEXT NOT NULL,
    p_conform REAL,
    decision TEXT NOT NULL,
    final INTEGER NOT NULL,
    final_decision TEXT,
    reason TEXT,
    nominal_mm REAL NOT NULL,
    tolerance_mm REAL NOT NULL,
    threshold REAL NOT NULL,
    planned_mean_mm REAL,
    planned_sd_mm REAL,
    image_ref TEXT,
    measured_at REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS measurements_part ON measurements (part_row);
CREATE TABLE IF NOT EXISTS station_fault (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    latched_at REAL NOT NULL,
    run_id TEXT NOT NULL,
    code INTEGER,
    code_name TEXT,
    device TEXT,
    reason TEXT NOT NULL,
    cleared_at REAL,
    cleared_by_run TEXT
);
""" + LEASE_SCHEMA


class StoreError(RuntimeError):
    """The store could not write; the part must be treated as rejected."""


@dataclass
class MeasurementRecord:
    entity: str
    setting_index: int
    attempt: int
    ok: bool
    length_px: float
    length_mm: float
    quality: dict
    p_conform: float
    decision: str                 # accept | reject | undecided | failed
    nominal_mm: float
    tolerance_mm: float
    threshold: float
    planned_mean_mm: float | None = None
    planned_sd_mm: float | None = None
    reason: str = ""
    final: bool = False
    final_decision: str | None = None     # accept | reject on the record that decided
    frame_key: Any = None                 # key into the frames handed to finalise_part
    measured_at: float = field(default_factory=time.time)


def _num(x) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _json_safe(obj):
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    return str(obj)


def write_pnm(path: Path, image: np.ndarray) -> None:
    """Binary PGM (H, W) or PPM (H, W, 3), 8- or 16-bit (big-endian), fsynced."""
    img = np.asarray(image)
    if img.dtype == np.uint8:
        maxval, data = 255, img
    else:
        if img.dtype.kind == "f":
            img = np.clip(np.nan_to_num(img), 0, None)
            img = np.rint(img * (255.0 if img.max(initial=0) <= 1.0 else 1.0))
        data = np.clip(img, 0, 65535).astype(">u2")
        maxval = 65535
    if data.ndim == 2:
        magic = b"P5"
    elif data.ndim == 3 and data.shape[2] == 3:
        magic = b"P6"
    else:
        raise ValueError(f"cannot write an image of shape {data.shape}")
    h, w = data.shape[:2]
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(magic + b"\n%d %d\n%d\n" % (w, h, maxval))
        fh.write(np.ascontiguousarray(data).tobytes())
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


class ResultsStore:
    def __init__(self, path: str | Path, *, image_dir: str | Path | None = None,
                 image_policy: str = "failures", timeout_s: float = 10.0):
        if image_policy not in IMAGE_POLICIES:
            raise ValueError(f"image_policy {image_policy!r} not one of {', '.join(IMAGE_POLICIES)}")
        self.path = Path(path)
        self.image_policy = image_policy
        self.image_dir = Path(image_dir) if image_dir is not None else self.path.parent / "images"
        if self.path.parent and not self.path.parent.exists():
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(str(self.path), timeout=timeout_s, isolation_level=None)
        self._closed = False                        # close() done: every use raises sqlite3.ProgrammingError
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.execute("PRAGMA foreign_keys=ON")
        self.lease: Lease | None = None
        with self._tx(check=False):
            for stmt in _SCHEMA.split(";"):
                if stmt.strip():
                    self._db.execute(stmt)
            self._db.execute("INSERT OR IGNORE INTO meta (key, value) VALUES ('schema_version', ?)",
                             (str(SCHEMA_VERSION),))

    # ----- plumbing
    def _tx(self, check: bool = True):
        """A write transaction (BEGIN IMMEDIATE). ``check``: first make sure this store may
        write (its lease is still its own; without a lease, no live run owns the store);
        else StoreError, nothing written."""
        db = self._db
        store = self

        class _Tx:
            def __enter__(self_inner):
                db.execute("BEGIN IMMEDIATE")
                if check:
                    try:
                        store._check_owner()
                    except BaseException as e:
                        db.execute("ROLLBACK")
                        if isinstance(e, LeaseError):
                            raise StoreError(str(e)) from e
                        raise

            def __exit__(self_inner, et, ev, tb):
                if et is None:
                    db.execute("COMMIT")
                else:
                    db.execute("ROLLBACK")
                return False
        return _Tx()

    def _check_owner(self) -> None:
        if self.lease is not None:
            self.lease.check(self._db)
        else:
            check_unowned(self._db, str(self.path))

    def acquire_lease(self, run_id: str, *, ttl_s: float = DEFAULT_TTL_S, on_lost=None,
                      keep_alive: bool = True) -> Lease:
        """Own the store for run ``run_id`` (controller/lease.py): raises
        :class:`controller.lease.LeaseHeld` naming the live owner; takes over a stale
        lease (``lease.taken_over`` says whose and why; logged in ``lease_log``); renews
        it from a thread every ``ttl_s / 3`` until :meth:`release_lease` or :meth:`close`."""
        if self.lease is not None and self.lease.lost is None:
            raise LeaseError(f"{self.path}: this store already holds a lease (run {self.lease.run_id})")
        self.lease = Lease.acquire(self._db, lambda: self._tx(check=False), str(self.path), run_id,
                                   ttl_s=ttl_s, on_lost=on_lost, keep_alive=keep_alive)
        return self.lease

    def release_lease(self) -> None:
        lease, self.lease = self.lease, None
        if lease is not None and not self._closed:
            lease.release(self._db, lambda: self._tx(check=False))

    def close(self) -> None:
        if not self._closed:
            try:
                self.release_lease()
            finally:
                self._db.close()
                self._closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def pragma(self, name: str):
        return self._db.execute(f"PRAGMA {name}").fetchone()[0]

    # ----- writing
    def begin_part(self, part_id: str, *, recipe_digest: str, plan_digest: str, run_id: str,
                   started_at: float | None = None, reason: str | None = None) -> int:
        """A part row ``in_progress``; ``reason``: why the row exists, from its start (a
        repeated part id's new attempt), kept if the process dies before it is finalised."""
        try:
            with self._tx():
                cur = self._db.execute(
                    "INSERT INTO parts (part_id, run_id, recipe_digest, plan_digest, started_at, state, reason) "
                    "VALUES (?, ?, ?, ?, ?, 'in_progress', ?)",
                    (str(part_id), run_id, recipe_digest, plan_digest,
                     time.time() if started_at is None else started_at, reason))
                assert cur.lastrowid is not None        # set by the INSERT
                return int(cur.lastrowid)
        except sqlite3.Error as e:
            raise StoreError(f"cannot record the start of part {part_id}: {e}") from e

    def finalise_part(self, row: int, *, verdict: str, code: ResultCode, reason: str,
                      measurements: Iterable[MeasurementRecord] = (),
                      frames: dict | None = None, ended_at: float | None = None) -> None:
        if verdict not in ("pass", "reject"):
            raise ValueError(f"verdict {verdict!r} not 'pass' or 'reject'")
        code = ResultCode(code)
        if verdict == "pass" and code is not ResultCode.OK:
            raise ValueError(f"a passing part must have result code OK, got {code.name}")
        measurements = list(measurements)
        try:
            refs = self._save_images(row, verdict, measurements, frames or {})
            with self._tx():
                n = self._db.execute(
                    "UPDATE parts SET state='done', verdict=?, result_code=?, result_name=?, reason=?, "
                    "ended_at=? WHERE id=? AND state='in_progress'",
                    (verdict, int(code), code.name, reason,
                     time.time() if ended_at is None else ended_at, row)).rowcount
                if n != 1:
                    raise StoreError(f"part row {row} is not in progress (already finalised or recovered)")
                self._db.executemany(
                    "INSERT INTO measurements (part_row, entity, setting_index, attempt, ok, length_px, "
                    "length_mm, quality, p_conform, decision, final, final_decision, reason, nominal_mm, "
                    "tolerance_mm, threshold, planned_mean_mm, planned_sd_mm, image_ref, measured_at) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    [(row, m.entity, int(m.setting_index), int(m.attempt), int(bool(m.ok)),
                      _num(m.length_px), _num(m.length_mm), json.dumps(_json_safe(m.quality)),
                      _num(m.p_conform), m.decision, int(bool(m.final)), m.final_decision, m.reason,
                      float(m.nominal_mm), float(m.tolerance_mm), float(m.threshold),
                      _num(m.planned_mean_mm), _num(m.planned_sd_mm), refs.get(m.frame_key),
                      float(m.measured_at)) for m in measurements])
        except sqlite3.Error as e:
            raise StoreError(f"cannot finalise part row {row}: {e}") from e
        except OSError as e:
            raise StoreError(f"cannot save images of part row {row}: {e}") from e

    def _save_images(self, row: int, verdict: str, measurements, frames: dict) -> dict:
        if self.image_policy == "none" or not frames:
            return {}
        if self.image_policy == "failures":
            bad_keys = {m.frame_key for m in measurements if m.decision != "accept"}
            if verdict == "pass" and not bad_keys:
                return {}
            keys = list(frames) if verdict == "reject" else [k for k in frames if k in bad_keys]
        else:
            keys = list(frames)
        folder = self.image_dir / f"part{row:08d}"
        folder.mkdir(parents=True, exist_ok=True)
        refs = {}
        for key in keys:
            frame = frames[key]
            img = getattr(frame, "image", frame)
            img = np.asarray(img)
            tag = "_".join(str(k) for k in (key if isinstance(key, tuple) else (key,)))
            name = f"s{tag}.{'ppm' if img.ndim == 3 else 'pgm'}"
            write_pnm(folder / name, img)
            refs[key] = str((folder / name).relative_to(self.image_dir))
        return refs

    def record_plc(self, row: int, *, verdict: str, code: ResultCode, part_id: str, acked: bool) -> None:
        try:
            with self._tx():
                self._db.execute(
                    "UPDATE parts SET plc_verdict=?, plc_result_code=?, plc_part_id=?, plc_acked=? WHERE id=?",
                    (verdict, int(code), str(part_id), int(bool(acked)), row))
        except sqlite3.Error as e:
            raise StoreError(f"cannot record the PLC report of part row {row}: {e}") from e

    def amend_fault(self, row: int, *, code: ResultCode, reason: str) -> None:
        """A finalised part turns into a reject (e.g. the PLC never acknowledged)."""
        code = ResultCode(code)
        try:
            with self._tx():
                self._db.execute(
                    "UPDATE parts SET verdict='reject', result_code=?, result_name=?, "
                    "reason=COALESCE(reason || '; ', '') || ? WHERE id=? AND state='done'",
                    (int(code), code.name, reason, row))
        except sqlite3.Error as e:
            raise StoreError(f"cannot amend part row {row}: {e}") from e

    def append_reason(self, row: int, note: str) -> None:
        """Add ``note`` to a finalised part's reason (its verdict unchanged)."""
        try:
            with self._tx():
                self._db.execute("UPDATE parts SET reason=COALESCE(NULLIF(reason, '') || '; ', '') || ? "
                                 "WHERE id=? AND state='done'", (note, row))
        except sqlite3.Error as e:
            raise StoreError(f"cannot annotate part row {row}: {e}") from e

    def recover_in_progress(self) -> list[dict]:
        """Mark every in-progress part rejected ABORTED_RESTART; returns them (once). The
        reason is appended to what the row said at its start (a repeated part id's attempt
        must still say why it is a second verdict for that id)."""
        code = ResultCode.ABORTED_RESTART
        with self._tx():
            rows = [dict(r) for r in self._db.execute(
                "SELECT * FROM parts WHERE state='in_progress' ORDER BY id")]
            for r in rows:
                self._db.execute(
                    "UPDATE parts SET state='done', verdict='reject', result_code=?, result_name=?, "
                    "reason=COALESCE(reason || '; ', '') || ?, ended_at=?, recovered=1 "
                    "WHERE id=? AND state='in_progress'",
                    (int(code), code.name, "controller restarted while the part was in progress",
                     time.time(), r["id"]))
        return rows

    # ----- latched fault (PackML Aborted, kept across processes)
    def latch_fault(self, *, run_id: str, reason: str, code: ResultCode | None = None,
                    device: str = "") -> int:
        """Latch a fault that ended a run in Aborted: the next run needs ``--clear``.
        An already latched fault stays (the first cause is the one to fix); returns its id."""
        try:
            with self._tx():
                r = self._db.execute("SELECT id FROM station_fault WHERE cleared_at IS NULL "
                                     "ORDER BY id LIMIT 1").fetchone()
                if r is not None:
                    return int(r["id"])
                cur = self._db.execute(
                    "INSERT INTO station_fault (latched_at, run_id, code, code_name, device, reason) "
                    "VALUES (?, ?, ?, ?, ?, ?)",
                    (time.time(), run_id, None if code is None else int(code),
                     None if code is None else ResultCode(code).name, device, reason))
                assert cur.lastrowid is not None        # set by the INSERT
                return int(cur.lastrowid)
        except sqlite3.Error as e:
            raise StoreError(f"cannot latch the fault: {e}") from e

    def latched_fault(self) -> dict | None:
        r = self._db.execute("SELECT * FROM station_fault WHERE cleared_at IS NULL ORDER BY id LIMIT 1").fetchone()
        return dict(r) if r else None

    def clear_fault(self, *, run_id: str) -> list[dict]:
        """The operator's Clear: every latched fault is marked cleared by ``run_id``; returns them."""
        try:
            with self._tx():
                rows = [dict(r) for r in self._db.execute(
                    "SELECT * FROM station_fault WHERE cleared_at IS NULL ORDER BY id")]
                self._db.execute("UPDATE station_fault SET cleared_at=?, cleared_by_run=? WHERE cleared_at IS NULL",
                                 (time.time(), run_id))
                return rows
        except sqlite3.Error as e:
            raise StoreError(f"cannot clear the latched fault: {e}") from e

    def station_faults(self) -> list[dict]:
        return [dict(r) for r in self._db.execute("SELECT * FROM station_fault ORDER BY id")]

    def lease_owner(self) -> dict | None:
        r = self._db.execute("SELECT * FROM lease WHERE name='results'").fetchone()
        return dict(r) if r else None

    def lease_log(self) -> list[dict]:
        return [dict(r) for r in self._db.execute("SELECT * FROM lease_log ORDER BY id")]

    # ----- reading
    def part(self, row: int) -> dict | None:
        r = self._db.execute("SELECT * FROM parts WHERE id=?", (row,)).fetchone()
        return dict(r) if r else None

    def parts(self, since: float | None = None) -> list[dict]:
        q = "SELECT * FROM parts"
        args: tuple[float, ...] = ()
        if since is not None:
            q, args = q + " WHERE started_at >= ?", (since,)
        return [dict(r) for r in self._db.execute(q + " ORDER BY id", args)]

    def measurements(self, since: float | None = None, part_row: int | None = None) -> list[dict]:
        q = "SELECT m.* FROM measurements m JOIN parts p ON p.id = m.part_row"
        cond, args = [], []
        if since is not None:
            cond.append("p.started_at >= ?")
            args.append(since)
        if part_row is not None:
            cond.append("m.part_row = ?")
            args.append(part_row)
        if cond:
            q += " WHERE " + " AND ".join(cond)
        out = []
        for r in self._db.execute(q + " ORDER BY m.id", args):
            d = dict(r)
            d["quality"] = json.loads(d["quality"])
            out.append(d)
        return out

    def last_part(self) -> dict | None:
        r = self._db.execute("SELECT * FROM parts ORDER BY id DESC LIMIT 1").fetchone()
        return dict(r) if r else None

    def count_parts(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM parts").fetchone()[0])


# ----------------------------------------------------------------------------- part-id look-up
# Added for the verdict handshake (controller/sequencer/cycle.py): a repeated part id is found
# before the part is inspected again.
def rows_for_part_id(store: ResultsStore, part_id: str) -> list[dict]:
    """Every row recorded for ``part_id``, oldest first; StoreError if it cannot be read."""
    try:
        return [dict(r) for r in store._db.execute(
            "SELECT * FROM parts WHERE part_id=? ORDER BY id", (str(part_id),))]
    except sqlite3.Error as e:
        raise StoreError(f"cannot look up part id {part_id}: {e}") from e
