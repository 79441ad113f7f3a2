"""Cell config (config/cells/*.yaml): load, validate, expose as frozen dataclasses.

``load_cell_config(path)`` reads the YAML with common.yamlio (safe) and returns a
``CellConfig``; every problem raises ``ConfigError(file, field, reason)`` with a
dotted field path (``plc.signals.part_id.address``). Unknown keys are errors
(a typo must not silently fall back to a default). The format is documented in
docs/drivers.md. ``CellConfig.raw`` keeps the parsed dict for modules that read
their own sections (the planner reads ``lens.calibration`` and ``camera.intrinsics``).

The records live in drivers/cell_records.py, the validators and the device sections'
parsers in drivers/cell_sections.py; every public name is importable from here.
"""
from __future__ import annotations

import copy
import math
import os
from typing import Any

from common.errors import unknown_key_reason
from common.yamlio import load_config_file

from .cell_records import (BIT_SIGNALS, BIT_TABLES, CAMERA_BACKENDS, DEFAULT_HEARTBEAT_PERIOD_S, LENS_BACKENDS,
                           OPTIONAL_STATION_SIGNALS, PLC_BACKENDS, PLC_OWNED_SIGNALS, PLC_TABLES,
                           REPEATED_PART_ID_POLICIES, ROBOT_BACKENDS, SIGNAL_PURPOSE, STATION_OWNED_SIGNALS,
                           WRITABLE_TABLES, CameraConfig, CameraIntrinsics, CellConfig, LensConfig, PlcConfig,
                           PoseTolerance, RobotConfig, SignalSpec)
from .cell_sections import _Checker, _parse_camera, _parse_lens, _parse_plc, _parse_robot
from .errors import ConfigError

__all__ = ["BIT_SIGNALS", "BIT_TABLES", "CAMERA_BACKENDS", "DEFAULT_HEARTBEAT_PERIOD_S", "LENS_BACKENDS",
           "OPTIONAL_STATION_SIGNALS", "PLC_BACKENDS", "PLC_OWNED_SIGNALS", "PLC_TABLES",
           "REPEATED_PART_ID_POLICIES", "ROBOT_BACKENDS", "SIGNAL_PURPOSE", "STATION_OWNED_SIGNALS",
           "WRITABLE_TABLES", "CameraConfig", "CameraIntrinsics", "CellConfig", "ConfigError", "LensConfig",
           "PlcConfig", "PoseTolerance", "RobotConfig", "SignalSpec", "check_cell_config",
           "check_cell_config_dict", "load_cell_config", "parse_cell_config"]

_TOP_KEYS = ("name", "robot", "lens", "camera", "plc", "home_pose", "tcp_T_cam", "base_T_part",
             "pose_tolerance", "ur5e_dh", "camera_body", "robot_error", "obstacles", "joint_limits_rad")


# --------------------------------------------------------------------------- entry points
_REQUIRED_TOP = ("name", "robot", "lens", "camera", "plc", "home_pose", "tcp_T_cam", "base_T_part",
                 "pose_tolerance", "camera_body")


def _parse_pose_tolerance(c: _Checker, d) -> PoseTolerance:
    tol = c.mapping(d, "pose_tolerance", allowed=("translation_mm", "rotation_rad"),
                    required=("translation_mm", "rotation_rad"))
    return PoseTolerance(
        translation_mm=c.number(tol["translation_mm"], "pose_tolerance.translation_mm", lo=0, lo_open=True),
        rotation_rad=c.number(tol["rotation_rad"], "pose_tolerance.rotation_rad", lo=0, lo_open=True))


def _parse_camera_body(c: _Checker, d) -> tuple[tuple[float, float, float], float]:
    body = c.mapping(d, "camera_body", allowed=("size_mm", "clearance_mm"), required=("size_mm",))
    clearance_mm = c.number(body.get("clearance_mm", 10.0), "camera_body.clearance_mm", lo=0, hi=1000)
    x, y, z = c.vector(body["size_mm"], "camera_body.size_mm", 3, positive=True)
    return (x, y, z), clearance_mm


def _parse_joint_limits(c: _Checker, d) -> tuple:
    jl = c.mapping(d, "joint_limits_rad", allowed=("lower", "upper"), required=("lower", "upper"))
    lo = c.vector(jl["lower"], "joint_limits_rad.lower", 6)
    hi = c.vector(jl["upper"], "joint_limits_rad.upper", 6)
    for j in range(6):
        if not -2 * math.pi - 1e-9 <= lo[j] < hi[j] <= 2 * math.pi + 1e-9:
            c.fail(f"joint_limits_rad.lower[{j}]",
                   f"joint {j + 1}: need -2 pi <= lower < upper <= 2 pi, got [{lo[j]:g}, {hi[j]:g}]")
    return tuple(lo), tuple(hi)


def _parse_dh(c: _Checker, d) -> dict:
    dh = c.mapping(d, "ur5e_dh", allowed=("a_mm", "d_mm", "alpha_rad"), required=("a_mm", "d_mm", "alpha_rad"))
    for k in ("a_mm", "d_mm", "alpha_rad"):
        c.vector(dh[k], f"ur5e_dh.{k}", 6)
    return copy.deepcopy(dh)


def _parse_robot_error(c: _Checker, d) -> dict:
    re_ = copy.deepcopy(c.mapping(d, "robot_error", allowed=("translation_sd_mm", "rotation_sd_rad",
                                                              "systematic_translation_sd_mm",
                                                              "systematic_rotation_sd_rad", "seed")))
    for k, hi in (("translation_sd_mm", 100.0), ("rotation_sd_rad", 1.0),    # sd of a positioning error:
                  ("systematic_translation_sd_mm", 100.0), ("systematic_rotation_sd_rad", 1.0)):  # random, per pose
        if k in re_:
            re_[k] = c.number(re_[k], f"robot_error.{k}", lo=0, hi=hi)
    if "seed" in re_:
        re_["seed"] = c.number(re_["seed"], "robot_error.seed", lo=0, hi=2**32 - 1, integer=True)
    return re_


def _parse_obstacles(c: _Checker, d) -> tuple:
    if d is None:
        return ()
    if not isinstance(d, list):
        c.fail("obstacles", f"expected a list, got {type(d).__name__}")
    return tuple(copy.deepcopy(d))


def check_cell_config_dict(raw: Any, file: str = "<cell config>") -> tuple[CellConfig | None, list[ConfigError]]:
    """Validate a parsed cell config; return (config or None, every problem found). Each
    top-level section is checked on its own, so one pass lists the first problem of every
    section (and every unknown or missing top-level key)."""
    c = _Checker(file)
    if not isinstance(raw, dict):
        return None, [ConfigError(file, "(top level)", f"expected a mapping, got {type(raw).__name__}")]
    errors: list[ConfigError] = []
    for k in sorted(map(str, raw)):
        if k not in _TOP_KEYS:
            errors.append(ConfigError(file, k, unknown_key_reason(k, _TOP_KEYS)))
    errors += [ConfigError(file, k, "missing") for k in _REQUIRED_TOP if k not in raw]
    d = raw
    base_dir = os.path.dirname(os.path.abspath(file)) if not file.startswith("<") else os.getcwd()
    sections = {            # CellConfig field -> (key in the file, parser); in the order they are checked
        "pose_tolerance": ("pose_tolerance", lambda v: _parse_pose_tolerance(c, v)),
        "camera_body": ("camera_body", lambda v: _parse_camera_body(c, v)),
        "joint_limits_rad": ("joint_limits_rad", lambda v: _parse_joint_limits(c, v)),
        "ur5e_dh": ("ur5e_dh", lambda v: _parse_dh(c, v)),
        "robot_error": ("robot_error", lambda v: _parse_robot_error(c, v)),
        "obstacles": ("obstacles", lambda v: _parse_obstacles(c, v)),
        "name": ("name", lambda v: c.string(v, "name")),
        "robot": ("robot", lambda v: _parse_robot(c, v)),
        "lens": ("lens", lambda v: _parse_lens(c, v)),
        "camera": ("camera", lambda v: _parse_camera(c, v, base_dir)),
        "plc": ("plc", lambda v: _parse_plc(c, v)),
        "home_pose": ("home_pose", lambda v: c.vector(v, "home_pose", 6)),
        "tcp_T_cam": ("tcp_T_cam", lambda v: c.vector(v, "tcp_T_cam", 6)),
        "base_T_part": ("base_T_part", lambda v: c.vector(v, "base_T_part", 6)),
    }
    optional = ("joint_limits_rad", "ur5e_dh", "robot_error", "obstacles")
    kw: dict[str, Any] = {}
    for fld, (key, parse) in sections.items():
        if key not in d or (key in optional and d[key] is None):
            kw[fld] = None
            continue
        try:
            kw[fld] = parse(d[key])
        except ConfigError as exc:
            errors.append(exc)
    if errors:
        return None, errors
    body_mm, clearance_mm = kw.pop("camera_body")
    kw["obstacles"] = kw["obstacles"] or ()
    return CellConfig(file=file, camera_body_mm=body_mm, clearance_mm=clearance_mm, raw=copy.deepcopy(d),
                      **kw), []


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
