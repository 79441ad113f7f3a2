"""tests/pg_cluster.py: a test run killed before its teardown leaves no PostgreSQL server behind
(the cluster's watchdog shuts it down once the process that started it is gone)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = """
import sys, time
sys.path.insert(0, sys.argv[1])
from pg_cluster import PgCluster
c = PgCluster().start()
pid = int((c.data / "postmaster.pid").read_text().split()[0])
print(pid, c.base, flush=True)
time.sleep(600)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_a_killed_run_leaves_no_server():
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(HERE.parent)], stdout=subprocess.PIPE, text=True)
    try:
        line = child.stdout.readline().split()      # the cluster is up: its postmaster's pid and folder
        assert len(line) == 2, "the child did not start a cluster"
        pid, base = int(line[0]), Path(line[1])
        assert _alive(pid)
    finally:
        child.send_signal(signal.SIGKILL)            # no teardown runs
        child.wait(timeout=10)
    deadline = time.monotonic() + 30
    while (_alive(pid) or base.exists()) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _alive(pid), "the server outlived the killed run"
    assert not base.exists(), "the cluster's folder was left behind"
