"""One exception hierarchy for every device backend.

Every backend (real or simulated) raises these, and only these, for the same
kinds of failure, so the sequencer can handle a fault without knowing which
device or library produced it.
"""
from __future__ import annotations

from common.errors import ConfigError  # noqa: F401  (the one ConfigError, re-exported to drivers' users)


class DeviceError(Exception):
    """Base of all device errors. ``device`` names the device (e.g. 'robot')."""

    def __init__(self, message: str, *, device: str = "", code: str | int | None = None):
        super().__init__(message)
        self.device = device
        self.code = code

    def __str__(self) -> str:  # "robot: connection refused (code 3)"
        base = super().__str__()
        prefix = f"{self.device}: " if self.device else ""
        suffix = f" (code {self.code})" if self.code is not None else ""
        return f"{prefix}{base}{suffix}"


class DeviceConnectionError(DeviceError):
    """Cannot connect, or the connection was lost."""


class DeviceTimeout(DeviceError):
    """The device did not answer, or an operation did not finish, in time."""


class DeviceFault(DeviceError):
    """The device reported a fault; ``code`` is the device's own code."""


class ProtocolError(DeviceError):
    """The device answered something the protocol does not allow."""


class SetpointOutOfRange(DeviceError, ValueError):
    """A set-point was refused before being sent: value and limit in the message."""


