"""PLC over Modbus TCP (pymodbus 3.16.1, pinned), read/write by signal name.

The register map comes from the cell config (``plc.signals``: name -> table,
address, width), so the sequencer never sees addresses. pymodbus reports
failures two ways, both mapped here to ``drivers.errors``:

- exceptions for I/O: ``ConnectionException`` -> DeviceConnectionError,
  ``ModbusIOException`` (no answer in time) -> DeviceTimeout, other
  ``ModbusException`` -> ProtocolError;
- ``isError()`` replies (a Modbus exception response) -> DeviceFault with the
  Modbus exception code (2 illegal data address, 6 device busy, ...).

32-bit values (``width: 2``) are two registers, high word first.

``read_many(names)`` is one consistent read of several signals: signals that sit
next to each other in one table come in ONE request (the shipped cells put every
PLC-owned handshake signal in one block of input registers for this); names that
need more than one request are read round after round until two rounds in a row
agree (at most ``MAX_ROUNDS``), so a value cannot come from before a PLC scan and
another from after it.

Thread safe: the pymodbus sync client is not, so one lock serialises every
request/reply (``_call``) and ``connect()``/``close()``. The controller's heartbeat
thread (controller/sequencer/heartbeat.py) shares the driver with the engine this way.
"""
from __future__ import annotations

import numbers
import threading
from typing import TYPE_CHECKING

from .cell_config import SignalSpec
from .errors import DeviceConnectionError, DeviceFault, DeviceTimeout, ProtocolError, SetpointOutOfRange

if TYPE_CHECKING:
    from pymodbus.client import ModbusTcpClient

MODBUS_EXCEPTIONS = {
    1: "illegal function", 2: "illegal data address", 3: "illegal data value",
    4: "server device failure", 5: "acknowledge", 6: "server device busy",
    8: "memory parity error", 10: "gateway path unavailable",
    11: "gateway target device failed to respond",
}


class ModbusPlc:
    """PLC backend ``modbus``. Implements ``drivers.protocols.Plc``."""

    def __init__(self, host: str, port: int = 502, *, signals: dict[str, SignalSpec],
                 device_id: int = 1, timeout_s: float = 1.0, retries: int = 0, name: str = "plc"):
        self.name = name
        self.host = host
        self.port = port
        self.signals = dict(signals)
        self.device_id = device_id
        self.timeout_s = timeout_s
        self.retries = retries
        self._client: ModbusTcpClient | None = None
        self._lock = threading.Lock()

    @property
    def connected(self) -> bool:
        return self._client is not None and self._client.connected

    def connect(self) -> None:
        from pymodbus.client import ModbusTcpClient

        with self._lock:
            if self._client is not None and self._client.connected:
                return
            if self._client is not None:
                self._client.close()
            client = ModbusTcpClient(self.host, port=self.port, timeout=self.timeout_s,
                                     retries=self.retries, reconnect_delay=0, reconnect_delay_max=0)
            try:
                ok = client.connect()
            except Exception as exc:  # pymodbus raises on some resolver failures
                client.close()
                raise DeviceConnectionError(f"cannot connect to {self.host}:{self.port}: {exc}",
                                            device=self.name) from None
            if not ok:
                client.close()
                raise DeviceConnectionError(f"cannot connect to {self.host}:{self.port}",
                                            device=self.name)
            self._client = client

    def close(self) -> None:
        with self._lock:
            c, self._client = self._client, None
            if c is not None:
                c.close()

    # ------------------------------------------------------------------ signals
    def spec(self, signal: str) -> SignalSpec:
        try:
            return self.signals[signal]
        except KeyError:
            raise KeyError(f"unknown PLC signal {signal!r} (known: {', '.join(sorted(self.signals))})") from None

    def read(self, signal: str) -> int | bool:
        s = self.spec(signal)
        fn = {"coil": "read_coils", "discrete_input": "read_discrete_inputs",
              "holding_register": "read_holding_registers",
              "input_register": "read_input_registers"}[s.table]
        rr = self._call(fn, s, s.address, count=s.width)
        if s.is_bit:
            if not rr.bits:
                raise ProtocolError(f"{signal}: reply carried no bits", device=self.name)
            return bool(rr.bits[0])
        regs = list(rr.registers)
        if len(regs) != s.width:
            raise ProtocolError(f"{signal}: expected {s.width} registers, got {len(regs)}", device=self.name)
        return self._value(s, regs, 0)

    def _value(self, s: SignalSpec, regs: list[int], i: int) -> int | bool:
        v = regs[i] if s.width == 1 else (regs[i] << 16) | regs[i + 1]
        if s.flag:
            if v not in (0, 1):
                raise ProtocolError(f"{s.name}: the flag register {s.table} {s.address} holds {v} "
                                    f"(0 or 1 allowed)", device=self.name)
            return bool(v)
        return v

    def write(self, signal: str, value: int | bool) -> None:
        s = self.spec(signal)
        if not s.writable:
            raise ValueError(f"PLC signal {signal!r} is a {s.table}: the station cannot write it")
        v = check_signal_value(s, value, device=self.name)
        if s.is_bit:
            self._call("write_coil", s, s.address, bool(v))
        elif s.width == 1:
            self._call("write_register", s, s.address, v)
        else:
            self._call("write_registers", s, s.address, [(v >> 16) & 0xFFFF, v & 0xFFFF])

    def read_all(self) -> dict[str, int | bool]:
        return {name: self.read(name) for name in self.signals}

    MAX_ROUNDS = 10

    def read_many(self, signals) -> dict[str, int | bool]:
        """One consistent read of ``signals`` -> {name: value} (see the module doc)."""
        names = list(dict.fromkeys(signals))
        runs = signal_runs([self.spec(n) for n in names], self.signals.values())
        prev = None
        for _ in range(self.MAX_ROUNDS):
            cur: dict[str, int | bool] = {}
            for run in runs:
                cur.update(self._read_run(run, names))
            cur = {n: cur[n] for n in names}
            if len(runs) == 1 or cur == prev:
                return cur
            prev = cur
        raise ProtocolError(f"no consistent read of {', '.join(signals)} in {self.MAX_ROUNDS} rounds: "
                            f"the values changed between the requests every time", device=self.name)

    def _read_run(self, run: list[SignalSpec], wanted) -> dict[str, int | bool]:
        first, last = run[0], run[-1]
        count = last.address + last.width - first.address
        fn = {"coil": "read_coils", "discrete_input": "read_discrete_inputs",
              "holding_register": "read_holding_registers",
              "input_register": "read_input_registers"}[first.table]
        names = ", ".join(s.name for s in run)
        rr = self._call(fn, first, first.address, count=count)
        out: dict[str, int | bool] = {}
        if first.is_bit:
            bits = list(rr.bits or [])
            if len(bits) < count:
                raise ProtocolError(f"{names}: expected {count} bits, got {len(bits)}", device=self.name)
            for s in run:
                if s.name in wanted:
                    out[s.name] = bool(bits[s.address - first.address])
            return out
        regs = list(rr.registers)
        if len(regs) != count:
            raise ProtocolError(f"{names}: expected {count} registers, got {len(regs)}", device=self.name)
        for s in run:
            if s.name in wanted:
                out[s.name] = self._value(s, regs, s.address - first.address)
        return out

    def _call(self, fn: str, s: SignalSpec, *args, **kw):
        from pymodbus.exceptions import ConnectionException, ModbusException, ModbusIOException

        with self._lock:
            if self._client is None:
                raise DeviceConnectionError("not connected (call connect())", device=self.name)
            try:
                rr = getattr(self._client, fn)(*args, device_id=self.device_id, **kw)
            except ConnectionException as exc:
                self._client.close()
                raise DeviceConnectionError(f"{s.name}: {exc}", device=self.name) from None
            except ModbusIOException as exc:
                raise DeviceTimeout(f"{s.name}: no answer within {self.timeout_s:g} s ({exc})",
                                    device=self.name) from None
            except ModbusException as exc:
                raise ProtocolError(f"{s.name}: {exc}", device=self.name) from None
            except OSError as exc:
                self._client.close()
                raise DeviceConnectionError(f"{s.name}: {exc}", device=self.name) from None
        if rr is None:
            raise DeviceTimeout(f"{s.name}: no answer", device=self.name)
        if rr.isError():
            code = getattr(rr, "exception_code", None)
            what = MODBUS_EXCEPTIONS.get(code, "exception reply") if isinstance(code, int) else "exception reply"
            raise DeviceFault(f"{s.name} ({s.table} {s.address}): {what}", device=self.name, code=code)
        return rr


def check_signal_value(s: SignalSpec, value, *, device: str = "plc") -> int:
    """Validate a value for signal ``s``; SetpointOutOfRange names value and limit."""
    if isinstance(value, bool):
        v = int(value)
    elif isinstance(value, numbers.Integral):
        v = int(value)
    else:
        raise SetpointOutOfRange(f"{s.name}: value {value!r} is not an integer or bool", device=device)
    if not 0 <= v <= s.max_value:
        raise SetpointOutOfRange(f"{s.name}: value {v} outside [0, {s.max_value}]", device=device)
    return v


MAX_SPAN = {"coil": 2000, "discrete_input": 2000, "holding_register": 125, "input_register": 125}


def signal_runs(specs, mapped=()) -> list[list[SignalSpec]]:
    """Group signals into runs one Modbus request can read: same table, each starting
    where the previous one ends -- bridging a gap with the ``mapped`` signals that fill
    it (so a request never spans an unmapped address), up to the Modbus request size."""
    wanted = {s.name for s in specs}
    pool = {s.name: s for s in mapped}
    pool.update({s.name: s for s in specs})
    by_table: dict[str, list[SignalSpec]] = {}
    for s in pool.values():
        by_table.setdefault(s.table, []).append(s)
    runs: list[list[SignalSpec]] = []
    for table in sorted(by_table):
        cur: list[SignalSpec] = []
        for s in sorted(by_table[table], key=lambda s: s.address):
            if cur and s.address == cur[-1].address + cur[-1].width and \
                    s.address + s.width - cur[0].address <= MAX_SPAN[table]:
                cur.append(s)
            else:
                if cur:
                    runs.append(cur)
                cur = [s]
        if cur:
            runs.append(cur)
    out = []
    for run in runs:                       # trim each run to its first..last wanted signal
        idx = [i for i, s in enumerate(run) if s.name in wanted]
        if idx:
            out.append(run[idx[0]:idx[-1] + 1])
    return out
