"""Build a cell (robot, lens, camera, PLC) from a validated cell config.

``build_cell(cell_config)`` constructs every backend and connects nothing (each
backend's ``connect()`` is separate). Backends by name:

    robot:  ur_rtde (drivers.ur_rtde_robot.URRtdeRobot) | sim (sim.sim_robot.SimRobot)
    lens:   ef232 (drivers.ef232_lens.EF232Lens)         | sim (sim.sim_lens.SimLens)
    camera: opencv | replay (drivers.opencv_camera)      | sim (sim.sim_camera.SimCamera)
    plc:    modbus (drivers.modbus_plc.ModbusPlc)        | sim (sim.sim_plc.SimPlc)

Simulated backends live in sim/, which may import drivers but not the other way
round at import time: they are imported here inside the function, by name.
"""
from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from typing import Callable

from .cell_config import CellConfig, load_cell_config
from .errors import ConfigError


@dataclass
class Cell:
    config: CellConfig
    robot: object
    lens: object
    camera: object
    plc: object

    def devices(self) -> dict[str, object]:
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


def _import(cfg: CellConfig, field: str, module: str, attr: str):
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(cfg.file, field, f"backend needs {module}.{attr}, which is not available "
                                           f"({exc})") from None


def build_robot(cfg: CellConfig):
    r = cfg.robot
    if r.backend == "ur_rtde":
        cls = _import(cfg, "robot.backend", "drivers.ur_rtde_robot", "URRtdeRobot")
        kw = dict(name="robot", connect_timeout=r.connect_timeout_s, move_timeout=r.move_timeout_s)
        if r.frequency_hz is not None:
            kw["frequency_hz"] = r.frequency_hz
        kw.update(r.options)
        return cls(r.host, **_accepted(cls, kw, cfg, "robot.options"))
    cls = _import(cfg, "robot.backend", "sim.sim_robot", "SimRobot")
    if hasattr(cls, "from_cell_config"):
        return cls.from_cell_config(cfg)
    kin = _import(cfg, "robot.backend", "sim.ur_kinematics", "matrix_from_pose_vector")
    PoseErrorModel = _import(cfg, "robot.backend", "sim.pose_error", "PoseErrorModel")
    err = cfg.robot_error or {}
    kw = dict(name="robot", move_timeout=r.move_timeout_s,
              home=kin(cfg.home_pose),                      # mm + rotation vector -> 4x4 (mm)
              tcp_T_frame=kin(cfg.tcp_T_cam),      # error applied in the camera frame (seeds)
              error=PoseErrorModel.from_sd(err.get("translation_sd_mm", 0.0), err.get("rotation_sd_rad", 0.0)),
              seed=err.get("seed", 0))
    kw.update(r.options)
    return cls(**_accepted(cls, kw, cfg, "robot.options"))


def _accepted(cls, kw: dict, cfg: CellConfig, field: str) -> dict:
    """Keep the keyword arguments ``cls`` takes; an unknown *option* is a config error."""
    params = inspect.signature(cls).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return kw
    out = {}
    for k, v in kw.items():
        if k in params:
            out[k] = v
        elif k in cfg.robot.options:
            raise ConfigError(cfg.file, f"{field}.{k}", f"not an option of {cls.__name__} "
                              f"(options: {', '.join(p for p in params if p not in ('self', 'host'))})")
    return out


def build_lens(cfg: CellConfig):
    c = cfg.lens
    if c.backend == "ef232":
        from .ef232_lens import EF232Lens
        return EF232Lens(c.port, calibration=c.calibration, baudrate=c.baudrate, timeout_s=c.timeout_s,
                         move_timeout_s=c.move_timeout_s, learn_timeout_s=c.learn_timeout_s,
                         focus_tolerance_counts=c.focus_tolerance_counts, name="lens")
    SimLens = _import(cfg, "lens.backend", "sim.sim_lens", "SimLens")
    return SimLens.from_lens_config(c)


def build_camera(cfg: CellConfig, render: Callable | None = None):
    from .opencv_camera import FrameChecks, OpenCVCamera, ReplayCamera

    c = cfg.camera
    checks = FrameChecks.from_camera_config(c)
    if c.backend == "opencv":
        return OpenCVCamera(c.source, exposure_us=c.exposure_us, gain_db=c.gain_db,
                            exposure_unit_us=c.exposure_unit_us, capture_timeout_s=c.capture_timeout_s,
                            grayscale=c.grayscale, checks=checks, name="camera")
    if c.backend == "replay":
        return ReplayCamera(c.source, loop=c.loop, grayscale=c.grayscale, checks=checks, name="camera")
    SimCamera = _import(cfg, "camera.backend", "sim.sim_camera", "SimCamera")
    return SimCamera.from_camera_config(c, render=render)


def build_plc(cfg: CellConfig):
    c = cfg.plc
    if c.backend == "modbus":
        from .modbus_plc import ModbusPlc
        return ModbusPlc(c.host, c.port, signals=c.signals, device_id=c.device_id, timeout_s=c.timeout_s,
                         retries=c.retries, name="plc")
    SimPlc = _import(cfg, "plc.backend", "sim.sim_plc", "SimPlc")
    return SimPlc.from_plc_config(c)


def build_cell(cell_config: CellConfig | str, *, render: Callable | None = None) -> Cell:
    """Construct all four backends of the cell (no I/O). ``cell_config`` may be a path.

    ``render``: the rendering camera's callable for a ``sim`` camera (sim/sim_camera.py).
    """
    cfg = load_cell_config(cell_config) if isinstance(cell_config, str) else cell_config
    return Cell(cfg, robot=build_robot(cfg), lens=build_lens(cfg), camera=build_camera(cfg, render),
                plc=build_plc(cfg))
