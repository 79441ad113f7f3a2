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
                 name: str = "heartbeat"):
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
        self.value = self.rest_value     # the value last written (or to be written)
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
            except Exception as exc:                 # best effort: the link may be down at exit
                self.failures += 1
                self.last_error = exc

    def __enter__(self) -> "Heartbeat":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------ thread
    def _tick(self) -> None:
        """One period: write the toggled value (or skip while the link is down)."""
        if not getattr(self.plc, "connected", True):
            self.skipped += 1
            return
        want = not self.value
        try:
            self.plc.write(self.signal, want)
        except Exception as exc:       # the thread must not die: count it, retry next period
            self.failures += 1
            if self.last_error is None:
                log.warning("%s: write of %r failed: %s", self.name, self.signal, exc)
            self.last_error = exc
            return
        if self.last_error is not None:
            log.info("%s: writing %r again", self.name, self.signal)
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
