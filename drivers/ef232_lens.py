"""Birger EF-232 (Canon EF lens controller) over pyserial, verbose mode.

Wire format (docs/drivers.md, shared protocols notes): ASCII commands ending in
``\\r``; in verbose mode (``rm1,0``) the controller echoes the command, answers
``OK`` and then the command's result lines, or ``ERRn`` (in place of ``OK`` for
a command it cannot parse, or as a result line for one that failed). Replies end
in ``\\r`` and sometimes ``\\r\\n``; ``Lens Connected.`` / ``Lens Disconnected.`` may
arrive unsolicited at any time and are tracked, not treated as replies.

The driver is a thin class over an injected transport (anything with
``write(bytes)``, ``read_until(b"\\r") -> bytes``, a settable ``timeout``,
``reset_input_buffer()`` and ``close()``); by default ``serial.serial_for_url`` on
a device path or a ``socket://host:port`` URL. No I/O happens in ``__init__``.
"""
from __future__ import annotations

import re
import threading
import time
from typing import Callable, Protocol

from common.lens_table import LensRangeError, LensTable

from .errors import (DeviceConnectionError, DeviceFault, DeviceTimeout, ProtocolError,
                     SetpointOutOfRange)
from .protocols import LensPosition

# EF-232 error codes (controller manual); anything else is reported by number.
EF232_ERRORS = {
    1: "unrecognised command",
    2: "lens is in manual focus mode",
    3: "no lens connected",
    4: "distance-stop error",
    5: "aperture not initialised",
    9: "invalid parameter",
    24: "invalid focus range (relearn with 'la')",
    25: "distance stops not supported by this lens",
}
UNSOLICITED = {"Lens Connected.": True, "Lens Disconnected.": False}

_RE_ERR = re.compile(r"^ERR(\d+)$")
_RE_FOCUS_DONE = re.compile(r"^DONE(-?\d+),([01])$")
_RE_AP_DONE = re.compile(r"^DONE(-?\d+),f(\d+(?:\.\d+)?)$")
_RE_AP_POS = re.compile(r"^(-?\d+),f(\d+(?:\.\d+)?)$")
_RE_INT = re.compile(r"^-?\d+$")


class SerialTransport(Protocol):
    timeout: float | None

    def write(self, data: bytes) -> int | None: ...
    def read_until(self, expected: bytes = b"\n", size: int | None = None) -> bytes: ...
    def reset_input_buffer(self) -> None: ...
    def close(self) -> None: ...


def parse_f_number(text: str) -> float:
    """EF-232 f-number field: ``f56`` is f/5.6 (tenths, as in ``id`` -> ``400mm,f28``);
    a field with a decimal point (``f5.6``) is taken literally."""
    return float(text) if "." in text else int(text) / 10.0


def open_serial(port: str, baudrate: int, timeout_s: float) -> SerialTransport:
    """Open a device path or URL (``socket://host:port``) as 115200 8N1, no flow control."""
    import serial  # pyserial 3.5

    try:
        return serial.serial_for_url(port, baudrate=baudrate, bytesize=serial.EIGHTBITS,
                                     parity=serial.PARITY_NONE, stopbits=serial.STOPBITS_ONE,
                                     timeout=timeout_s, write_timeout=timeout_s,
                                     xonxoff=False, rtscts=False, dsrdtr=False)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise DeviceConnectionError(f"cannot open {port}: {exc}", device="lens") from None


class EF232Lens:
    """Lens backend ``ef232``. Implements ``drivers.protocols.Lens``.

    ``focus_tolerance_counts``: a focus read-back further than this from the
    set-point is a fault (the EF-232 lands on the count for absolute moves).
    """

    def __init__(self, port: str | None = None, *, calibration: LensTable | None = None,
                 baudrate: int = 115200, timeout_s: float = 1.0, move_timeout_s: float = 15.0,
                 learn_timeout_s: float = 60.0, focus_tolerance_counts: int = 0,
                 transport: SerialTransport | None = None,
                 transport_factory: Callable[[], SerialTransport] | None = None,
                 name: str = "lens"):
        if port is None and transport is None and transport_factory is None:
            raise ValueError("EF232Lens needs a port, a transport or a transport_factory")
        self.name = name
        self.port = port
        self.calibration = calibration
        self.baudrate = baudrate
        self.timeout_s = timeout_s
        self.move_timeout_s = move_timeout_s
        self.learn_timeout_s = learn_timeout_s
        self.focus_tolerance_counts = focus_tolerance_counts
        self._transport_factory = transport_factory
        self._given_transport = transport
        self._t: SerialTransport | None = None
        self._lock = threading.RLock()
        self._resync = False
        self.lens_present: bool | None = None
        self.info: dict[str, str] = {}
        self.focus_range: int | None = None     # learned: counts from near stop (0) to infinity
        self._focus: int | None = None
        self._aperture: tuple[int, float] | None = None

    # ------------------------------------------------------------------ lifecycle
    @property
    def connected(self) -> bool:
        return self._t is not None

    @property
    def initialized(self) -> bool:
        return self.focus_range is not None

    def connect(self) -> None:
        """Open the port, switch to verbose mode, read serial number and versions."""
        with self._lock:
            if self._t is not None:
                return
            if self._given_transport is not None:
                self._t = self._given_transport
            elif self._transport_factory is not None:
                self._t = self._transport_factory()
            else:
                assert self.port is not None            # __init__: a port, a transport or a factory
                self._t = open_serial(self.port, self.baudrate, self.timeout_s)
            try:
                self._set_verbose()
                self.info["serial"] = self._query("sn")
                self.info["lens_firmware"] = self._query("lv")
                self.info["hardware"] = self._query("hv")
            except BaseException:
                self._drop()
                raise

    def close(self) -> None:
        with self._lock:
            self._drop()

    def _drop(self) -> None:
        t, self._t = self._t, None
        if t is not None:
            try:
                t.close()
            except Exception:   # closing a dead port must not mask the original error
                pass

    # ------------------------------------------------------------------ start-up
    def initialize(self) -> None:
        """Start-up sequence: ``id``, ``in`` (aperture), ``pa``, ``mz``, ``sf0``, ``la``, ``mi``.

        The count reached at ``mi`` (infinity stop, after zeroing the counter at the
        near stop) is the learned focus range; set-points outside [0, range] are
        refused. A calibration table reaching beyond the learned range is a fault.
        """
        with self._lock:
            self._require_connected()
            self.info["lens_id"] = self._query("id")
            self._expect_exact("in", "DONE", self.move_timeout_s)
            self._aperture = self._parse_ap(self._query("pa"), _RE_AP_POS, "pa")
            near, _ = self._focus_move("mz", self.move_timeout_s)
            self._exchange("sf0", 0, self.timeout_s)
            self._expect_exact("la", "DONE:LA", self.learn_timeout_s)
            far, _ = self._focus_move("mi", self.move_timeout_s)
            if far <= 0:
                raise DeviceFault(f"learned focus range is {far} counts (near stop at 0)",
                                  device=self.name, code=24)
            self.focus_range = far
            self._focus = far
            if self.calibration is not None and self.calibration.focus_count_range[1] > far:
                self.focus_range = None
                raise DeviceFault(
                    f"calibration table reaches {self.calibration.focus_count_range[1]} counts but "
                    f"the lens's learned focus range is {far}: recalibrate this lens",
                    device=self.name, code="calibration")

    # ------------------------------------------------------------------ moves
    def set_focus(self, counts: int) -> int:
        """Absolute focus move to ``counts``; verified by ``pf``; returns the read-back."""
        counts = self._check_focus(counts)
        with self._lock:
            self._require_connected()
            reached, stop = self._focus_move(f"fa{counts}", self.move_timeout_s)
            pos = self._read_focus()
            if abs(pos - counts) > self.focus_tolerance_counts:
                raise DeviceFault(f"focus read back {pos} counts after a move to {counts} "
                                  f"(reply said {reached})", device=self.name, code="readback")
            if stop and self.focus_range is not None and 0 < counts < self.focus_range:
                raise DeviceFault(f"focus move to {counts} hit a stop inside the learned range "
                                  f"[0, {self.focus_range}]: relearn", device=self.name, code=4)
            return pos

    def set_focus_distance(self, distance_mm: float) -> int:
        """Focus at ``distance_mm`` through the calibration table; returns counts read back."""
        if self.calibration is None:
            raise DeviceFault("no calibration table: cannot focus by distance", device=self.name,
                              code="calibration")
        try:
            counts = self.calibration.counts_from_distance(distance_mm)
        except LensRangeError as exc:
            raise SetpointOutOfRange(str(exc), device=self.name) from exc
        return self.set_focus(int(round(counts)))

    def set_aperture(self, f_number: float | None = None, step: int | None = None) -> LensPosition:
        """Absolute aperture move by f-number (through the table) or by step; verified by ``pa``."""
        step = self._check_aperture(f_number, step)
        with self._lock:
            self._require_connected()
            self._require_initialized()
            self._parse_ap(self._exchange(f"ma{step}", 1, self.move_timeout_s)[0], _RE_AP_DONE, "ma")
            pos, fnum = self._parse_ap(self._query("pa"), _RE_AP_POS, "pa")
            self._aperture = (pos, fnum)
            if pos != step:
                raise DeviceFault(f"aperture read back step {pos} after a move to {step}",
                                  device=self.name, code="readback")
            return LensPosition(self._focus if self._focus is not None else -1, pos, fnum)

    def position(self) -> LensPosition:
        with self._lock:
            self._require_connected()
            focus = self._read_focus()
            pos, fnum = self._parse_ap(self._query("pa"), _RE_AP_POS, "pa")
            self._aperture = (pos, fnum)
            return LensPosition(focus, pos, fnum)

    def stop(self) -> None:
        """Nothing to stop: EF-232 moves are short and reply when the motor has stopped."""

    # ------------------------------------------------------------------ checks
    def _check_focus(self, counts) -> int:
        if isinstance(counts, bool) or not float(counts).is_integer():
            raise SetpointOutOfRange(f"focus counts must be an integer, got {counts!r}", device=self.name)
        counts = int(counts)
        if self.focus_range is None:
            raise DeviceFault("focus range not learned: call initialize() first", device=self.name,
                              code="not_initialized")
        if not 0 <= counts <= self.focus_range:
            raise SetpointOutOfRange(f"focus {counts} counts outside the learned range "
                                     f"[0, {self.focus_range}]", device=self.name)
        return counts

    def _check_aperture(self, f_number, step) -> int:
        if (f_number is None) == (step is None):
            raise ValueError("set_aperture takes exactly one of f_number or step")
        cal = self.calibration
        if f_number is not None:
            if cal is None:
                raise DeviceFault("no calibration table: cannot set an f-number", device=self.name,
                                  code="calibration")
            try:
                return int(round(cal.step_from_f_number(f_number)))
            except LensRangeError as exc:
                raise SetpointOutOfRange(str(exc), device=self.name) from exc
        if isinstance(step, bool) or not float(step).is_integer():
            raise SetpointOutOfRange(f"aperture step must be an integer, got {step!r}", device=self.name)
        step = int(step)
        lo, hi = cal.aperture_step_range if cal is not None else (0, None)
        if step < lo or (hi is not None and step > hi):
            raise SetpointOutOfRange(f"aperture step {step} outside the lens range [{lo}, {hi}]",
                                     device=self.name)
        return step

    def _require_connected(self) -> SerialTransport:
        t = self._t
        if t is None:
            raise DeviceConnectionError("not connected (call connect())", device=self.name)
        return t

    def _require_initialized(self) -> None:
        if self.focus_range is None:
            raise DeviceFault("lens not initialised: call initialize() first", device=self.name,
                              code="not_initialized")

    # ------------------------------------------------------------------ exchanges
    def _set_verbose(self) -> None:
        """``rm1,0``; the controller may have been terse, so accept an echo or not."""
        self._require_connected().reset_input_buffer()
        self._write("rm1,0")
        deadline = time.monotonic() + self.timeout_s
        line = self._readline(deadline)
        if line == "rm1,0":
            line = self._readline(deadline)
        self._raise_if_err(line, "rm1,0")
        if line != "OK":
            raise ProtocolError(f"'rm1,0' answered {line!r}, expected 'OK'", device=self.name)

    def _query(self, cmd: str) -> str:
        return self._exchange(cmd, 1, self.timeout_s)[0]

    def _expect_exact(self, cmd: str, reply: str, timeout: float) -> None:
        line = self._exchange(cmd, 1, timeout)[0]
        if line != reply:
            raise ProtocolError(f"{cmd!r} answered {line!r}, expected {reply!r}", device=self.name)

    def _focus_move(self, cmd: str, timeout: float) -> tuple[int, bool]:
        line = self._exchange(cmd, 1, timeout)[0]
        m = _RE_FOCUS_DONE.match(line)
        if not m:
            raise ProtocolError(f"{cmd!r} answered {line!r}, expected 'DONE<n>,<0|1>'", device=self.name)
        self._focus = int(m.group(1))
        return self._focus, m.group(2) == "1"

    def _read_focus(self) -> int:
        line = self._query("pf")
        if not _RE_INT.match(line):
            raise ProtocolError(f"'pf' answered {line!r}, expected an integer", device=self.name)
        self._focus = int(line)
        return self._focus

    def _parse_ap(self, line: str, pattern: re.Pattern, cmd: str) -> tuple[int, float]:
        m = pattern.match(line)
        if not m:
            raise ProtocolError(f"{cmd!r} answered {line!r}, expected '<step>,f<fnum>'", device=self.name)
        return int(m.group(1)), parse_f_number(m.group(2))

    def _exchange(self, cmd: str, n_results: int, timeout: float) -> list[str]:
        """Send ``cmd``; check the echo and ``OK``; return ``n_results`` result lines."""
        if self._resync:
            self._require_connected().reset_input_buffer()
            self._resync = False
        self._write(cmd)
        line = self._readline(time.monotonic() + self.timeout_s)
        self._raise_if_err(line, cmd)
        if line != cmd:
            self._resync = True
            raise ProtocolError(f"expected the echo {cmd!r}, got {line!r}", device=self.name)
        line = self._readline(time.monotonic() + self.timeout_s)
        self._raise_if_err(line, cmd)
        if line != "OK":
            self._resync = True
            raise ProtocolError(f"{cmd!r}: expected 'OK' after the echo, got {line!r}", device=self.name)
        out = []
        deadline = time.monotonic() + timeout
        for _ in range(n_results):
            line = self._readline(deadline)
            self._raise_if_err(line, cmd)
            out.append(line)
        return out

    def _raise_if_err(self, line: str, cmd: str) -> None:
        m = _RE_ERR.match(line)
        if m:
            code = int(m.group(1))
            if code == 3:
                self.lens_present = False
            what = EF232_ERRORS.get(code, "controller error")
            raise DeviceFault(f"{cmd!r} failed: {what}", device=self.name, code=code)

    def _write(self, cmd: str) -> None:
        t = self._require_connected()
        try:
            t.write(cmd.encode("ascii") + b"\r")
        except Exception as exc:
            raise self._io_error(exc, f"writing {cmd!r}") from None

    def _readline(self, deadline: float) -> str:
        """One reply line (unsolicited notices skipped), before ``deadline``."""
        t = self._require_connected()
        while True:
            buf = b""
            while not buf.endswith(b"\r"):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    self._resync = True
                    got = f" (partial {buf!r})" if buf.strip() else ""
                    raise DeviceTimeout(f"no reply within the timeout{got}", device=self.name)
                try:
                    t.timeout = remaining
                    chunk = t.read_until(b"\r")
                except Exception as exc:
                    raise self._io_error(exc, "reading") from None
                buf += chunk
            try:
                text = buf.decode("ascii")
            except UnicodeDecodeError:
                self._resync = True
                raise ProtocolError(f"garbled reply {buf!r}", device=self.name) from None
            text = text.strip("\r\n")
            if not text:
                continue
            if not text.isprintable():
                self._resync = True
                raise ProtocolError(f"garbled reply {buf!r}", device=self.name)
            if text in UNSOLICITED:
                self.lens_present = UNSOLICITED[text]
                continue
            return text

    def _io_error(self, exc: Exception, what: str) -> Exception:
        import serial

        if isinstance(exc, serial.SerialTimeoutException):
            return DeviceTimeout(f"{what}: write timed out", device=self.name)
        if isinstance(exc, (serial.SerialException, OSError)):
            self._drop()
            return DeviceConnectionError(f"{what}: {exc}", device=self.name)
        raise exc
