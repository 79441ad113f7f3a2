"""The cycle's document stream (in the style of bluesky's event model; see docs/sequencer.md,
"Document stream").

Every part the cycle takes emits, in this order::

    start                     one; the part's trigger (bluesky: RunStart)
    descriptor, event ...     per acquisition a descriptor (the setting looked from, the
                              frame), per look (one entity's measurement and decision) an
                              event (bluesky: EventDescriptor, Event)
    decision                  one, unless the part ended before it was inspected: the verdict
    report, amend ...         what the PLC was told and whether it acknowledged; a verdict
                              turned into a reject afterwards (withdrawn, no acknowledge)
    stop                      one; the part's outcome (bluesky: RunStop)

Each document is a plain dict with ``uid`` (uuid4 hex), ``time`` (wall clock, s) and
``type``; every document after ``start`` names it by ``start`` (the start's uid).

A :class:`Dispatcher` hands each document to its **recorder** first (at most one: the
results store, controller/sequencer/recorder.py), then to every subscriber. The recorder
is synchronous and durable: ``emit`` returns only once the recorder has committed the
document, and the recorder's exception propagates to the cycle (the part is then faulted,
FAULT_STORE), so "durable before the PLC is told" is the order of ``emit`` calls in the
cycle as :class:`Refused`. A document the recorder refused is still passed on to the
subscribers, marked ``refused`` (the recorder's error, in words). A subscriber's exception
is kept in ``errors`` and never reaches the cycle (a display cannot fault a part).

The inspection id (the id the verdict handshake posts to the PLC) is the recorder's answer
to ``start`` (the store's row id, monotonic across restarts); with no recorder it is the
dispatcher's own counter (``first_inspection_id``, then +1 per part: monotonic for the
dispatcher's life only). The dispatcher writes it into the start document before the
subscribers see it; a start the recorder refused has inspection id 0 (none).

The PLC holds the inspection id in a 32-bit register pair (``plc.signals.inspection_id``,
width 2: docs/drivers.md), so an id above :data:`MAX_INSPECTION_ID` cannot be told and is
never wrapped: a ``first_inspection_id`` above it is refused here, a store whose next id is
above it is refused at the run's start (controller/sequencer/cycle.py ``run_parts``), and a
part whose start got such an id is rejected without being armed (``part_cycle``).
"""
from __future__ import annotations

import time
import uuid
from typing import Any, Callable, Protocol

KINDS = ("start", "descriptor", "event", "decision", "report", "amend", "stop")
MAX_ERRORS = 100                # subscriber failures kept (the oldest are dropped)
MAX_INSPECTION_ID = 2**32 - 1   # the PLC's inspection_id: a 32-bit register pair (never wrapped)

Document = dict[str, Any]
Callback = Callable[[Document], Any]


class Refused(Exception):
    """The recorder could not record ``doc`` (``error``: its exception; the message is its)."""

    def __init__(self, doc: Document, error: BaseException):
        super().__init__(str(error))
        self.doc, self.error = doc, error


class Recorder(Protocol):
    """The dispatcher's durable subscriber (e.g. the results store)."""

    def __call__(self, doc: Document) -> Any: ...

    def history(self, part_id: str) -> list[dict]:
        """What is recorded for ``part_id`` (oldest first; for the repeated-id policy)."""
        ...


class Dispatcher:
    """Emits the cycle's documents to a recorder and to subscribers (module doc)."""

    def __init__(self, recorder: Recorder | None = None, *, first_inspection_id: int = 1,
                 wall_clock: Callable[[], float] = time.time):
        if first_inspection_id < 1:
            raise ValueError(f"first_inspection_id {first_inspection_id} must be >= 1 (0 means no inspection)")
        if first_inspection_id > MAX_INSPECTION_ID:
            raise ValueError(f"first_inspection_id {first_inspection_id} is beyond the PLC's inspection_id "
                             f"(plc.signals.inspection_id, a 32-bit register pair: at most {MAX_INSPECTION_ID})")
        self.recorder = recorder
        self.wall_clock = wall_clock
        self._subs: dict[int, Callback] = {}
        self._tokens = 0
        self._next_id = int(first_inspection_id)
        self.errors: list[tuple[Document, BaseException]] = []
        self.emitted = 0

    @property
    def next_inspection_id(self) -> int:
        """The id the counter gives the next start (with no recorder)."""
        return self._next_id

    def subscribe(self, callback: Callback) -> int:
        """``callback(doc)`` for every document from now on -> a token for :meth:`unsubscribe`."""
        if not callable(callback):
            raise TypeError(f"subscribe: {callback!r} is not callable")
        self._tokens += 1
        self._subs[self._tokens] = callback
        return self._tokens

    def unsubscribe(self, token: int) -> None:
        """Stop sending documents to the subscriber of ``token`` (an unknown token: no-op)."""
        self._subs.pop(token, None)

    def history(self, part_id: str) -> list[dict]:
        """The recorder's rows for ``part_id``; none without a recorder."""
        return [] if self.recorder is None else self.recorder.history(part_id)

    def emit(self, kind: str, start: Document | None = None, **fields: Any) -> Document:
        """Build and send one document -> the document. ``start``: the part's start
        document (its uid is this document's ``start``). Raises :class:`Refused` (after the
        subscribers have had the document) when the recorder failed."""
        if kind not in KINDS:
            raise ValueError(f"unknown document type {kind!r} (types: {', '.join(KINDS)})")
        doc: Document = {"uid": uuid.uuid4().hex, "time": self.wall_clock(), "type": kind}
        if start is not None:
            doc["start"] = start["uid"]
        doc.update(fields)
        refused: Refused | None = None
        try:
            reply = self.recorder(doc) if self.recorder is not None else None
            if kind == "start":
                doc["inspection_id"] = self._inspection_id(reply)
        except Exception as e:
            refused = Refused(doc, e)
            doc["refused"] = f"{type(e).__name__}: {e}"
            if kind == "start":
                doc["inspection_id"] = 0
        self.emitted += 1
        for callback in list(self._subs.values()):
            try:
                callback(doc)
            except Exception as e:              # a display or a log must not fault the part
                self.errors.append((doc, e))
                del self.errors[:-MAX_ERRORS]
        if refused is not None:
            raise refused from refused.error
        return doc

    def _inspection_id(self, reply: Any) -> int:
        if self.recorder is not None:
            if isinstance(reply, bool) or not isinstance(reply, int) or reply < 1:
                raise TypeError(f"the recorder answered start with {reply!r}, not an inspection id (int >= 1)")
            return reply
        iid, self._next_id = self._next_id, self._next_id + 1
        return iid


class Collector:
    """A subscriber that keeps every document (tests, tools): ``docs``, ``of(kind)``."""

    def __init__(self) -> None:
        self.docs: list[Document] = []

    def __call__(self, doc: Document) -> None:
        self.docs.append(doc)

    def of(self, kind: str) -> list[Document]:
        return [d for d in self.docs if d["type"] == kind]
