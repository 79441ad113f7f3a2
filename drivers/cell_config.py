"""Cell config (config/cells/*.yaml): load, validate, expose as frozen dataclasses.

``load_cell_config(path)`` reads the YAML with common.yamlio (safe) and returns a
``CellConfig``; every problem raises ``ConfigError(file, field, reason)`` with a
dotted field path (``plc.signals.part_id.address``). Unknown keys are errors
(a typo must not silently fall back to a default). The format is documented in
docs/drivers.md. ``CellConfig.raw`` keeps the parsed dict for modules that read
their own sections (the planner reads ``lens.calibration`` and ``camera.intrinsics``).

The records live in drivers/cell_records.py, the schema (pydantic models through
common/schema.py: every problem in one pass, did-you-mean on unknown keys and choices) in
drivers/cell_schema.py; every public name is importable from here.
"""
from __future__ import annotations

import copy
import os
from typing import Any

from common.schema import typos_first, validate
from common.yamlio import load_config_file

from .cell_records import (BIT_SIGNALS, BIT_TABLES, CAMERA_BACKENDS, DEFAULT_HEARTBEAT_PERIOD_S, LENS_BACKENDS,
                           OPTIONAL_STATION_SIGNALS, PLC_BACKENDS, PLC_OWNED_SIGNALS, PLC_TABLES,
                           REPEATED_PART_ID_POLICIES, ROBOT_BACKENDS, SIGNAL_PURPOSE, STATION_OWNED_SIGNALS,
                           WRITABLE_TABLES, CameraCalibration, CameraConfig, CameraIntrinsics, CellConfig, LensConfig, PlcConfig,
                           PoseTolerance, RobotConfig, SignalSpec)
from .cell_schema import CameraCalibrationModel, CameraModel, CellModel, LensModel, PlcModel, RobotModel
from .errors import ConfigError

__all__ = ["BIT_SIGNALS", "BIT_TABLES", "CAMERA_BACKENDS", "DEFAULT_HEARTBEAT_PERIOD_S", "LENS_BACKENDS",
           "OPTIONAL_STATION_SIGNALS", "PLC_BACKENDS", "PLC_OWNED_SIGNALS", "PLC_TABLES",
           "REPEATED_PART_ID_POLICIES", "ROBOT_BACKENDS", "SIGNAL_PURPOSE", "STATION_OWNED_SIGNALS",
           "WRITABLE_TABLES", "CameraCalibration", "CameraConfig", "CameraIntrinsics", "CellConfig", "ConfigError", "LensConfig",
           "PlcConfig", "PoseTolerance", "RobotConfig", "SignalSpec", "check_cell_config",
           "check_cell_config_dict", "load_cell_config", "parse_cell_config"]


# --------------------------------------------------------------------------- model -> records
def _robot(m: RobotModel, raw: dict) -> RobotConfig:
    return RobotConfig(backend=m.backend, host=m.host, connect_timeout_s=m.connect_timeout_s,
                       move_timeout_s=m.move_timeout_s, frequency_hz=m.frequency_hz,
                       options=copy.deepcopy(raw.get("options", {})))


def _lens(m: LensModel, raw: dict) -> LensConfig:
    return LensConfig(backend=m.backend, calibration=m.calibration.table, port=m.port, baudrate=m.baudrate,
                      timeout_s=m.timeout_s, move_timeout_s=m.move_timeout_s, learn_timeout_s=m.learn_timeout_s,
                      focus_tolerance_counts=m.focus_tolerance_counts, sim=copy.deepcopy(raw.get("sim", {})))


def _camera(m: CameraModel, raw: dict, base_dir: str) -> CameraConfig:
    source = m.source
    if isinstance(source, str) and not (os.path.isabs(source) or source.startswith("/dev/")):
        source = os.path.normpath(os.path.join(base_dir, source))    # relative to the cell file
    i = m.intrinsics
    return CameraConfig(
        backend=m.backend, source=source, exposure_us=m.exposure_us, gain_db=m.gain_db,
        intrinsics=CameraIntrinsics(pixel_pitch_mm=i.pixel_pitch_mm, width_px=i.width_px, height_px=i.height_px,
                                    focal_length_mm=i.focal_length_mm),
        exposure_unit_us=m.exposure_unit_us, capture_timeout_s=m.capture_timeout_s, black_level=m.black_level,
        saturation_level=m.saturation_level, max_black_fraction=m.max_black_fraction,
        max_saturated_fraction=m.max_saturated_fraction, loop=m.loop, grayscale=m.grayscale,
        sim=copy.deepcopy(raw.get("sim", {})), calibration=_calibration(m.calibration, raw.get("calibration")),
        genicam=m.genicam.model_dump() if m.genicam is not None else {}, exposure_f_number=m.exposure_f_number)


def _calibration(m: CameraCalibrationModel | None, raw: Any) -> CameraCalibration | None:
    if m is None:
        return None
    c, pv = m.intrinsics, m.provenance
    prov = {k: copy.deepcopy(v) for k, v in raw["provenance"].items() if k != "date"}
    return CameraCalibration(fx_px=c.fx_px, fy_px=c.fy_px, cx_px=c.cx_px, cy_px=c.cy_px,
                             distortion=tuple(c.distortion), width_px=c.width_px, height_px=c.height_px,
                             focus_distance_mm=m.focus_distance_mm, date=pv.date,
                             sd={k: v for k, v in m.sd.model_dump().items() if v is not None}, provenance=prov)


def _plc(m: PlcModel, raw: dict) -> PlcConfig:
    signals = {name: SignalSpec(name, s.table, s.address, s.width,
                                flag=name in BIT_SIGNALS and s.table not in BIT_TABLES)
               for name, s in m.signals.items()}
    return PlcConfig(backend=m.backend, signals=signals, host=m.host, port=m.port, device_id=m.device_id,
                     timeout_s=m.timeout_s, retries=m.retries, sim=copy.deepcopy(raw.get("sim", {})),
                     heartbeat_period_s=m.heartbeat_period_s, repeated_part_id=m.repeated_part_id,
                     busy_min_s=m.busy_min_s)


def _cell(m: CellModel, raw: dict, file: str) -> CellConfig:
    base_dir = os.path.dirname(os.path.abspath(file)) if not file.startswith("<") else os.getcwd()
    jl = m.joint_limits_rad
    return CellConfig(
        name=m.name, file=file, robot=_robot(m.robot, raw["robot"]), lens=_lens(m.lens, raw["lens"]),
        camera=_camera(m.camera, raw["camera"], base_dir), plc=_plc(m.plc, raw["plc"]),
        home_pose=m.home_pose, tcp_T_cam=m.tcp_T_cam, base_T_part=m.base_T_part,
        pose_tolerance=PoseTolerance(m.pose_tolerance.translation_mm, m.pose_tolerance.rotation_rad),
        camera_body_mm=m.camera_body.size_mm, clearance_mm=m.camera_body.clearance_mm,
        ur5e_dh=copy.deepcopy(raw["ur5e_dh"]) if m.ur5e_dh is not None else None,
        robot_error=m.robot_error.model_dump(exclude_unset=True) if m.robot_error is not None else None,
        obstacles=tuple(copy.deepcopy(raw.get("obstacles") or ())),
        joint_limits_rad=(jl.lower, jl.upper) if jl is not None else None, raw=copy.deepcopy(raw))


# --------------------------------------------------------------------------- entry points
_SECTIONS = ("name", "robot", "lens", "camera", "plc", "home_pose", "tcp_T_cam", "base_T_part", "pose_tolerance",
             "camera_body")          # the order a cell file writes them in (config/cells/*.yaml)


def _listing_order(e: ConfigError) -> tuple[int, int]:
    """Unknown top-level keys first, then missing sections (in the file's order), then the
    sections' own problems."""
    top = "." not in e.field and "[" not in e.field
    if top and e.reason.startswith("unknown key"):
        return 0, 0
    if top and e.reason == "missing":
        return 1, _SECTIONS.index(e.field) if e.field in _SECTIONS else len(_SECTIONS)
    return 2, 0


def check_cell_config_dict(raw: Any, file: str = "<cell config>") -> tuple[CellConfig | None, list[ConfigError]]:
    """Validate a parsed cell config; return (config or None, every problem found in one pass)."""
    m, errors = validate(CellModel, raw, file)
    if m is None:
        return None, typos_first(sorted(errors, key=_listing_order))
    return _cell(m, raw, file), []


def parse_cell_config(raw: Any, file: str = "<cell config>") -> CellConfig:
    """Validate an already-parsed cell config dict (``file`` names it in errors); raises the
    first problem (``check_cell_config_dict`` lists them all)."""
    cfg, errors = check_cell_config_dict(raw, file)
    if errors:
        raise errors[0]
    assert cfg is not None                      # a config whenever there is no problem
    return cfg


def check_cell_config(path: str | os.PathLike) -> tuple[CellConfig | None, list[ConfigError]]:
    """Read and validate a cell config file; (config or None, every problem found)."""
    path = os.fspath(path)
    try:
        raw = load_config_file(path, json_suffix=False)
    except ConfigError as exc:
        return None, [exc]
    if raw is None:
        return None, [ConfigError(path, "(file)", "empty")]
    return check_cell_config_dict(raw, path)


def load_cell_config(path: str | os.PathLike) -> CellConfig:
    """Read and validate a cell config file. Raises ConfigError (never a bare traceback)."""
    cfg, errors = check_cell_config(path)
    if errors:
        raise errors[0]
    assert cfg is not None                      # a config whenever there is no problem
    return cfg
