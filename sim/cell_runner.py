"""Start a cell's wire-level emulators (``viper sim up``) and check every driver (``viper sim check``).

``EmulatedCell(cell_config)`` starts, for each device whose backend is a real
driver, the emulator it talks to:

- robot ``ur_rtde``: ``python -m sim.ur_emulator --host <robot.host>`` as a
  subprocess (ur_rtde's constructors hold the GIL, so never in-process), starting
  at the cell's ``home_pose``, with the cell's ``robot_error`` applied in the camera
  frame (``tcp_T_cam``) as in the sim cell; with the cell's ``collision:`` section it checks
  every commanded move against the cell's collision model (``--cell``, with the part mesh
  of ``part_mesh``: a contact is a protective stop; sim/ur_emulator_check.py); ready when it
  prints ``READY`` (within ``UR_READY_TIMEOUT_S``; a child that exits first is reported
  with its log);
- lens ``ef232``: ``EF232Emulator`` on a pty and, for ``socket://`` ports, on that TCP
  port;
- PLC ``modbus``: ``ModbusPlcServer`` on ``plc.host:plc.port`` with the part feeder
  of ``plc.sim.feeder``;
- camera ``genicam``: ``GigECameraEmulator`` (sim/gige_camera.py), a GigE Vision camera with
  the serial number ``camera.genicam.device`` on ``camera.sim.interface`` (default loopback),
  its sensor the cell's ``camera.intrinsics`` size (plus offsets), serving the test pattern;
  ``sim`` runs in-process (no wire protocol).

``EmulatedCell.failures()`` says which emulator has died since (the UR child
exited, the EF-232 or PLC serving thread ended), each with the tail of its log;
``EmulatedCell.watch(stop, duration)`` polls it until ``stop`` is set or the
duration ends (``viper sim up`` reports what it returns and exits 1).

``check_cell(cell_config)`` builds the cell with the factory, connects each device
and reports its state, one row per device.
"""
from __future__ import annotations

import collections
import importlib.util
import os
import select
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING
from urllib.parse import urlparse

from drivers.cell_config import CellConfig
from drivers.errors import ConfigError, DeviceError

if TYPE_CHECKING:
    from .ef232_emulator import EF232Emulator
    from .gige_camera import GigECameraEmulator
    from .gige_scene import SceneServer
    from .modbus_plc_server import ModbusPlcServer

UR_READY_TIMEOUT_S = 20.0
LOG_TAIL_LINES = 20


class ChildLog:
    """The output (stdout + stderr) of a child process, read by a thread with raw reads and a
    poll timeout, so neither a partial line nor a silent child blocks anyone; keeps the last
    ``keep`` lines and the first line starting with ``ready_prefix``."""

    def __init__(self, stream, keep: int = 200, ready_prefix: str = "READY", name: str = "child-log"):
        self._lines: collections.deque[str] = collections.deque(maxlen=keep)
        self._lock = threading.Lock()
        self.ready_prefix = ready_prefix
        self.ready_line: str | None = None
        self.ready = threading.Event()
        self.eof = threading.Event()
        self._fd = stream.fileno()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        buf = b""
        try:
            while not self._stop.is_set():
                r, _, _ = select.select([self._fd], [], [], 0.2)
                if not r:
                    continue
                try:
                    chunk = os.read(self._fd, 65536)
                except OSError:
                    chunk = b""
                if not chunk:
                    break
                *done, buf = (buf + chunk).split(b"\n")
                for raw in done:
                    self._add(raw)
            if buf:
                self._add(buf)
        finally:
            self.eof.set()

    def _add(self, raw: bytes) -> None:
        line = raw.decode("utf-8", "replace").rstrip("\r")
        with self._lock:
            self._lines.append(line)
        if self.ready_line is None and line.startswith(self.ready_prefix):
            self.ready_line = line
            self.ready.set()

    @property
    def lines(self) -> list[str]:
        with self._lock:
            return list(self._lines)

    def tail(self, n: int = LOG_TAIL_LINES) -> list[str]:
        return self.lines[-n:]

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        self._thread.join(timeout)


@dataclass
class Failure:
    """An emulator that stopped serving: which device, what happened, the tail of its log."""
    device: str
    message: str
    log: list[str]

    def __str__(self) -> str:
        text = f"{self.device}: {self.message}"
        if self.log:
            what = "line" if len(self.log) == 1 else f"{len(self.log)} lines"
            text += f"\n  last {what} of its log:\n" + "\n".join("  | " + ln for ln in self.log)
        return text


def _csv(values) -> str:
    return ",".join(repr(float(v)) for v in values)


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
                 feeder_fault: str | None = None, python: str = sys.executable, ur_args: tuple[str, ...] = (),
                 part_mesh: str | None = None):
        self.cell = cell
        self.part_mesh = part_mesh               # the part the UR emulator's motion check holds at base_T_part
        self._cell_copy: str | None = None       # the config handed to the UR emulator, when not cell.file
        self.ur_args = tuple(ur_args)            # more arguments of the UR emulator (e.g. --time-scale 0)
        self.want_robot = robot
        self.parts = parts
        self.feeder_fault = feeder_fault
        self.python = python
        self.ur_process: subprocess.Popen | None = None
        self.ur_log: ChildLog | None = None
        self.lens_emulator: EF232Emulator | None = None
        self.plc_server: ModbusPlcServer | None = None
        self.camera_emulator: GigECameraEmulator | None = None
        self.scene_server: SceneServer | None = None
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
        host = r.host
        assert host is not None                  # cell_config requires robot.host for ur_rtde
        if not self.want_robot:
            return Row("robot", r.backend, host, "SKIPPED", "UR emulator not started (--no-robot)")
        if importlib.util.find_spec("sim.ur_emulator") is None:
            return Row("robot", r.backend, host, "MISSING", "sim.ur_emulator is not available")
        err = self.cell.robot_error or {}
        # --home / --error-frame take mm and a rotation vector, written with '=' (they start
        # with a minus sign); the arm starts where the cell's plans start (home_pose)
        cmd = [self.python, "-m", "sim.ur_emulator", "--host", host,
               f"--home={_csv(self.cell.home_pose)}", f"--error-frame={_csv(self.cell.tcp_T_cam)}",
               "--translation-sd", str(err.get("translation_sd_mm", 0.0)),
               "--rotation-sd", str(err.get("rotation_sd_rad", 0.0)),
               "--seed", str(err.get("seed", 0)), *self._check_args(), *self.ur_args]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.ur_process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                           stdin=subprocess.DEVNULL, env=env)
        self.ur_log = ChildLog(self.ur_process.stdout, name="ur-emulator-output")
        line = self._wait_ready(self.ur_process, self.ur_log, UR_READY_TIMEOUT_S)
        return Row("robot", r.backend, host, "UP", line.replace("READY ", ""))

    def _check_args(self) -> list[str]:
        from .ur_emulator_check import emulator_args

        args, self._cell_copy = emulator_args(self.cell, self.part_mesh)
        return args

    @property
    def ur_output(self) -> list[str]:
        """The UR emulator's output lines kept so far (the last 200)."""
        return self.ur_log.lines if self.ur_log is not None else []

    def _wait_ready(self, proc: subprocess.Popen, log: ChildLog, timeout: float) -> str:
        """The child's READY line; RuntimeError naming the device, with the tail of its log,
        when it exits first or is not ready within ``timeout`` s."""
        deadline = time.monotonic() + timeout
        host = self.cell.robot.host
        while not log.ready.wait(0.05):
            if proc.poll() is not None:
                log.eof.wait(2.0)
                raise RuntimeError(str(Failure("robot", f"UR emulator on {host} exited with code "
                                                        f"{proc.returncode} before it was ready",
                                               log.tail())))
            if time.monotonic() > deadline:
                raise RuntimeError(str(Failure("robot", f"UR emulator on {host} not ready within "
                                                        f"{timeout:g} s", log.tail())))
        return log.ready_line or ""

    # ------------------------------------------------------------------ lens
    def _start_lens(self) -> Row:
        c = self.cell.lens
        if c.backend != "ef232":
            return Row("lens", c.backend, "in-process", "-", "EF-232 state machine in the controller process")
        from .ef232_emulator import EF232Emulator
        from .sim_lens import EF232Controller

        host: str | None = None
        port: int | None = None
        if c.port is not None and c.port.startswith("socket://"):
            u = urlparse(c.port)
            host, port = u.hostname, u.port
        emu = EF232Emulator(EF232Controller.from_lens_config(c), tcp_host=host or "127.0.0.1",
                            tcp_port=port)
        try:
            emu.start()
        except OSError as exc:
            raise OSError(f"lens emulator cannot bind {host}:{port}: {exc.strerror or exc}") from None
        self.lens_emulator = emu
        addr = emu.socket_url or emu.pty_path or "-"
        note = f"pty {emu.pty_path}"
        if port is None:
            note += f" (lens.port is {c.port}: point it at the pty to use the emulator)"
        return Row("lens", c.backend, addr, "UP", note)

    def _start_camera(self) -> Row:
        c = self.cell.camera
        if c.backend == "sim":
            return Row("camera", "sim", "in-process", "-", "test pattern until a renderer is plugged in")
        if c.backend == "genicam":
            from .gige_camera import GigECameraEmulator

            g, i = c.genicam, c.intrinsics
            emu = GigECameraEmulator(g["device"], interface=str(c.sim.get("interface", "lo")),
                                     sensor_width=i.width_px + g["offset_x"], sensor_height=i.height_px + g["offset_y"])
            try:
                emu.start()
            except Exception as exc:      # GLib.Error (socket in use, no such interface)
                raise OSError(f"GigE Vision camera emulator cannot start: {exc}") from None
            self.camera_emulator = emu
            scene = self._start_scene_port()
            return Row("camera", c.backend, emu.address, "UP",
                       f"GigE Vision camera {g['device']} ({i.width_px} x {i.height_px} px test pattern{scene})")
        return Row("camera", c.backend, str(c.source), "-", "no emulator: the source is used directly")

    def _start_scene_port(self) -> str:
        """``camera.sim.scene_port``: the port a run hands its scene to (sim/gige_scene.py); from
        then on the camera serves the renderer's image of the part the PLC presents, at the UR
        emulator's true pose, with the EF-232 emulator's focus and aperture."""
        port = self.cell.camera.sim.get("scene_port")
        if not port:
            return ""
        from .gige_scene import SceneServer

        try:
            self.scene_server = SceneServer(self._take_scene, port=int(port)).start()
        except OSError as exc:
            raise OSError(f"GigE camera emulator's scene port cannot bind 127.0.0.1:{port}: "
                          f"{exc.strerror or exc}") from None
        return f"; the part rendered once a run sends its scene to 127.0.0.1:{port}"

    def _take_scene(self, payload: dict) -> str:
        from .gige_scene import EmulatedLens, PresentedPart, scene_hook
        from .sim_cell import emulator_true_pose

        missing = [what for what, emu in (("the UR emulator (robot.backend ur_rtde)", self.ur_process),
                                          ("the EF-232 emulator (lens.backend ef232)", self.lens_emulator),
                                          ("the Modbus PLC emulator (plc.backend modbus)", self.plc_server))
                   if emu is None]
        if missing:
            raise RuntimeError(f"the camera renders the cell's part with {', '.join(missing)}: not running here")
        assert self.lens_emulator is not None and self.plc_server is not None and self.cell.robot.host
        hook = scene_hook(self.cell, payload, lens=EmulatedLens(self.lens_emulator.controller),
                          plc=PresentedPart(self.plc_server), true_pose=emulator_true_pose(self.cell.robot.host))
        assert self.camera_emulator is not None
        self.camera_emulator.set_render(hook)
        return f"{len(payload['entities'])} entities, {len(payload['faces'])} faces, seed {payload['seed']}"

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
        assert c.host is not None                # cell_config requires plc.host for modbus
        srv = ModbusPlcServer(c.signals, host=c.host, port=c.port, device_id=c.device_id, feeder=feeder)
        srv.start()
        self.plc_server = srv
        return Row("plc", c.backend, f"{srv.host}:{srv.port}", "UP",
                   f"device {c.device_id}, feeding {n_parts} parts")

    def refeed(self) -> None:
        """The PLC emulator again from its first part (a second run sees the same part ids)."""
        if self.plc_server is not None:
            self.plc_server.stop()
            self.plc_server = None
            self.rows[3] = self._start_plc()

    # ------------------------------------------------------------------ health
    def failures(self) -> list[Failure]:
        """The emulators that have stopped serving since ``start`` (empty: all well)."""
        out = []
        p = self.ur_process
        if p is not None and p.poll() is not None:
            assert self.ur_log is not None              # started with ur_process
            self.ur_log.eof.wait(2.0)                   # the child's last words
            how = f"killed by signal {-p.returncode}" if p.returncode < 0 else f"exited with code {p.returncode}"
            out.append(Failure("robot", f"UR emulator on {self.cell.robot.host} {how}", self.ur_log.tail()))
        lens = self.lens_emulator
        if lens is not None and not lens.alive:
            out.append(Failure("lens", lens.failure or "EF-232 emulator serving thread ended", []))
        cam = self.camera_emulator
        if cam is not None and not cam.running:
            out.append(Failure("camera", "GigE Vision camera emulator stopped", cam.render_errors[-3:]))
        if self.scene_server is not None and not self.scene_server.alive:
            out.append(Failure("camera", "GigE camera emulator's scene port stopped serving", []))
        plc = self.plc_server
        if plc is not None and not _serving(plc):
            out.append(Failure("plc", "Modbus PLC emulator serving thread ended", []))
        return out

    def watch(self, stop: threading.Event, duration: float | None = None,
              poll_s: float = 0.2) -> list[Failure]:
        """Wait until ``stop`` is set or ``duration`` s pass (None: no limit), checking the
        emulators every ``poll_s`` s; returns the failures that ended the wait (empty if none)."""
        deadline = None if duration is None else time.monotonic() + duration
        while True:
            found = self.failures()
            if found:
                return found
            step = poll_s if deadline is None else min(poll_s, deadline - time.monotonic())
            if step <= 0 or stop.wait(step):
                return []

    # ------------------------------------------------------------------ stop
    def stop(self) -> None:
        if self.scene_server is not None:
            self.scene_server.stop()
            self.scene_server = None
        if self.camera_emulator is not None:
            self.camera_emulator.stop()
            self.camera_emulator = None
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
                    try:
                        p.wait(5)
                    except subprocess.TimeoutExpired:
                        pass                     # unkillable: leave it to the OS, do not hang
            if self.ur_log is not None:
                self.ur_log.stop(5)
            if p.stdout is not None:
                p.stdout.close()
        if self._cell_copy is not None:
            os.unlink(self._cell_copy)
            self._cell_copy = None


def _serving(server) -> bool:
    """A server object's serving thread is alive (its ``alive`` if it has one)."""
    alive = getattr(server, "alive", None)
    if alive is not None:
        return bool(alive)
    thread = getattr(server, "_thread", None)
    return thread is None or thread.is_alive()


# ---------------------------------------------------------------------- check
def _address(cell: CellConfig, device: str) -> str:
    if device == "robot":
        return cell.robot.host or "in-process"
    if device == "lens":
        return cell.lens.port or "in-process"
    if device == "camera":
        if cell.camera.backend == "genicam":
            return cell.camera.genicam["device"]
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
