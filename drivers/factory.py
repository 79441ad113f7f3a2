"""Build a cell (robot, lens, camera, PLC) from a validated cell config.

``build_cell(cell_config)`` constructs every backend and connects nothing (each
backend's ``connect()`` is separate). Backends are looked up by (kind, name) in one
registry:

    robot:  ur_rtde (drivers.ur_rtde_robot.URRtdeRobot)
    lens:   ef232 (drivers.ef232_lens.EF232Lens)
    camera: opencv | replay (drivers.opencv_camera), genicam (drivers.genicam_camera.GenicamCamera)
    plc:    modbus (drivers.modbus_plc.ModbusPlc)

The real backends above register here. Other packages register theirs through the
``viper.backends`` entry-point group (pyproject.toml): each entry point is a callable
taking ``register_backend``; the simulated backends (``sim`` for every kind) come from
``sim.backends:register``. drivers never imports sim: the link is declared in the
package metadata, not written as an import or a module name in a string here.
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Callable

from common.errors import did_you_mean

from .cell_config import CellConfig, load_cell_config
from .errors import ConfigError
from .protocols import Camera, Device, Lens, Plc, Robot

KINDS = ("robot", "lens", "camera", "plc")
_BACKENDS: dict[tuple[str, str], Callable] = {}
_plugins_loaded = False


def quiet_client_logs() -> None:
    """Keep the client libraries' own log lines off an operator's terminal: pymodbus logs
    ``Connection to (host, port) failed: ...`` on every failed connect through logging's
    last-resort handler, and drivers/modbus_plc.py turns each failure into a typed DeviceError
    that the command reports. Called by the CLIs' entry points (controller/cli/main.py,
    sim/cli.py), not at import: a program of its own keeps its logging as it sets it."""
    import logging

    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


def register_backend(kind: str, name: str, builder: Callable) -> None:
    """Register ``builder(cfg: CellConfig, **extra)`` as backend ``name`` of ``kind``."""
    if kind not in KINDS:
        raise ValueError(f"backend kind must be one of {KINDS}, got {kind!r}")
    _BACKENDS[(kind, name)] = builder


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for ep in entry_points(group="viper.backends"):
        ep.load()(register_backend)


def backend_builder(cfg: CellConfig, kind: str, name: str) -> Callable:
    """The registered builder of backend ``name`` for ``kind``; ConfigError naming the field."""
    if (kind, name) not in _BACKENDS:
        _load_plugins()
    try:
        return _BACKENDS[(kind, name)]
    except KeyError:
        known = sorted(n for k, n in _BACKENDS if k == kind)
        raise ConfigError(cfg.file, f"{kind}.backend", f"no backend {name!r} is installed "
                                                       f"(installed: {', '.join(known)})") from None


@dataclass
class Cell:
    config: CellConfig
    robot: Robot
    lens: Lens
    camera: Camera
    plc: Plc

    def devices(self) -> dict[str, Device]:
        return {"robot": self.robot, "lens": self.lens, "camera": self.camera, "plc": self.plc}

    def close(self) -> None:
        """Close every device (each close is idempotent; one failing does not skip the rest)."""
        errors = []
        for dev in self.devices().values():
            try:
                dev.close()
            except Exception as exc:   # collected and re-raised after closing the others
                errors.append(exc)
        if errors:
            raise errors[0]


def accepted_options(cls, kw: dict, cfg: CellConfig, field: str, options: dict) -> dict:
    """Keep the keyword arguments ``cls`` takes; an unknown *option* is a config error."""
    params = inspect.signature(cls).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return kw
    out = {}
    for k, v in kw.items():
        if k in params:
            out[k] = v
        elif k in options:
            names = [p for p in params if p not in ("self", "host")]
            raise ConfigError(cfg.file, f"{field}.{k}", f"not an option of {cls.__name__}{did_you_mean(k, names)} "
                              f"(options: {', '.join(names)})")
    return out


def _ur_rtde_robot(cfg: CellConfig):
    from .ur_rtde_robot import URRtdeRobot

    r = cfg.robot
    kw = dict(name="robot", connect_timeout=r.connect_timeout_s, move_timeout=r.move_timeout_s)
    if r.frequency_hz is not None:
        kw["frequency_hz"] = r.frequency_hz
    kw.update(r.options)
    assert r.host is not None                  # cell_config requires robot.host for ur_rtde
    return URRtdeRobot(r.host, **accepted_options(URRtdeRobot, kw, cfg, "robot.options", r.options))


def _ef232_lens(cfg: CellConfig):
    from .ef232_lens import EF232Lens

    c = cfg.lens
    return EF232Lens(c.port, calibration=c.calibration, baudrate=c.baudrate, timeout_s=c.timeout_s,
                     move_timeout_s=c.move_timeout_s, learn_timeout_s=c.learn_timeout_s,
                     focus_tolerance_counts=c.focus_tolerance_counts, name="lens")


def _opencv_camera(cfg: CellConfig, render: Callable | None = None):
    from .opencv_camera import FrameChecks, OpenCVCamera

    c = cfg.camera
    assert c.source is not None                # cell_config requires camera.source for opencv
    return OpenCVCamera(c.source, exposure_us=c.exposure_us, gain_db=c.gain_db,
                        exposure_unit_us=c.exposure_unit_us, capture_timeout_s=c.capture_timeout_s,
                        grayscale=c.grayscale, checks=FrameChecks.from_camera_config(c), name="camera")


def _replay_camera(cfg: CellConfig, render: Callable | None = None):
    from .opencv_camera import FrameChecks, ReplayCamera

    c = cfg.camera
    assert isinstance(c.source, str)           # cell_config requires a path for replay
    return ReplayCamera(c.source, loop=c.loop, grayscale=c.grayscale, checks=FrameChecks.from_camera_config(c),
                        name="camera")


def _genicam_camera(cfg: CellConfig, render: Callable | None = None):
    from .genicam_camera import GenicamCamera, GenicamSettings
    from .opencv_camera import FrameChecks

    c = cfg.camera
    g = c.genicam                              # cell_config requires camera.genicam for genicam
    settings = GenicamSettings(width=c.intrinsics.width_px, height=c.intrinsics.height_px,
                               offset_x=g["offset_x"], offset_y=g["offset_y"], pixel_format=g["pixel_format"],
                               packet_size=g["packet_size"], packet_resend=g["packet_resend"],
                               stream_buffers=g["stream_buffers"])
    return GenicamCamera(g["device"], settings, exposure_us=c.exposure_us, gain_db=c.gain_db,
                         capture_timeout_s=c.capture_timeout_s, checks=FrameChecks.from_camera_config(c),
                         name="camera")


def _modbus_plc(cfg: CellConfig):
    from .modbus_plc import ModbusPlc

    c = cfg.plc
    assert c.host is not None                  # cell_config requires plc.host for modbus
    return ModbusPlc(c.host, c.port, signals=c.signals, device_id=c.device_id, timeout_s=c.timeout_s,
                     retries=c.retries, name="plc")


register_backend("robot", "ur_rtde", _ur_rtde_robot)
register_backend("lens", "ef232", _ef232_lens)
register_backend("camera", "opencv", _opencv_camera)
register_backend("camera", "replay", _replay_camera)
register_backend("camera", "genicam", _genicam_camera)
register_backend("plc", "modbus", _modbus_plc)


def build_robot(cfg: CellConfig):
    builder = backend_builder(cfg, "robot", cfg.robot.backend)
    if not cfg.robot.options:
        return builder(cfg)
    try:
        return builder(cfg)
    except (TypeError, ValueError) as exc:      # a value in robot.options the backend refuses
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(cfg.file, "robot.options", f"refused by the {cfg.robot.backend} backend: {exc}") from None


def build_lens(cfg: CellConfig):
    return backend_builder(cfg, "lens", cfg.lens.backend)(cfg)


def build_camera(cfg: CellConfig, render: Callable | None = None):
    return backend_builder(cfg, "camera", cfg.camera.backend)(cfg, render=render)


def build_plc(cfg: CellConfig):
    return backend_builder(cfg, "plc", cfg.plc.backend)(cfg)


def build_cell(cell_config: CellConfig | str, *, render: Callable | None = None) -> Cell:
    """Construct all four backends of the cell (no I/O). ``cell_config`` may be a path.

    ``render``: the rendering camera's callable for a ``sim`` camera (sim/sim_camera.py).
    """
    cfg = load_cell_config(cell_config) if isinstance(cell_config, str) else cell_config
    return Cell(cfg, robot=build_robot(cfg), lens=build_lens(cfg), camera=build_camera(cfg, render),
                plc=build_plc(cfg))
