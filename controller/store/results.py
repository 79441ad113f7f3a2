"""Results store: durable before the PLC is told; SQLite or PostgreSQL.

Every method that writes commits before it returns, so a row that exists after a crash
is a row that was written: on SQLite through a WAL journal with ``synchronous=FULL``; on
PostgreSQL through a commit with ``synchronous_commit=on`` (the server's WAL flushed).
Where the store lives is what ``ResultsStore(target)`` is given (controller/store/backends.py):
a path or ``sqlite:///PATH``, or ``postgresql://...``.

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

Cells: every part row and latched fault carries ``cell``, the name of the cell that wrote
it (``ResultsStore(..., cell=NAME)``; ``viper run`` gives the cell config's name). Row ids
(the inspection ids) come from one sequence, unique and increasing across cells.

One owner: ``viper run`` takes the store's lease (:meth:`ResultsStore.acquire_lease`,
controller/lease.py) before anything moves and holds it for the whole run; every write
transaction checks it (a run whose lease was taken over cannot write; a store opened
without a lease cannot write while a live run owns the store). The owner's *scope* is
what the lease covers: on SQLite the file (one run per file, as before cells); on
PostgreSQL the cell (several cells write one database, one run per cell). Recovery, the
latched fault, the newest row and the repeated-part-id look-up work within that scope;
reading (:meth:`parts`, :meth:`measurements`, :meth:`count_parts`) spans every cell unless
given ``cell=``.

Latched fault: a run that ends Aborted by a fault latches it in the store
(:meth:`ResultsStore.latch_fault`); the next ``viper run`` refuses to start until
``viper run --clear`` (:meth:`ResultsStore.clear_fault`). Every latch and clear is kept.

Images (policy ``all``, ``failures`` or ``none``) are written as PGM/PPM files
(8- or 16-bit, lossless, readable by common image tools) under ``image_dir``
before the rows that reference them are committed.

The schema is versioned (controller/store/schema.py): opening a database of an older
version migrates it; a newer one is refused (StoreOpenError) before anything is written.
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from controller.lease import DEFAULT_TTL_S, Lease, LeaseError, check_unowned
from controller.sequencer.result_codes import ResultCode
from controller.store.connection import Connected, Transaction
from controller.store.schema import migrate
from controller.store.backends import PostgresBackend, SqliteBackend, backend_for
from controller.store.records import (CommitUnknown, MeasurementRecord, StoreError, StoreOpenError, _json_safe, _num,
                                      frame_acquisition, write_durable, write_pnm)

IMAGE_POLICIES = ("all", "failures", "none")
ALL_CELLS: Any = object()                   # reading: every cell (the default)

__all__ = ["ResultsStore", "StoreError", "StoreOpenError", "MeasurementRecord", "write_pnm",
           "rows_for_part_id", "IMAGE_POLICIES", "open_store"]


class ResultsStore(Connected):
    """The results store at ``target`` (module doc): a path or ``sqlite:///PATH`` (SQLite),
    ``postgresql://...`` (PostgreSQL). ``cell``: the name written on every row, and on
    PostgreSQL the lease's scope (default ``default``). ``timeout_s``: SQLite's busy
    timeout; PostgreSQL's connect, statement and lock timeouts. A bad URL, a server that
    cannot be reached or refuses the credentials, a schema newer than this code:
    :class:`StoreOpenError`, before anything is written."""

    def __init__(self, path: str | Path, *, image_dir: str | Path | None = None,
                 image_policy: str = "failures", timeout_s: float = 10.0, cell: str | None = None):
        if image_policy not in IMAGE_POLICIES:
            raise ValueError(f"image_policy {image_policy!r} not one of {', '.join(IMAGE_POLICIES)}")
        self.backend: SqliteBackend | PostgresBackend = backend_for(path, timeout_s=timeout_s, cell=cell)
        self.name = self.backend.name
        self.cell = cell or ""
        # the owner's scope (module doc): the cell on PostgreSQL, the whole file on SQLite
        self.scope: str | None = self.backend.lease.name if self.backend.dialect == "postgresql" else None
        if self.scope is not None:
            self.cell = self.scope
        self.path = self.backend.path if isinstance(self.backend, SqliteBackend) else None
        self.image_policy = image_policy
        if image_dir is not None:
            self.image_dir = Path(image_dir)
        elif self.path is not None:
            self.image_dir = self.path.parent / "images"
        else:
            self.image_dir = Path("results") / "images"
        self._closed = False
        self.reconnects = 0                 # connections made again after a loss (PostgreSQL)
        self.lease: Lease | None = None
        self._db: Any = self.backend.connect()
        try:
            self.schema_found = self._migrate()
        except BaseException:
            self._db.close()
            self._closed = True
            raise

    def _migrate(self) -> int:
        try:
            with self._tx(check=False):
                self.backend.schema_lock(self._db)
                found, _ = migrate(self._db, self.backend.dialect, self.name)
                return found
        except self.backend.errors as e:
            raise StoreOpenError(f"{self.name}: cannot open the results store: {' '.join(str(e).split())}"
                                 ) from None

    # ----- plumbing
    def _tx(self, check: bool = True) -> Transaction:
        """A write transaction (SQLite: BEGIN IMMEDIATE). ``check``: first make sure this store
        may write (its lease is still its own; without a lease, no live run owns the store);
        else StoreError, nothing written."""
        return Transaction(self, check)

    def _check_owner(self) -> None:
        if self.lease is not None:
            self.lease.check(self._db)
        else:
            check_unowned(self._db, self.name, dialect=self.backend.lease)

    def _scoped(self, where: str = "", args: tuple = ()) -> tuple[str, tuple]:
        """``where`` (conditions joined by AND, may be empty) limited to the owner's scope."""
        conds = [where] if where else []
        if self.scope is not None:
            conds.append("cell=?")
            args = (*args, self.scope)
        return (" WHERE " + " AND ".join(conds)) if conds else "", args

    def acquire_lease(self, run_id: str, *, ttl_s: float = DEFAULT_TTL_S, on_lost=None,
                      keep_alive: bool = True) -> Lease:
        """Own the store (on PostgreSQL: this cell of it) for run ``run_id``
        (controller/lease.py): raises :class:`controller.lease.LeaseHeld` naming the live
        owner; takes over a stale lease (``lease.taken_over`` says whose and why; logged in
        ``lease_log``); renews it from a thread every ``ttl_s / 3`` until
        :meth:`release_lease` or :meth:`close`."""
        if self.lease is not None and self.lease.lost is None:
            raise LeaseError(f"{self.name}: this store already holds a lease (run {self.lease.run_id})")
        try:
            self.lease = Lease.acquire(self._db, lambda: self._tx(check=False), self.name, run_id,
                                       ttl_s=ttl_s, on_lost=on_lost, keep_alive=keep_alive,
                                       dialect=self.backend.lease, connect=self.backend.lease_connect)
        except self.backend.errors as e:
            raise StoreError(f"{self.name}: cannot take the results-store lease: {e}") from e
        return self.lease

    def release_lease(self) -> None:
        lease, self.lease = self.lease, None
        if lease is not None and not self._closed:
            lease.release(self._db, lambda: self._tx(check=False))

    def close(self) -> None:
        if not self._closed:
            try:
                self.release_lease()
            except self.backend.errors:
                pass        # the connection is gone: the lease is taken over once this process ends
            finally:
                self._db.close()
                self._closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def pragma(self, name: str):
        """A SQLite pragma's value (SQLite only)."""
        if not isinstance(self.backend, SqliteBackend):
            raise StoreError(f"{self.name}: pragma {name}: not a SQLite store")
        return self._db.execute(f"PRAGMA {name}").fetchone()[0]

    def setting(self, name: str) -> str:
        """A PostgreSQL run-time setting of this connection (SHOW; PostgreSQL only)."""
        if isinstance(self.backend, SqliteBackend):
            raise StoreError(f"{self.name}: setting {name}: not a PostgreSQL store")
        return str(self._db.execute("SELECT current_setting(?) AS v", (name,)).fetchone()["v"])

    # ----- writing
    def begin_part(self, part_id: str, *, recipe_digest: str, plan_digest: str, run_id: str,
                   started_at: float | None = None, reason: str | None = None) -> int:
        """A part row ``in_progress``; ``reason``: why the row exists, from its start (a
        repeated part id's new attempt), kept if the process dies before it is finalised."""
        try:
            with self._tx():
                return self.backend.insert(
                    self._db, "INSERT INTO parts (cell, part_id, run_id, recipe_digest, plan_digest, started_at, "
                    "state, reason) VALUES (?, ?, ?, ?, ?, ?, 'in_progress', ?)",
                    (self.cell, str(part_id), run_id, recipe_digest, plan_digest,
                     time.time() if started_at is None else started_at, reason))
        except self.backend.errors as e:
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
        refs, image_error = self._save_images(row, verdict, measurements, frames or {})
        if image_error is not None:     # the measurements are kept, the part is rejected (fail safe)
            image_error = (f"cannot save images of part row {row}: {image_error}; decided {verdict} "
                           f"{code.name}, recorded a reject with every measurement kept")
            verdict, code = "reject", ResultCode.FAULT_STORE
            reason = f"{code.name}: {image_error}" + (f"; {reason}" if reason else "")
        try:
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
        except CommitUnknown as e:          # done if the row is final with this verdict: only this
            row_now = self._outcome(row)    # transaction finalises an in-progress row
            if row_now is None or (row_now["state"], row_now["verdict"], row_now["result_code"]) != \
                    ("done", verdict, int(code)):
                raise StoreError(f"cannot finalise part row {row}: {e}") from e
        except self.backend.errors as e:
            raise StoreError(f"cannot finalise part row {row}: {e}") from e
        if image_error is not None:     # recorded; the cycle rejects the part FAULT_STORE, as the row says
            raise StoreError(image_error)

    def _save_images(self, row: int, verdict: str, measurements, frames: dict) -> tuple[dict, str | None]:
        """The frames the image policy keeps, written under ``image_dir`` -> (frame key -> image
        reference, None or why an image could not be written: the references of those written
        before it are kept, the rest None)."""
        if self.image_policy == "none" or not frames:
            return {}, None
        if self.image_policy == "failures":
            bad_keys = {m.frame_key for m in measurements if m.decision != "accept"}
            if verdict == "pass" and not bad_keys:
                return {}, None
            keys = list(frames) if verdict == "reject" else [k for k in frames if k in bad_keys]
        else:
            keys = list(frames)
        folder = self.image_dir / f"part{row:08d}"
        refs: dict = {}
        try:
            folder.mkdir(parents=True, exist_ok=True)
            for key in keys:
                frame = frames[key]
                img = getattr(frame, "image", frame)
                img = np.asarray(img)
                tag = "_".join(str(k) for k in (key if isinstance(key, tuple) else (key,)))
                name = f"s{tag}.{'ppm' if img.ndim == 3 else 'pgm'}"
                write_pnm(folder / name, img)
                side = frame_acquisition(frame)
                if side:  # the replay camera's sidecar (drivers/opencv_camera.py): the frame's set-points
                    write_durable((folder / name).with_suffix(".json"), json.dumps(side, sort_keys=True).encode())
                refs[key] = str((folder / name).relative_to(self.image_dir))
        except OSError as e:
            return refs, f"{e.strerror or e}" + (f" ({e.filename})" if getattr(e, "filename", None) else "")
        return refs, None

    def record_plc(self, row: int, *, verdict: str, code: ResultCode, part_id: str, acked: bool) -> None:
        args = (verdict, int(code), str(part_id), int(bool(acked)), row)
        for attempt in (0, 1):              # the same values again: safe to repeat after CommitUnknown
            try:
                with self._tx():
                    self._db.execute("UPDATE parts SET plc_verdict=?, plc_result_code=?, plc_part_id=?, "
                                     "plc_acked=? WHERE id=?", args)
                return
            except CommitUnknown as e:
                if attempt:
                    raise StoreError(f"cannot record the PLC report of part row {row}: {e}") from e
            except self.backend.errors as e:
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
        except CommitUnknown as e:          # done if the row says so now (not appended twice)
            now = self._outcome(row)
            if now is None or now["verdict"] != "reject" or now["result_code"] != int(code) \
                    or not str(now["reason"] or "").endswith(reason):
                raise StoreError(f"cannot amend part row {row}: {e}") from e
        except self.backend.errors as e:
            raise StoreError(f"cannot amend part row {row}: {e}") from e

    def append_reason(self, row: int, note: str) -> None:
        """Add ``note`` to a finalised part's reason (its verdict unchanged)."""
        try:
            with self._tx():
                self._db.execute("UPDATE parts SET reason=COALESCE(NULLIF(reason, '') || '; ', '') || ? "
                                 "WHERE id=? AND state='done'", (note, row))
        except self.backend.errors as e:
            raise StoreError(f"cannot annotate part row {row}: {e}") from e

    def recover_in_progress(self) -> list[dict]:
        """Mark every in-progress part rejected ABORTED_RESTART; returns them (once). The
        reason is appended to what the row said at its start (a repeated part id's attempt
        must still say why it is a second verdict for that id). A connection lost during it
        (a server's outage at the station's start) is bridged once: a COMMIT whose answer was
        lost is looked up (done if every row is now done), and a transaction the server did
        not commit is made again on a new connection; it is all or nothing and touches only
        rows still in progress, so nothing is appended twice."""
        code = ResultCode.ABORTED_RESTART
        where, args = self._scoped("state='in_progress'")
        for attempt in (0, 1):
            rows: list[dict] = []
            try:
                with self._tx():
                    rows = [dict(r) for r in self._db.execute(f"SELECT * FROM parts{where} ORDER BY id", args)]
                    for r in rows:
                        self._db.execute(
                            "UPDATE parts SET state='done', verdict='reject', result_code=?, result_name=?, "
                            "reason=COALESCE(reason || '; ', '') || ?, ended_at=?, recovered=1 "
                            "WHERE id=? AND state='in_progress'",
                            (int(code), code.name, "controller restarted while the part was in progress",
                             time.time(), r["id"]))
                return rows
            except CommitUnknown as e:
                now = [self._outcome(r["id"]) for r in rows]
                if all(o is not None and o["state"] == "done" for o in now):
                    return rows                     # the server committed it
                if attempt or any(o is None for o in now):
                    raise StoreError(f"cannot recover the parts in progress: {e}") from e
            except self.backend.errors as e:
                if attempt or not self._lost():     # lost inside: the server rolled it back
                    raise StoreError(f"cannot recover the parts in progress: {e}") from e
        raise AssertionError("unreachable")

    # ----- latched fault (PackML Aborted, kept across processes; per scope)
    def latch_fault(self, *, run_id: str, reason: str, code: ResultCode | None = None,
                    device: str = "") -> int:
        """Latch a fault that ended a run in Aborted: the next run needs ``--clear``.
        An already latched fault stays (the first cause is the one to fix); returns its id."""
        where, args = self._scoped("cleared_at IS NULL")
        try:
            with self._tx():
                r = self._db.execute(f"SELECT id FROM station_fault{where} ORDER BY id LIMIT 1", args).fetchone()
                if r is not None:
                    return int(r["id"])
                return self.backend.insert(
                    self._db, "INSERT INTO station_fault (cell, latched_at, run_id, code, code_name, device, "
                    "reason) VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (self.cell, time.time(), run_id, None if code is None else int(code),
                     None if code is None else ResultCode(code).name, device, reason))
        except self.backend.errors as e:
            raise StoreError(f"cannot latch the fault: {e}") from e

    def latched_fault(self) -> dict | None:
        where, args = self._scoped("cleared_at IS NULL")
        r = self._read_one(f"SELECT * FROM station_fault{where} ORDER BY id LIMIT 1", args)
        return dict(r) if r else None

    def clear_fault(self, *, run_id: str) -> list[dict]:
        """The operator's Clear: every latched fault is marked cleared by ``run_id``; returns them."""
        where, args = self._scoped("cleared_at IS NULL")
        try:
            with self._tx():
                rows = [dict(r) for r in self._db.execute(f"SELECT * FROM station_fault{where} ORDER BY id", args)]
                self._db.execute(f"UPDATE station_fault SET cleared_at=?, cleared_by_run=?{where}",
                                 (time.time(), run_id, *args))
                return rows
        except self.backend.errors as e:
            raise StoreError(f"cannot clear the latched fault: {e}") from e

    def station_faults(self) -> list[dict]:
        where, args = self._scoped()
        return self._read(f"SELECT * FROM station_fault{where} ORDER BY id", args)

    def lease_owner(self) -> dict | None:
        r = self._read_one("SELECT * FROM lease WHERE name=?", (self.backend.lease.name,))
        return dict(r) if r else None

    def lease_log(self) -> list[dict]:
        return self._read("SELECT * FROM lease_log WHERE name=? ORDER BY id", (self.backend.lease.name,))

    # ----- reading
    def _cells(self, cell, conds: list[str], args: list, column: str = "cell") -> None:
        if cell is ALL_CELLS or cell is None:
            return
        cells = [cell] if isinstance(cell, str) else list(cell)
        conds.append(f"{column} IN ({', '.join('?' for _ in cells)})")
        args.extend(cells)

    def part(self, row: int) -> dict | None:
        return self._read_one("SELECT * FROM parts WHERE id=?", (row,))

    def parts(self, since: float | None = None, *, cell: Any = ALL_CELLS) -> list[dict]:
        """Every part row (of ``cell``: a name or names; default every cell), oldest first."""
        conds: list[str] = []
        args: list = []
        if since is not None:
            conds.append("started_at >= ?")
            args.append(since)
        self._cells(cell, conds, args)
        where = (" WHERE " + " AND ".join(conds)) if conds else ""
        return self._read(f"SELECT * FROM parts{where} ORDER BY id", args)

    def measurements(self, since: float | None = None, part_row: int | None = None, *,
                     cell: Any = ALL_CELLS) -> list[dict]:
        q = "SELECT m.* FROM measurements m JOIN parts p ON p.id = m.part_row"
        cond: list[str] = []
        args: list = []
        if since is not None:
            cond.append("p.started_at >= ?")
            args.append(since)
        if part_row is not None:
            cond.append("m.part_row = ?")
            args.append(part_row)
        self._cells(cell, cond, args, "p.cell")
        if cond:
            q += " WHERE " + " AND ".join(cond)
        out = self._read(q + " ORDER BY m.id", args)
        for d in out:
            d["quality"] = json.loads(d["quality"])
        return out

    def cells(self) -> list[str]:
        """The cells that wrote a part row, by name."""
        return [r["cell"] for r in self._read("SELECT DISTINCT cell FROM parts ORDER BY cell")]

    def last_part(self) -> dict | None:
        """The owner's newest row (its scope: the cell on PostgreSQL, the file on SQLite)."""
        where, args = self._scoped()
        return self._read_one(f"SELECT * FROM parts{where} ORDER BY id DESC LIMIT 1", args)

    def next_part_id(self) -> int:
        """The row id (inspection id) the next :meth:`begin_part` will get, as the id sequence
        stands now (SQLite: the AUTOINCREMENT counter; PostgreSQL: the identity sequence,
        shared by the cells, so another cell may take it first); StoreError if unreadable."""
        if isinstance(self.backend, SqliteBackend):
            seq = self._read_one("SELECT seq FROM sqlite_sequence WHERE name='parts'")
            top = self._read_one("SELECT MAX(id) AS m FROM parts")
            return max(int(seq["seq"]) if seq else 0, int((top or {}).get("m") or 0)) + 1
        name = self._read_one("SELECT pg_get_serial_sequence('parts', 'id') AS s")
        if name is None or not name["s"]:
            raise StoreError(f"{self.name}: parts.id has no id sequence")
        seq = self._read_one(f"SELECT last_value, is_called FROM {name['s']}")
        inc = self._read_one("SELECT seqincrement AS inc FROM pg_sequence WHERE seqrelid = CAST(? AS regclass)",
                             (name["s"],))
        assert seq is not None and inc is not None          # a sequence has one row and one catalog entry
        return int(seq["last_value"]) + (int(inc["inc"]) if seq["is_called"] else 0)

    def count_parts(self, *, cell: Any = ALL_CELLS) -> int:
        conds: list[str] = []
        args: list = []
        self._cells(cell, conds, args)
        where = (" WHERE " + " AND ".join(conds)) if conds else ""
        return int(self._read(f"SELECT COUNT(*) AS n FROM parts{where}", args)[0]["n"])


def open_store(target: str | Path, **kw) -> ResultsStore:
    """The results store at ``target`` (a path, ``sqlite:///PATH`` or ``postgresql://...``);
    keyword arguments as :class:`ResultsStore`."""
    return ResultsStore(target, **kw)


# ----------------------------------------------------------------------------- part-id look-up
# Added for the verdict handshake (controller/sequencer/cycle.py): a repeated part id is found
# before the part is inspected again.
def rows_for_part_id(store: ResultsStore, part_id: str) -> list[dict]:
    """Every row recorded for ``part_id`` in the owner's scope, oldest first; StoreError if
    it cannot be read."""
    where, args = store._scoped("part_id=?", (str(part_id),))
    try:
        return store._read(f"SELECT * FROM parts{where} ORDER BY id", args)
    except StoreError as e:
        raise StoreError(f"cannot look up part id {part_id}: {e.__cause__ or e}") from e

