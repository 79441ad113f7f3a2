"""The cycle's configuration: cell- and recipe-level numbers, the PLC's signal names.

The repeated-part-id policies are the cell's (drivers/cell_records.py), re-exported here.

:class:`CycleConfig` is re-exported by controller/sequencer/cycle.py.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field, fields
from typing import Any

from pydantic import Field, create_model

from common.limits import MAX_TIMEOUT_S
from common.schema import ConfigModel, Integer, Maybe, Number, Text, validate
from drivers.cell_records import REPEATED_PART_ID_POLICIES, RepeatedPartIdPolicy

__all__ = ["CycleConfig", "DEFAULT_SIGNALS", "REPEATED_PART_ID_POLICIES"]

DEFAULT_SIGNALS = {
    "part_present": "part_present", "start": "start", "part_id_in": "part_id", "ack": "ack",
    "busy": "busy", "result_valid": "result_valid", "pass": "pass", "fail": "fail",
    "result_code": "result_code", "part_id_out": "part_id_out", "inspection_id": "inspection_id",
}


@dataclass
class CycleConfig:
    """Cell- and recipe-level numbers of the cycle (units in the names)."""
    speed_mm_s: float = 250.0
    acceleration_mm_s2: float = 1200.0
    move_timeout_s: float = 30.0
    pose_tol_mm: float = 0.1
    pose_tol_rad: float = 0.002
    focus_tol_counts: int = 0
    f_number_tol: float = 0.05          # relative
    capture_timeout_s: float = 2.0
    black_level: float = 2.0            # DN: a frame whose max is at or below is black
    min_std: float = 0.5                # DN: a frame flatter than this is refused
    part_timeout_s: float = 30.0        # wait for part_present + start (then: starved)
    ack_timeout_s: float = 5.0
    max_remeasure: int = 2
    poll_s: float = 0.005               # PLC polling period of the handshake's own waits
    busy_min_s: float = 0.1             # busy is up at least this long before result_valid rises, so a
                                        # PLC scanning slower than the station's quickest verdict (a stored
                                        # one told again: a few ms) still sees busy (plc.busy_min_s)
    repeated_part_id: str = "reinspect"  # reinspect | report_stored (a part id the store holds)
    remeasure_away_mm: float = 20.0     # retract along the flange's -z to move away and back
    exposure_us: float | None = None        # with exposure_f_number: the exposure at that f-number, scaled
    exposure_f_number: float | None = None  # to each setting's (camera.exposure_f_number; None: fixed exposure)
    camera_exposure_us: float | None = None  # the cell's camera.exposure_us: a plan's per-setting exposure
                                             # (planner/exposure.py) is a scale of it
    signals: dict = field(default_factory=lambda: dict(DEFAULT_SIGNALS))
    # the re-measure moves allowed on a cell with a collision model (controller/sequencer/remeasure.py
    # MoveCheck, set by controller/run_setup.py build_run_cell); None: nothing checked (no collision: section)
    moves: Any = field(default=None, compare=False, repr=False)

    def rest_outputs(self) -> dict:
        """Every station output of the handshake at rest, result_valid first."""
        sig = self.signals
        return {sig["result_valid"]: False, sig["pass"]: False, sig["fail"]: False, sig["busy"]: False,
                sig["result_code"]: 0, sig["part_id_out"]: 0, sig["inspection_id"]: 0}

    def trigger_signals(self) -> list[str]:
        """What the one consistent read of the trigger reads."""
        sig = self.signals
        return [sig["part_present"], sig["start"], sig["ack"], sig["part_id_in"]]

    @classmethod
    def from_cell_config(cls, cell_cfg, **overrides) -> "CycleConfig":
        """Take the cell's pose tolerance and timeouts (drivers.cell_config.CellConfig,
        read by attribute), then ``overrides`` (CycleConfig fields)."""
        kw: dict[str, Any] = {}
        tol = getattr(cell_cfg, "pose_tolerance", None)
        if tol is not None:
            kw["pose_tol_mm"] = float(tol.translation_mm)
            kw["pose_tol_rad"] = float(tol.rotation_rad)
        robot = getattr(cell_cfg, "robot", None)
        if robot is not None and getattr(robot, "move_timeout_s", None):
            kw["move_timeout_s"] = float(robot.move_timeout_s)
        cam = getattr(cell_cfg, "camera", None)
        if cam is not None and getattr(cam, "capture_timeout_s", None):
            kw["capture_timeout_s"] = float(cam.capture_timeout_s)
        if cam is not None and getattr(cam, "exposure_us", None):
            kw["camera_exposure_us"] = float(cam.exposure_us)
        if cam is not None and getattr(cam, "exposure_f_number", None):
            kw["exposure_us"], kw["exposure_f_number"] = float(cam.exposure_us), float(cam.exposure_f_number)
        plc = getattr(cell_cfg, "plc", None)
        if plc is not None and getattr(plc, "repeated_part_id", None):
            kw["repeated_part_id"] = str(plc.repeated_part_id)
        if plc is not None and getattr(plc, "busy_min_s", None):
            kw["busy_min_s"] = float(plc.busy_min_s)
        kw.update(overrides)
        return cls(**kw)

    @classmethod
    def from_dict(cls, data: dict, source: str = "<cycle>") -> "CycleConfig":
        """A CycleConfig from a mapping of its fields (every problem checked in one pass by the
        schema derived from the fields, :func:`_schema`; the first raised as ConfigError)."""
        model, errors = validate(_schema(), data, source)
        if errors:
            raise errors[0]
        kw = model.model_dump(exclude_unset=True) if model is not None else {}
        if "signals" in kw:
            kw["signals"] = dict(DEFAULT_SIGNALS) | {k: v for k, v in kw["signals"].items() if v is not None}
        return cls(**kw)


_Role: Any = Maybe[Text]                        # type: ignore[misc]  # a value, not an annotation
_ROLES: dict[str, Any] = {role: (_Role, None) for role in DEFAULT_SIGNALS}
_Signals = create_model("_Signals", __base__=ConfigModel, **_ROLES)     # the roles: 'pass' is no attribute name


@functools.cache
def _schema() -> type[ConfigModel]:
    """The schema of :meth:`CycleConfig.from_dict`, from the dataclass's own fields: a number
    >= 0 (> 0 for a time, ``_s``), an integer for the counts, the policy a choice, ``signals``
    a partial mapping role -> signal name."""
    spec: dict[str, Any] = {}
    for f in fields(CycleConfig):
        if f.name == "moves":                       # not configured: built from the cell's collision model
            continue
        if f.name == "signals":
            spec[f.name] = (_Signals, None)
        elif f.name == "repeated_part_id":
            spec[f.name] = (RepeatedPartIdPolicy, f.default)
        else:
            bound: dict[str, Any] = {"gt": 0} if f.name.endswith("_s") else {"ge": 0}
            if f.name.endswith("timeout_s") or f.name in ("poll_s", "busy_min_s"):
                bound["le"] = MAX_TIMEOUT_S             # a bound every OS timer holds (common/limits.py)
            typ = Integer if f.type in (int, "int") else Number
            default: Any = f.default
            spec[f.name] = (typ, Field(default=default, **bound))
    model: type[ConfigModel] = create_model("CycleConfigSchema", __base__=ConfigModel, **spec)
    return model


def setting_exposure(setting, cfg: CycleConfig) -> tuple[float | None, float | None]:
    """(exposure_us, at f-number) for the capture at ``setting`` (msgs.capture: the camera is set
    to it, corrected to the f-number the lens read back; (None, None): the exposure stays).
    A setting with a planned exposure (scale, f-number; planner/exposure.py): the cell's
    camera.exposure_us x scale at that f-number. Else the cell's rule (camera.exposure_f_number)."""
    planned = getattr(setting, "exposure", None)
    if planned is None:
        return cfg.exposure_us, cfg.exposure_f_number
    if cfg.camera_exposure_us is None:
        raise ValueError(f"setting {setting.index} sets the exposure as a scale of the cell's "
                         "camera.exposure_us, which this cycle was not given")
    scale, f_number = planned
    return float(cfg.camera_exposure_us) * float(scale), float(f_number)
