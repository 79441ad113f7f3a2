"""Round-trip latency of the real drivers against their emulators on this machine.

Prints, per link: median and 95th percentile of one exchange (lens: ``position()``
= 2 commands ``pf`` + ``pa``; PLC: one ``read``), and the lens start-up sequence; and for
the GenICam camera (drivers/genicam_camera.py, Aravis) against the GigE Vision emulator on
loopback (sim/gige_camera.py): software trigger to frame in hand, for a 5 MP Mono8 frame
(2448 x 2048) and a 0.25 MP one. That time includes the emulator's side (its fill hook
copying a cached test pattern into the frame, GVSP packetising) and the client's copy of the
frame into numpy, all on this machine's cores.
"""
from __future__ import annotations

import logging
import statistics
import time

from drivers.cell_config import load_cell_config
from drivers.ef232_lens import EF232Lens
from drivers.genicam_camera import GenicamCamera, GenicamSettings
from drivers.modbus_plc import ModbusPlc
from sim.ef232_emulator import EF232Emulator
from sim.gige_camera import GigECameraEmulator
from sim.modbus_plc_server import ModbusPlcServer
from sim.sim_lens import EF232Controller, SimLens
from sim.sim_plc import SimPlc

N = 300
N_FRAMES = 40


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


def camera_rows() -> list:
    """Trigger-to-frame over GigE Vision on loopback, 5 MP and 0.25 MP Mono8; the 5 MP frame also with
    8192-byte (jumbo) packets instead of the negotiated size."""
    rows = []
    emu = GigECameraEmulator("VIPER-BENCH", sensor_width=2448, sensor_height=2048).start()
    try:
        for w, h, packet_size in ((512, 480, None), (2448, 2048, None), (2448, 2048, 8192)):
            cam = GenicamCamera("VIPER-BENCH", GenicamSettings(w, h, packet_size=packet_size), exposure_us=10000.0,
                                capture_timeout_s=5.0)
            cam.connect()
            cam.capture()                                   # first frame: buffers and socket warm
            frames = [cam.capture() for _ in range(N_FRAMES)]
            packet = cam._cam.gv_get_packet_size()
            cam.close()
            lat = [f.meta["trigger_to_frame_s"] for f in frames]
            mb_s = w * h / 1e6 / statistics.median(lat)
            rows.append((f"camera genicam {w}x{h} Mono8 trigger->frame (N={N_FRAMES}, {packet} B packets, "
                         f"{mb_s:.0f} MB/s)", *stats(lat)))
    finally:
        emu.stop()
    return rows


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
    rows += camera_rows()
    print(f"{'link':52s} {'median ms':>10s} {'p95 ms':>8s}   (N={N} unless stated)")
    for label, med, p95 in rows:
        print(f"{label:52s} {med:10.3f} {p95:8.3f}")


if __name__ == "__main__":
    main()
