"""EF-232 driver against scripted exact exchanges (bytes written and bytes replied).

The scripted transport fails the test on an unexpected write, on a write while a
reply is still unread, and (at the end) on a left-over exchange or unread bytes.
"""
from __future__ import annotations

import pytest

from drivers.ef232_lens import EF232Lens
from drivers.errors import DeviceConnectionError, DeviceFault, DeviceTimeout, ProtocolError, SetpointOutOfRange
from common.lens_table import LensTable


class ScriptedTransport:
    """A serial port that plays a script of (expected write, reply) exchanges."""

    def __init__(self, script: list[tuple[bytes, bytes]]):
        self.script = list(script)
        self.pending = b""
        self.timeout = None
        self.closed = False
        self.resets = 0
        self.written: list[bytes] = []

    def write(self, data: bytes) -> int:
        # the LF of a CRLF ending stays in the port and is read before the next reply
        carry = self.pending if self.pending.strip(b"\n") == b"" else b""
        if self.pending and not carry:
            raise AssertionError(f"write {data!r} while reply {self.pending!r} is unread")
        if not self.script:
            raise AssertionError(f"unexpected write {data!r}: script is exhausted")
        expected, reply = self.script.pop(0)
        if data != expected:
            raise AssertionError(f"unexpected write {data!r}, script expects {expected!r}")
        self.written.append(data)
        self.pending = carry + reply
        return len(data)

    def read_until(self, expected: bytes = b"\r", size=None) -> bytes:
        i = self.pending.find(expected)
        if i < 0:
            data, self.pending = self.pending, b""
            return data        # what pyserial returns at its timeout (b'' if nothing)
        data, self.pending = self.pending[: i + 1], self.pending[i + 1:]
        return data

    def reset_input_buffer(self) -> None:
        self.resets += 1
        self.pending = b""

    def close(self) -> None:
        self.closed = True

    def assert_done(self) -> None:
        assert not self.script, f"left-over exchanges: {self.script!r}"
        assert not self.pending.strip(b"\n"), f"unread reply bytes: {self.pending!r}"


def x(cmd: str, *results: str, ok: bool = True) -> tuple[bytes, bytes]:
    """Exchange in verbose mode: echo, OK, result lines."""
    reply = cmd + "\r" + ("OK\r" if ok else "") + "".join(r + "\r" for r in results)
    return cmd.encode() + b"\r", reply.encode()


CONNECT = [x("rm1,0"), x("sn", "10342"), x("lv", "1.3"), x("hv", "2.0")]
INIT = [x("id", "100mm,f28"), x("in", "DONE"), x("pa", "0,f28"), x("mz", "DONE-1523,1"), x("sf0"),
        x("la", "DONE:LA"), x("mi", "DONE1600,1")]


@pytest.fixture
def cal():
    return LensTable.from_tables([[0, 300.0], [800, 600.0], [1600, 5000.0]],
                                       [[0, 2.8], [40, 8.0], [80, 32.0]])


def make(script, cal=None, **kw):
    t = ScriptedTransport(script)
    return EF232Lens(transport=t, calibration=cal, timeout_s=0.05, move_timeout_s=0.05,
                     learn_timeout_s=0.05, **kw), t


def test_no_io_in_constructor(cal):
    lens, t = make([], cal)
    assert t.written == [] and not lens.connected
    t.assert_done()


def test_connect_and_startup_sequence(cal):
    lens, t = make(CONNECT + INIT, cal)
    lens.connect()
    assert lens.info == {"serial": "10342", "lens_firmware": "1.3", "hardware": "2.0"}
    assert t.resets == 1            # stale input discarded before rm1,0
    lens.initialize()
    assert lens.focus_range == 1600
    assert lens.info["lens_id"] == "100mm,f28"
    assert [w.decode().strip() for w in t.written] == ["rm1,0", "sn", "lv", "hv", "id", "in", "pa",
                                                       "mz", "sf0", "la", "mi"]
    t.assert_done()


def test_rm_reply_without_echo_accepted():
    # a controller in terse mode answers the mode switch without an echo
    t = ScriptedTransport([(b"rm1,0\r", b"OK\r"), x("sn", "1"), x("lv", "1"), x("hv", "1")])
    lens = EF232Lens(transport=t, timeout_s=0.05)
    lens.connect()
    t.assert_done()


def test_focus_move_verified_by_readback(cal):
    lens, t = make(CONNECT + INIT + [x("fa700", "DONE700,0"), x("pf", "700")], cal)
    lens.connect(); lens.initialize()
    assert lens.set_focus(700) == 700
    t.assert_done()


def test_focus_readback_mismatch_is_a_fault(cal):
    lens, t = make(CONNECT + INIT + [x("fa700", "DONE700,0"), x("pf", "690")], cal)
    lens.connect(); lens.initialize()
    with pytest.raises(DeviceFault, match="read back 690"):
        lens.set_focus(700)
    t.assert_done()


def test_stop_hit_inside_range_is_a_fault(cal):
    lens, t = make(CONNECT + INIT + [x("fa700", "DONE650,1"), x("pf", "700")], cal)
    lens.connect(); lens.initialize()
    with pytest.raises(DeviceFault) as ei:
        lens.set_focus(700)
    assert ei.value.code == 4
    t.assert_done()


def test_focus_outside_learned_range_refused_without_io(cal):
    lens, t = make(CONNECT + INIT, cal)
    lens.connect(); lens.initialize()
    with pytest.raises(SetpointOutOfRange, match=r"1601 .*\[0, 1600\]"):
        lens.set_focus(1601)
    with pytest.raises(SetpointOutOfRange, match=r"-1 "):
        lens.set_focus(-1)
    t.assert_done()                  # nothing was sent


def test_focus_before_initialize_refused(cal):
    lens, t = make(CONNECT, cal)
    lens.connect()
    with pytest.raises(DeviceFault, match="initialize"):
        lens.set_focus(10)
    t.assert_done()


def test_aperture_by_f_number_through_table(cal):
    lens, t = make(CONNECT + INIT + [x("ma40", "DONE40,f80"), x("pa", "40,f80")], cal)
    lens.connect(); lens.initialize()
    pos = lens.set_aperture(f_number=8.0)
    assert (pos.aperture_step, pos.f_number, pos.focus_counts) == (40, 8.0, 1600)
    t.assert_done()


def test_aperture_beyond_lens_refused(cal):
    lens, t = make(CONNECT + INIT, cal)
    lens.connect(); lens.initialize()
    with pytest.raises(SetpointOutOfRange, match=r"f/2.8, f/32"):
        lens.set_aperture(f_number=1.4)
    with pytest.raises(SetpointOutOfRange, match=r"81 .*\[0, 80\]"):
        lens.set_aperture(step=81)
    t.assert_done()


def test_aperture_readback_mismatch(cal):
    lens, t = make(CONNECT + INIT + [x("ma40", "DONE40,f80"), x("pa", "39,f78")], cal)
    lens.connect(); lens.initialize()
    with pytest.raises(DeviceFault, match="step 39"):
        lens.set_aperture(step=40)
    t.assert_done()


@pytest.mark.parametrize("code", [2, 3, 4, 5, 9, 24, 25, 77])
def test_err_result_line_maps_to_fault_with_code(cal, code):
    lens, t = make(CONNECT + INIT + [x("fa10", f"ERR{code}")], cal)
    lens.connect(); lens.initialize()
    with pytest.raises(DeviceFault) as ei:
        lens.set_focus(10)
    assert ei.value.code == code and ei.value.device == "lens"
    t.assert_done()


def test_err_in_place_of_ok(cal):
    lens, t = make(CONNECT + [(b"id\r", b"id\rERR1\r")], cal)
    lens.connect()
    with pytest.raises(DeviceFault) as ei:
        lens.initialize()
    assert ei.value.code == 1
    t.assert_done()


def test_no_lens_marks_absent(cal):
    lens, t = make(CONNECT + [x("id", "ERR3")], cal)
    lens.connect()
    with pytest.raises(DeviceFault, match="no lens"):
        lens.initialize()
    assert lens.lens_present is False
    t.assert_done()


def test_unsolicited_notices_are_skipped_and_tracked(cal):
    lens, t = make(CONNECT + INIT + [(b"pf\r", b"Lens Disconnected.\rpf\rOK\r5\r"),
                                     (b"pa\r", b"pa\rOK\rLens Connected.\r0,f28\r")], cal)
    lens.connect(); lens.initialize()
    pos = lens.position()
    assert pos.focus_counts == 5 and lens.lens_present is True
    t.assert_done()


def test_crlf_line_endings(cal):
    lens, t = make(CONNECT + INIT + [(b"pf\r", b"pf\r\nOK\r\n12\r\n"), (b"pa\r", b"pa\r\nOK\r\n0,f28\r\n")], cal)
    lens.connect(); lens.initialize()
    assert lens.position().focus_counts == 12
    t.assert_done()


def test_timeout_is_device_timeout_and_resyncs(cal):
    lens, t = make(CONNECT + INIT + [(b"pf\r", b"pf\rOK\r"), x("pf", "3"), x("pa", "0,f28")], cal)
    lens.connect(); lens.initialize()
    resets = t.resets
    with pytest.raises(DeviceTimeout):
        lens.position()
    assert lens.position().focus_counts == 3
    assert t.resets == resets + 1     # late bytes of the timed-out exchange are discarded
    t.assert_done()


def test_partial_line_times_out(cal):
    lens, t = make(CONNECT + [(b"id\r", b"id\rOK\r100mm,f")], cal)
    lens.connect()
    with pytest.raises(DeviceTimeout, match="partial"):
        lens.initialize()
    t.assert_done()


@pytest.mark.parametrize("reply", [b"fa10\rOK\r\xfe\xff\r", b"fa10\rOK\rDONE10\r", b"fa10\rOK\rDONEx,0\r"])
def test_garbled_or_malformed_is_protocol_error(cal, reply):
    lens, t = make(CONNECT + INIT + [(b"fa10\r", reply)], cal)
    lens.connect(); lens.initialize()
    with pytest.raises(ProtocolError):
        lens.set_focus(10)
    t.assert_done()


def test_wrong_echo_is_protocol_error(cal):
    lens, t = make(CONNECT + [(b"id\r", b"ix\rOK\r100mm,f28\r")], cal)
    lens.connect()
    with pytest.raises(ProtocolError, match="echo"):
        lens.initialize()
    t.pending = b""          # the driver resyncs on the next command
    t.assert_done()


def test_calibration_beyond_learned_range_is_fault():
    cal = LensTable.from_tables([[0, 300.0], [2000, 5000.0]], [[0, 2.8], [80, 32.0]])
    lens, t = make(CONNECT + INIT, cal)
    lens.connect()
    with pytest.raises(DeviceFault, match="recalibrate"):
        lens.initialize()
    assert not lens.initialized
    t.assert_done()


def test_focus_by_distance(cal):
    lens, t = make(CONNECT + INIT + [x("fa533", "DONE533,0"), x("pf", "533")], cal)
    lens.connect(); lens.initialize()
    # counts linear in 1/D between (0, 300 mm) and (800, 600 mm):
    # 800 (1/300 - 1/450) / (1/300 - 1/600) = 533.3 -> 533 (linear in D would give 400)
    assert lens.set_focus_distance(450.0) == 533
    with pytest.raises(SetpointOutOfRange, match="6000"):
        lens.set_focus_distance(6000.0)
    t.assert_done()


def test_io_error_is_connection_error():
    import serial

    class Dead(ScriptedTransport):
        def write(self, data):
            raise serial.SerialException("device reports readiness to read but returned no data")

    t = Dead([])
    lens = EF232Lens(transport=t, timeout_s=0.05)
    with pytest.raises(DeviceConnectionError):
        lens.connect()
    assert not lens.connected


def test_not_connected_is_connection_error(cal):
    lens, t = make(CONNECT + INIT, cal)
    with pytest.raises(DeviceConnectionError):
        lens.position()


def test_open_nonexistent_port_is_connection_error():
    lens = EF232Lens("/dev/does-not-exist-ef232", timeout_s=0.05)
    with pytest.raises(DeviceConnectionError, match="does-not-exist"):
        lens.connect()
