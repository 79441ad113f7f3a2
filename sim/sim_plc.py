"""In-process PLC: a signal table with the cell's register map, and the part feeder.

``PartFeeder`` plays the PLC side of the station handshake (docs/drivers.md) one
part after another: it sets ``part_id`` and ``part_present``, raises ``start``,
waits for ``result_valid``, reads ``pass``/``fail``/``result_code``, raises ``ack``,
waits for the station to drop ``result_valid``, then clears ``start``, ``ack`` and
``part_present``. No result within ``result_timeout_s`` means reject (fail safe).
It is a step function over a signal store, so the same logic drives the
in-process ``SimPlc`` (stepped on every read/write) and the Modbus server
(stepped by a task in the server's event loop).

Faults: ``fault="no_ack"`` (never acknowledges), ``fault="disconnect_before_ack"``
(calls ``disconnect_hook`` when the result arrives, then acknowledges).
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

from drivers.cell_config import SignalSpec
from drivers.errors import DeviceConnectionError, DeviceTimeout
from drivers.modbus_plc import check_signal_value


class SignalStore(Protocol):
    def get(self, name: str) -> int | bool: ...
    def set(self, name: str, value: int | bool) -> None: ...


@dataclass
class PartResult:
    part_id: int
    verdict: str                 # "pass" | "fail" | "no_result"
    result_code: int | None
    acknowledged: bool
    t_start: float
    t_end: float
    note: str = ""


@dataclass
class PartFeeder:
    part_ids: list[int]
    result_timeout_s: float = 30.0
    ack_timeout_s: float = 5.0
    interval_s: float = 0.1                      # gap between parts (start low)
    fault: str | None = None                     # None | "no_ack" | "disconnect_before_ack"
    disconnect_hook: Callable[[], None] | None = None
    results: list[PartResult] = field(default_factory=list)

    def __post_init__(self):
        if self.fault not in (None, "no_ack", "disconnect_before_ack"):
            raise ValueError(f"unknown feeder fault {self.fault!r}")
        self.part_ids = list(self.part_ids)
        self._state = "idle"
        self._t = None
        self._current: int | None = None
        self._pending: PartResult | None = None
        self._lock = threading.Lock()

    @classmethod
    def from_config(cls, feeder_cfg: dict, **kw) -> "PartFeeder":
        n = int(feeder_cfg.get("parts", 0))
        first = int(feeder_cfg.get("first_part_id", 1001))
        return cls(list(range(first, first + n)),
                   result_timeout_s=float(feeder_cfg.get("result_timeout_s", 30.0)),
                   ack_timeout_s=float(feeder_cfg.get("ack_timeout_s", 5.0)),
                   interval_s=float(feeder_cfg.get("interval_s", 0.1)), **kw)

    @property
    def done(self) -> bool:
        return self._state == "idle" and not self.part_ids

    @property
    def state(self) -> str:
        return self._state

    def step(self, sig: SignalStore, now: float | None = None) -> None:
        """Advance the handshake by reading/writing ``sig`` (call it often)."""
        now = time.monotonic() if now is None else now
        with self._lock:
            self._step(sig, now)

    def _step(self, sig: SignalStore, now: float) -> None:
        if self._state == "idle":
            if not self.part_ids or (self._t is not None and now - self._t < self.interval_s):
                return
            self._current = self.part_ids.pop(0)
            sig.set("part_id", self._current)
            sig.set("part_present", True)
            sig.set("ack", False)
            sig.set("start", True)
            self._state, self._t = "wait_result", now
        elif self._state == "wait_result":
            if sig.get("result_valid"):
                passed, failed = bool(sig.get("pass")), bool(sig.get("fail"))
                verdict = "pass" if passed and not failed else "fail"
                note = "" if passed != failed else "pass and fail both set or both clear: rejected"
                self._pending = PartResult(self._current, verdict, int(sig.get("result_code")), False,
                                           self._t, now, note)
                if self.fault == "disconnect_before_ack" and self.disconnect_hook is not None:
                    self.disconnect_hook()
                if self.fault == "no_ack":
                    self._state, self._t = "no_ack", now
                else:
                    sig.set("ack", True)
                    self._pending.acknowledged = True
                    self._state, self._t = "wait_clear", now
            elif now - self._t > self.result_timeout_s:
                self._finish(sig, now, PartResult(self._current, "no_result", None, False, self._t, now,
                                                  "no result in time: rejected (fail safe)"))
        elif self._state == "wait_clear":
            if not sig.get("result_valid") or now - self._t > self.ack_timeout_s:
                self._finish(sig, now, self._pending)
        elif self._state == "no_ack":
            if now - self._t > self.ack_timeout_s:
                self._finish(sig, now, self._pending)

    def _finish(self, sig: SignalStore, now: float, result: PartResult) -> None:
        sig.set("start", False)
        sig.set("ack", False)
        sig.set("part_present", False)
        result.t_end = now
        self.results.append(result)
        self._pending = None
        self._current = None
        self._state, self._t = "idle", now


class SignalTable:
    """Named signal values with the register map's types and ranges (PLC side: any write)."""

    def __init__(self, signals: dict[str, SignalSpec]):
        self.signals = dict(signals)
        self._values: dict[str, int | bool] = {n: (False if s.is_bit else 0) for n, s in signals.items()}

    def get(self, name: str) -> int | bool:
        return self._values[name]

    def set(self, name: str, value: int | bool) -> None:
        s = self.signals[name]
        v = check_signal_value(s, value)
        self._values[name] = bool(v) if s.is_bit else v


class SimPlc:
    """PLC backend ``sim``: same names, types, ranges and errors as ``ModbusPlc``."""

    def __init__(self, signals: dict[str, SignalSpec], *, feeder: PartFeeder | None = None,
                 name: str = "plc"):
        self.name = name
        self.signals = dict(signals)
        self.table = SignalTable(signals)
        self.feeder = feeder
        if feeder is not None and feeder.disconnect_hook is None:
            feeder.disconnect_hook = lambda: self.inject("disconnect")
        self._connected = False
        self._fault: str | None = None
        self._lock = threading.Lock()

    @classmethod
    def from_plc_config(cls, plc_cfg, name: str = "plc") -> "SimPlc":
        feeder_cfg = plc_cfg.sim.get("feeder")
        feeder = PartFeeder.from_config(feeder_cfg) if feeder_cfg else None
        return cls(plc_cfg.signals, feeder=feeder, name=name)

    @property
    def connected(self) -> bool:
        return self._connected

    def connect(self) -> None:
        self._connected = True

    def close(self) -> None:
        self._connected = False

    def inject(self, fault: str) -> None:
        """``disconnect`` (the link drops) or ``no_answer`` (the next call times out)."""
        if fault not in ("disconnect", "no_answer"):
            raise ValueError(f"unknown fault {fault!r}")
        self._fault = fault

    def _check(self) -> None:
        fault, self._fault = self._fault, None
        if fault == "disconnect":
            self._connected = False
            raise DeviceConnectionError("connection lost", device=self.name)
        if not self._connected:
            raise DeviceConnectionError("not connected (call connect())", device=self.name)
        if fault == "no_answer":
            raise DeviceTimeout("no answer", device=self.name)

    def spec(self, signal: str) -> SignalSpec:
        try:
            return self.signals[signal]
        except KeyError:
            raise KeyError(f"unknown PLC signal {signal!r} (known: {', '.join(sorted(self.signals))})") from None

    def read(self, signal: str) -> int | bool:
        self.spec(signal)
        with self._lock:
            self._check()
            self.pump()
            return self.table.get(signal)

    def write(self, signal: str, value: int | bool) -> None:
        s = self.spec(signal)
        if not s.writable:
            raise ValueError(f"PLC signal {signal!r} is a {s.table}: the station cannot write it")
        check_signal_value(s, value, device=self.name)
        with self._lock:
            self._check()
            self.table.set(signal, value)
            self.pump()

    def read_all(self) -> dict[str, int | bool]:
        return {name: self.read(name) for name in self.signals}

    def pump(self) -> None:
        """Let the feeder advance (done on every read/write)."""
        if self.feeder is not None:
            self.feeder.step(self.table)
