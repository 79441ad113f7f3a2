"""Pytest fixtures for the UR controller emulator (a subprocess per test).

Import in a test module under tests/system with ``from ur_fixtures import ur_emulator``
(pytest puts that directory on sys.path; tests/ is not a package). Each emulator
binds its own loopback address, picked per process so that parallel runs and
other suites on the same machine do not collide, and is stopped at teardown.
"""
from __future__ import annotations

import itertools
import os
import socket
import sys

import pytest

from sim.ur_emulator_process import EmulatorProcess

_counter = itertools.count()


def free_loopback_address() -> str:
    """A 127.x.y.z address on which the fixed UR ports (30004, 30003, 29999, 29990) are free."""
    base = 100 + os.getpid() % 100
    for _ in range(200):
        n = next(_counter)
        host = f"127.{base}.{(n // 250) % 250 + 1}.{n % 250 + 2}"
        try:
            for port in (30004, 30003, 29999, 29990):
                with socket.socket() as s:
                    s.bind((host, port))
        except OSError:
            continue
        return host
    raise RuntimeError("no free loopback address for a UR emulator")


@pytest.fixture
def ur_emulator():
    """Factory: ``ur_emulator(*cli_args) -> EmulatorProcess`` (started, on its own address)."""
    started: list[EmulatorProcess] = []

    def start(*args: str) -> EmulatorProcess:
        emu = EmulatorProcess(free_loopback_address(), *args, python=sys.executable)
        emu.start()
        started.append(emu)
        return emu

    yield start
    for emu in started:
        emu.stop()
