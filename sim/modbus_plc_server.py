"""Modbus TCP PLC emulator (pymodbus 3.16.1 server) with the cell's register map.

Four separate tables (coils, discrete inputs, holding registers, input
registers), served by ``pymodbus.server.ModbusTcpServer`` with a ``SimDevice``.
Only the mapped addresses answer: a request that touches an address no signal of
the map holds gets Modbus exception 2 (illegal data address), in every table (the
pymodbus bit tables are padded to 16 bits; the padding does not answer). A
``PartFeeder`` (sim/sim_plc.py) runs in the server's event loop and plays the PLC
program of the verdict handshake on those registers: one scan every ``step_s`` and one
after every client write the server answered (as ``SimPlc`` steps on every request), so a
station output held for one request -- ``busy`` between the arm and the verdict of a part
that is not inspected again -- is seen by the program, however late the timer fires on a
loaded machine. Faults:
``drop_connections()`` (close every client link), ``hang(True)`` (accept requests
and never answer), ``exception_reply(code)`` (answer every request with Modbus
exception ``code``), and the PLC program's own faults (``sim.sim_plc.FAULTS``:
withdraw, no / slow / lost acknowledge, disconnect before / after the acknowledge,
duplicate trigger, restart reusing ids).
Inspection: ``writes()`` is the log of every client write the server answered,
``(monotonic time, signal name, value)`` in arrival order (what the PLC saw, for
tests: e.g. the heartbeat's toggles, or the verdict bits of one part).

Runnable as a process::

    python -m sim.modbus_plc_server --cell config/cells/hil.yaml [--parts N] [--fault FAULT]

and as a pytest fixture (``with ModbusPlcServer(signals) as srv: srv.port``); the
server runs in its own thread and event loop, and ``stop()`` joins it.
"""
from __future__ import annotations

import argparse
import asyncio
import logging
import signal
import sys
import threading
import time
from typing import TYPE_CHECKING, cast

from drivers.cell_config import SignalSpec
from drivers.modbus_plc import check_signal_value

from .sim_plc import FAULTS, PartFeeder

if TYPE_CHECKING:
    from pymodbus.datastore import ModbusServerContext
    from pymodbus.server import ModbusTcpServer

_FC_READ = {"coil": 1, "discrete_input": 2, "holding_register": 3, "input_register": 4}
_FC_WRITE = _FC_READ          # server-side access picks the table by a function code of it
_FC_CLIENT_WRITE = {5: "coil", 15: "coil", 6: "holding_register", 16: "holding_register"}
_FC_TABLE = {1: "coil", 5: "coil", 15: "coil", 2: "discrete_input", 3: "holding_register",
             6: "holding_register", 16: "holding_register", 22: "holding_register", 23: "holding_register",
             4: "input_register"}


class _MappedOnly:
    """The server's datastore, answering only the addresses the register map holds
    (anything else: ExcCodes.ILLEGAL_ADDRESS), for client and PLC-side access alike."""

    def __init__(self, inner, signals: dict[str, SignalSpec]):
        self.inner = inner
        self.mapped: dict[str, set[int]] = {t: set() for t in _FC_READ}
        for s in signals.values():
            self.mapped[s.table].update(range(s.address, s.address + s.width))

    def _ok(self, func_code: int, address: int, count: int) -> bool:
        table = _FC_TABLE.get(func_code)
        if table is None:
            return True                      # not a data-table request: pymodbus decides
        m = self.mapped[table]
        return count >= 1 and all(a in m for a in range(address, address + count))

    async def async_getValues(self, device_id, func_code, address, count=1):
        from pymodbus.constants import ExcCodes

        if not self._ok(func_code, address, count):
            return ExcCodes.ILLEGAL_ADDRESS
        return await self.inner.async_getValues(device_id, func_code, address, count)

    async def async_setValues(self, device_id, func_code, address, values):
        from pymodbus.constants import ExcCodes

        if not self._ok(func_code, address, len(values)):
            return ExcCodes.ILLEGAL_ADDRESS
        return await self.inner.async_setValues(device_id, func_code, address, values)

    def __getattr__(self, name):
        return getattr(self.inner, name)


class _Snapshot:
    """A sync signal store over values read from the server (for the feeder step)."""

    def __init__(self, values: dict):
        self.values = dict(values)
        self.changed: dict = {}

    def get(self, name):
        return self.values[name]

    def set(self, name, value):
        self.values[name] = value
        self.changed[name] = value


class ModbusPlcServer:
    def __init__(self, signals: dict[str, SignalSpec], *, host: str = "127.0.0.1", port: int = 0,
                 device_id: int = 1, feeder: PartFeeder | None = None, step_s: float = 0.005):
        self.signals = dict(signals)
        self.host = host
        self.port = port
        self.device_id = device_id
        self.feeder = feeder
        if feeder is not None and feeder.disconnect_hook is None:
            feeder.disconnect_hook = self._drop_connections_in_loop
        self.step_s = step_s
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: ModbusTcpServer | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._hang = False
        self._exc_code: int | None = None
        self._release: asyncio.Event | None = None
        self._stopping: asyncio.Event | None = None
        self._wake: asyncio.Event | None = None          # a client write: scan now
        self._writes: list[tuple[float, str, int | bool]] = []
        self._writes_lock = threading.Lock()

    # ------------------------------------------------------------------ lifecycle
    @property
    def address(self) -> tuple[str, int]:
        return self.host, self.port

    def start(self) -> "ModbusPlcServer":
        if self._thread is not None:
            return self
        self._thread = threading.Thread(target=self._run, name="modbus-plc-server", daemon=True)
        self._thread.start()
        if not self._ready.wait(10.0):
            raise RuntimeError("Modbus server did not start within 10 s")
        if self._error is not None:
            self._thread.join(5.0)
            self._thread = None
            raise self._error
        return self

    def stop(self) -> None:
        if self._thread is None:
            return
        if self._loop is not None and self._stopping is not None:
            try:
                self._loop.call_soon_threadsafe(self._stop_in_loop)
            except RuntimeError:            # the loop has ended already (its thread is joined below)
                pass
        self._thread.join(10.0)
        self._thread = None

    def _stop_in_loop(self) -> None:
        assert self._stopping is not None
        self._stopping.set()
        if self._wake is not None:
            self._wake.set()                # the scan loop waits on it: end now, not at its timer

    def __enter__(self) -> "ModbusPlcServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------ faults
    def hang(self, on: bool = True) -> None:
        """Keep accepting requests but answer none (``on``) / answer again."""
        self._hang = on
        if not on and self._loop is not None:
            self._loop.call_soon_threadsafe(self._release_waiters)

    def exception_reply(self, code: int | None) -> None:
        """Answer every request with Modbus exception ``code`` (None: normal)."""
        self._exc_code = code

    def drop_connections(self) -> None:
        self._call(self._drop_async())

    # ------------------------------------------------------------------ inspection
    def writes(self, signal: str | None = None) -> list[tuple[float, str, int | bool]]:
        """Client writes answered so far: (time.monotonic(), signal, value), oldest first;
        only those of ``signal`` if given."""
        with self._writes_lock:
            return [w for w in self._writes if signal is None or w[1] == signal]

    def _log_write(self, function_code: int, address: int, values) -> None:
        table = _FC_CLIENT_WRITE.get(function_code)
        if table is None or not values:
            return
        now = time.monotonic()
        end = address + len(values)
        out = []
        for s in self.signals.values():
            if s.table == table and address <= s.address and s.address + s.width <= end:
                v = values[s.address - address: s.address - address + s.width]
                if s.boolean:
                    out.append((s.address, s.name, bool(v[0])))
                else:
                    out.append((s.address, s.name, v[0] if s.width == 1 else (v[0] << 16) | v[1]))
        with self._writes_lock:
            self._writes.extend((now, name, value) for _, name, value in sorted(out))

    # ------------------------------------------------------------------ PLC-side access
    def get(self, name: str):
        return self._call(self._get(name))

    def set(self, name: str, value) -> None:
        self._call(self._set(name, value))

    def _call(self, coro, timeout: float = 5.0):
        if self._loop is None:
            raise RuntimeError("server not started")
        return asyncio.run_coroutine_threadsafe(coro, self._loop).result(timeout)

    def _srv(self) -> ModbusTcpServer:
        if self._server is None:
            raise RuntimeError("server not started")
        return self._server

    async def _get(self, name: str):
        s = self.signals[name]
        vals = await self._srv().async_getValues(self.device_id, _FC_READ[s.table], s.address, s.width)
        if s.boolean:
            return bool(vals[0])
        return vals[0] if s.width == 1 else (vals[0] << 16) | vals[1]

    async def _set(self, name: str, value) -> None:
        s = self.signals[name]
        v = check_signal_value(s, value)
        values: list[bool] | list[int]
        if s.is_bit:
            values = [bool(v)]
        elif s.width == 1:
            values = [v]
        else:
            values = [(v >> 16) & 0xFFFF, v & 0xFFFF]
        await self._srv().async_setValues(self.device_id, _FC_WRITE[s.table], s.address, values)

    async def _drop_async(self) -> None:
        self._drop_connections_in_loop()

    def _drop_connections_in_loop(self) -> None:
        for conn in list(self._srv().active_connections.values()):
            conn.close()

    def _release_waiters(self) -> None:
        if self._release is not None:
            self._release.set()
            self._release = asyncio.Event()

    # ------------------------------------------------------------------ loop
    def _build_device(self):
        from pymodbus.simulator import DataType, SimData, SimDevice

        sizes = {t: 1 for t in _FC_READ}
        for s in self.signals.values():
            sizes[s.table] = max(sizes[s.table], s.address + s.width)

        def block(table):
            bits = table in ("coil", "discrete_input")
            return [SimData(0, count=sizes[table], values=False if bits else 0,
                            datatype=DataType.BITS if bits else DataType.REGISTERS)]

        return SimDevice(id=self.device_id, simdata=(block("coil"), block("discrete_input"),
                                                     block("holding_register"), block("input_register")),
                         action=self._action)

    async def _action(self, function_code, start_address, address, count, registers, set_values):
        from pymodbus.constants import ExcCodes

        if self._hang and self._release is not None:
            await self._release.wait()
        if self._exc_code is not None:
            return ExcCodes(self._exc_code)
        if set_values is not None:
            self._log_write(function_code, address, set_values)
            if self._wake is not None and function_code in _FC_CLIENT_WRITE:
                self._wake.set()         # the PLC program scans once the client's write is in its memory
        return None

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:   # reported to start(); the thread must not die silently
            self._error = exc
            if self._ready.is_set():
                logging.getLogger(__name__).exception("Modbus PLC emulator stopped on an error")
            self._ready.set()

    async def _main(self) -> None:
        from pymodbus.server import ModbusTcpServer

        self._loop = asyncio.get_running_loop()
        self._release = asyncio.Event()
        stopping = self._stopping = asyncio.Event()
        wake = self._wake = asyncio.Event()
        server = self._server = ModbusTcpServer(self._build_device(), address=(self.host, self.port))
        # _MappedOnly is a duck-typed proxy of the context (the two coroutines the server calls)
        server.context = cast("ModbusServerContext", _MappedOnly(server.context, self.signals))
        try:
            await server.serve_forever(background=True)
        except RuntimeError as exc:
            raise OSError(f"cannot listen on {self.host}:{self.port}") from exc
        listener = cast(asyncio.Server, server.transport)      # a listening server's transport
        self.port = listener.sockets[0].getsockname()[1]
        self._ready.set()
        try:
            while not stopping.is_set():
                wake.clear()                 # a write from here on scans again
                if self.feeder is not None:
                    snap = _Snapshot({n: await self._get(n) for n in self.signals})
                    self.feeder.step(snap, time.monotonic())
                    for name, value in snap.changed.items():
                        await self._set(name, value)
                try:
                    await asyncio.wait_for(wake.wait(), self.step_s)
                except asyncio.TimeoutError:
                    pass
        finally:
            self._release.set()
            self._drop_connections_in_loop()
            await server.shutdown()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim.modbus_plc_server",
                                description="Modbus TCP PLC emulator with the cell's register map")
    p.add_argument("--cell", required=True, help="cell config (plc.signals, plc.host, plc.port)")
    p.add_argument("--host", default=None)
    p.add_argument("--port", type=int, default=None)
    p.add_argument("--parts", type=int, default=None, help="number of parts to feed (default plc.sim.feeder)")
    p.add_argument("--fault", choices=FAULTS, default=None, help="a PLC fault for every part (sim/sim_plc.py)")
    args = p.parse_args(argv)
    from drivers.cell_config import load_cell_config
    from drivers.errors import ConfigError

    try:
        cell = load_cell_config(args.cell)
    except ConfigError as exc:
        print(f"modbus_plc_server: {exc}", file=sys.stderr)
        return 2
    feeder_cfg = dict(cell.plc.sim.get("feeder", {}))
    if args.parts is not None:
        feeder_cfg["parts"] = args.parts
    feeder = PartFeeder.from_config(feeder_cfg, fault=args.fault)
    n_parts = len(feeder.part_ids)
    logging.getLogger("pymodbus").setLevel(logging.ERROR)
    srv = ModbusPlcServer(cell.plc.signals, host=args.host or cell.plc.host or "127.0.0.1",
                          port=args.port if args.port is not None else cell.plc.port,
                          device_id=cell.plc.device_id, feeder=feeder)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        srv.start()
    except OSError as exc:
        print(f"modbus_plc_server: {exc}", file=sys.stderr)
        return 1
    print(f"modbus plc: {srv.host}:{srv.port} device {srv.device_id}, "
          f"{n_parts} parts to feed", flush=True)
    reported = 0
    try:
        while not stop.wait(0.2):
            while reported < len(feeder.results):
                r = feeder.results[reported]
                reported += 1
                iid = f" inspection {r.inspection_id}" if r.latched else ""
                print(f"part {r.part_id}: {r.verdict} code {r.result_code}{iid} {r.note}".rstrip(), flush=True)
    finally:
        srv.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
