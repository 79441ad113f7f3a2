"""The heartbeat over the real PLC driver (pymodbus client) and the Modbus TCP emulator on
loopback: what the PLC sees (the server's log of client writes), sharing the driver with
the handshake traffic, a dropped link, and the whole `viper run`-style cell wiring."""
from __future__ import annotations

import logging
import threading
import time

import numpy as np
import pytest

from controller.sequencer.heartbeat import Heartbeat
from drivers.cell_config import load_cell_config
from drivers.modbus_plc import ModbusPlc
from sim.modbus_plc_server import ModbusPlcServer

SIGNALS = load_cell_config("config/cells/hil.yaml").plc.signals


@pytest.fixture(autouse=True)
def quiet_pymodbus():
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


@pytest.fixture
def server():
    with ModbusPlcServer(SIGNALS, host="127.0.0.1", port=0) as srv:
        yield srv


@pytest.fixture
def plc(server):
    p = ModbusPlc("127.0.0.1", server.port, signals=SIGNALS, timeout_s=0.5)
    p.connect()
    yield p
    p.close()


def beats(server, t0=-np.inf, t1=np.inf):
    return [(t, v) for t, _, v in server.writes("heartbeat") if t0 <= t <= t1]


def wait_until(pred, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError("condition not reached in time")
        time.sleep(0.005)


def test_the_plc_sees_the_coil_toggle_at_the_period_and_stop(server, plc):
    period = 0.05
    hb = Heartbeat(plc, period).start()
    wait_until(lambda: len(beats(server)) >= 2)
    t0 = time.monotonic()
    time.sleep(1.0)
    t1 = time.monotonic()
    seen_running = server.get("heartbeat")
    hb.stop()
    t_stop = time.monotonic()
    window = beats(server, t0, t1)
    # 1.0 s / 0.05 s = 20 toggles; generous low bound for a loaded machine, the high bound is
    # the schedule's (no catch-up burst): at most one per period, +1 at the window's edge
    assert 8 <= len(window) <= 21, len(window)
    vals = [v for _, v in beats(server)]
    assert all(a != b for a, b in zip(vals, vals[1:])), vals            # every write a toggle
    assert seen_running in (True, False) and server.get("heartbeat") is False   # rests at 0
    time.sleep(4 * period)
    assert beats(server, t_stop) == []                                   # nothing after stop
    assert hb.failures == 0 and not hb.running


def test_heartbeat_and_handshake_share_the_driver(server, plc):
    """A 5 ms heartbeat while the main thread writes and reads back 300 values: every
    request gets its own reply (the driver serialises the pymodbus client)."""
    hb = Heartbeat(plc, 0.005).start()
    try:
        for k in range(300):
            plc.write("result_code", k)
            assert plc.read("result_code") == k
            server_k = server.get("result_code")
            assert server_k == k
            assert plc.read("part_present") is False
    finally:
        hb.stop()
    assert hb.failures == 0 and hb.writes >= 5
    codes = [v for _, n, v in server.writes() if n == "result_code"]
    assert codes == list(range(300))                                    # none lost or doubled


def test_heartbeat_pauses_on_a_dropped_link_and_resumes_after_reconnect(server, plc):
    hb = Heartbeat(plc, 0.02).start()
    try:
        wait_until(lambda: len(beats(server)) >= 3)
        server.drop_connections()
        wait_until(lambda: hb.failures >= 1 or hb.skipped >= 1)
        plc.connect()                        # what the engine does on Clear/Reset/Unhold
        n = len(beats(server))
        wait_until(lambda: len(beats(server)) >= n + 3)
        assert hb.running
    finally:
        hb.stop()
    assert server.get("heartbeat") is False


def test_heartbeat_thread_is_gone_after_stop(server, plc):
    hb = Heartbeat(plc, 0.01, name="hb-under-test").start()
    assert any(t.name == "hb-under-test" for t in threading.enumerate())
    hb.stop()
    assert not any(t.name == "hb-under-test" for t in threading.enumerate())
