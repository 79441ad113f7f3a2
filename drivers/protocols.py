"""Device capabilities as small ``typing.Protocol``s.

The sequencer sees only these. Units at this boundary are viper's: millimetres,
radians, 4x4 homogeneous transforms named ``a_T_b``. A backend converts to its
device's units (UR: metres and rotation vectors) inside itself.

Rules every backend follows (checked by the conformance tests):
- constructing a backend does no I/O; ``connect()`` is separate and idempotent;
- every blocking call has a timeout and raises ``drivers.errors.DeviceTimeout``
  when it runs out;
- failures are raised as the ``drivers.errors`` hierarchy, never as a library's
  own exception type;
- a set-point outside the device's range raises ``SetpointOutOfRange`` naming the
  value and the limit; nothing is clipped silently.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class RobotState:
    connected: bool
    mode: str                 # e.g. "RUNNING", "IDLE", "POWER_OFF", "DISCONNECTED"
    protective_stop: bool
    emergency_stop: bool
    program_running: bool = False

    @property
    def ready(self) -> bool:
        return self.connected and not self.protective_stop and not self.emergency_stop


@dataclass(frozen=True)
class LensPosition:
    focus_counts: int
    aperture_step: int
    f_number: float


@dataclass(frozen=True)
class Frame:
    image: np.ndarray         # (H, W) uint8/uint16 or (H, W, 3)
    timestamp: float          # seconds since the epoch
    exposure_us: float
    gain_db: float
    frame_id: int
    meta: dict = field(default_factory=dict)   # backend extras (e.g. sim ground truth)


@runtime_checkable
class Device(Protocol):
    name: str

    def connect(self) -> None: ...
    def close(self) -> None: ...


@runtime_checkable
class Robot(Device, Protocol):
    def move_to(self, base_T_tcp: np.ndarray, speed: float, acceleration: float,
                timeout: float | None = None) -> np.ndarray:
        """Linear move (mm/s, mm/s^2); blocks until done; returns the reached base_T_tcp."""
    def pose(self) -> np.ndarray:
        """Current base_T_tcp (4x4, mm)."""
    def stop(self) -> None: ...
    def state(self) -> RobotState: ...
    def recover(self) -> None:
        """Clear a protective stop where the controller allows it (operator request)."""


@runtime_checkable
class Lens(Device, Protocol):
    def initialize(self) -> None:
        """Aperture init and focus-range learning (the controller's start-up sequence)."""
    def set_focus(self, counts: int) -> int:
        """Absolute focus move; returns the position read back."""
    def set_aperture(self, f_number: float | None = None, step: int | None = None) -> LensPosition:
        """Absolute aperture move by f-number or controller step; returns the position read back."""
    def position(self) -> LensPosition: ...


@runtime_checkable
class Camera(Device, Protocol):
    def configure(self, exposure_us: float, gain_db: float) -> None: ...
    def capture(self, timeout: float | None = None) -> Frame: ...


@runtime_checkable
class Plc(Device, Protocol):
    def read(self, signal: str) -> int | bool:
        """Read a named signal of the cell's register map."""
    def read_many(self, signals) -> dict:
        """One consistent read of several named signals -> {name: value}: no value is
        from before a PLC update and another from after it."""
    def write(self, signal: str, value: int | bool) -> None: ...
