"""Round-trip latency of the real drivers against their emulators on this machine.

Prints, per link: median and 95th percentile of one exchange (lens: ``position()``
= 2 commands ``pf`` + ``pa``; PLC: one ``read``), and the lens start-up sequence.
"""
from __future__ import annotations

import logging
import statistics
import time

from drivers.cell_config import load_cell_config
from drivers.ef232_lens import EF232Lens
from drivers.modbus_plc import ModbusPlc
from sim.ef232_emulator import EF232Emulator
from sim.modbus_plc_server import ModbusPlcServer
from sim.sim_lens import EF232Controller, SimLens
from sim.sim_plc import SimPlc

N = 300


def stats(samples):
    s = sorted(samples)
    return statistics.median(s) * 1e3, s[int(0.95 * (len(s) - 1))] * 1e3


def timed(fn, n=N):
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def main() -> None:
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    cell = load_cell_config("config/cells/hil.yaml")
    rows = []
    ctl = EF232Controller.from_lens_config(cell.lens, move_s_per_1000_counts=0.0, learn_s=0.0)
    with EF232Emulator(ctl) as emu:
        for label, url in (("lens ef232 over pty", emu.pty_path), ("lens ef232 over socket://", emu.socket_url)):
            lens = EF232Lens(url, calibration=cell.lens.calibration, timeout_s=1.0)
            lens.connect()
            t0 = time.perf_counter()
            lens.initialize()
            init_ms = (time.perf_counter() - t0) * 1e3
            rows.append((label + " position()", *stats(timed(lens.position))))
            rows.append((label + " initialize() (no motor time)", init_ms, init_ms))
            lens.close()
    sl = SimLens.from_lens_config(cell.lens)
    sl.connect(); sl.initialize()
    rows.append(("lens sim position()", *stats(timed(sl.position))))
    with ModbusPlcServer(cell.plc.signals, port=0) as srv:
        plc = ModbusPlc("127.0.0.1", srv.port, signals=cell.plc.signals, timeout_s=1.0)
        plc.connect()
        rows.append(("plc modbus read(part_id)", *stats(timed(lambda: plc.read("part_id")))))
        rows.append(("plc modbus write(result_code)", *stats(timed(lambda: plc.write("result_code", 5)))))
        plc.close()
    sp = SimPlc(cell.plc.signals); sp.connect()
    rows.append(("plc sim read(part_id)", *stats(timed(lambda: sp.read("part_id")))))
    print(f"{'link':52s} {'median ms':>10s} {'p95 ms':>8s}   (N={N})")
    for label, med, p95 in rows:
        print(f"{label:52s} {med:10.3f} {p95:8.3f}")


if __name__ == "__main__":
    main()
