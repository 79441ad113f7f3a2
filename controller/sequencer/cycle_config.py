"""The cycle's configuration: cell- and recipe-level numbers, the PLC's signal names.

:class:`CycleConfig` is re-exported by controller/sequencer/cycle.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from drivers.errors import ConfigError

DEFAULT_SIGNALS = {
    "part_present": "part_present", "start": "start", "part_id_in": "part_id", "ack": "ack",
    "busy": "busy", "result_valid": "result_valid", "pass": "pass", "fail": "fail",
    "result_code": "result_code", "part_id_out": "part_id_out", "inspection_id": "inspection_id",
}
REPEATED_PART_ID_POLICIES = ("reinspect", "report_stored")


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
    repeated_part_id: str = "reinspect"  # reinspect | report_stored (a part id the store holds)
    remeasure_away_mm: float = 20.0     # retract along the flange's -z to move away and back
    signals: dict = field(default_factory=lambda: dict(DEFAULT_SIGNALS))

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
        plc = getattr(cell_cfg, "plc", None)
        if plc is not None and getattr(plc, "repeated_part_id", None):
            kw["repeated_part_id"] = str(plc.repeated_part_id)
        kw.update(overrides)
        return cls(**kw)

    @classmethod
    def from_dict(cls, data: dict, source: str = "<cycle>") -> "CycleConfig":
        if not isinstance(data, dict):
            raise ConfigError(source, "(top level)", "expected a mapping")
        known = {f.name: f for f in fields(cls)}
        kw: dict[str, Any] = {}
        for k, v in data.items():
            if k not in known:
                raise ConfigError(source, str(k), f"unknown key (allowed: {', '.join(known)})")
            if k == "repeated_part_id":
                if v not in REPEATED_PART_ID_POLICIES:
                    raise ConfigError(source, k, f"unknown policy {v!r} (choose one of: "
                                                 f"{', '.join(REPEATED_PART_ID_POLICIES)})")
                kw[k] = v
                continue
            if k == "signals":
                if not isinstance(v, dict) or not all(isinstance(x, str) and x for x in v.values()):
                    raise ConfigError(source, "signals", "expected a mapping of role -> signal name")
                bad = sorted(set(v) - set(DEFAULT_SIGNALS))
                if bad:
                    raise ConfigError(source, f"signals.{bad[0]}",
                                      f"unknown role (roles: {', '.join(DEFAULT_SIGNALS)})")
                kw[k] = dict(DEFAULT_SIGNALS) | v
                continue
            integer = k in ("focus_tol_counts", "max_remeasure")
            if isinstance(v, bool) or not isinstance(v, int if integer else (int, float)) \
                    or not math.isfinite(v):
                raise ConfigError(source, k, f"expected {'an integer' if integer else 'a number'}, got {v!r}")
            if v < 0 or (v == 0 and k.endswith("_s")):
                raise ConfigError(source, k, f"{v!r} must be {'> 0' if k.endswith('_s') else '>= 0'}")
            kw[k] = v
        return cls(**kw)
