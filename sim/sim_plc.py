"""In-process PLC backend ``sim``: a signal table with the cell's register map, driven by
the PLC program of the verdict handshake (``PartFeeder``, sim/plc_program.py).

``SimPlc`` steps the program on every read and write. The program, its faults and the
verdict invariant live in sim/plc_program.py and are re-exported here (``FAULTS``,
``PartFeeder``, ``PartResult``, ``SignalStore``, ``verdict_violations``).
"""
from __future__ import annotations

import threading

from drivers.cell_config import SignalSpec
from drivers.errors import DeviceConnectionError, DeviceTimeout
from drivers.modbus_plc import check_signal_value

from sim.plc_program import FAULTS, PartFeeder, PartResult, SignalStore, verdict_violations

__all__ = ["FAULTS", "PartFeeder", "PartResult", "SignalStore", "SignalTable", "SimPlc", "verdict_violations"]


class SignalTable:
    """Named signal values with the register map's types and ranges (PLC side: any write)."""

    def __init__(self, signals: dict[str, SignalSpec]):
        self.signals = dict(signals)
        self._values: dict[str, int | bool] = {n: (False if s.boolean else 0) for n, s in signals.items()}

    def get(self, name: str) -> int | bool:
        return self._values[name]

    def set(self, name: str, value: int | bool) -> None:
        s = self.signals[name]
        v = check_signal_value(s, value)
        self._values[name] = bool(v) if s.boolean else v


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

    def read_many(self, signals) -> dict[str, int | bool]:
        """One consistent read: every value from the same instant (one feeder step)."""
        names = list(dict.fromkeys(signals))
        for n in names:
            self.spec(n)
        with self._lock:
            self._check()
            self.pump()
            return {n: self.table.get(n) for n in names}

    def pump(self) -> None:
        """Let the feeder advance (done on every read/write)."""
        if self.feeder is not None:
            self.feeder.step(self.table)
