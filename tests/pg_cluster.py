"""A throwaway PostgreSQL server for the tests: Debian's PostgreSQL 15 binaries
(``VIPER_PG_BIN``, default /usr/lib/postgresql/15/bin), a cluster made by ``initdb`` in a
temporary directory, started with ``pg_ctl`` on a free loopback port, stopped at the end.

initdb and the server refuse to run as root; the tests run as root, so then every server
command runs as the ``postgres`` system user (``runuser``) on a directory chowned to it.
Authentication: ``trust`` for the superuser ``viper`` (loopback and the socket), and a
password user ``pwuser`` (scram-sha-256) for the wrong-credentials test. Every wait has a
timeout (pg_ctl -t, subprocess timeouts). A run killed before its teardown does not leave the
server running: a watchdog stops it when the test process is gone (:meth:`PgCluster._guard`).

Without the binaries the fixture FAILS (it does not skip): the project's machines have
them, and `make test` must not pass by leaving the PostgreSQL tests out.
"""
from __future__ import annotations

import itertools
import os
import pwd
import shutil
import signal
import socket
import subprocess
import tempfile
from pathlib import Path

import pytest

PG_BIN = Path(os.environ.get("VIPER_PG_BIN", "/usr/lib/postgresql/15/bin"))
SUPERUSER = "viper"
PW_USER, PW_PASSWORD = "pwuser", "s3cret-pw"
START_TIMEOUT_S = 60


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class PgCluster:
    def __init__(self) -> None:
        missing = [b for b in ("initdb", "pg_ctl", "postgres") if not (PG_BIN / b).is_file()]
        if missing:
            pytest.fail(f"PostgreSQL server binaries {', '.join(missing)} not found in {PG_BIN} (set VIPER_PG_BIN, "
                        "or install Debian's postgresql-15): the PostgreSQL store tests need a real server",
                        pytrace=False)
        self.base = Path(tempfile.mkdtemp(prefix="viper-pg-"))
        self.data, self.sock, self.log = self.base / "data", self.base / "sock", self.base / "server.log"
        self.sock.mkdir()
        self.as_postgres = os.geteuid() == 0
        if self.as_postgres:
            pw = pwd.getpwnam("postgres")
            for p in (self.base, self.sock):
                os.chown(p, pw.pw_uid, pw.pw_gid)
        self.port = _free_port()
        self._dbs = itertools.count()
        self.started = False

    def _run(self, *cmd: str, timeout: float = START_TIMEOUT_S) -> subprocess.CompletedProcess:
        argv = list(cmd)
        if self.as_postgres:
            argv = ["runuser", "-u", "postgres", "--", *argv]
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, cwd=self.base)
        if proc.returncode != 0:
            log = self.log.read_text() if self.log.exists() else ""
            raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stdout}{proc.stderr}{log}")
        return proc

    def start(self) -> "PgCluster":
        self._run(str(PG_BIN / "initdb"), "-D", str(self.data), "-U", SUPERUSER, "--auth=trust",
                  "--no-sync", "-E", "UTF8", "--locale=C")
        hba = self.data / "pg_hba.conf"
        hba_text = (f"local all {SUPERUSER} trust\n"
                    f"host all {SUPERUSER} 127.0.0.1/32 trust\n"
                    f"host all {PW_USER} 127.0.0.1/32 scram-sha-256\n"
                    f"local all {PW_USER} scram-sha-256\n")
        self._write_as_owner(hba, hba_text)
        opts = (f"-p {self.port} -k {self.sock} -c listen_addresses=127.0.0.1 -c max_connections=60 "
                f"-c shared_buffers=16MB -c fsync=on")
        self._run(str(PG_BIN / "pg_ctl"), "-D", str(self.data), "-l", str(self.log), "-o", opts,
                  "-w", "-t", str(START_TIMEOUT_S), "start", timeout=START_TIMEOUT_S + 10)
        self.started = True
        self._guard()
        with self.connect("postgres") as con:
            con.execute(f"CREATE ROLE {PW_USER} LOGIN PASSWORD '{PW_PASSWORD}'")
        return self

    def _guard(self) -> None:
        """A watchdog in its own session: once this process is gone (a test run killed, so that
        :meth:`stop` never ran) it shuts the server down (SIGQUIT: immediate) and removes the
        cluster. After a normal stop it finds no postmaster.pid and only removes what is left."""
        pidfile, base = self.data / "postmaster.pid", self.base
        script = (f"while kill -0 {os.getpid()} 2>/dev/null; do sleep 1; done; "
                  f"p=$(head -n 1 '{pidfile}' 2>/dev/null) && kill -QUIT \"$p\" 2>/dev/null; "
                  f"for i in 1 2 3 4 5 6 7 8 9 10; do [ -e '{pidfile}' ] || break; sleep 1; done; "
                  f"rm -rf '{base}'")
        # detached: the outer shell exits at once and the watchdog is the init process's child, not
        # this one's (tests that check this process leaves no child behind, test_plan_batch, see none)
        subprocess.run(["sh", "-c", f"({script}) </dev/null >/dev/null 2>&1 &"], start_new_session=True,
                       stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=10)

    def restart(self) -> None:
        """Restart the server (``fast``: every session is ended, as a server restart does)."""
        self._run(str(PG_BIN / "pg_ctl"), "-D", str(self.data), "-l", str(self.log), "-m", "fast", "-w",
                  "-t", str(START_TIMEOUT_S), "restart", timeout=START_TIMEOUT_S + 10)

    def _write_as_owner(self, path: Path, text: str) -> None:
        path.write_text(text)
        if self.as_postgres:
            pw = pwd.getpwnam("postgres")
            os.chown(path, pw.pw_uid, pw.pw_gid)

    def stop(self) -> None:
        """Stop the server: ``immediate`` (no shutdown checkpoint: the cluster is deleted
        next, and a checkpoint over every test's database can outlast a timeout on a loaded
        machine); if pg_ctl fails, SIGKILL the postmaster (its pid from postmaster.pid)."""
        try:
            if self.started:
                try:
                    self._run(str(PG_BIN / "pg_ctl"), "-D", str(self.data), "-m", "immediate", "-w", "-t", "30",
                              "stop", timeout=40)
                except (RuntimeError, subprocess.TimeoutExpired):
                    self._kill_postmaster()
                self.started = False
        finally:
            shutil.rmtree(self.base, ignore_errors=True)

    def _kill_postmaster(self) -> None:
        try:
            pid = int((self.data / "postmaster.pid").read_text().split()[0])
            os.kill(pid, signal.SIGKILL)
        except (OSError, ValueError, IndexError):
            pass                            # already gone

    def url(self, dbname: str = "postgres", user: str = SUPERUSER, password: str | None = None) -> str:
        cred = user if password is None else f"{user}:{password}"
        return f"postgresql://{cred}@127.0.0.1:{self.port}/{dbname}"

    def connect(self, dbname: str = "postgres"):
        import psycopg

        return psycopg.connect(self.url(dbname), autocommit=True, connect_timeout=10)

    def new_database(self) -> str:
        """A fresh, empty database; returns its URL."""
        name = f"t{os.getpid()}_{next(self._dbs)}"
        with self.connect("postgres") as con:
            con.execute(f"CREATE DATABASE {name}")
        return self.url(name)

    def drop_database(self, url: str) -> None:
        """Drop a database of :meth:`new_database` (its sessions ended first)."""
        with self.connect("postgres") as con:
            con.execute(f"DROP DATABASE IF EXISTS {url.rsplit('/', 1)[1]} WITH (FORCE)")


@pytest.fixture(scope="session")
def pg_cluster():
    cluster = PgCluster()
    try:
        cluster.start()
    except BaseException:
        cluster.stop()
        raise
    yield cluster
    cluster.stop()


@pytest.fixture
def pg_url(pg_cluster):
    """A new empty database on the session's server, dropped after the test."""
    url = pg_cluster.new_database()
    yield url
    pg_cluster.drop_database(url)


@pytest.fixture(params=["sqlite", "postgresql"])
def store_target(request, tmp_path) -> str:
    """Where a test's results store lives: a SQLite file, then a PostgreSQL database."""
    if request.param == "sqlite":
        return str(tmp_path / "r.db")
    return request.getfixturevalue("pg_url")
