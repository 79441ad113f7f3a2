"""The cell config's validators (``_Checker``: mapping, number, string, boolean, vector, each
raising ConfigError naming file and field) and the parsers of its device sections: robot,
lens, camera, plc (with the signal map). drivers/cell_config.py checks the top level and the
small sections and calls these.
"""
from __future__ import annotations

import copy
import math
import os
from typing import Any, Literal, NoReturn, overload
from urllib.parse import urlparse

from common.errors import unknown_key_reason, unknown_value_reason
from common.limits import MAX_PIXEL_PITCH_MM, MAX_SENSOR_PIXELS, MAX_SENSOR_SIDE_PX
from common.lens_table import LensTable

from .cell_records import (BIT_SIGNALS, BIT_TABLES, CAMERA_BACKENDS, LENS_BACKENDS, OPTIONAL_STATION_SIGNALS,
                           PLC_BACKENDS, PLC_OWNED_SIGNALS, PLC_TABLES, REPEATED_PART_ID_POLICIES, ROBOT_BACKENDS,
                           SIGNAL_PURPOSE, STATION_OWNED_SIGNALS, CameraConfig, CameraIntrinsics, LensConfig,
                           PlcConfig, RobotConfig, SignalSpec)
from .errors import ConfigError


# --------------------------------------------------------------------------- checks
class _Checker:
    """Small validators that raise ConfigError naming file and field."""

    def __init__(self, file: str):
        self.file = file

    def fail(self, fld: str, reason: str) -> NoReturn:
        raise ConfigError(self.file, fld, reason)

    def mapping(self, value, fld: str, *, allowed: tuple[str, ...] | None = None,
                required: tuple[str, ...] = ()) -> dict:
        if not isinstance(value, dict):
            self.fail(fld, f"expected a mapping, got {type(value).__name__}")
        for k in value:
            if not isinstance(k, str):
                self.fail(fld, f"keys must be strings, got {k!r}")
        if allowed is not None:
            unknown = sorted(set(value) - set(allowed))
            if unknown:
                self.fail(f"{fld}.{unknown[0]}" if fld else unknown[0], unknown_key_reason(unknown[0], allowed))
        for k in required:
            if k not in value:
                self.fail(f"{fld}.{k}" if fld else k, "missing")
        return value

    @overload
    def number(self, value: Any, fld: str, *, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False, integer: Literal[True]) -> int: ...

    @overload
    def number(self, value: Any, fld: str, *, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False, integer: Literal[False] = False) -> float: ...

    def number(self, value: Any, fld: str, *, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False, integer: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(fld, f"expected a number, got {value!r}")
        if integer and (not isinstance(value, int) and not float(value).is_integer()):
            self.fail(fld, f"expected an integer, got {value!r}")
        if not math.isfinite(float(value)):
            self.fail(fld, f"must be finite, got {value!r}")
        if lo is not None and (value <= lo if lo_open else value < lo):
            self.fail(fld, f"{value!r} is below the limit {'>' if lo_open else '>='} {lo:g}")
        if hi is not None and value > hi:
            self.fail(fld, f"{value!r} is above the limit <= {hi:g}")
        return int(value) if integer else float(value)

    def string(self, value, fld: str, *, choices: tuple[str, ...] | None = None) -> str:
        if not isinstance(value, str) or not value:
            self.fail(fld, f"expected a non-empty string, got {value!r}")
        if choices is not None and value not in choices:
            self.fail(fld, unknown_value_reason(value, choices))
        return value

    def boolean(self, value, fld: str) -> bool:
        if not isinstance(value, bool):
            self.fail(fld, f"expected true or false, got {value!r}")
        return value

    def vector(self, value, fld: str, n: int, *, positive: bool = False) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or len(value) != n:
            self.fail(fld, f"expected a list of {n} numbers, got {value!r}")
        return tuple(self.number(v, f"{fld}[{i}]", lo=0.0 if positive else None,
                                 lo_open=positive) for i, v in enumerate(value))


# --------------------------------------------------------------------------- device sections
def _check_host(c: _Checker, value, fld: str) -> str:
    host = c.string(value, fld)
    if any(ch.isspace() for ch in host) or "/" in host:
        c.fail(fld, f"not a host name or address: {host!r}")
    return host


def _parse_robot(c: _Checker, d) -> RobotConfig:
    d = c.mapping(d, "robot", required=("backend",),
                  allowed=("backend", "host", "connect_timeout_s", "move_timeout_s",
                           "frequency_hz", "options"))
    backend = c.string(d["backend"], "robot.backend", choices=ROBOT_BACKENDS)
    host = None
    if backend == "ur_rtde":
        if "host" not in d:
            c.fail("robot.host", "missing (the ur_rtde backend needs the controller's address)")
    if "host" in d:
        host = _check_host(c, d["host"], "robot.host")
    options = c.mapping(d.get("options", {}), "robot.options")
    return RobotConfig(
        backend=backend, host=host,
        connect_timeout_s=c.number(d.get("connect_timeout_s", 5.0), "robot.connect_timeout_s", lo=0, lo_open=True),
        move_timeout_s=c.number(d.get("move_timeout_s", 60.0), "robot.move_timeout_s", lo=0, lo_open=True),
        frequency_hz=(c.number(d["frequency_hz"], "robot.frequency_hz", lo=0, lo_open=True, hi=500)
                      if "frequency_hz" in d else None),
        options=copy.deepcopy(options))


def _check_serial_port(c: _Checker, value, fld: str) -> str:
    port = c.string(value, fld)
    if "://" in port:
        u = urlparse(port)
        if u.scheme not in ("socket", "rfc2217", "loop"):
            c.fail(fld, f"unsupported URL scheme {u.scheme!r} (use a device path, socket://host:port "
                        "or rfc2217://host:port)")
        if u.scheme != "loop":
            try:
                p = u.port
            except ValueError:
                p = None
            if not u.hostname or not p:
                c.fail(fld, f"URL needs host and port: {port!r}")
    return port


def _parse_lens(c: _Checker, d) -> LensConfig:
    d = c.mapping(d, "lens", required=("backend", "calibration"),
                  allowed=("backend", "port", "baudrate", "timeout_s", "move_timeout_s",
                           "learn_timeout_s", "focus_tolerance_counts", "calibration", "sim"))
    backend = c.string(d["backend"], "lens.backend", choices=LENS_BACKENDS)
    port = None
    if backend == "ef232" and "port" not in d:
        c.fail("lens.port", "missing (device path such as /dev/ttyUSB0, or socket://host:port)")
    if "port" in d:
        port = _check_serial_port(c, d["port"], "lens.port")
    cal = c.mapping(d["calibration"], "lens.calibration", allowed=("focus", "aperture"),
                    required=("focus", "aperture"))
    try:
        calibration = LensTable.from_tables(cal["focus"], cal["aperture"])
    except ValueError as exc:
        msg = str(exc)
        sub, _, reason = msg.partition(": ")
        c.fail(f"lens.calibration.{sub}", reason or msg)
    sim = c.mapping(d.get("sim", {}), "lens.sim",
                    allowed=("focus_range_counts", "aperture_max_step", "lens_id", "serial",
                             "move_s_per_1000_counts", "learn_s"))
    if "focus_range_counts" in sim:
        fr = c.number(sim["focus_range_counts"], "lens.sim.focus_range_counts", lo=1, integer=True)
        if calibration.focus_count_range[1] > fr:
            c.fail("lens.calibration.focus", f"table reaches {calibration.focus_count_range[1]} counts, "
                   f"beyond the simulated lens's focus range {fr} (lens.sim.focus_range_counts)")
    if "aperture_max_step" in sim:
        am = c.number(sim["aperture_max_step"], "lens.sim.aperture_max_step", lo=1, integer=True)
        if calibration.aperture_step_range[1] > am:
            c.fail("lens.calibration.aperture", f"table reaches step {calibration.aperture_step_range[1]}, "
                   f"beyond the simulated lens's last step {am} (lens.sim.aperture_max_step)")
    for k in ("move_s_per_1000_counts", "learn_s"):
        if k in sim:
            c.number(sim[k], f"lens.sim.{k}", lo=0)
    for k in ("lens_id", "serial"):
        if k in sim:
            c.string(sim[k], f"lens.sim.{k}")
    return LensConfig(
        backend=backend, calibration=calibration, port=port,
        baudrate=c.number(d.get("baudrate", 115200), "lens.baudrate", lo=1200, integer=True),
        timeout_s=c.number(d.get("timeout_s", 1.0), "lens.timeout_s", lo=0, lo_open=True),
        move_timeout_s=c.number(d.get("move_timeout_s", 15.0), "lens.move_timeout_s", lo=0, lo_open=True),
        learn_timeout_s=c.number(d.get("learn_timeout_s", 60.0), "lens.learn_timeout_s", lo=0, lo_open=True),
        focus_tolerance_counts=c.number(d.get("focus_tolerance_counts", 0), "lens.focus_tolerance_counts",
                                        lo=0, hi=100, integer=True),
        sim=copy.deepcopy(sim))


def _parse_intrinsics(c: _Checker, d) -> CameraIntrinsics:
    d = c.mapping(d, "camera.intrinsics",
                  required=("pixel_pitch_mm", "width_px", "height_px", "focal_length_mm"),
                  allowed=("pixel_pitch_mm", "width_px", "height_px", "focal_length_mm"))
    pp = c.vector(d["pixel_pitch_mm"], "camera.intrinsics.pixel_pitch_mm", 2, positive=True)
    for i, v in enumerate(pp):
        if v > MAX_PIXEL_PITCH_MM:
            c.fail(f"camera.intrinsics.pixel_pitch_mm[{i}]", f"{v:g} mm is above the limit <= {MAX_PIXEL_PITCH_MM:g} mm "
                   "(pixel pitch is given in mm, e.g. 0.0055)")
    w = c.number(d["width_px"], "camera.intrinsics.width_px", lo=1, hi=MAX_SENSOR_SIDE_PX, integer=True)
    h = c.number(d["height_px"], "camera.intrinsics.height_px", lo=1, hi=MAX_SENSOR_SIDE_PX, integer=True)
    if w * h > MAX_SENSOR_PIXELS:
        c.fail("camera.intrinsics.width_px", f"{w} x {h} px = {w * h / 1e6:g} MP is above the limit of "
                                             f"{MAX_SENSOR_PIXELS / 1e6:g} MP")
    return CameraIntrinsics(
        pixel_pitch_mm=(pp[0], pp[1]), width_px=w, height_px=h,
        focal_length_mm=c.number(d["focal_length_mm"], "camera.intrinsics.focal_length_mm",
                                 lo=0, lo_open=True))


def _parse_camera(c: _Checker, d, base_dir: str) -> CameraConfig:
    d = c.mapping(d, "camera", required=("backend", "intrinsics"),
                  allowed=("backend", "source", "exposure_us", "gain_db", "exposure_unit_us",
                           "capture_timeout_s", "black_level", "saturation_level",
                           "max_black_fraction", "max_saturated_fraction", "loop", "grayscale",
                           "intrinsics", "sim"))
    backend = c.string(d["backend"], "camera.backend", choices=CAMERA_BACKENDS)
    source: int | str | None = None
    if backend in ("opencv", "replay") and "source" not in d:
        c.fail("camera.source", "missing (device index, device path, video file, image "
                                "pattern, or for replay a folder)")
    if "source" in d:
        s = d["source"]
        if isinstance(s, bool) or not isinstance(s, (int, str)) or s == "":
            c.fail("camera.source", f"expected a device index or a path, got {s!r}")
        if isinstance(s, int):
            if s < 0:
                c.fail("camera.source", f"device index {s} is below the limit >= 0")
            if backend == "replay":
                c.fail("camera.source", "replay needs a folder or a video file, not a device index")
            source = s
        else:
            source = s if (os.path.isabs(s) or s.startswith("/dev/")) else os.path.normpath(
                os.path.join(base_dir, s))
    sim = c.mapping(d.get("sim", {}), "camera.sim", allowed=("pattern", "noise_dn", "seed",
                                                            "nominal_exposure_us"))
    if "pattern" in sim:
        c.string(sim["pattern"], "camera.sim.pattern", choices=("checker",))
    if "noise_dn" in sim:
        c.number(sim["noise_dn"], "camera.sim.noise_dn", lo=0)
    if "seed" in sim:
        c.number(sim["seed"], "camera.sim.seed", lo=0, integer=True)
    if "nominal_exposure_us" in sim:
        c.number(sim["nominal_exposure_us"], "camera.sim.nominal_exposure_us", lo=0, lo_open=True)
    return CameraConfig(
        backend=backend, intrinsics=_parse_intrinsics(c, d["intrinsics"]), source=source,
        exposure_us=c.number(d.get("exposure_us", 10000.0), "camera.exposure_us", lo=0, lo_open=True),
        gain_db=c.number(d.get("gain_db", 0.0), "camera.gain_db", lo=0, hi=48),
        exposure_unit_us=c.number(d.get("exposure_unit_us", 1.0), "camera.exposure_unit_us", lo=0, lo_open=True),
        capture_timeout_s=c.number(d.get("capture_timeout_s", 2.0), "camera.capture_timeout_s", lo=0, lo_open=True),
        black_level=c.number(d.get("black_level", 4), "camera.black_level", lo=0, hi=254, integer=True),
        saturation_level=c.number(d.get("saturation_level", 250), "camera.saturation_level", lo=1, hi=255,
                                  integer=True),
        max_black_fraction=c.number(d.get("max_black_fraction", 0.98), "camera.max_black_fraction", lo=0, hi=1),
        max_saturated_fraction=c.number(d.get("max_saturated_fraction", 0.98), "camera.max_saturated_fraction",
                                        lo=0, hi=1),
        loop=c.boolean(d.get("loop", False), "camera.loop"),
        grayscale=c.boolean(d.get("grayscale", True), "camera.grayscale"),
        sim=copy.deepcopy(sim))


def _parse_signals(c: _Checker, d) -> dict[str, SignalSpec]:
    d = c.mapping(d, "plc.signals")
    out: dict[str, SignalSpec] = {}
    for name, spec in d.items():
        fld = f"plc.signals.{name}"
        spec = c.mapping(spec, fld, allowed=("table", "address", "width"), required=("table", "address"))
        table = c.string(spec["table"], f"{fld}.table", choices=PLC_TABLES)
        address = c.number(spec["address"], f"{fld}.address", lo=0, hi=65535, integer=True)
        width = c.number(spec.get("width", 1), f"{fld}.width", lo=1, hi=2, integer=True)
        if table in BIT_TABLES and width != 1:
            c.fail(f"{fld}.width", f"a {table} is one bit; width must be 1, got {width}")
        if address + width - 1 > 65535:
            c.fail(f"{fld}.address", f"{address} + width {width} runs past the last address 65535")
        out[name] = SignalSpec(name, table, address, width,
                               flag=name in BIT_SIGNALS and table not in BIT_TABLES)
    # overlapping addresses within one table
    by_table: dict[str, list[SignalSpec]] = {}
    for s in out.values():
        by_table.setdefault(s.table, []).append(s)
    for table, specs in by_table.items():
        specs.sort(key=lambda s: s.address)
        for a, b in zip(specs, specs[1:]):
            if b.address < a.address + a.width:
                c.fail(f"plc.signals.{b.name}.address",
                       f"{table} address {b.address} overlaps signal '{a.name}' "
                       f"(addresses {a.address}..{a.address + a.width - 1})")
    for name in PLC_OWNED_SIGNALS + STATION_OWNED_SIGNALS:
        if name not in out:
            c.fail(f"plc.signals.{name}", f"missing: the station/PLC handshake needs '{name}' "
                   f"({SIGNAL_PURPOSE[name]}; docs/drivers.md)")
    for name in STATION_OWNED_SIGNALS + OPTIONAL_STATION_SIGNALS:
        if name in out and not out[name].writable:
            c.fail(f"plc.signals.{name}.table", f"the station writes '{name}', so it must be a "
                   f"coil or holding_register, not a {out[name].table}")
    for name in BIT_SIGNALS:
        if name in out and not out[name].is_bit and out[name].width != 1:
            c.fail(f"plc.signals.{name}.width", "a bit signal held in a register must have width 1")
    for name in ("part_id", "part_id_out", "inspection_id", "result_code"):
        if out[name].is_bit:
            c.fail(f"plc.signals.{name}.table", f"'{name}' is a number: it must be a register, "
                   f"not a {out[name].table}")
    if out["part_id_out"].width < out["part_id"].width:
        c.fail("plc.signals.part_id_out.width", f"width {out['part_id_out'].width} cannot echo "
               f"'part_id' of width {out['part_id'].width}")
    if out["inspection_id"].width != 2:
        c.fail("plc.signals.inspection_id.width", "must be 2 (a 32-bit register pair): the inspection "
               "id is monotonic over the results store's life and must not wrap at 65535")
    return out


def _parse_plc(c: _Checker, d) -> PlcConfig:
    d = c.mapping(d, "plc", required=("backend", "signals"),
                  allowed=("backend", "host", "port", "device_id", "timeout_s", "retries", "signals", "sim",
                           "heartbeat_period_s", "repeated_part_id"))
    backend = c.string(d["backend"], "plc.backend", choices=PLC_BACKENDS)
    host = None
    if backend == "modbus" and "host" not in d:
        c.fail("plc.host", "missing (the modbus backend needs the PLC's address)")
    if "host" in d:
        host = _check_host(c, d["host"], "plc.host")
    sim = c.mapping(d.get("sim", {}), "plc.sim", allowed=("feeder",))
    if "feeder" in sim:
        f = c.mapping(sim["feeder"], "plc.sim.feeder",
                      allowed=("parts", "first_part_id", "result_timeout_s", "ack_timeout_s",
                               "interval_s", "heartbeat_timeout_s"))
        if "parts" in f:
            c.number(f["parts"], "plc.sim.feeder.parts", lo=0, hi=10**9, integer=True)
        if "first_part_id" in f:
            c.number(f["first_part_id"], "plc.sim.feeder.first_part_id", lo=0, hi=2**32 - 1, integer=True)
        for k in ("result_timeout_s", "ack_timeout_s", "interval_s"):
            if k in f:
                c.number(f[k], f"plc.sim.feeder.{k}", lo=0)
        if "heartbeat_timeout_s" in f:
            c.number(f["heartbeat_timeout_s"], "plc.sim.feeder.heartbeat_timeout_s", lo=0, lo_open=True)
    signals = _parse_signals(c, d["signals"])
    heartbeat_period_s = None
    if "heartbeat_period_s" in d:
        heartbeat_period_s = c.number(d["heartbeat_period_s"], "plc.heartbeat_period_s", lo=0, lo_open=True)
    return PlcConfig(
        backend=backend, signals=signals, host=host,
        port=c.number(d.get("port", 502), "plc.port", lo=1, hi=65535, integer=True),
        device_id=c.number(d.get("device_id", 1), "plc.device_id", lo=0, hi=255, integer=True),
        timeout_s=c.number(d.get("timeout_s", 1.0), "plc.timeout_s", lo=0, lo_open=True),
        retries=c.number(d.get("retries", 0), "plc.retries", lo=0, hi=10, integer=True),
        sim=copy.deepcopy(sim), heartbeat_period_s=heartbeat_period_s,
        repeated_part_id=c.string(d.get("repeated_part_id", "reinspect"), "plc.repeated_part_id",
                                  choices=REPEATED_PART_ID_POLICIES))
