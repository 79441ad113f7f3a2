"""The engine's PackML state as OPC 40100-1 (OPC UA for Machine Vision) models a vision system.

OPC 40100-1's VisionStateMachineType has the top states Preoperational, Halted, Error and
Operational, with Operational's sub-states Initialized, Ready, SingleExecution and
ContinuousExecution. The station runs ISA-TR88 PackML (controller/sequencer/packml.py);
:data:`VISION_STATE` maps every PackML state onto one vision state (docs/opcua.md has the
table and the reasons). A production order of one part is a SingleExecution, of more a
ContinuousExecution. With no recipe selected the system is Preoperational whatever PackML says.
"""
from __future__ import annotations

from controller.sequencer.packml import State

PREOPERATIONAL, READY, SINGLE, CONTINUOUS, HALTED, ERROR = (
    "Preoperational", "Ready", "SingleExecution", "ContinuousExecution", "Halted", "Error")
VISION_STATES = (PREOPERATIONAL, HALTED, ERROR, READY, SINGLE, CONTINUOUS)

EXECUTING = "executing"          # SingleExecution or ContinuousExecution, by the order's size

VISION_STATE: dict[State, str] = {
    State.STOPPED: PREOPERATIONAL, State.STOPPING: PREOPERATIONAL, State.RESETTING: PREOPERATIONAL,
    State.CLEARING: PREOPERATIONAL, State.COMPLETING: PREOPERATIONAL, State.COMPLETE: PREOPERATIONAL,
    State.IDLE: READY,
    State.STARTING: EXECUTING, State.EXECUTE: EXECUTING, State.UNHOLDING: EXECUTING,
    State.UNSUSPENDING: EXECUTING,
    State.HOLDING: HALTED, State.HELD: HALTED, State.SUSPENDING: HALTED, State.SUSPENDED: HALTED,
    State.ABORTING: ERROR, State.ABORTED: ERROR,
}

PACKML_NUMBER: dict[State, int] = {
    State.CLEARING: 1, State.STOPPED: 2, State.STARTING: 3, State.IDLE: 4, State.SUSPENDED: 5,
    State.EXECUTE: 6, State.STOPPING: 7, State.ABORTING: 8, State.ABORTED: 9, State.HOLDING: 10,
    State.HELD: 11, State.UNHOLDING: 12, State.SUSPENDING: 13, State.UNSUSPENDING: 14,
    State.RESETTING: 15, State.COMPLETING: 16, State.COMPLETE: 17,
}
"""ISA-TR88.00.02 / OPC 30050 state numbers (PackML's StateCurrent)."""


def vision_state(state: State, *, selected: bool, order_parts: int) -> str:
    """The OPC 40100-1 state of a station in PackML ``state``; ``selected``: a recipe and plan are
    loaded; ``order_parts``: the production order's size (1: SingleExecution)."""
    if not selected:
        return PREOPERATIONAL
    v = VISION_STATE[State(state)]
    if v == EXECUTING:
        return SINGLE if order_parts == 1 else CONTINUOUS
    return v
