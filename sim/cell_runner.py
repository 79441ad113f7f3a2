"""Start a cell's wire-level emulators (``viper sim up``) and check every driver (``viper sim check``).

``EmulatedCell(cell_config)`` starts, for each device whose backend is a real
driver, the emulator it talks to:

- robot ``ur_rtde``: ``python -m sim.ur_emulator --host <robot.host>`` as a
  subprocess (ur_rtde's constructors hold the GIL, so never in-process), with the
  cell's ``robot_error``; ready when it prints ``READY``;
- lens ``ef232``: ``EF232Emulator`` on a pty and, for ``socket://`` ports, on that TCP
  port;
- PLC ``modbus``: ``ModbusPlcServer`` on ``plc.host:plc.port`` with the part feeder
  of ``plc.sim.feeder``;
- camera: there is no camera wire protocol to emulate; ``sim`` runs in-process.

``check_cell(cell_config)`` builds the cell with the factory, connects each device
and reports its state, one row per device.
"""
from __future__ import annotations

import importlib.util
import os
import selectors
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from urllib.parse import urlparse

from drivers.cell_config import CellConfig
from drivers.errors import ConfigError, DeviceError

UR_READY_TIMEOUT_S = 20.0


@dataclass
class Row:
    device: str
    backend: str
    address: str
    status: str
    detail: str


def format_table(rows: list[Row], header=("device", "backend", "address", "status", "detail")) -> str:
    cells = [list(header)] + [[r.device, r.backend, r.address, r.status, r.detail] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(header) - 1)]
    lines = []
    for k, c in enumerate(cells):
        lines.append("  ".join(c[i].ljust(widths[i]) for i in range(len(widths))) + "  " + c[-1])
        if k == 0:
            lines.append("  ".join("-" * w for w in widths) + "  " + "-" * max(6, len(c[-1])))
    return "\n".join(lines)


class EmulatedCell:
    """The emulators of one cell. ``start()`` returns a table row per device."""

    def __init__(self, cell: CellConfig, *, robot: bool = True, parts: int | None = None,
                 feeder_fault: str | None = None, python: str = sys.executable):
        self.cell = cell
        self.want_robot = robot
        self.parts = parts
        self.feeder_fault = feeder_fault
        self.python = python
        self.ur_process: subprocess.Popen | None = None
        self._ur_drain: threading.Thread | None = None
        self.ur_output: list[str] = []
        self.lens_emulator = None
        self.plc_server = None
        self.rows: list[Row] = []

    def __enter__(self) -> "EmulatedCell":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self) -> list[Row]:
        try:
            self.rows = [self._start_robot(), self._start_lens(), self._start_camera(), self._start_plc()]
        except BaseException:
            self.stop()
            raise
        return self.rows

    # ------------------------------------------------------------------ robot
    def _start_robot(self) -> Row:
        r = self.cell.robot
        if r.backend != "ur_rtde":
            return Row("robot", r.backend, "in-process", "-", "simulated in the controller process")
        if not self.want_robot:
            return Row("robot", r.backend, r.host, "SKIPPED", "UR emulator not started (--no-robot)")
        if importlib.util.find_spec("sim.ur_emulator") is None:
            return Row("robot", r.backend, r.host, "MISSING", "sim.ur_emulator is not available")
        err = self.cell.robot_error or {}
        cmd = [self.python, "-m", "sim.ur_emulator", "--host", r.host,
               "--translation-sd", str(err.get("translation_sd_mm", 0.0)),
               "--rotation-sd", str(err.get("rotation_sd_rad", 0.0)),
               "--seed", str(err.get("seed", 0))]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.ur_process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                           stdin=subprocess.DEVNULL, text=True, env=env)
        line = self._wait_ready(self.ur_process, UR_READY_TIMEOUT_S)
        self._ur_drain = threading.Thread(target=self._drain, name="ur-emulator-output", daemon=True)
        self._ur_drain.start()
        return Row("robot", r.backend, r.host, "UP", line.replace("READY ", ""))

    def _wait_ready(self, proc: subprocess.Popen, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        try:
            while True:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise RuntimeError(f"UR emulator not ready within {timeout:g} s: "
                                       + " | ".join(self.ur_output[-5:]))
                if not sel.select(remaining):
                    continue
                line = proc.stdout.readline()
                if not line:
                    proc.wait(5)
                    raise RuntimeError(f"UR emulator exited (code {proc.returncode}): "
                                       + " | ".join(self.ur_output[-5:]))
                line = line.rstrip("\n")
                self.ur_output.append(line)
                if line.startswith("READY"):
                    return line
        finally:
            sel.close()

    def _drain(self) -> None:
        for line in self.ur_process.stdout:
            self.ur_output.append(line.rstrip("\n"))
            del self.ur_output[:-200]

    # ------------------------------------------------------------------ lens
    def _start_lens(self) -> Row:
        c = self.cell.lens
        if c.backend != "ef232":
            return Row("lens", c.backend, "in-process", "-", "EF-232 state machine in the controller process")
        from .ef232_emulator import EF232Emulator
        from .sim_lens import EF232Controller

        host = port = None
        if c.port.startswith("socket://"):
            u = urlparse(c.port)
            host, port = u.hostname, u.port
        emu = EF232Emulator(EF232Controller.from_lens_config(c), tcp_host=host or "127.0.0.1",
                            tcp_port=port)
        try:
            emu.start()
        except OSError as exc:
            raise OSError(f"lens emulator cannot bind {host}:{port}: {exc.strerror or exc}") from None
        self.lens_emulator = emu
        addr = emu.socket_url or emu.pty_path
        note = f"pty {emu.pty_path}"
        if port is None:
            note += f" (lens.port is {c.port}: point it at the pty to use the emulator)"
        return Row("lens", c.backend, addr, "UP", note)

    def _start_camera(self) -> Row:
        c = self.cell.camera
        if c.backend == "sim":
            return Row("camera", "sim", "in-process", "-", "test pattern until a renderer is plugged in")
        return Row("camera", c.backend, str(c.source), "-", "no emulator: the source is used directly")

    # ------------------------------------------------------------------ plc
    def _start_plc(self) -> Row:
        c = self.cell.plc
        if c.backend != "modbus":
            return Row("plc", c.backend, "in-process", "-", "signal table + part feeder in-process")
        from .modbus_plc_server import ModbusPlcServer
        from .sim_plc import PartFeeder

        feeder_cfg = dict(c.sim.get("feeder", {}))
        if self.parts is not None:
            feeder_cfg["parts"] = self.parts
        feeder = PartFeeder.from_config(feeder_cfg, fault=self.feeder_fault)
        n_parts = len(feeder.part_ids)
        srv = ModbusPlcServer(c.signals, host=c.host, port=c.port, device_id=c.device_id, feeder=feeder)
        srv.start()
        self.plc_server = srv
        return Row("plc", c.backend, f"{srv.host}:{srv.port}", "UP",
                   f"device {c.device_id}, feeding {n_parts} parts")

    # ------------------------------------------------------------------ stop
    def stop(self) -> None:
        if self.plc_server is not None:
            self.plc_server.stop()
            self.plc_server = None
        if self.lens_emulator is not None:
            self.lens_emulator.stop()
            self.lens_emulator = None
        p, self.ur_process = self.ur_process, None
        if p is not None:
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(5)
            if self._ur_drain is not None:
                self._ur_drain.join(5)
                self._ur_drain = None
            p.stdout.close()


# ---------------------------------------------------------------------- check
def _address(cell: CellConfig, device: str) -> str:
    if device == "robot":
        return cell.robot.host or "in-process"
    if device == "lens":
        return cell.lens.port or "in-process"
    if device == "camera":
        return str(cell.camera.source) if cell.camera.source is not None else "in-process"
    return f"{cell.plc.host}:{cell.plc.port}" if cell.plc.backend == "modbus" else "in-process"


def _describe(device: str, dev, initialize_lens: bool) -> str:
    if device == "robot":
        s = dev.state()
        p = dev.pose()
        return (f"mode {s.mode}, protective stop {'YES' if s.protective_stop else 'no'}, "
                f"e-stop {'YES' if s.emergency_stop else 'no'}, tcp ({p[0, 3]:.1f}, {p[1, 3]:.1f}, "
                f"{p[2, 3]:.1f}) mm")
    if device == "lens":
        info = dict(getattr(dev, "info", {}))
        if initialize_lens:
            dev.initialize()
            pos = dev.position()
            return (f"serial {info.get('serial', '?')}, focus range {dev.focus_range} counts, "
                    f"focus {pos.focus_counts}, aperture step {pos.aperture_step} (f/{pos.f_number:g})")
        return (f"serial {info.get('serial', '?')}, lens fw {info.get('lens_firmware', '?')}, "
                f"hw {info.get('hardware', '?')} (not initialised: --initialize-lens)")
    if device == "camera":
        f = dev.capture()
        return (f"frame {f.image.shape[1]}x{f.image.shape[0]} {f.image.dtype}, mean {f.image.mean():.1f} DN, "
                f"exposure {f.exposure_us:g} us")
    values = dev.read_all()
    return " ".join(f"{k}={int(v)}" for k, v in values.items())


def check_cell(cell: CellConfig, *, initialize_lens: bool = False, render=None) -> list[Row]:
    """Connect every driver of ``cell``, report its state, close it. Never raises a DeviceError."""
    from drivers.factory import build_camera, build_lens, build_plc, build_robot

    builders = {"robot": build_robot, "lens": build_lens,
                "camera": lambda c: build_camera(c, render), "plc": build_plc}
    backends = {"robot": cell.robot.backend, "lens": cell.lens.backend, "camera": cell.camera.backend,
                "plc": cell.plc.backend}
    rows = []
    for device, build in builders.items():
        addr = _address(cell, device)
        dev = None
        try:
            dev = build(cell)
            dev.connect()
            detail = _describe(device, dev, initialize_lens)
            rows.append(Row(device, backends[device], addr, "OK", detail))
        except (DeviceError, ConfigError) as exc:
            rows.append(Row(device, backends[device], addr, "FAIL", f"{type(exc).__name__}: {exc}"))
        finally:
            if dev is not None:
                try:
                    dev.close()
                except DeviceError:
                    pass
    return rows
