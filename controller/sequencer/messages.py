"""The message vocabulary of inspection plans.

A plan is a generator that yields :class:`Msg` objects; the
:class:`controller.sequencer.engine.RunEngine` performs each one and sends the result
back into the generator (``result = yield move(...)``). A device failure is
thrown into the generator as a :class:`StepFault` carrying the result code
that names the cause, so a plan can reject its part fail-safe and then
re-raise. Operator Stop/Abort requests are thrown in as :class:`Interrupted`.

Commands and what the engine returns for them:

================  ===========================================  ======================
command           arguments                                    result
================  ===========================================  ======================
``move``          base_T_tcp (4x4 mm), speed, acceleration,     reached base_T_tcp
                  timeout, tol_mm, tol_rad
``set_lens``      focus_counts, f_number | step, focus_tol,    LensPosition read back
                  f_number_tol
``capture``       timeout, black_level, min_std, exposure_us,  Frame (checked)
                  exposure_f_number (None: the exposure stays)
``measure``       frame, setting                               {entity: EntityMeasurement}
``decide``        measurement (mm), spec, error                Decision
``read``          signal                                        value
``read_many``     [signal, ...]                                 {signal: value}: one
                                                                consistent read
``write``         {signal: value, ...} (written in order)       None
``wait_signal``   {signal: value, ...}, timeout, on_timeout,    True, or with
                  or_differs, also                              ``also`` the snapshot
                                                                {signal: value} that met
                                                                it (False on timeout if
                                                                on_timeout="return")
``checkpoint``    -                                             pending Hold/Suspend or None
``delay``         seconds (finite, 0 <= s <= MAX_DELAY_S)       seconds waited (engine
                                                                clock)
================  ===========================================  ======================

``delay`` touches no device: the engine waits on its own (injectable) clock and sleep in
slices of at most ``RunEngine.delay_slice_s``, checking Stop/Abort before every slice
(as ``wait_signal`` does at every poll); Hold/Suspend stay pending for the next
``checkpoint``. The sequencer waits for a setting's time window with
:func:`timed_wait`, which is a ``delay``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from common.limits import MAX_DELAY_S      # one delay's upper bound (a plan's window_s too)
from controller.sequencer.result_codes import ResultCode

COMMANDS = frozenset({"move", "set_lens", "capture", "measure", "decide", "read", "read_many", "write",
                      "wait_signal", "checkpoint", "delay"})


@dataclass(frozen=True, slots=True)
class Msg:
    command: str
    args: tuple = ()
    kwargs: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        return f"Msg({self.command!r})"


class StepFault(Exception):
    """A plan step failed; ``code`` names the cause (a fault ResultCode)."""

    def __init__(self, code: ResultCode, message: str, *, device: str = ""):
        super().__init__(message)
        self.code = ResultCode(code)
        self.device = device

    @property
    def reason(self) -> str:
        return f"{self.code.name}: {self}"


class Interrupted(Exception):
    """The operator asked for Stop or Abort while the plan ran."""

    def __init__(self, command: str):
        super().__init__(f"operator {command}")
        self.command = command

    @property
    def code(self) -> ResultCode:
        return ResultCode.ABORTED_OPERATOR if self.command == "Abort" else ResultCode.STOPPED_OPERATOR


def _require_timeout(name: str, timeout: float | None) -> float:
    if timeout is None or not (timeout > 0):
        raise ValueError(f"{name}: timeout must be a positive number of seconds, got {timeout!r}")
    return float(timeout)


def move(base_T_tcp, *, speed: float, acceleration: float, timeout: float,
         tol_mm: float, tol_rad: float) -> Msg:
    return Msg("move", (base_T_tcp,), dict(speed=speed, acceleration=acceleration,
                                            timeout=_require_timeout("move", timeout),
                                            tol_mm=tol_mm, tol_rad=tol_rad))


def set_lens(focus_counts: int, *, f_number: float | None = None, step: int | None = None,
             focus_tol: int = 0, f_number_tol: float = 0.05) -> Msg:
    if (f_number is None) == (step is None):
        raise ValueError("set_lens: give exactly one of f_number and step")
    return Msg("set_lens", (int(focus_counts),), dict(f_number=f_number, step=step,
                                                      focus_tol=focus_tol, f_number_tol=f_number_tol))


def capture(*, timeout: float, black_level: float = 2.0, min_std: float = 0.5, exposure_us: float | None = None,
            exposure_f_number: float | None = None) -> Msg:
    """``exposure_us`` at ``exposure_f_number`` given: the camera is configured for the f-number the
    lens was set to before the frame (device_steps.py:exposure_at_f_number); else its exposure stays."""
    return Msg("capture", (), dict(timeout=_require_timeout("capture", timeout), black_level=black_level,
                                   min_std=min_std, exposure_us=exposure_us, exposure_f_number=exposure_f_number))


def measure(frame, setting) -> Msg:
    return Msg("measure", (frame, setting))


def decide(measured_mm: float, spec, error) -> Msg:
    return Msg("decide", (measured_mm, spec, error))


def read(signal: str) -> Msg:
    return Msg("read", (signal,))


def read_many(signals) -> Msg:
    """One consistent read of several PLC signals (the driver's ``read_many``)."""
    return Msg("read_many", (tuple(signals),))


def write(values: dict[str, Any]) -> Msg:
    return Msg("write", (dict(values),))


def wait_signal(conditions: dict[str, Any], *, timeout: float, on_timeout: str = "raise",
                or_differs: tuple[str, Any] | None = None, also: tuple[str, ...] | None = None) -> Msg:
    """Wait until every signal in ``conditions`` has its value, or (``or_differs`` =
    (signal, value)) until that signal reads something other than ``value``. Every poll
    is ONE consistent read (``read_many``) of the conditions' signals, the ``or_differs``
    signal and the ``also`` signals; with ``also`` the result is that read's snapshot."""
    if on_timeout not in ("raise", "return"):
        raise ValueError(f"wait_signal: on_timeout must be 'raise' or 'return', got {on_timeout!r}")
    kw = dict(timeout=_require_timeout("wait_signal", timeout), on_timeout=on_timeout)
    if or_differs is not None:
        kw["or_differs"] = tuple(or_differs)
    if also is not None:
        kw["also"] = tuple(also)
    return Msg("wait_signal", (dict(conditions),), kw)


def checkpoint() -> Msg:
    return Msg("checkpoint")


def check_delay(seconds) -> float:
    """``seconds`` as a float if it is a finite number in [0, MAX_DELAY_S]; else ValueError
    naming the value and the limit."""
    if isinstance(seconds, bool):
        raise ValueError(f"delay: seconds must be a number, got {seconds!r}")
    try:
        s = float(seconds)
    except (TypeError, ValueError):
        raise ValueError(f"delay: seconds must be a number, got {seconds!r}") from None
    if not math.isfinite(s):
        raise ValueError(f"delay: seconds must be finite, got {seconds!r}")
    if s < 0:
        raise ValueError(f"delay: seconds must be >= 0, got {seconds!r}")
    if s > MAX_DELAY_S:
        raise ValueError(f"delay: {s:g} s is above the limit of {MAX_DELAY_S:g} s for one wait")
    return s


def delay(seconds: float) -> Msg:
    """Wait ``seconds`` on the engine's clock, touching no device; Stop/Abort end it
    within one slice (raised into the plan as :class:`Interrupted`)."""
    return Msg("delay", (check_delay(seconds),))


def timed_wait(seconds: float, *, poll_signal: str | None = None) -> Msg:
    """Wait ``seconds`` through the engine: a :func:`delay`. ``poll_signal`` is accepted
    and ignored (the wait used to poll that PLC signal; it polls nothing now)."""
    return delay(seconds)
