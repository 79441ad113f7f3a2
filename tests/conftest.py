"""Shared test fixtures.

- ``rng``: a seeded ``numpy.random.Generator`` (the seed is the test's node id
  hashed, so every test is reproducible and independent of test order).
- ``no_leaks`` (autouse): fails a test that leaves threads or sockets behind.
- A hard watchdog (faulthandler) per test, which fires even while a C extension
  holds the GIL (ur_rtde's constructors do): it dumps every thread's traceback
  and exits the run instead of hanging CI.
"""
from __future__ import annotations

import faulthandler
import os
import threading
import time
import zlib

import numpy as np
import pytest

HARD_TIMEOUT_S = float(os.environ.get("VIPER_TEST_HARD_TIMEOUT", "300"))


@pytest.fixture
def rng(request) -> np.random.Generator:
    seed = zlib.crc32(request.node.nodeid.encode())
    return np.random.default_rng(seed)


def _open_sockets() -> set[str]:
    out = set()
    fd_dir = "/proc/self/fd"
    try:
        names = os.listdir(fd_dir)
    except OSError:
        return out
    for name in names:
        try:
            target = os.readlink(os.path.join(fd_dir, name))
        except OSError:
            continue
        if target.startswith("socket:"):
            out.add(f"{name}->{target}")
    return out


def _live_threads() -> set[threading.Thread]:
    return {t for t in threading.enumerate() if t.is_alive()}


@pytest.fixture(autouse=True)
def no_leaks(request):
    if request.node.get_closest_marker("allow_leaks"):
        yield
        return
    threads_before = _live_threads()
    sockets_before = _open_sockets()
    faulthandler.dump_traceback_later(HARD_TIMEOUT_S, exit=True)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()
    deadline = time.monotonic() + 2.0
    while True:
        new_threads = _live_threads() - threads_before
        new_sockets = _open_sockets() - sockets_before
        if not new_threads and not new_sockets:
            return
        if time.monotonic() > deadline:
            break
        time.sleep(0.02)
    problems = []
    if new_threads:
        problems.append("threads left running: " + ", ".join(sorted(t.name for t in new_threads)))
    if new_sockets:
        problems.append(f"sockets left open: {len(new_sockets)}")
    pytest.fail("; ".join(problems), pytrace=False)


def pytest_configure(config):
    config.addinivalue_line("markers", "allow_leaks: test may leave threads/sockets (must say why)")
    config.addinivalue_line("markers", "gige: starts a GigE Vision fake camera (one per machine: GVCP port 3956)")


# `make test` runs the suite on pytest-xdist workers (``-n auto --dist loadgroup``). Every server a
# test starts binds an ephemeral port or its own loopback address, except Aravis's fake GigE Vision
# camera: GVCP's port 3956 on lo is fixed, so two at once would answer each other's discovery.
# Those tests share one group, which xdist runs on one worker, one after another.
GIGE_MODULES = ("gige", "genicam")


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = item.path.name if hasattr(item, "path") else ""
        if item.get_closest_marker("gige") or any(k in name for k in GIGE_MODULES):
            item.add_marker(pytest.mark.xdist_group("gige"))


# The PostgreSQL server of the store tests (a session fixture: started once, stopped at the end).
from pg_cluster import pg_cluster, pg_url, store_target  # noqa: E402,F401
