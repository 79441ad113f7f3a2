"""The station's heartbeat to the PLC: toggle the ``heartbeat`` bit while the controller runs.

A PLC watches the bit and declares the station dead when it has not changed for
a few periods (its own watchdog; typically 3 x the period). :class:`Heartbeat`
toggles it from one background thread every ``period_s`` seconds (the value
changes every period, so a full square-wave cycle is two periods).

Rule (docs/drivers.md, "Heartbeat"): the heartbeat says *the controller process
is alive and talking to the PLC*, nothing about the machine state. It keeps
toggling while the state machine is Held, Aborted, Suspended or Complete (the
PLC reads the state from the handshake and the result codes); it stops when
the process exits (cleanly: :meth:`Heartbeat.stop` leaves the bit at 0; killed:
the bit freezes, which is what the PLC's watchdog detects) and it pauses while
the PLC link is down (``plc.connected`` is False; the engine reconnects on
Clear/Reset/Unhold, the heartbeat does not reconnect on its own).

Errors reach the operator (docs/drivers.md, "Heartbeat"): the first failed write of a
streak, a failed rest write at stop, and any error of the thread's own (a driver whose
``connected`` raised) are logged (``viper.heartbeat``, WARNING) and handed to ``on_error``
(text), which ``viper run`` prints at once and the HMI station raises as a ``plc`` alarm;
``status()`` is the counters and the current error for a display. None of them faults a
part: the heartbeat says nothing about a part, and a PLC link that is really down faults
the part in progress through the engine's own PLC calls.

Thread safety: the heartbeat thread and the engine share the PLC driver. The
drivers serialise their calls (``ModbusPlc`` holds a lock around each
request/reply, since the pymodbus sync client is not thread safe; ``SimPlc``
holds its table lock), so one heartbeat write delays an engine call by at most
one Modbus round trip.
"""
from __future__ import annotations

import logging
import math
import threading
import time
from typing import Callable

log = logging.getLogger("viper.heartbeat")


class Heartbeat:
    """Toggle ``signal`` on ``plc`` every ``period_s`` s from a thread (start/stop, or ``with``).

    Counters for tests and the operator: ``writes`` (successful writes),
    ``failures`` (writes that raised), ``skipped`` (periods with the link down),
    ``last_error`` (the error of the current failure streak; None again once a
    write succeeds). A failed write is retried with the same value at the next
    period; a write that takes longer than a period does not cause a burst (the
    schedule restarts from now).
    """

    def __init__(self, plc, period_s: float, *, signal: str = "heartbeat", rest_value: bool = False,
                 name: str = "heartbeat", on_error: Callable[[str], object] | None = None):
        if isinstance(period_s, bool) or not isinstance(period_s, (int, float)) \
                or not math.isfinite(period_s) or period_s <= 0:
            raise ValueError(f"heartbeat period_s {period_s!r} must be a finite number > 0")
        spec = getattr(plc, "spec", None)
        if spec is not None:
            spec(signal)                 # KeyError naming the known signals if it is not mapped
        self.plc = plc
        self.period_s = float(period_s)
        self.signal = signal
        self.rest_value = bool(rest_value)
        self.name = name
        self.writes = 0
        self.failures = 0
        self.skipped = 0
        self.last_error: BaseException | None = None
        self.on_error = on_error
        self.reported = 0                # errors handed to on_error (and logged)
        self.value = self.rest_value     # the value last written (or to be written)
        self._was_up = False             # the link was up at the last period (a pause is news)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @classmethod
    def for_cell(cls, cell, **kw) -> "Heartbeat | None":
        """The heartbeat of a built cell (drivers.factory.Cell): None when its PLC map has
        no ``heartbeat`` signal, else at ``plc.heartbeat_period_s`` of the cell config."""
        interval = cell.config.plc.heartbeat_interval_s
        if interval is None:
            return None
        return cls(cell.plc, interval, **kw)

    def status(self) -> dict:
        """The counters and the current error, for a display (``last_error`` in words, or None)."""
        err = self.last_error
        return {"running": self.running, "period_s": self.period_s, "writes": self.writes,
                "failures": self.failures, "skipped": self.skipped,
                "last_error": None if err is None else f"{type(err).__name__}: {err}"}

    def _report(self, text: str) -> None:
        """Log ``text`` and hand it to ``on_error`` (whose own failure is logged, never raised:
        a display cannot stop the heartbeat)."""
        self.reported += 1
        log.warning("%s", text)
        if self.on_error is not None:
            try:
                self.on_error(text)
            except Exception as exc:
                log.warning("%s: reporting a heartbeat error failed: %s: %s", self.name, type(exc).__name__, exc)

    # ------------------------------------------------------------------ lifecycle
    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> "Heartbeat":
        if self._thread is not None:
            return self
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float | None = None) -> None:
        """Stop toggling, join the thread (waits at most ``timeout_s``, default one period
        plus 10 s for a write in flight), then write ``rest_value`` if the link is up."""
        t = self._thread
        if t is None:
            return
        self._stop.set()
        t.join(self.period_s + 10.0 if timeout_s is None else timeout_s)
        if t.is_alive():
            raise RuntimeError(f"{self.name}: thread did not stop within the timeout (a PLC write hangs?)")
        self._thread = None
        if getattr(self.plc, "connected", True) and self.value != self.rest_value:
            try:
                self.plc.write(self.signal, self.rest_value)
                self.value = self.rest_value
                self.writes += 1
            except Exception as exc:                 # the link may be down at exit: said, not raised
                self.failures += 1
                self.last_error = exc
                self._report(f"PLC heartbeat: the rest write of {self.signal!r} ({self.rest_value}) at stop failed: "
                             f"{type(exc).__name__}: {exc}; the bit stays {self.value}, and the PLC's watchdog "
                             f"sees the station stop when it no longer toggles")

    def __enter__(self) -> "Heartbeat":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------ thread
    def _tick(self) -> None:
        """One period: write the toggled value (or skip while the link is down). Every error is
        counted, the first of a streak reported (:meth:`_report`); the thread never dies of it."""
        want = not self.value
        try:
            up = bool(getattr(self.plc, "connected", True))
            if not up:
                self.skipped += 1
                if self._was_up and self.last_error is None:
                    self._report("PLC heartbeat paused: the PLC link is down (the heartbeat does not reconnect; "
                                 "the engine reconnects at Clear, Reset or Unhold): the PLC's watchdog will see "
                                 "the station as dead")
                self._was_up = False
                return
            self._was_up = True
            self.plc.write(self.signal, want)
        except Exception as exc:       # the thread must not die: count it, retry next period
            self.failures += 1
            if self.last_error is None:
                self._report(f"PLC heartbeat: write of {self.signal!r} failed: {type(exc).__name__}: {exc} "
                             f"(retried every {self.period_s:g} s; the PLC's watchdog sees the station as dead "
                             f"while it fails)")
            self.last_error = exc
            return
        if self.last_error is not None:
            log.warning("%s: writing %r again after %d failure(s)", self.name, self.signal, self.failures)
            self.last_error = None
        self.value = want
        self.writes += 1

    def _run(self) -> None:
        clock = time.monotonic
        nxt = clock()
        while not self._stop.is_set():
            if clock() >= nxt:
                self._tick()
                nxt += self.period_s
                if nxt <= clock():                    # a slow write: no catch-up burst
                    nxt = clock() + self.period_s
            self._stop.wait(max(0.0, nxt - clock()))
