"""RunEngine: runs inspection plans (generators of messages) on a cell.

In the style of bluesky's RunEngine: a plan yields :class:`controller.sequencer.messages.Msg`;
the engine performs it on the cell's devices and sends the result back. The
engine owns the PackML machine (:mod:`controller.sequencer.packml`) and is the only code
that touches devices during a run, through their capability protocols
(:mod:`drivers.protocols`) and the PLC's named signals, never addresses.

Faults. A failing step is classified into a :class:`ResultCode` naming the cause
and raised into the plan as :class:`StepFault`, after the engine has stopped
everything the plan moved. From then on the plan may only talk to the PLC (to
report its part rejected); motion, lens and camera messages are refused. When
the exception leaves the plan the machine goes to Held or Aborted
(:attr:`ResultCode.fault_state`) with the reason, and :meth:`RunEngine.run`
re-raises it.

Operator commands (:meth:`RunEngine.request`, thread- and signal-safe): Stop
and Abort are raised into the plan as :class:`Interrupted` at the next message
(or within one poll period of a ``wait_signal``, one slice of a ``delay``); Hold
and Suspend take effect at the next ``checkpoint`` (between parts).

Signals (:class:`OperatorSignals`, what ``viper run`` installs): SIGINT (Ctrl-C),
SIGTERM and SIGHUP. The first is a clean Stop (:meth:`RunEngine.shutdown`: kept
until a plan runs, never cleared by Reset or Clear); the second an Abort, and if
the engine is then inside a device step that can block (a move, a lens move, a
capture, connecting or initialising the devices) it raises KeyboardInterrupt there:
the engine stops what moved, the part row stays ``in_progress`` and the next start
rejects it ``ABORTED_RESTART`` and tells the PLC. A part is never finalised and then
left untold by a signal: outside those device steps the Abort goes through the plan,
which rejects the part and tells the PLC.

Recovery: Clear reconnects the devices and clears a protective stop where the
robot allows it; Reset and Unhold reconnect, check the robot is ready, ask
the arm where it is, and run the lens start-up (``initialize``) if it has not
run since start, the last Clear or a lens fault. A plan's move always reads the arm's state and pose first;
nothing is replayed.
"""
from __future__ import annotations

import math
import time
from collections import deque
from typing import Any, Callable, Generator

import numpy as np

from controller.sequencer.messages import COMMANDS, Interrupted, Msg, StepFault, check_delay
from controller.sequencer.packml import Command, IllegalCommand, PackMLMachine, State
from controller.sequencer.device_steps import BAD_FRAME_CODES, DeviceSteps, check_frame  # noqa: F401 (re-exported)
from controller.sequencer.operator_signals import (  # noqa: F401 (re-exported: moved out of this module)
    OPERATOR_SIGNALS, OperatorSignals, _say, stop_on_sigint)
from controller.sequencer.result_codes import ResultCode

RC = ResultCode

INTERRUPTIBLE_STEPS = frozenset({"move", "set_lens", "capture"})
"""Plan steps a second operator signal interrupts at once (they can block for their
device's timeout); every other step (PLC, measure, decide) runs to its end first."""


class EngineStateError(RuntimeError):
    """A plan was given to the engine outside the Execute state."""


class RunEngine(DeviceSteps):
    def __init__(self, cell, *, measure: Callable | None = None,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
                 poll_s: float = 0.005, machine: PackMLMachine | None = None,
                 delay_slice_s: float = 0.02):
        for name in ("robot", "lens", "camera", "plc"):
            if not hasattr(cell, name):
                raise TypeError(f"cell has no {name!r} device")
        self.cell = cell
        self.measure = measure
        self.clock = clock
        self.sleep = sleep
        self.poll_s = float(poll_s)
        if not (math.isfinite(delay_slice_s) and delay_slice_s > 0):
            raise ValueError(f"delay_slice_s must be a positive number of seconds, got {delay_slice_s!r}")
        self.delay_slice_s = float(delay_slice_s)   # longest sleep of a delay between interrupt checks
        self.machine = machine or PackMLMachine()
        self.last_fault: str = ""
        self.arm_pose: np.ndarray | None = None     # where the arm was last seen
        self._requests: deque[Command] = deque()
        self._moved: list = []
        self._faulted = False
        self.step: str | None = None                # the blocking device step in progress, if any
        self._shutdown: Command | None = None       # Stop/Abort from a signal: sticky
        self._shutdown_raised: set[Command] = set()
        self.lens_ready = False                     # lens.initialize() done since the last Clear
        # station outputs at rest {signal: value}, written in order at Reset and Unhold (the
        # sequencer sets them, controller.cycle.run_parts): a verdict left valid by a fault
        # or a dead process is withdrawn before anything waits for a part
        self.plc_rest_outputs: dict | None = None
        self._handlers: dict[str, Callable[..., Any]] = {
            "move": self._move, "set_lens": self._set_lens, "capture": self._capture,
            "measure": self._measure, "decide": self._decide, "read": self._read,
            "read_many": self._read_many, "write": self._write, "wait_signal": self._wait_signal, "checkpoint": self._checkpoint,
            "delay": self._delay,
        }
        assert set(self._handlers) == COMMANDS

    @property
    def state(self) -> State:
        return self.machine.state

    # ------------------------------------------------------------------ operator commands
    def request(self, command: Command | str) -> None:
        """Ask for Stop/Abort/Hold/Suspend while a plan runs (any thread, signal handler)."""
        command = Command(command)
        if command not in (Command.STOP, Command.ABORT, Command.HOLD, Command.SUSPEND):
            raise ValueError(f"{command} cannot be requested during a run; use command()")
        self._requests.append(command)

    def shutdown(self, command: Command | str) -> None:
        """Stop or Abort because the process is asked to end (signal-safe). Unlike
        :meth:`request` it is not cleared by Clear/Reset/Unhold: it is raised into the
        next plan that runs (once per command; Abort after Stop escalates)."""
        command = Command(command)
        if command not in (Command.STOP, Command.ABORT):
            raise ValueError(f"shutdown takes Stop or Abort, not {command}")
        if self._shutdown is not Command.ABORT:
            self._shutdown = command

    @property
    def shutdown_requested(self) -> Command | None:
        return self._shutdown

    def command(self, command: Command | str, reason: str = "") -> State:
        """Perform a PackML command with no plan running: the acting state's work
        is done here and the machine ends in the next wait state. A failure of
        that work aborts (Aborted, with the reason) and raises StepFault."""
        command = Command(command)
        acting = self.machine.command(command, reason or f"operator {command}")
        try:
            if acting is State.CLEARING:
                self.step = "clear"
                self._connect_all()
                self._clear_robot()
                self.lens_ready = False
                self._requests.clear()
            elif acting in (State.RESETTING, State.UNHOLDING):
                self.step = str(command).lower()
                self._connect_all()
                self._clear_plc_outputs()
                self._locate_arm()
                self._init_lens()
                self._requests.clear()
            elif acting in (State.STOPPING, State.ABORTING):
                self._halt_motion()
                try:                                    # an operator Stop/Abort stops the arm, always
                    self.cell.robot.stop()
                except Exception:
                    pass
        except StepFault as f:
            self._fail_to_aborted(f.reason)
            raise
        finally:
            self.step = None
        self.machine.complete()
        return self.machine.state

    def to_execute(self) -> State:
        """Bring the machine to Execute from Stopped, Complete, Idle, Held or
        Suspended (Reset/Start, Unhold, Unsuspend). Aborted needs Clear first."""
        st = self.machine.state
        if st is State.EXECUTE:
            return st
        if st in (State.STOPPED, State.COMPLETE):
            self.command(Command.RESET)
            st = self.machine.state
        if st is State.IDLE:
            return self.command(Command.START)
        if st is State.HELD:
            return self.command(Command.UNHOLD)
        if st is State.SUSPENDED:
            return self.command(Command.UNSUSPEND)
        raise IllegalCommand(Command.START, st, self.machine.reason)

    def complete_execute(self, reason: str = "production order done") -> State:
        """Execute -> Completing -> Complete."""
        if self.machine.state is State.EXECUTE:
            self.machine.complete(reason)
            self.machine.complete(reason)
        return self.machine.state

    # ------------------------------------------------------------------ running plans
    def run(self, plan: Generator[Msg, Any, Any]) -> Any:
        if self.machine.state is not State.EXECUTE:
            raise EngineStateError(f"a plan runs only in Execute; the machine is {self.machine.state}")
        self._moved = []
        self._faulted = False
        send: Any = None
        exc: BaseException | None = None
        while True:
            try:
                msg = plan.send(send) if exc is None else plan.throw(exc)
            except StopIteration as stop:
                return stop.value
            except BaseException as e:
                self._plan_failed(e)
                raise
            send, exc = None, None
            try:
                self._check_interrupt()
                if self._faulted and msg.command in ("move", "set_lens", "capture"):
                    raise StepFault(RC.FAULT_INTERNAL,
                                    f"{msg.command} refused: the plan already faulted ({self.last_fault})")
                handler = self._handlers.get(msg.command)
                if handler is None:
                    raise StepFault(RC.FAULT_INTERNAL, f"unknown plan message {msg.command!r}")
                self.step = msg.command if msg.command in INTERRUPTIBLE_STEPS else None
                try:
                    send = handler(*msg.args, **msg.kwargs)
                finally:
                    self.step = None
            except (StepFault, Interrupted) as e:
                if isinstance(e, StepFault) and e.device == "lens":
                    self.lens_ready = False
                if not self._faulted:
                    self._halt_motion()
                    self._faulted = True
                    self.last_fault = e.reason if isinstance(e, StepFault) else str(e)
                exc = e
            except BaseException as e:
                self._halt_motion()
                plan.close()
                self._fail_to_aborted(f"{RC.ABORTED_OPERATOR.name}: operator Abort (second interrupt) during "
                                      f"{msg.command}" if isinstance(e, KeyboardInterrupt)
                                      else "interrupted by an exception outside the plan")
                raise

    def _check_interrupt(self) -> None:
        sd = self._shutdown
        if sd is not None and sd not in self._shutdown_raised:
            self._shutdown_raised.add(sd)
            raise Interrupted(str(sd))
        for cmd in list(self._requests):
            if cmd in (Command.STOP, Command.ABORT):
                self._requests.remove(cmd)
                raise Interrupted(str(cmd))

    def _plan_failed(self, e: BaseException) -> None:
        self._halt_motion()
        if self.machine.state is not State.EXECUTE:
            return
        if isinstance(e, StepFault):
            reason = e.reason
            self.last_fault = reason
            if e.code.fault_state == "Held":
                self.machine.command(Command.HOLD, reason)
                self.machine.complete(reason)
                return
            self._fail_to_aborted(reason)
        elif isinstance(e, Interrupted):
            self.last_fault = str(e)
            if e.command == "Abort" or self._shutdown is Command.ABORT:
                self._fail_to_aborted(str(e))
            else:
                self.machine.command(Command.STOP, str(e))
                self.machine.complete(str(e))
        else:
            self._fail_to_aborted(f"{RC.FAULT_INTERNAL.name}: {type(e).__name__}: {e}")

    def _fail_to_aborted(self, reason: str) -> None:
        self.last_fault = reason
        st = self.machine.state
        if st is State.ABORTED:
            return
        if st is not State.ABORTING:
            self.machine.command(Command.ABORT, reason)
        self._halt_motion()
        self.machine.complete(reason)

    def _halt_motion(self) -> None:
        """Stop everything the plan moved; a stop that fails is not fatal here."""
        for dev in self._moved:
            stop = getattr(dev, "stop", None)
            if stop is None:
                continue
            try:
                stop()
            except Exception:
                pass
        self._moved = []

    def _wait_signal(self, conditions: dict, *, timeout, on_timeout, or_differs=None, also=None):
        plc = self.cell.plc
        deadline = self.clock() + timeout
        names = list(dict.fromkeys([*conditions, *([or_differs[0]] if or_differs else []), *(also or ())]))
        while True:
            snap = self._plc_call(plc.read_many, names)       # one consistent read per poll
            last = {n: snap[n] for n in conditions}
            if all(_signal_equal(last[n], v) for n, v in conditions.items()) or \
                    (or_differs is not None and str(snap[or_differs[0]]) != str(or_differs[1])):
                return snap if also is not None else True
            self._check_interrupt()
            if self.clock() >= deadline:
                if on_timeout == "return":
                    return False
                raise StepFault(RC.FAULT_PLC_TIMEOUT,
                                f"PLC signals {conditions} not reached within {timeout:g} s (last {last})",
                                device="plc")
            self.sleep(self.poll_s)

    def _delay(self, seconds):
        """Wait ``seconds`` on the engine's clock, touching no device: sleep slices of at
        most ``delay_slice_s`` (the last one cut to what is left), Stop/Abort checked before
        every slice and after the last, as ``wait_signal`` checks at every poll (raised as
        Interrupted); Hold/Suspend stay pending for the next checkpoint. Returns the seconds
        waited on the engine's clock. Bounded twice: the value (messages.check_delay: finite,
        0..MAX_DELAY_S) and the number of slices (a clock that does not advance with
        ``sleep`` is a FAULT_INTERNAL, not an endless loop)."""
        try:
            seconds = check_delay(seconds)
        except ValueError as e:
            raise StepFault(RC.FAULT_INTERNAL, str(e)) from e
        start = self.clock()
        deadline = start + seconds
        max_slices = 2 * math.ceil(seconds / self.delay_slice_s) + 10
        for _ in range(max_slices):
            self._check_interrupt()
            left = deadline - self.clock()
            if left <= 0.0:
                return self.clock() - start
            self.sleep(min(self.delay_slice_s, left))
        raise StepFault(RC.FAULT_INTERNAL, f"delay of {seconds:g} s: the engine's clock advanced only "
                                           f"{self.clock() - start:g} s in {max_slices} sleeps")

    def _checkpoint(self):
        for cmd in list(self._requests):
            if cmd in (Command.HOLD, Command.SUSPEND):
                self._requests.remove(cmd)
                self.machine.command(cmd, f"operator {cmd}")
                self.machine.complete()
                return str(cmd)
        return None

    def suspend(self, reason: str) -> State:
        """Execute -> Suspending -> Suspended (e.g. starved of parts)."""
        self.machine.command(Command.SUSPEND, reason)
        self.machine.complete(reason)
        return self.machine.state


def _signal_equal(value, wanted) -> bool:
    if isinstance(wanted, bool):
        return bool(value) == wanted
    return value == wanted
