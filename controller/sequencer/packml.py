"""OMAC PackML machine states and commands (ISA-TR88.00.02), explicit table.

The engine owns one :class:`PackMLMachine`. Commands move the machine from a
wait state into an acting state (``Start``: Idle -> Starting); when the acting
state's work is done the engine calls :meth:`PackMLMachine.complete` ("state
complete", SC), which moves it to the next state (Starting -> Execute). Every
pair not in :data:`COMMAND_TABLE` is refused with :class:`IllegalCommand`,
naming the state and the commands it would accept.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from enum import Enum
from typing import Callable


class State(str, Enum):
    STOPPED = "Stopped"
    RESETTING = "Resetting"
    IDLE = "Idle"
    STARTING = "Starting"
    EXECUTE = "Execute"
    COMPLETING = "Completing"
    COMPLETE = "Complete"
    HOLDING = "Holding"
    HELD = "Held"
    UNHOLDING = "Unholding"
    SUSPENDING = "Suspending"
    SUSPENDED = "Suspended"
    UNSUSPENDING = "Unsuspending"
    STOPPING = "Stopping"
    ABORTING = "Aborting"
    ABORTED = "Aborted"
    CLEARING = "Clearing"

    def __str__(self) -> str:
        return self.value


class Command(str, Enum):
    START = "Start"
    STOP = "Stop"
    HOLD = "Hold"
    UNHOLD = "Unhold"
    SUSPEND = "Suspend"
    UNSUSPEND = "Unsuspend"
    ABORT = "Abort"
    CLEAR = "Clear"
    RESET = "Reset"

    def __str__(self) -> str:
        return self.value


S, C = State, Command

ACTING_STATES = frozenset({
    S.RESETTING, S.STARTING, S.COMPLETING, S.HOLDING, S.UNHOLDING, S.SUSPENDING,
    S.UNSUSPENDING, S.STOPPING, S.ABORTING, S.CLEARING, S.EXECUTE,
})
"""States that end by themselves (state complete). Execute is one: it completes
when the production order (n parts) is done."""

STATE_COMPLETE: dict[State, State] = {
    S.RESETTING: S.IDLE,
    S.STARTING: S.EXECUTE,
    S.EXECUTE: S.COMPLETING,
    S.COMPLETING: S.COMPLETE,
    S.HOLDING: S.HELD,
    S.UNHOLDING: S.EXECUTE,
    S.SUSPENDING: S.SUSPENDED,
    S.UNSUSPENDING: S.EXECUTE,
    S.STOPPING: S.STOPPED,
    S.ABORTING: S.ABORTED,
    S.CLEARING: S.STOPPED,
}


def _build_command_table() -> dict[tuple[State, Command], State]:
    t: dict[tuple[State, Command], State] = {
        (S.IDLE, C.START): S.STARTING,
        (S.STOPPED, C.RESET): S.RESETTING,
        (S.COMPLETE, C.RESET): S.RESETTING,
        (S.EXECUTE, C.HOLD): S.HOLDING,
        (S.SUSPENDING, C.HOLD): S.HOLDING,
        (S.SUSPENDED, C.HOLD): S.HOLDING,
        (S.UNSUSPENDING, C.HOLD): S.HOLDING,
        (S.HELD, C.UNHOLD): S.UNHOLDING,
        (S.EXECUTE, C.SUSPEND): S.SUSPENDING,
        (S.SUSPENDED, C.UNSUSPEND): S.UNSUSPENDING,
        (S.ABORTED, C.CLEAR): S.CLEARING,
    }
    for st in State:
        if st not in (S.STOPPED, S.STOPPING, S.ABORTING, S.ABORTED, S.CLEARING):
            t[(st, C.STOP)] = S.STOPPING
        if st not in (S.ABORTING, S.ABORTED):
            t[(st, C.ABORT)] = S.ABORTING
    return t


COMMAND_TABLE: dict[tuple[State, Command], State] = _build_command_table()


def allowed_commands(state: State) -> list[Command]:
    return [c for c in Command if (state, c) in COMMAND_TABLE]


class IllegalCommand(RuntimeError):
    """A command the current state does not accept."""

    def __init__(self, command: Command, state: State, detail: str = ""):
        allowed = ", ".join(str(c) for c in allowed_commands(state)) or "none"
        msg = f"command {command} refused in state {state} (accepted there: {allowed})"
        if detail:
            msg += f": {detail}"
        super().__init__(msg)
        self.command = command
        self.state = state


@dataclass(frozen=True)
class Transition:
    time: float        # time.time()
    source: State
    target: State
    cause: str         # the command, or "SC" (state complete)
    reason: str


class PackMLMachine:
    """The state and its history. Thread-safe; listeners get every Transition."""

    def __init__(self, initial: State = State.STOPPED, history_limit: int = 1000):
        self._state = State(initial)
        self._lock = threading.Lock()
        self.reason = ""
        self.history: list[Transition] = []
        self._history_limit = history_limit
        self._listeners: list[Callable[[Transition], None]] = []

    @property
    def state(self) -> State:
        return self._state

    def subscribe(self, fn: Callable[[Transition], None]) -> None:
        self._listeners.append(fn)

    def unsubscribe(self, fn: Callable[[Transition], None]) -> None:
        """Stop calling ``fn`` (not subscribed: no-op)."""
        self._listeners = [f for f in self._listeners if f != fn]

    def can(self, command: Command) -> bool:
        return (self._state, Command(command)) in COMMAND_TABLE

    def command(self, command: Command | str, reason: str = "") -> State:
        command = Command(command)
        with self._lock:
            target = COMMAND_TABLE.get((self._state, command))
            if target is None:
                raise IllegalCommand(command, self._state)
            tr = self._move(target, str(command), reason)
        self._notify(tr)
        return target

    def complete(self, reason: str = "") -> State:
        """State complete (SC): the acting state's work is done."""
        with self._lock:
            target = STATE_COMPLETE.get(self._state)
            if target is None:
                raise RuntimeError(f"state {self._state} is a wait state: it does not complete by itself")
            tr = self._move(target, "SC", reason)
        self._notify(tr)
        return target

    def _move(self, target: State, cause: str, reason: str) -> Transition:
        tr = Transition(time.time(), self._state, target, cause, reason)
        self._state = target
        if reason or cause != "SC":
            self.reason = reason
        self.history.append(tr)
        if len(self.history) > self._history_limit:
            del self.history[: len(self.history) - self._history_limit]
        return tr

    def _notify(self, tr: Transition) -> None:
        for fn in list(self._listeners):
            fn(tr)
