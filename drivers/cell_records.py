"""The cell config's records (config/cells/*.yaml, docs/drivers.md): the frozen dataclasses
``CellConfig`` and its sections (robot, lens, camera, PLC and its signals, pose tolerance),
and the names and choices the validator checks against (backends, register tables, the
handshake's signals). drivers/cell_schema.py validates a cell, drivers/cell_config.py builds them;
import them from drivers.cell_config.
"""
from __future__ import annotations

import datetime
from dataclasses import dataclass, field
from typing import Literal, get_args

from common.lens_table import LensTable

# The choices, as types for the schema (drivers/cell_schema.py) and as tuples for everyone else.
RobotBackend = Literal["ur_rtde", "sim"]
LensBackend = Literal["ef232", "sim"]
CameraBackend = Literal["opencv", "replay", "sim", "genicam"]
PlcBackend = Literal["modbus", "sim"]
PlcTable = Literal["coil", "discrete_input", "holding_register", "input_register"]
RepeatedPartIdPolicy = Literal["reinspect", "report_stored"]

ROBOT_BACKENDS: tuple[str, ...] = get_args(RobotBackend)
LENS_BACKENDS: tuple[str, ...] = get_args(LensBackend)
CAMERA_BACKENDS: tuple[str, ...] = get_args(CameraBackend)
PLC_BACKENDS: tuple[str, ...] = get_args(PlcBackend)

PLC_TABLES: tuple[str, ...] = get_args(PlcTable)
WRITABLE_TABLES = ("coil", "holding_register")          # a Modbus client can write these
BIT_TABLES = ("coil", "discrete_input")

# Signals of the station <-> PLC handshake (docs/drivers.md, "Station <-> PLC handshake").
# PLC-owned signals are read by the station; station-owned ones are written by it, so
# they must sit in a table a Modbus client can write. Every one of them is needed: the
# verdict handshake binds each verdict to one inspection by echoing the part id
# (part_id_out) and the inspection id with it, and the PLC watches the heartbeat.
PLC_OWNED_SIGNALS = ("part_present", "start", "part_id", "ack")
STATION_OWNED_SIGNALS = ("busy", "result_valid", "pass", "fail", "result_code", "part_id_out",
                         "inspection_id", "heartbeat")
OPTIONAL_STATION_SIGNALS: tuple[str, ...] = ()
BIT_SIGNALS = ("part_present", "start", "ack", "busy", "result_valid", "pass", "fail", "heartbeat")
SIGNAL_PURPOSE = {
    "part_present": "the PLC says a part is in the fixture",
    "start": "the PLC's trigger",
    "part_id": "the PLC's id of the part it presents",
    "ack": "the PLC's acknowledge of a verdict",
    "busy": "the station has taken the trigger",
    "result_valid": "the verdict is valid",
    "pass": "verdict bit",
    "fail": "verdict bit",
    "result_code": "the verdict's result code",
    "part_id_out": "the part id echoed with every verdict",
    "inspection_id": "the inspection id posted with every verdict",
    "heartbeat": "the station's heartbeat the PLC watches",
}
REPEATED_PART_ID_POLICIES: tuple[str, ...] = get_args(RepeatedPartIdPolicy)
DEFAULT_HEARTBEAT_PERIOD_S = 0.5     # plc.heartbeat_period_s when 'heartbeat' is mapped and no period given


# --------------------------------------------------------------------------- dataclasses
@dataclass(frozen=True)
class RobotConfig:
    backend: str
    host: str | None = None
    connect_timeout_s: float = 5.0
    move_timeout_s: float = 60.0
    frequency_hz: float | None = None
    options: dict = field(default_factory=dict)     # backend-specific extras (sim motion, ...)


@dataclass(frozen=True)
class LensConfig:
    backend: str
    calibration: LensTable
    port: str | None = None            # device path or socket://host:port
    baudrate: int = 115200
    timeout_s: float = 1.0             # per exchange (a reply line)
    move_timeout_s: float = 15.0       # focus/aperture moves
    learn_timeout_s: float = 60.0      # 'la' learn focus range
    focus_tolerance_counts: int = 0    # allowed |read-back - set-point| after a focus move
    sim: dict = field(default_factory=dict)


@dataclass(frozen=True)
class CameraIntrinsics:
    pixel_pitch_mm: tuple[float, float]
    width_px: int
    height_px: int
    focal_length_mm: float


@dataclass(frozen=True)
class CameraCalibration:
    """``camera.calibration`` (``viper calibrate intrinsics --write-cell``): the calibrated camera
    matrix (px) and OpenCV distortion (k1 k2 p1 p2 k3) at the lens focus ``focus_distance_mm``
    (inf: focused at infinity), their sd, the date and the rest of the provenance."""
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    distortion: tuple[float, ...]
    width_px: int
    height_px: int
    focus_distance_mm: float
    date: datetime.datetime             # timezone-aware
    sd: dict = field(default_factory=dict)          # name -> sd (fx..cy px; k1..k3), reported ones only
    provenance: dict = field(default_factory=dict)  # method, rms_px, coverage, views, dropped, target


@dataclass(frozen=True)
class CameraConfig:
    backend: str
    intrinsics: CameraIntrinsics
    source: int | str | None = None
    exposure_us: float = 10000.0
    gain_db: float = 0.0
    exposure_unit_us: float = 1.0      # OpenCV CAP_PROP_EXPOSURE unit (V4L2 UVC: 100 us)
    capture_timeout_s: float = 2.0
    black_level: int = 4               # pixel <= this counts as black (8-bit DN, scaled for 16-bit)
    saturation_level: int = 250        # pixel >= this counts as saturated
    max_black_fraction: float = 0.98   # a frame with more black pixels is a fault
    max_saturated_fraction: float = 0.98
    loop: bool = False                 # replay: start again at the end
    grayscale: bool = True
    sim: dict = field(default_factory=dict)
    calibration: CameraCalibration | None = None   # None: the nominal pinhole of ``intrinsics``
    genicam: dict = field(default_factory=dict)    # backend genicam: camera.genicam, validated
    exposure_f_number: float | None = None         # exposure_us is for this f-number; scaled per setting


@dataclass(frozen=True)
class SignalSpec:
    name: str
    table: str                  # coil | discrete_input | holding_register | input_register
    address: int
    width: int = 1              # registers: 1 (16-bit) or 2 (32-bit, high word first)
    flag: bool = False          # a bit signal held in a register: 0 or 1, read as a bool

    @property
    def writable(self) -> bool:
        return self.table in WRITABLE_TABLES

    @property
    def is_bit(self) -> bool:
        return self.table in BIT_TABLES

    @property
    def boolean(self) -> bool:
        """Read and written as a bool: a coil, a discrete input, or a flag register."""
        return self.is_bit or self.flag

    @property
    def max_value(self) -> int:
        return 1 if self.boolean else (1 << (16 * self.width)) - 1


@dataclass(frozen=True)
class PlcConfig:
    backend: str
    signals: dict[str, SignalSpec]
    host: str | None = None
    port: int = 502
    device_id: int = 1
    timeout_s: float = 1.0
    retries: int = 0
    sim: dict = field(default_factory=dict)
    heartbeat_period_s: float | None = None   # toggle interval of 'heartbeat' (None: not configured)
    repeated_part_id: str = "reinspect"       # policy for a part id the store already holds
    busy_min_s: float = 0.1                   # busy is up at least this long before result_valid rises

    @property
    def heartbeat_interval_s(self) -> float | None:
        """Seconds between heartbeat toggles, or None when ``heartbeat`` is not mapped."""
        if "heartbeat" not in self.signals:
            return None
        return self.heartbeat_period_s if self.heartbeat_period_s is not None else DEFAULT_HEARTBEAT_PERIOD_S


@dataclass(frozen=True)
class PoseTolerance:
    translation_mm: float
    rotation_rad: float


@dataclass(frozen=True)
class CellConfig:
    name: str
    file: str
    robot: RobotConfig
    lens: LensConfig
    camera: CameraConfig
    plc: PlcConfig
    home_pose: tuple[float, ...]          # x, y, z mm; rx, ry, rz rotation vector rad (UR)
    tcp_T_cam: tuple[float, ...]          # hand-eye, same 6-number form
    base_T_part: tuple[float, ...]        # fixture pose, same form
    pose_tolerance: PoseTolerance
    camera_body_mm: tuple[float, float, float]
    ur5e_dh: dict | None = None
    robot_error: dict | None = None       # translation_sd_mm, rotation_sd_rad (random), systematic_*, seed
    obstacles: tuple = ()
    clearance_mm: float = 10.0            # camera body to part, required by the planner
    joint_limits_rad: tuple | None = None  # ((6 lower), (6 upper)); None: +-2 pi
    raw: dict = field(default_factory=dict, compare=False, repr=False)
