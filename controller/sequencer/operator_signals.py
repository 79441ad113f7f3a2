"""Operator signals for a run: SIGINT, SIGTERM and SIGHUP as a clean Stop, a second one as
an Abort (docs/sequencer.md, "Signals"); moved out of controller/sequencer/engine.py, which
re-exports these names."""
from __future__ import annotations

import contextlib
import os as _os
import signal as _signal
import threading
from typing import Any

from controller.sequencer.packml import Command

OPERATOR_SIGNALS = tuple(getattr(_signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(_signal, n))


def _say(text: str) -> None:
    """Write to stderr from a signal handler: unbuffered (a buffered print there can
    re-enter a print the main thread was in) and never raising (a hung-up terminal)."""
    try:
        _os.write(2, (text + "\n").encode("utf-8", "replace"))
    except OSError:
        pass


class OperatorSignals:
    """SIGINT (Ctrl-C), SIGTERM and SIGHUP while ``viper run`` runs (a context manager,
    main thread only; elsewhere it does nothing). All three mean the same.

    - No engine attached (set-up: loading, planning, connecting the store; nothing has
      moved): the signal raises KeyboardInterrupt at once.
    - Engine attached: the first signal is a clean Stop (:meth:`RunEngine.shutdown`):
      the part in progress is rejected ``STOPPED_OPERATOR``, its row finalised, the PLC
      told; state Stopped. The second and later are an Abort; inside a blocking device
      step (:attr:`RunEngine.step`) they raise KeyboardInterrupt there (the engine stops
      what moved; the row stays in progress for the next start to recover).
    - Detached (:meth:`detach`, the run is over and cleaning up): noted, ignored.
    ``received``: the signal names, in order."""

    def __init__(self, engine: Any = None, *, signals=OPERATOR_SIGNALS, say=_say):   # engine: a RunEngine
        self.engine = engine
        self.signals = tuple(signals)
        self.say = say
        self.received: list[str] = []
        self.detached = False
        self._old: dict = {}

    def attach(self, engine: Any) -> None:
        self.engine = engine

    def detach(self) -> None:
        self.engine, self.detached = None, True

    def __enter__(self) -> "OperatorSignals":
        if threading.current_thread() is threading.main_thread():
            for s in self.signals:
                self._old[s] = _signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            _signal.signal(s, old)
        self._old = {}

    def _handle(self, signum, frame) -> None:
        name = _signal.Signals(signum).name
        self.received.append(name)
        eng = self.engine
        if eng is None:
            if self.detached:
                self.say(f"viper: {name}: the run is already ending")
                return
            raise KeyboardInterrupt(name)
        if len(self.received) == 1:
            eng.shutdown(Command.STOP)
            self.say(f"viper: {name}: stopping (the part in progress is rejected and reported to the PLC); "
                     f"send it again to abort")
            return
        eng.shutdown(Command.ABORT)
        step = eng.step
        if step is not None:
            self.say(f"viper: {name} again: aborting now, during {step}; the part in progress is left for "
                     f"the next start, which rejects it and tells the PLC")
            raise KeyboardInterrupt(name)
        self.say(f"viper: {name} again: aborting (the part in progress is rejected and reported to the PLC)")


@contextlib.contextmanager
def stop_on_sigint(engine: Any):
    """Ctrl-C as :class:`OperatorSignals` handles it (SIGINT only): a clean Stop, then Abort."""
    with OperatorSignals(engine, signals=(_signal.SIGINT,)) as sig:
        yield sig
