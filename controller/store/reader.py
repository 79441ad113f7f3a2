"""A second, read-only view of a results store, for a thread that does not own it (the HMI's
page reads the last parts while the station's worker thread records them).

:class:`StoreReader` opens its own connection through the store's backend
(controller/store/backends.py ``read_connect``: a read-only connection to the SQLite file,
or a PostgreSQL connection with the store's timeouts), takes no lease and migrates nothing: it reads a store that its owner has opened.
Its scope is the owner's (results.py ``ResultsStore._scoped``): on PostgreSQL the one cell's
rows, on SQLite the whole file. Thread-safe (one lock around its connection, opened on first
use and again after an error).
"""
from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

from controller.store.backends import DEFAULT_CELL, SqliteBackend, backend_for
from controller.store.records import StoreError

PART_COLUMNS = ("id", "part_id", "run_id", "cell", "plan_digest", "started_at", "ended_at", "state", "verdict",
                "result_name", "reason", "plc_acked")
MEASUREMENT_COLUMNS = ("id", "entity", "setting_index", "attempt", "ok", "length_px", "length_mm", "quality",
                       "p_conform", "decision", "final", "final_decision", "reason", "nominal_mm", "tolerance_mm",
                       "threshold", "image_ref", "measured_at")


class StoreReader:
    def __init__(self, target: str | Path, *, cell: str | None = None, timeout_s: float = 5.0):
        self.backend = backend_for(target, timeout_s=timeout_s, cell=cell)
        self.name = self.backend.name
        self.scope = None if isinstance(self.backend, SqliteBackend) else (cell or DEFAULT_CELL)
        self._lock = threading.Lock()
        self._db: Any = None

    def _read(self, sql: str, args: tuple = ()) -> list[dict]:
        with self._lock:
            if self._db is None:
                self._db = self.backend.read_connect()
            try:
                return [dict(r) for r in self._db.execute(sql, args)]
            except self.backend.errors as e:
                self._close()
                raise StoreError(f"{self.name}: cannot read: {e}") from e

    def _where(self, cond: str = "", args: tuple = ()) -> tuple[str, tuple]:
        conds = [cond] if cond else []
        if self.scope is not None:
            conds.append("cell = ?")
            args = (*args, self.scope)
        return (" WHERE " + " AND ".join(conds)) if conds else "", args

    def last_parts(self, limit: int = 20) -> list[dict]:
        """The newest ``limit`` part rows of the scope, newest first."""
        where, args = self._where()
        return self._read(f"SELECT {', '.join(PART_COLUMNS)} FROM parts{where} ORDER BY id DESC LIMIT ?",
                          (*args, int(limit)))

    def part(self, row: int) -> dict | None:
        """One part row of the scope (None: no such row, or another cell's)."""
        where, args = self._where("id = ?", (int(row),))
        rows = self._read(f"SELECT {', '.join(PART_COLUMNS)} FROM parts{where}", args)
        return rows[0] if rows else None

    def measurements(self, part_row: int) -> list[dict] | None:
        """The looks of one part row in the order they were recorded (``quality`` decoded);
        None: no such row in the scope."""
        if self.part(part_row) is None:
            return None
        rows = self._read(f"SELECT {', '.join(MEASUREMENT_COLUMNS)} FROM measurements WHERE part_row = ? "
                          "ORDER BY id", (int(part_row),))
        for r in rows:
            r["quality"] = json.loads(r["quality"]) if r.get("quality") else {}
            r["ok"], r["final"] = bool(r["ok"]), bool(r["final"])
        return rows

    # the read methods controller/report.py:build_report calls on a ResultsStore, with its arguments
    def parts(self, since: float | None = None, *, cell: Any = None) -> list[dict]:
        """Every part row of the scope (``cell``: a further limit), oldest first."""
        where, args = self._where(*self._since_cell("", since, cell))
        return self._read(f"SELECT * FROM parts{where} ORDER BY id", args)

    def all_measurements(self, since: float | None = None, *, cell: Any = None) -> list[dict]:
        """Every measurement of the scope's parts (``quality`` decoded), in record order."""
        cond, args = self._since_cell("p.", since, cell)
        if self.scope is not None:
            cond = " AND ".join(c for c in (cond, "p.cell = ?") if c)
            args = (*args, self.scope)
        where = f" WHERE {cond}" if cond else ""
        rows = self._read(f"SELECT m.* FROM measurements m JOIN parts p ON p.id = m.part_row{where} ORDER BY m.id",
                          args)
        for r in rows:
            r["quality"] = json.loads(r["quality"]) if r.get("quality") else {}
        return rows

    @staticmethod
    def _since_cell(prefix: str, since: float | None, cell: Any) -> tuple[str, tuple]:
        conds: list[str] = []
        args: list[Any] = []
        if since is not None:
            conds.append(f"{prefix}started_at >= ?")
            args.append(since)
        if isinstance(cell, str):
            conds.append(f"{prefix}cell = ?")
            args.append(cell)
        return " AND ".join(conds), tuple(args)

    def _close(self) -> None:
        if self._db is not None:
            try:
                self._db.close()
            finally:
                self._db = None

    def close(self) -> None:
        with self._lock:
            self._close()
