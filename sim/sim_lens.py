"""The EF-232 controller as a state machine, and the in-process sim lens built on it.

``EF232Controller`` answers command lines exactly as the wire emulator
(sim/ef232_emulator.py) sends them: verbose mode echoes the command, then ``OK``
and result lines, or ``ERRn``. It keeps the physical focus motor position, the
focus counter (``sf`` re-zeroes it), the learned range, the aperture step, lens
presence and manual-focus switch, and it takes injected faults (error codes, no
reply, garbled reply, lens removed).

``SimLens`` (backend ``sim``) is the real ``EF232Lens`` driver over an in-memory
transport to that state machine: everything above the bytes is the production
code, and moves are instant.
"""
from __future__ import annotations

import collections
import re
import threading
import time
from dataclasses import dataclass

import numpy as np

from common.lens_table import LensTable, log_linear
from drivers.ef232_lens import EF232Lens

GARBLED = b"\xfe\x81#!\xff\r"
_PRINTABLE = re.compile(r"[ -~]*")


@dataclass
class _Fault:
    kind: str                 # "error" | "no_reply" | "garbled"
    command: str | None       # command prefix (e.g. "fa"), None = any
    count: int
    code: int = 0


@dataclass(frozen=True)
class Chunk:
    """Bytes to send ``delay_s`` after the command arrived."""
    delay_s: float
    data: bytes


class EF232Controller:
    """EF-232 state machine. ``handle(line) -> list[Chunk]`` (thread-safe)."""

    LENS_COMMANDS = ("id", "in", "mo", "mc", "mn", "ma", "pa", "la", "mz", "mi", "mf", "fa",
                     "pf", "fp", "sf")

    def __init__(self, *, focus_range_counts: int = 1600, aperture_max_step: int = 80,
                 f_number_table: list | None = None, lens_id: str = "100mm,f28",
                 serial: str = "10342", move_s_per_1000_counts: float = 0.0, learn_s: float = 0.0,
                 crlf_results: bool = False):
        self.focus_range_counts = int(focus_range_counts)
        self.aperture_max_step = int(aperture_max_step)
        rows = f_number_table or [[0, 2.8], [self.aperture_max_step, 32.0]]
        self._ap_steps = np.array([r[0] for r in rows], float)
        self._ap_f = np.array([r[1] for r in rows], float)
        self.lens_id = lens_id
        self.serial = serial
        self.move_s_per_1000_counts = move_s_per_1000_counts
        self.learn_s = learn_s
        self.crlf_results = crlf_results
        self.verbose = False
        self.lens_present = True
        self.manual_focus = False
        self.aperture_initialized = False
        self.aperture_step = 0
        self.focus_phys = self.focus_range_counts // 2      # motor position, 0 = near stop
        self.counter_offset = 0                              # counter = phys - offset
        self.range_learned = False
        self._faults: list[_Fault] = []
        self._lock = threading.Lock()
        self.log: collections.deque[str] = collections.deque(maxlen=200)
        self.unsolicited: collections.deque[bytes] = collections.deque()

    @classmethod
    def from_lens_config(cls, lens_cfg, **overrides) -> "EF232Controller":
        """Build from a ``drivers.cell_config.LensConfig`` (its ``sim`` section and table)."""
        cal: LensTable = lens_cfg.calibration
        sim = dict(lens_cfg.sim)
        kw = dict(
            focus_range_counts=sim.get("focus_range_counts", cal.focus_count_range[1]),
            aperture_max_step=sim.get("aperture_max_step", cal.aperture_step_range[1]),
            f_number_table=cal.as_tables()["aperture"],
            lens_id=sim.get("lens_id", "100mm,f28"), serial=sim.get("serial", "10342"),
            move_s_per_1000_counts=sim.get("move_s_per_1000_counts", 0.0),
            learn_s=sim.get("learn_s", 0.0))
        kw.update(overrides)
        return cls(**kw)

    # ------------------------------------------------------------------ faults
    def inject_error(self, code: int, command: str | None = None, count: int = 1) -> None:
        """The next ``count`` matching commands answer ``ERR<code>``."""
        with self._lock:
            self._faults.append(_Fault("error", command, count, code))

    def inject_no_reply(self, command: str | None = None, count: int = 1) -> None:
        with self._lock:
            self._faults.append(_Fault("no_reply", command, count))

    def inject_garbled(self, command: str | None = None, count: int = 1) -> None:
        with self._lock:
            self._faults.append(_Fault("garbled", command, count))

    def clear_faults(self) -> None:
        with self._lock:
            self._faults.clear()

    def remove_lens(self) -> None:
        with self._lock:
            self.lens_present = False
            self.aperture_initialized = False
            self.range_learned = False
            self.unsolicited.append(b"Lens Disconnected.\r")

    def insert_lens(self) -> None:
        with self._lock:
            self.lens_present = True
            self.unsolicited.append(b"Lens Connected.\r")

    def _take_fault(self, cmd: str) -> _Fault | None:
        for f in self._faults:
            if f.command is None or cmd.startswith(f.command):
                f.count -= 1
                if f.count <= 0:
                    self._faults.remove(f)
                return f
        return None

    # ------------------------------------------------------------------ helpers
    @property
    def focus_counter(self) -> int:
        return self.focus_phys - self.counter_offset

    def f_number(self, step: int | None = None) -> float:
        """The f-number at an aperture step: log-linear between table rows (the steps are
        equal fractions of a stop), the rule of common/lens_table.py."""
        s = self.aperture_step if step is None else step
        return float(log_linear(s, self._ap_steps, self._ap_f))

    def _fnum_field(self, step: int | None = None) -> str:
        return f"f{int(round(self.f_number(step) * 10))}"

    def _move_focus_phys(self, target_phys: int) -> tuple[float, bool]:
        clipped = min(max(target_phys, 0), self.focus_range_counts)
        hit = clipped != target_phys or clipped in (0, self.focus_range_counts)
        dt = abs(clipped - self.focus_phys) / 1000.0 * self.move_s_per_1000_counts
        self.focus_phys = clipped
        return dt, hit

    # ------------------------------------------------------------------ commands
    def handle(self, line: str) -> list[Chunk]:
        """Answer one command line (without its ``\\r``).

        A line with a byte that is not printable ASCII (noise, a wrong baud rate; it
        arrives here as U+FFFD or a control character) is an unrecognised command:
        ``ERR1``, echoed in verbose mode with each such character as ``?``. Replies are
        always ASCII."""
        if not _PRINTABLE.fullmatch(line):
            line = "".join(ch if " " <= ch <= "~" else "?" for ch in line)
            with self._lock:
                self.log.append(line)
                pre = [line] if self.verbose else []
                return [Chunk(0.0, self._encode(pre + ["ERR1"]))]
        with self._lock:
            self.log.append(line)
            fault = self._take_fault(line)
            if fault is not None and fault.kind == "no_reply":
                return []
            if fault is not None and fault.kind == "garbled":
                return [Chunk(0.0, GARBLED)]
            pre = [line] if self.verbose or line.startswith("rm") else []
            try:
                if fault is not None and fault.kind == "error":
                    raise _Err(fault.code)
                delay, results = self._execute(line)
            except _Err as e:
                # unrecognised/unparsable -> ERR instead of OK; execution errors after OK
                tail = [f"ERR{e.code}"] if e.code in (1,) else (["OK"] if self.verbose else []) + [f"ERR{e.code}"]
                return [Chunk(0.0, self._encode(pre + tail))]
            head = pre + (["OK"] if self.verbose else [])
            out = [Chunk(0.0, self._encode(head))] if head else []
            if results:
                out.append(Chunk(delay, self._encode(results, self.crlf_results)))
            return out

    @staticmethod
    def _encode(lines: list[str], crlf: bool = False) -> bytes:
        end = "\r\n" if crlf else "\r"
        return "".join(s + end for s in lines).encode("ascii", "replace")

    def _execute(self, line: str) -> tuple[float, list[str]]:
        m = re.fullmatch(r"([a-z]{2})(.*)", line)
        if not m:
            raise _Err(1)
        cmd, arg = m.groups()
        if cmd == "rm":
            mm = re.fullmatch(r"([01]),([01])", arg)
            if not mm:
                raise _Err(9)
            self.verbose = mm.group(1) == "1"
            return 0.0, []
        simple = {"sn": self.serial, "lv": "EF232 lens v1.3 emul", "hv": "HW 1.0 emul",
                  "lp": "1" if self.lens_present else "0"}
        if cmd in simple:
            if arg:
                raise _Err(9)
            return 0.0, [simple[cmd]]
        if cmd not in self.LENS_COMMANDS:
            raise _Err(1)
        if not self.lens_present:
            raise _Err(3)
        if cmd == "id":
            return 0.0, [self.lens_id]
        if cmd == "in":
            self.aperture_initialized = True
            self.aperture_step = 0
            return 0.0, ["DONE"]
        if cmd in ("mo", "mc", "mn", "ma", "pa"):
            if not self.aperture_initialized:
                raise _Err(5)
            if cmd == "pa":
                return 0.0, [f"{self.aperture_step},{self._fnum_field()}"]
            if cmd == "mo":
                self.aperture_step = 0
            elif cmd == "mc":
                self.aperture_step = self.aperture_max_step
            else:
                n = _int_arg(arg, signed=cmd == "mn")
                target = self.aperture_step + n if cmd == "mn" else n
                if not 0 <= target <= self.aperture_max_step:
                    raise _Err(9)
                self.aperture_step = target
            return 0.0, [f"DONE{self.aperture_step},{self._fnum_field()}"]
        if cmd == "pf":
            return 0.0, [str(self.focus_counter)]
        if cmd == "fp":
            lo, hi = -self.counter_offset, self.focus_range_counts - self.counter_offset
            return 0.0, [f"fmin:{lo}  fmax:{hi}  current:{self.focus_counter}"]
        if cmd == "sf":
            n = _int_arg(arg, signed=True)
            self.counter_offset = self.focus_phys - n
            return 0.0, []
        if cmd == "la":
            if self.manual_focus:
                raise _Err(2)
            self.range_learned = True
            return self.learn_s, ["DONE:LA"]
        # focus moves
        if self.manual_focus:
            raise _Err(2)
        if cmd == "mz":
            dt, hit = self._move_focus_phys(0)
        elif cmd == "mi":
            dt, hit = self._move_focus_phys(self.focus_range_counts)
        elif cmd == "mf":
            dt, hit = self._move_focus_phys(self.focus_phys + _int_arg(arg, signed=True))
        else:  # fa
            dt, hit = self._move_focus_phys(_int_arg(arg, signed=True) + self.counter_offset)
        return dt, [f"DONE{self.focus_counter},{int(hit)}"]


class _Err(Exception):
    def __init__(self, code: int):
        super().__init__(code)
        self.code = code


def _int_arg(arg: str, *, signed: bool) -> int:
    if not re.fullmatch(r"[+-]?\d+" if signed else r"\d+", arg or ""):
        raise _Err(9)
    return int(arg)


class LoopbackTransport:
    """In-memory serial port to an ``EF232Controller`` (instant replies).

    With nothing to read, ``read_until`` waits ``timeout`` seconds and returns
    b'' — what a real port does — so a missing reply ends in the driver's timeout.
    """

    def __init__(self, controller: EF232Controller, timeout: float | None = 1.0):
        self.controller = controller
        self.timeout = timeout
        self._in = bytearray()
        self._out = bytearray()
        self.is_open = True

    def write(self, data: bytes) -> int:
        if not self.is_open:
            import serial
            raise serial.SerialException("port closed")
        self._in += data
        while b"\r" in self._in:
            line, _, rest = bytes(self._in).partition(b"\r")
            self._in = bytearray(rest)
            for chunk in self.controller.handle(line.decode("ascii", "replace").strip("\n")):
                self._out += chunk.data
        return len(data)

    def read_until(self, expected: bytes = b"\r", size: int | None = None) -> bytes:
        while self.controller.unsolicited:
            self._out += self.controller.unsolicited.popleft()
        i = self._out.find(expected)
        if i < 0:
            if self._out:
                data, self._out = bytes(self._out), bytearray()
                return data
            if self.timeout:
                time.sleep(min(self.timeout, 5.0))
            return b""
        data = bytes(self._out[: i + len(expected)])
        del self._out[: i + len(expected)]
        return data

    def reset_input_buffer(self) -> None:
        self._out.clear()

    def close(self) -> None:
        self.is_open = False


class SimLens(EF232Lens):
    """Lens backend ``sim``: the EF-232 driver over ``LoopbackTransport`` to a state machine.

    ``controller`` is exposed for fault injection (``sim_lens.controller.remove_lens()``).
    """

    def __init__(self, calibration: LensTable | None = None, *,
                 controller: EF232Controller | None = None, timeout_s: float = 0.2,
                 name: str = "lens", **controller_kw):
        if controller is None:
            if calibration is not None:
                controller_kw.setdefault("focus_range_counts", calibration.focus_count_range[1])
                controller_kw.setdefault("aperture_max_step", calibration.aperture_step_range[1])
                controller_kw.setdefault("f_number_table", calibration.as_tables()["aperture"])
            controller = EF232Controller(**controller_kw)
        self.controller = controller
        super().__init__(calibration=calibration, timeout_s=timeout_s, move_timeout_s=timeout_s,
                         learn_timeout_s=timeout_s,
                         transport_factory=lambda: LoopbackTransport(controller, timeout_s),
                         name=name)

    @classmethod
    def from_lens_config(cls, lens_cfg, name: str = "lens") -> "SimLens":
        return cls(lens_cfg.calibration, controller=EF232Controller.from_lens_config(lens_cfg),
                   timeout_s=min(lens_cfg.timeout_s, 0.5), name=name)
