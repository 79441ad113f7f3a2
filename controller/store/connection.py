"""The results store's connection: transactions, and what happens when the connection is lost.

:class:`Transaction` is a write transaction on a store's connection; :class:`Connected` is the
part of :class:`controller.store.results.ResultsStore` that keeps that connection: it connects
again where nothing can be half done (docs/store.md, "A lost connection"), and looks up the
outcome of a COMMIT whose answer was lost (:class:`CommitUnknown`).
"""
from __future__ import annotations

import time
from typing import Any

from controller.lease import LeaseError
from controller.store.records import CommitUnknown, StoreError, StoreOpenError


class Transaction:
    """A write transaction on ``store``'s connection (ResultsStore._tx)."""

    def __init__(self, store: Any, check: bool):         # a ResultsStore
        self.store, self.check = store, check

    def __enter__(self) -> "Transaction":
        store = self.store
        try:
            store._db.execute(store.backend.begin)
        except store.backend.errors:
            if not store._lost():
                raise
            store._reconnect()              # nothing of this transaction was sent: safe to begin anew
            store._db.execute(store.backend.begin)
        if self.check:
            try:
                self.store._check_owner()
            except BaseException as e:
                self._rollback()
                if isinstance(e, LeaseError):
                    raise StoreError(str(e)) from e
                raise
        return self

    def _rollback(self) -> None:
        try:
            self.store._db.execute("ROLLBACK")
        except self.store.backend.errors:
            pass                            # the connection is gone: so is the transaction

    def __exit__(self, et, ev, tb) -> None:
        if et is None:
            try:
                self.store._db.execute("COMMIT")
            except self.store.backend.errors as e:
                if self.store._lost():      # the server may have committed before the cut
                    raise CommitUnknown(f"the connection was lost during COMMIT: {e}") from e
                raise
        else:
            self._rollback()


class Connected:
    """The connection half of the results store (module doc): reads, reconnecting, the
    outcome of a lost COMMIT. The store sets ``_db``, ``_closed``, ``backend``, ``name`` and
    ``reconnects``."""

    _db: Any
    _closed: bool
    backend: Any
    name: str
    reconnects: int

    # ----- a lost connection (PostgreSQL): reconnect where nothing can be half done
    def _lost(self) -> bool:
        """The connection was lost (not closed by :meth:`close`: a closed store stays closed)."""
        return not self._closed and bool(getattr(self._db, "lost", False))

    def _reconnect(self) -> None:
        """A new connection in place of a lost one (the server restarted, a backend was killed).
        Only at the start of a transaction or for a read outside one: a transaction that lost
        its connection after BEGIN is not repeated (its part faults FAULT_STORE, as the cycle
        says), so nothing is ever written twice or half. The lease is re-checked by the next
        transaction as always. A server that does not answer within the store's timeout:
        StoreError."""
        try:
            self._db.close()
        except self.backend.errors:
            pass
        deadline, pause = time.monotonic() + self.backend.timeout_s, 0.1
        while True:                         # a restarting server refuses for a second or two
            try:
                self._db = self.backend.connect()
                break
            except StoreOpenError as e:
                if time.monotonic() + pause > deadline:
                    raise StoreError(f"the connection was lost and could not be made again within "
                                     f"{self.backend.timeout_s:g} s: {e}") from None
                time.sleep(pause)
                pause = min(2 * pause, 1.0)
        self.reconnects += 1

    def _outcome(self, row: int) -> dict | None:
        """Part row ``row`` as the server has it now (a new connection if need be), or None if
        it cannot be read: after :class:`CommitUnknown`, to see whether the commit went through."""
        try:
            return self._read_one("SELECT state, verdict, result_code, reason FROM parts WHERE id=?", (row,))
        except StoreError:
            return None

    def _read(self, sql: str, args: tuple | list = ()) -> list[dict]:
        try:
            try:
                return [dict(r) for r in self._db.execute(sql, args)]
            except self.backend.errors:
                if not self._lost():
                    raise
                self._reconnect()           # a read outside any transaction: safe to repeat
                return [dict(r) for r in self._db.execute(sql, args)]
        except self.backend.errors as e:
            raise StoreError(f"{self.name}: cannot read: {e}") from e

    def _read_one(self, sql: str, args: tuple | list = ()) -> dict | None:
        rows = self._read(sql, args)
        return rows[0] if rows else None
