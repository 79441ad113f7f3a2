"""Result codes sent to the PLC and stored with every part.

Each code names a cause. ``OK`` is the only passing code; every other code is a
reject (fail safe). The numeric value is what goes into the PLC's
``result_code`` register, so values are stable: never renumber, only append.

Fault codes also say which PackML state the machine goes to: ``Aborted`` for
anything touching motion or safety (the arm must be located and the cell
cleared by the operator), ``Held`` for faults of the lens, camera, measurement
or PLC link (the cell is safe; the operator unholds once the cause is fixed).
"""
from __future__ import annotations

from enum import IntEnum


class ResultCode(IntEnum):
    OK = 0
    REJECT_OUT_OF_TOLERANCE = 1
    REJECT_UNDECIDED = 2
    REJECT_MEASUREMENT_FAILED = 3
    REJECT_SCHEDULE_MISSED = 4
    REJECT_WITHDRAWN = 5

    FAULT_ROBOT_CONNECTION = 10
    FAULT_PROTECTIVE_STOP = 11
    FAULT_EMERGENCY_STOP = 12
    FAULT_POSE_VERIFY = 13
    FAULT_ROBOT_TIMEOUT = 14
    FAULT_ROBOT = 15

    FAULT_LENS = 20
    FAULT_LENS_TIMEOUT = 21

    FAULT_CAMERA_TIMEOUT = 30
    FAULT_CAMERA = 31
    FAULT_BAD_FRAME = 32

    FAULT_MEASUREMENT = 40

    FAULT_PLC = 50
    FAULT_PLC_TIMEOUT = 51

    STOPPED_OPERATOR = 60
    ABORTED_OPERATOR = 61
    ABORTED_RESTART = 62

    FAULT_STORE = 70
    FAULT_INTERNAL = 99

    @property
    def passed(self) -> bool:
        return self is ResultCode.OK

    @property
    def is_fault(self) -> bool:
        """A fault stops the cell (Held or Aborted); a plain reject does not."""
        return self.value >= 10

    @property
    def fault_state(self) -> str | None:
        """'Held' or 'Aborted' for a fault, None for OK and plain rejects."""
        if not self.is_fault:
            return None
        return "Held" if self in _HOLD_CODES else "Aborted"

    @property
    def description(self) -> str:
        return _DESCRIPTIONS[self]


_HOLD_CODES = frozenset({
    ResultCode.FAULT_LENS, ResultCode.FAULT_LENS_TIMEOUT,
    ResultCode.FAULT_CAMERA_TIMEOUT, ResultCode.FAULT_CAMERA, ResultCode.FAULT_BAD_FRAME,
    ResultCode.FAULT_MEASUREMENT, ResultCode.FAULT_PLC, ResultCode.FAULT_PLC_TIMEOUT,
})

_DESCRIPTIONS = {
    ResultCode.OK: "every entity accepted",
    ResultCode.REJECT_OUT_OF_TOLERANCE: "an entity is out of tolerance with at least the threshold probability",
    ResultCode.REJECT_UNDECIDED: "an entity stayed undecided after the allowed re-measurements",
    ResultCode.REJECT_MEASUREMENT_FAILED: "an entity could not be measured (failed measurement never accepts)",
    ResultCode.REJECT_SCHEDULE_MISSED: "a scheduled setting could not capture within its time window "
                                       "(its entities fail; the part is rejected)",
    ResultCode.REJECT_WITHDRAWN: "the PLC withdrew the part (or replaced it) before its verdict: no verdict "
                                 "was given (the PLC's fail-safe default rejects it)",
    ResultCode.FAULT_ROBOT_CONNECTION: "robot connection lost or refused",
    ResultCode.FAULT_PROTECTIVE_STOP: "robot in protective stop",
    ResultCode.FAULT_EMERGENCY_STOP: "robot emergency stop",
    ResultCode.FAULT_POSE_VERIFY: "reached pose differs from the planned pose beyond tolerance",
    ResultCode.FAULT_ROBOT_TIMEOUT: "robot move did not finish in time",
    ResultCode.FAULT_ROBOT: "robot reported a fault",
    ResultCode.FAULT_LENS: "lens error reply or position not verified",
    ResultCode.FAULT_LENS_TIMEOUT: "lens did not answer in time",
    ResultCode.FAULT_CAMERA_TIMEOUT: "camera did not deliver a frame in time",
    ResultCode.FAULT_CAMERA: "camera fault",
    ResultCode.FAULT_BAD_FRAME: "frame unusable (black, flat or malformed)",
    ResultCode.FAULT_MEASUREMENT: "measurement routine failed",
    ResultCode.FAULT_PLC: "PLC link fault",
    ResultCode.FAULT_PLC_TIMEOUT: "PLC did not answer or acknowledge in time",
    ResultCode.STOPPED_OPERATOR: "operator Stop during the part",
    ResultCode.ABORTED_OPERATOR: "operator Abort during the part",
    ResultCode.ABORTED_RESTART: "part in progress when the controller process died",
    ResultCode.FAULT_STORE: "results could not be stored",
    ResultCode.FAULT_INTERNAL: "internal controller error",
}

assert set(_DESCRIPTIONS) == set(ResultCode)
