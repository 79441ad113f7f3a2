"""The cell config's schema (config/cells/*.yaml, docs/drivers.md): one ConfigModel per
section (common/schema.py), the cross-field rules in their ``model_validator``\\ s. Fields
are declared in the order their problems are listed (the hand-written reader's order).

This is the validation layer only: drivers/cell_config.py runs :class:`CellModel` over a
parsed file (every problem in one pass) and turns a valid one into the records of
drivers/cell_records.py.
"""
from __future__ import annotations

import datetime as _dt
import math
from typing import Annotated, Any, Literal
from urllib.parse import urlparse

from pydantic import AfterValidator, Field, PrivateAttr, model_validator
from pydantic_core import PydanticCustomError

from common.errors import did_you_mean
from common.lens_table import LensTable
from common.limits import MAX_PIXEL_PITCH_MM, MAX_SENSOR_PIXELS, MAX_SENSOR_SIDE_PX, MAX_TIMEOUT_S
from common.schema import Bool, ConfigModel, Integer, Maybe, Number, Problems, Text, Vector, problem

from .collision_schema import CollisionSectionModel
from .fiducial_schema import FiducialsModel
from .cell_records import (BIT_SIGNALS, BIT_TABLES, OPTIONAL_STATION_SIGNALS, PLC_OWNED_SIGNALS, SIGNAL_PURPOSE,
                           STATION_OWNED_SIGNALS, WRITABLE_TABLES, CameraBackend, LensBackend, PlcBackend,
                           PlcTable, RepeatedPartIdPolicy, RobotBackend)

# Optional keys are ``Maybe[T]`` (common/schema.py): None when absent, while a key present with
# no value is refused, "missing (the key has no value)", as the hand-written reader did.


def _host(v: str) -> str:
    if any(ch.isspace() for ch in v) or "/" in v:
        raise PydanticCustomError("viper_host", "not a host name or address: {got}", {"got": repr(v)})
    return v


def _serial_port(port: str) -> str:
    if "://" not in port:
        return port
    u = urlparse(port)
    if u.scheme not in ("socket", "rfc2217", "loop"):
        raise PydanticCustomError("viper_port", "unsupported URL scheme {s} (use a device path, socket://host:port "
                                  "or rfc2217://host:port)", {"s": repr(u.scheme)})
    if u.scheme != "loop":
        try:
            p = u.port
        except ValueError:
            p = None
        if not u.hostname or not p:
            raise PydanticCustomError("viper_port", "URL needs host and port: {got}", {"got": repr(port)})
    return port


def _source(s: Any) -> Any:
    if isinstance(s, bool) or not isinstance(s, (int, str)) or s == "":
        raise PydanticCustomError("viper_source", "must be a device index or a path, got {got}", {"got": repr(s)})
    if isinstance(s, int) and s < 0:
        raise PydanticCustomError("viper_source", "device index {s} must be >= 0", {"s": s})
    return s


Host = Annotated[Text, AfterValidator(_host)]
SerialPort = Annotated[Text, AfterValidator(_serial_port)]
Positive = Annotated[Number, Field(gt=0)]


# --------------------------------------------------------------------------- robot
class RobotModel(ConfigModel):
    backend: RobotBackend
    host: Maybe[Host] = None
    options: dict[str, Any] = {}                # the backend's, checked when it is built (drivers/factory.py)
    connect_timeout_s: Number = Field(default=5.0, gt=0, le=MAX_TIMEOUT_S)
    move_timeout_s: Number = Field(default=60.0, gt=0, le=MAX_TIMEOUT_S)
    frequency_hz: Maybe[Number] = Field(default=None, gt=0, le=500)

    @model_validator(mode="after")
    def _address(self) -> RobotModel:
        if self.backend == "ur_rtde" and self.host is None:
            raise problem("host", "missing (the ur_rtde backend needs the controller's address)")
        return self


class PoseToleranceModel(ConfigModel):
    translation_mm: Number = Field(gt=0)
    rotation_rad: Number = Field(gt=0)


class CameraBodyModel(ConfigModel):
    size_mm: Vector(3, gt=0)             # type: ignore[valid-type]
    clearance_mm: Number = Field(default=10.0, ge=0, le=1000)


class JointLimitsModel(ConfigModel):
    lower: Vector(6)                            # type: ignore[valid-type]
    upper: Vector(6)                            # type: ignore[valid-type]

    @model_validator(mode="after")
    def _ordered(self) -> JointLimitsModel:
        p = Problems()
        for j, (lo, hi) in enumerate(zip(self.lower, self.upper)):
            if not -2 * math.pi - 1e-9 <= lo < hi <= 2 * math.pi + 1e-9:
                p.add(f"lower[{j}]", f"joint {j + 1}: need -2 pi <= lower < upper <= 2 pi, got [{lo:g}, {hi:g}]")
        p.raise_if_any()
        return self


class DhModel(ConfigModel):
    a_mm: Vector(6)                             # type: ignore[valid-type]
    d_mm: Vector(6)                             # type: ignore[valid-type]
    alpha_rad: Vector(6)                        # type: ignore[valid-type]


class RobotErrorModel(ConfigModel):
    """sd of a positioning error: random per pose, and systematic per run; the seed of both."""
    translation_sd_mm: Maybe[Number] = Field(default=None, ge=0, le=100)
    rotation_sd_rad: Maybe[Number] = Field(default=None, ge=0, le=1)
    systematic_translation_sd_mm: Maybe[Number] = Field(default=None, ge=0, le=100)
    systematic_rotation_sd_rad: Maybe[Number] = Field(default=None, ge=0, le=1)
    seed: Maybe[Integer] = Field(default=None, ge=0, le=2**32 - 1)


# --------------------------------------------------------------------------- lens
class LensCalibrationModel(ConfigModel):
    """The lens tables; their rows are checked by LensTable.from_tables (common/lens_table.py)."""
    focus: Any
    aperture: Any
    _table: LensTable | None = PrivateAttr(None)

    @property
    def table(self) -> LensTable:
        assert self._table is not None          # set by _tables, which every valid model has passed
        return self._table

    @model_validator(mode="after")
    def _tables(self) -> LensCalibrationModel:
        try:
            self._table = LensTable.from_tables(self.focus, self.aperture)
        except ValueError as exc:
            sub, _, reason = str(exc).partition(": ")
            raise problem(sub, reason or str(exc)) from None
        return self


class LensSimModel(ConfigModel):
    focus_range_counts: Maybe[Integer] = Field(default=None, ge=1)
    aperture_max_step: Maybe[Integer] = Field(default=None, ge=1)
    lens_id: Maybe[Text] = None
    serial: Maybe[Text] = None
    move_s_per_1000_counts: Maybe[Number] = Field(default=None, ge=0)
    learn_s: Maybe[Number] = Field(default=None, ge=0)


class LensModel(ConfigModel):
    backend: LensBackend
    port: Maybe[SerialPort] = None
    calibration: LensCalibrationModel
    sim: LensSimModel = LensSimModel()
    baudrate: Integer = Field(default=115200, ge=1200)
    timeout_s: Number = Field(default=1.0, gt=0, le=MAX_TIMEOUT_S)
    move_timeout_s: Number = Field(default=15.0, gt=0, le=MAX_TIMEOUT_S)
    learn_timeout_s: Number = Field(default=60.0, gt=0, le=MAX_TIMEOUT_S)
    focus_tolerance_counts: Integer = Field(default=0, ge=0, le=100)

    @model_validator(mode="after")
    def _port_and_ranges(self) -> LensModel:
        p = Problems()
        if self.backend == "ef232" and self.port is None:
            p.add("port", "missing (device path such as /dev/ttyUSB0, or socket://host:port)")
        table = self.calibration.table
        fr, am = self.sim.focus_range_counts, self.sim.aperture_max_step
        if fr is not None and table.focus_count_range[1] > fr:
            p.add("calibration.focus", f"table reaches {table.focus_count_range[1]} counts, beyond the "
                  f"simulated lens's focus range {fr} (lens.sim.focus_range_counts)")
        if am is not None and table.aperture_step_range[1] > am:
            p.add("calibration.aperture", f"table reaches step {table.aperture_step_range[1]}, beyond the "
                  f"simulated lens's last step {am} (lens.sim.aperture_max_step)")
        p.raise_if_any()
        return self


# --------------------------------------------------------------------------- camera
class IntrinsicsModel(ConfigModel):
    pixel_pitch_mm: Vector(2, gt=0)      # type: ignore[valid-type]
    width_px: Integer = Field(ge=1, le=MAX_SENSOR_SIDE_PX)
    height_px: Integer = Field(ge=1, le=MAX_SENSOR_SIDE_PX)
    focal_length_mm: Number = Field(gt=0)

    @model_validator(mode="after")
    def _sensor(self) -> IntrinsicsModel:
        p = Problems()
        for i, v in enumerate(self.pixel_pitch_mm):
            if v > MAX_PIXEL_PITCH_MM:
                p.add(f"pixel_pitch_mm[{i}]", f"{v:g} mm is above the limit <= {MAX_PIXEL_PITCH_MM:g} mm "
                      "(pixel pitch is given in mm, e.g. 0.0055)")
        w, h = self.width_px, self.height_px
        if w * h > MAX_SENSOR_PIXELS:
            p.add("width_px", f"{w} x {h} px = {w * h / 1e6:g} MP is above the limit of "
                  f"{MAX_SENSOR_PIXELS / 1e6:g} MP")
        p.raise_if_any()
        return self


class CameraSimModel(ConfigModel):
    pattern: Maybe[Literal["checker"]] = None
    noise_dn: Maybe[Number] = Field(default=None, ge=0)
    seed: Maybe[Integer] = Field(default=None, ge=0)
    nominal_exposure_us: Maybe[Number] = Field(default=None, gt=0)
    # the simulated lens's true imperfections, applied by the renderer (sim/lens_distortion.py)
    distortion: Maybe[Vector(5)] = None                 # type: ignore[valid-type]  # k1 k2 p1 p2 k3
    principal_offset_px: Maybe[Vector(2)] = None        # type: ignore[valid-type]  # true - centre
    # the simulated cell's true hand-eye and fixture (pose6, as tcp_T_cam and base_T_part), where the renderer
    # puts the camera and the fixture whatever the config's (calibrated or nominal) values say; absent: those
    true_tcp_T_cam: Maybe[Vector(6)] = None             # type: ignore[valid-type]
    true_base_T_part: Maybe[Vector(6)] = None           # type: ignore[valid-type]
    interface: Maybe[Text] = None       # genicam: the network interface the GigE emulator serves on (lo)
    # genicam: the GigE emulator takes a run's scene on this 127.0.0.1 port (sim/gige_scene.py)
    scene_port: Maybe[Integer] = Field(default=None, ge=1, le=65535)
    noise_scale: Maybe[Number] = Field(default=None, gt=0)   # x the rendering sensor's noise sd (sim/render.py)


def _when(v: Any) -> Any:
    """An ISO 8601 date or date-time (a string, or a date YAML already parsed) -> aware datetime (UTC
    when no zone is given)."""
    if isinstance(v, _dt.datetime):
        when = v
    elif isinstance(v, _dt.date):
        when = _dt.datetime(v.year, v.month, v.day)
    elif isinstance(v, str):
        try:
            when = _dt.datetime.fromisoformat(v.strip())
        except ValueError:
            raise PydanticCustomError("viper_date", "not an ISO 8601 date (2026-12-24 or 2026-12-24T18:00:00+00:00), "
                                      "got {got}", {"got": repr(v)}) from None
    else:
        raise PydanticCustomError("viper_date", "must be an ISO 8601 date, got {got}", {"got": repr(v)})
    return when if when.tzinfo is not None else when.replace(tzinfo=_dt.timezone.utc)


def _focus(v: Any) -> Any:
    if isinstance(v, str) and v.strip().lower() in ("inf", "infinity", ".inf"):
        return math.inf
    if isinstance(v, float) and v == math.inf:
        return v
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
        raise PydanticCustomError("viper_focus", "must be a distance in mm > 0 or inf (focused at infinity), "
                                  "got {got}", {"got": repr(v)})
    return float(v)


When = Annotated[Any, AfterValidator(_when)]
FocusDistance = Annotated[Any, AfterValidator(_focus)]


class CalibratedIntrinsicsModel(ConfigModel):
    fx_px: Positive
    fy_px: Positive
    cx_px: Number
    cy_px: Number
    distortion: Vector(5)                       # type: ignore[valid-type]  # k1 k2 p1 p2 k3 (OpenCV)
    width_px: Integer = Field(ge=1, le=MAX_SENSOR_SIDE_PX)
    height_px: Integer = Field(ge=1, le=MAX_SENSOR_SIDE_PX)


class CalibrationSdModel(ConfigModel):
    """sd of each calibrated parameter (px for fx..cy); absent: not reported."""
    fx: Maybe[Number] = Field(default=None, ge=0)
    fy: Maybe[Number] = Field(default=None, ge=0)
    cx: Maybe[Number] = Field(default=None, ge=0)
    cy: Maybe[Number] = Field(default=None, ge=0)
    k1: Maybe[Number] = Field(default=None, ge=0)
    k2: Maybe[Number] = Field(default=None, ge=0)
    p1: Maybe[Number] = Field(default=None, ge=0)
    p2: Maybe[Number] = Field(default=None, ge=0)
    k3: Maybe[Number] = Field(default=None, ge=0)


class ProvenanceModel(ConfigModel):
    """Where a calibration comes from (``viper calibrate intrinsics`` writes every key)."""
    date: When
    method: Text
    rms_px: Number = Field(ge=0)
    coverage: Number = Field(ge=0, le=1)
    views: list[Any] = Field(min_length=1)
    target: Any = None
    dropped: list[Any] = []


class CameraCalibrationModel(ConfigModel):
    """``camera.calibration``: the calibrated intrinsics and distortion, their sd, the lens focus
    the images were taken at, and the provenance (required: a calibration nobody can trace is refused)."""
    intrinsics: CalibratedIntrinsicsModel
    focus_distance_mm: FocusDistance
    provenance: ProvenanceModel
    sd: CalibrationSdModel = CalibrationSdModel()


class HandEyeProvenanceModel(ConfigModel):
    """Where a hand-eye calibration comes from (``viper calibrate hand-eye`` writes every key)."""
    date: When
    method: Text
    views: list[Any] = Field(min_length=1)
    residual_rms_mm: Number = Field(ge=0)
    target: Any = None
    fixture_T_target: Maybe[Vector(6)] = None            # type: ignore[valid-type]
    consistency_mm: dict[str, Any] = {}
    focus_distance_mm: Maybe[Number] = None
    dropped: list[Any] = []


class HandEyeCalibrationModel(ConfigModel):
    """``hand_eye_calibration``: the sd of the calibrated tcp_T_cam and base_T_part (pose6 components,
    mm and rad, in each transform's own frame) and the provenance; the values are tcp_T_cam and base_T_part."""
    tcp_T_cam_sd: Vector(6)                               # type: ignore[valid-type]
    base_T_part_sd: Vector(6)                             # type: ignore[valid-type]
    provenance: HandEyeProvenanceModel


class GenicamModel(ConfigModel):
    """``camera.genicam``: the GenICam camera (backend genicam, drivers/genicam_camera.py)."""
    device: Text                       # serial number, user id (DeviceUserID), device id, IP or MAC
    pixel_format: Literal["Mono8", "Mono12", "Mono16"] = "Mono8"
    offset_x: Integer = Field(default=0, ge=0)
    offset_y: Integer = Field(default=0, ge=0)
    packet_size: Maybe[Integer] = Field(default=None, ge=576, le=16000)   # GigE bytes per packet; None: negotiated
    packet_resend: Bool = True
    stream_buffers: Integer = Field(default=4, ge=2, le=64)


class CameraModel(ConfigModel):
    backend: CameraBackend
    source: Annotated[Any, AfterValidator(_source)] = None
    sim: CameraSimModel = CameraSimModel()
    intrinsics: IntrinsicsModel
    calibration: Maybe[CameraCalibrationModel] = None
    exposure_us: Number = Field(default=10000.0, gt=0)
    gain_db: Number = Field(default=0.0, ge=0, le=48)
    exposure_unit_us: Number = Field(default=1.0, gt=0)
    capture_timeout_s: Number = Field(default=2.0, gt=0, le=MAX_TIMEOUT_S)
    black_level: Integer = Field(default=4, ge=0, le=254)
    saturation_level: Integer = Field(default=250, ge=1, le=255)
    max_black_fraction: Number = Field(default=0.98, ge=0, le=1)
    max_saturated_fraction: Number = Field(default=0.98, ge=0, le=1)
    loop: Bool = False
    grayscale: Bool = True
    genicam: Maybe[GenicamModel] = None
    exposure_f_number: Maybe[Number] = Field(default=None, gt=0)   # exposure_us at this f-number, scaled to each setting's

    @model_validator(mode="after")
    def _source_fits_backend(self) -> CameraModel:
        if self.backend == "genicam" and self.genicam is None:
            raise problem("genicam", "missing (genicam.device: the camera's serial number, user id or address)")
        if self.backend in ("opencv", "replay") and self.source is None:
            raise problem("source", "missing (device index, device path, video file, image "
                                    "pattern, or for replay a folder)")
        if self.backend == "replay" and isinstance(self.source, int):
            raise problem("source", "replay needs a folder or a video file, not a device index")
        c, i = self.calibration, self.intrinsics
        if c is not None and (c.intrinsics.width_px, c.intrinsics.height_px) != (i.width_px, i.height_px):
            raise problem("calibration.intrinsics.width_px", f"the calibration's images are {c.intrinsics.width_px} x "
                          f"{c.intrinsics.height_px} px, the camera's {i.width_px} x {i.height_px} px "
                          f"(camera.intrinsics): calibrate at the camera's resolution")
        if c is not None and not c.focus_distance_mm > i.focal_length_mm:
            raise problem("calibration.focus_distance_mm", f"{c.focus_distance_mm:g} mm is not beyond the focal "
                          f"length {i.focal_length_mm:g} mm")
        return self


# --------------------------------------------------------------------------- plc
class SignalModel(ConfigModel):
    table: PlcTable
    address: Integer = Field(ge=0, le=65535)
    width: Integer = Field(default=1, ge=1, le=2)

    @model_validator(mode="after")
    def _fits(self) -> SignalModel:
        if self.table in BIT_TABLES and self.width != 1:
            raise problem("width", f"a {self.table} is one bit; width must be 1, got {self.width}")
        if self.address + self.width - 1 > 65535:
            raise problem("address", f"{self.address} + width {self.width} runs past the last address 65535")
        return self


class FeederModel(ConfigModel):
    parts: Maybe[Integer] = Field(default=None, ge=0, le=10**9)
    first_part_id: Maybe[Integer] = Field(default=None, ge=0, le=2**32 - 1)
    result_timeout_s: Maybe[Number] = Field(default=None, ge=0, le=MAX_TIMEOUT_S)
    ack_timeout_s: Maybe[Number] = Field(default=None, ge=0, le=MAX_TIMEOUT_S)
    interval_s: Maybe[Number] = Field(default=None, ge=0)
    heartbeat_timeout_s: Maybe[Number] = Field(default=None, gt=0, le=MAX_TIMEOUT_S)
    same_part: Maybe[bool] = None      # type-1: the first part id presented every time (sim/sim_cell.py)


class PlcSimModel(ConfigModel):
    feeder: Maybe[FeederModel] = None


class PlcModel(ConfigModel):
    backend: PlcBackend
    host: Maybe[Host] = None
    sim: PlcSimModel = PlcSimModel()
    signals: dict[str, SignalModel]
    heartbeat_period_s: Maybe[Number] = Field(default=None, gt=0, le=MAX_TIMEOUT_S)
    port: Integer = Field(default=502, ge=1, le=65535)
    device_id: Integer = Field(default=1, ge=0, le=255)
    timeout_s: Number = Field(default=1.0, gt=0, le=MAX_TIMEOUT_S)
    retries: Integer = Field(default=0, ge=0, le=10)
    repeated_part_id: RepeatedPartIdPolicy = "reinspect"
    busy_min_s: Number = Field(default=0.1, gt=0, le=10.0)

    @model_validator(mode="after")
    def _handshake(self) -> PlcModel:
        p = Problems()
        if self.backend == "modbus" and self.host is None:
            p.add("host", "missing (the modbus backend needs the PLC's address)")
        _signal_map(self.signals, p)
        p.raise_if_any()
        return self


def _signal_map(sig: dict[str, SignalModel], p: Problems) -> None:
    """The register map's rules: no overlaps within a table, every handshake signal present,
    of the right kind and width (docs/drivers.md, "Station <-> PLC handshake")."""
    by_table: dict[str, list[tuple[str, SignalModel]]] = {}
    for name, s in sig.items():
        by_table.setdefault(s.table, []).append((name, s))
    for table, specs in by_table.items():
        specs.sort(key=lambda ns: ns[1].address)
        for (na, a), (nb, b) in zip(specs, specs[1:]):
            if b.address < a.address + a.width:
                p.add(f"signals.{nb}.address", f"{table} address {b.address} overlaps signal '{na}' "
                      f"(addresses {a.address}..{a.address + a.width - 1})")
    for name in PLC_OWNED_SIGNALS + STATION_OWNED_SIGNALS:
        if name not in sig:
            p.add(f"signals.{name}", f"missing: the station/PLC handshake needs '{name}' "
                  f"({SIGNAL_PURPOSE[name]}; docs/drivers.md)")
    for name in STATION_OWNED_SIGNALS + OPTIONAL_STATION_SIGNALS:
        if name in sig and sig[name].table not in WRITABLE_TABLES:
            p.add(f"signals.{name}.table", f"the station writes '{name}', so it must be a "
                  f"coil or holding_register, not a {sig[name].table}")
    for name in BIT_SIGNALS:
        if name in sig and sig[name].table not in BIT_TABLES and sig[name].width != 1:
            p.add(f"signals.{name}.width", "a bit signal held in a register must have width 1")
    for name in ("part_id", "part_id_out", "inspection_id", "result_code"):
        if name in sig and sig[name].table in BIT_TABLES:
            p.add(f"signals.{name}.table", f"'{name}' is a number: it must be a register, "
                  f"not a {sig[name].table}")
    if "part_id_out" in sig and "part_id" in sig and sig["part_id_out"].width < sig["part_id"].width:
        p.add("signals.part_id_out.width", f"width {sig['part_id_out'].width} cannot echo "
              f"'part_id' of width {sig['part_id'].width}")
    if "inspection_id" in sig and sig["inspection_id"].width != 2:
        p.add("signals.inspection_id.width", "must be 2 (a 32-bit register pair): the inspection "
              "id is monotonic over the results store's life and must not wrap at 65535")
    known = PLC_OWNED_SIGNALS + STATION_OWNED_SIGNALS + OPTIONAL_STATION_SIGNALS
    for name in sig:
        if name not in known:       # a misspelt signal would leave its register unread or unwritten
            p.add(f"signals.{name}", f"unknown signal{did_you_mean(name, known)} (signals: {', '.join(known)})")


# --------------------------------------------------------------------------- the cell
class CellModel(ConfigModel):
    """A cell config file. Fields in the order their problems are listed."""
    pose_tolerance: PoseToleranceModel
    camera_body: CameraBodyModel
    joint_limits_rad: JointLimitsModel | None = None
    ur5e_dh: DhModel | None = None
    robot_error: RobotErrorModel | None = None
    obstacles: list[Any] | None = None          # each obstacle: planner/obstacles.py parse_obstacles
    collision: CollisionSectionModel | None = None   # drivers/collision_schema.py (planner/collision/)
    name: Text
    robot: RobotModel
    lens: LensModel
    camera: CameraModel
    plc: PlcModel
    home_pose: Vector(6)                        # type: ignore[valid-type]
    tcp_T_cam: Vector(6)                        # type: ignore[valid-type]
    base_T_part: Vector(6)                      # type: ignore[valid-type]
    hand_eye_calibration: HandEyeCalibrationModel | None = None   # viper calibrate hand-eye --write-cell
    fiducials: FiducialsModel | None = None     # markers on the fixture: drivers/fiducial_schema.py
