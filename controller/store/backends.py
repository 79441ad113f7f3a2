"""Where a results store lives: a SQLite file or a PostgreSQL database.

:func:`backend_for` takes what ``--db`` says: a path or ``sqlite:///PATH`` is a SQLite
file (``sqlite:///rel/x.db``, ``sqlite:////abs/x.db``); ``postgresql://[USER[:PASSWORD]@]HOST[:PORT]/DBNAME[?PARAM=VALUE...]`` (or
``postgres://``) is a PostgreSQL database (libpq's URI form: ``sslmode``, a unix-socket
``host=/run/postgresql``, ... as libpq takes them). Anything else is refused naming the
accepted forms.

A backend opens connections (every one with a timeout: SQLite's busy timeout;
PostgreSQL's ``connect_timeout``, ``statement_timeout`` and ``lock_timeout``) and says
how its dialect differs from the SQL the store writes (SQLite's, with ``?``
placeholders). Its ``name`` is what messages call the store: the path, or the URL
without its password.
"""
from __future__ import annotations

import math
import re
import sqlite3
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from controller.lease import LeaseDialect
from controller.store.records import StoreOpenError

_USERINFO = re.compile(r"(://[^:/@\s\"]*:)[^@\s\"]*@")
URL_FORMS = "a file path, sqlite:///PATH or postgresql://[USER[:PASSWORD]@]HOST[:PORT]/DBNAME"


class SqliteBackend:
    """A SQLite file: WAL journal, ``synchronous=FULL``; one owner per file."""
    dialect = "sqlite"
    begin = "BEGIN IMMEDIATE"               # the write lock for the whole transaction
    errors: tuple[type[BaseException], ...] = (sqlite3.Error,)

    def __init__(self, path: str | Path, timeout_s: float):
        self.path = Path(path)
        self.name = str(self.path)
        self.timeout_s = float(timeout_s)
        self.lease = LeaseDialect()

    def connect(self) -> sqlite3.Connection:
        try:
            if self.path.parent and not self.path.parent.exists():
                self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:                     # a folder that cannot be made: bad input, not a crash
            raise StoreOpenError(f"{self.name}: cannot open the results database: cannot make its folder "
                                 f"{self.path.parent}: {e.strerror or e}") from None
        try:
            db = sqlite3.connect(str(self.path), timeout=self.timeout_s, isolation_level=None)
        except sqlite3.Error as e:
            raise StoreOpenError(f"{self.name}: cannot open the results database: {e}") from None
        try:
            db.row_factory = sqlite3.Row
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=FULL")
            db.execute("PRAGMA foreign_keys=ON")
        except sqlite3.Error as e:               # not a database, locked, read-only
            db.close()
            raise StoreOpenError(f"{self.name}: cannot open the results database: {e}") from None
        return db

    def lease_connect(self) -> sqlite3.Connection:
        return sqlite3.connect(str(self.path), timeout=max(1.0, self.timeout_s / 3), isolation_level=None)

    def read_connect(self) -> sqlite3.Connection:
        """A read-only connection to an existing file, usable from any thread (its user
        serialises the calls: controller/store/reader.py)."""
        try:
            db = sqlite3.connect(f"{self.path.resolve().as_uri()}?mode=ro", uri=True, timeout=self.timeout_s,
                                 isolation_level=None, check_same_thread=False)
        except sqlite3.Error as e:
            raise StoreOpenError(f"{self.name}: cannot open the results database to read: {e}") from None
        db.row_factory = sqlite3.Row
        return db

    def schema_lock(self, db) -> None:
        """BEGIN IMMEDIATE already serialises the schema transaction."""

    def insert(self, db, sql: str, args: tuple) -> int:
        cur = db.execute(sql, args)
        assert cur.lastrowid is not None        # set by the INSERT
        return int(cur.lastrowid)


class _PgConnection:
    """A psycopg connection in autocommit mode (the store says BEGIN and COMMIT itself),
    rows as dicts, taking the store's ``?`` placeholders."""

    def __init__(self, conn: Any):
        self.conn = conn

    def execute(self, sql: str, args: tuple | list = ()) -> Any:
        return self.conn.execute(sql.replace("?", "%s"), tuple(args) if args else None)

    def executemany(self, sql: str, rows: list) -> None:
        if rows:
            with self.conn.cursor() as cur:
                cur.executemany(sql.replace("?", "%s"), rows)

    def close(self) -> None:
        self.conn.close()

    @property
    def lost(self) -> bool:
        """The server side is gone (a restart, a killed backend, a network cut): psycopg
        marks the connection closed or broken; a new one is needed."""
        return bool(self.conn.closed or self.conn.broken)


class PostgresBackend:
    """A PostgreSQL database shared by several cells: a lease per cell; ids from one
    identity sequence, so unique and increasing across the cells."""
    dialect = "postgresql"
    begin = "BEGIN ISOLATION LEVEL READ COMMITTED"
    SCHEMA_LOCK = 0x76697065                # pg_advisory_xact_lock key ('vipe'): one migration at a time

    def __init__(self, url: str, timeout_s: float, cell: str):
        import psycopg

        self.url = url
        self.name = redact(url)
        self.timeout_s = float(timeout_s)
        self.errors: tuple[type[BaseException], ...] = (psycopg.Error,)
        self.lease = LeaseDialect(name=cell, for_update=" FOR UPDATE", begin=self.begin, errors=self.errors,
                                  server_clock=True)
        self._conninfo(url)                 # a malformed URL is refused here, before any connection

    def _conninfo(self, url: str) -> dict:
        from psycopg.conninfo import conninfo_to_dict

        try:
            return conninfo_to_dict(url)
        except Exception as e:
            raise StoreOpenError(f"{self.name}: not a valid PostgreSQL URL ({self._clean(e)}); expected "
                                 f"{URL_FORMS}") from None

    def _clean(self, e: BaseException) -> str:
        """libpq's message on one line, any password in it masked."""
        from psycopg.conninfo import conninfo_to_dict

        text = " ".join(str(e).split())
        secrets: set[str | None] = set()
        try:
            secrets.add(urlsplit(self.url).password)
        except ValueError:
            pass
        try:
            secrets.add(str(conninfo_to_dict(self.url).get("password") or "") or None)
        except Exception:
            pass
        for secret in secrets:
            if secret:
                text = text.replace(str(secret), "***")
        return _USERINFO.sub(r"\1***@", text)       # a URL libpq quotes back, even one it cannot parse

    def connect(self) -> _PgConnection:
        import psycopg
        from psycopg.rows import dict_row

        ms = int(math.ceil(self.timeout_s * 1000))
        try:
            conn = psycopg.connect(self.url, autocommit=True, row_factory=dict_row,
                                   connect_timeout=max(1, int(math.ceil(self.timeout_s))),
                                   application_name="viper",
                                   options=f"-c statement_timeout={ms} -c lock_timeout={ms} "
                                           f"-c idle_in_transaction_session_timeout={max(ms * 6, 60000)} "
                                           f"-c synchronous_commit=on -c TimeZone=UTC")
        except psycopg.Error as e:
            raise StoreOpenError(f"{self.name}: cannot connect to the results database: "
                                 f"{self._clean(e)}") from None
        return _PgConnection(conn)

    lease_connect = connect
    read_connect = connect                  # psycopg connections may be shared between threads

    def schema_lock(self, db) -> None:
        db.execute("SELECT pg_advisory_xact_lock(?)", (self.SCHEMA_LOCK,))

    def insert(self, db, sql: str, args: tuple) -> int:
        return int(db.execute(sql + " RETURNING id", args).fetchone()["id"])


def redact(url: str) -> str:
    """The URL without its password (also a ``password=`` query parameter)."""
    try:
        parts = urlsplit(url)
        netloc = parts.netloc
        if parts.password is not None:
            user = parts.username or ""
            netloc = f"{user}:***@{netloc.rsplit('@', 1)[1]}"
        query = "&".join("password=***" if q.lower().startswith("password=") else q
                         for q in parts.query.split("&")) if parts.query else ""
        return parts._replace(netloc=netloc, query=query).geturl()
    except ValueError:
        return _USERINFO.sub(r"\1***@", url)


def backend_for(target: str | Path, *, timeout_s: float, cell: str | None) -> SqliteBackend | PostgresBackend:
    """The backend for ``--db`` (module doc); StoreOpenError for a form it does not know."""
    if isinstance(target, Path):
        return SqliteBackend(target, timeout_s)
    text = str(target)
    scheme = text.split("://", 1)[0].lower() if "://" in text else ""
    if not scheme:
        return SqliteBackend(text, timeout_s)
    if scheme == "sqlite":
        path = text[len("sqlite://"):]
        if not path.startswith("/") or path == "/":
            raise StoreOpenError(f"{text}: a SQLite URL is sqlite:///PATH (three slashes, then the path)")
        return SqliteBackend(path[1:], timeout_s)        # sqlite:///rel/x.db, sqlite:////abs/x.db
    if scheme in ("postgresql", "postgres"):
        return PostgresBackend(text, timeout_s, cell or DEFAULT_CELL)
    raise StoreOpenError(f"{redact(text)}: unknown results-store URL scheme {scheme!r}; expected {URL_FORMS}")


DEFAULT_CELL = "default"
