"""Real EF-232 driver (pyserial) against the emulator over a pty and over socket://."""
from __future__ import annotations

import time

import pytest

from drivers.ef232_lens import EF232Lens
from drivers.errors import DeviceConnectionError, DeviceFault, DeviceTimeout, ProtocolError, SetpointOutOfRange
from common.lens_table import LensTable
from sim.ef232_emulator import EF232Emulator
from sim.sim_lens import EF232Controller

CAL = LensTable.from_tables([[0, 300.0], [800, 600.0], [1500, 5000.0]],
                                  [[0, 2.8], [40, 8.0], [80, 32.0]])
TIMEOUT = 0.3


@pytest.fixture
def emulator():
    ctl = EF232Controller(focus_range_counts=1500, aperture_max_step=80,
                          f_number_table=CAL.as_tables()["aperture"], move_s_per_1000_counts=0.02,
                          crlf_results=True)
    with EF232Emulator(ctl) as emu:
        yield emu


@pytest.fixture(params=["pty", "socket"])
def lens(request, emulator):
    url = emulator.pty_path if request.param == "pty" else emulator.socket_url
    lens = EF232Lens(url, calibration=CAL, timeout_s=TIMEOUT, move_timeout_s=1.0, learn_timeout_s=1.0)
    lens.connect()
    lens.initialize()
    yield lens
    lens.close()


def test_normal_path(lens, emulator):
    assert lens.focus_range == 1500
    assert lens.set_focus(1000) == 1000
    assert emulator.controller.focus_counter == 1000
    pos = lens.set_aperture(f_number=8.0)
    assert (pos.aperture_step, pos.f_number) == (40, 8.0)
    assert lens.position() == pos.__class__(1000, 40, 8.0)
    assert "lens_id" in lens.info and lens.info["serial"] == "10342"


def test_setpoints_out_of_range_refused(lens, emulator):
    n = len(emulator.controller.log)
    with pytest.raises(SetpointOutOfRange, match=r"1501 .*\[0, 1500\]"):
        lens.set_focus(1501)
    with pytest.raises(SetpointOutOfRange):
        lens.set_aperture(step=81)
    assert len(emulator.controller.log) == n         # nothing reached the wire


@pytest.mark.parametrize("code", [2, 3, 4, 9])
def test_injected_error_code(lens, emulator, code):
    emulator.controller.inject_error(code, "fa")
    with pytest.raises(DeviceFault) as ei:
        lens.set_focus(200)
    assert ei.value.code == code
    assert lens.set_focus(200) == 200               # next command works again


def test_no_reply_times_out_then_recovers(lens, emulator):
    emulator.controller.inject_no_reply("pf")
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout):
        lens.position()
    assert time.monotonic() - t0 < TIMEOUT + 2.0            # bounded by the timeout (a bound, not a speed check)
    assert lens.position().focus_counts == 1500


def test_garbled_reply(lens, emulator):
    emulator.controller.inject_garbled("pa")
    with pytest.raises(ProtocolError, match="garbled"):
        lens.position()
    assert lens.position().aperture_step == 0


def test_lens_removed(lens, emulator):
    emulator.controller.remove_lens()
    with pytest.raises(DeviceFault) as ei:
        lens.set_focus(10)
    assert ei.value.code == 3 and lens.lens_present is False
    emulator.controller.insert_lens()
    with pytest.raises(DeviceFault) as ei:        # aperture must be initialised again
        lens.set_aperture(step=10)
    assert ei.value.code == 5
    lens.initialize()
    assert lens.set_aperture(step=10).aperture_step == 10


def test_slow_move_exceeding_timeout(emulator):
    emulator.controller.move_s_per_1000_counts = 6.0      # 'mz' takes seconds, far past the 0.5 s move timeout
    lens = EF232Lens(emulator.pty_path, calibration=CAL, timeout_s=TIMEOUT, move_timeout_s=0.5)
    lens.connect()
    try:
        t0 = time.monotonic()
        with pytest.raises(DeviceTimeout):
            lens.initialize()
        assert time.monotonic() - t0 < 3.0           # the 0.5 s move timeout, not the move's end
    finally:
        lens.close()


def test_socket_connection_dropped(emulator):
    lens = EF232Lens(emulator.socket_url, calibration=CAL, timeout_s=TIMEOUT)
    lens.connect()
    try:
        emulator.drop_client()
        time.sleep(0.1)
        with pytest.raises((DeviceConnectionError, DeviceTimeout)):
            lens.position()
    finally:
        lens.close()


def test_nothing_listening_is_connection_error():
    lens = EF232Lens("socket://127.0.0.1:1", timeout_s=TIMEOUT)
    with pytest.raises(DeviceConnectionError):
        lens.connect()


def test_line_noise_without_cr_is_answered_err1(emulator):
    import serial

    port = serial.serial_for_url(emulator.socket_url, timeout=TIMEOUT)
    try:
        port.write(b"x" * 300)
        assert port.read_until(b"\r") == b"ERR1\r"
    finally:
        port.close()
    lens = EF232Lens(emulator.socket_url, calibration=CAL, timeout_s=TIMEOUT)
    lens.connect()                           # the emulator is still in a clean state
    lens.close()


@pytest.mark.parametrize("transport", ["pty", "socket"])
@pytest.mark.parametrize("noise", [b"\xe9", b"fa1\xff00", b"\x00\x01sn", "f\u00e4".encode()])
def test_a_non_ascii_byte_in_verbose_mode_is_err1_and_the_emulator_keeps_serving(emulator, transport, noise):
    """Before, the echo of a non-ASCII byte could not be encoded: the serving thread died
    with the port still open, and nothing answered again."""
    import serial

    url = emulator.pty_path if transport == "pty" else emulator.socket_url
    port = serial.serial_for_url(url, timeout=1.0)
    try:
        port.write(b"rm1,0\r")
        assert port.read_until(b"OK\r") == b"rm1,0\rOK\r"
        port.write(noise + b"\r")
        echo = noise.decode("ascii", "replace").replace("\ufffd", "?")
        echo = "".join(c if " " <= c <= "~" else "?" for c in echo).encode()
        assert port.read_until(b"ERR1\r") == echo + b"\rERR1\r"
        port.write(b"sn\r")
        assert port.read_until(b"10342\r") == b"sn\rOK\r10342\r"
    finally:
        port.close()
    assert emulator.alive and emulator.failure is None
    lens = EF232Lens(url, calibration=CAL, timeout_s=TIMEOUT, move_timeout_s=1.0, learn_timeout_s=1.0)
    lens.connect()
    try:
        lens.initialize()
        assert lens.set_focus(700) == 700
    finally:
        lens.close()


def test_a_serving_thread_that_dies_is_recorded(emulator):
    """Whatever kills the loop (here a failing flush) is kept in ``failure``; ``alive`` turns
    False, which `viper sim up` watches (tests/system/test_sim_cli.py)."""
    def broken():
        raise RuntimeError("flush failed")

    assert emulator.alive
    emulator._flush_due = broken
    emulator.drop_client()                    # wakes the loop
    deadline = time.monotonic() + 5.0
    while emulator.alive and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not emulator.alive
    assert "RuntimeError('flush failed')" in emulator.failure
