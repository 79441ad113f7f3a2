"""The results store as the document stream's recorder (controller/sequencer/documents.py).

It writes what the cycle wrote directly before, in the same transactions:

    start      -> ResultsStore.begin_part (the row ``in_progress``); answers the row id,
                  which becomes the part's inspection id
    descriptor -> kept in memory (the frame, for the images the store keeps)
    event      -> kept in memory (one measurement row each)
    decision   -> ResultsStore.finalise_part: the verdict and every measurement of the part
                  in one transaction (and the images, by the store's policy), durable
                  before ``emit`` returns -- so before the PLC is told
    report     -> ResultsStore.record_plc (what the PLC was told; acknowledged or not)
    amend      -> ResultsStore.amend_fault
    stop       -> forgets the part

Every failure is the store's StoreError, which the dispatcher passes to the cycle.
One part is open at a time (the cycle's); a new start drops what an unfinished one kept.
"""
from __future__ import annotations

from typing import Any

from controller.sequencer.documents import Document
from controller.sequencer.result_codes import ResultCode
from controller.store import MeasurementRecord, ResultsStore, rows_for_part_id


class _OpenPart:
    def __init__(self, uid: str, row: int):
        self.uid, self.row = uid, row
        self.frames: dict = {}
        self.records: list[tuple[int, MeasurementRecord]] = []


class StoreRecorder:
    """Records the stream in a :class:`controller.store.ResultsStore` (module doc)."""

    def __init__(self, store: ResultsStore):
        self.store = store
        self._open: _OpenPart | None = None

    def history(self, part_id: str) -> list[dict]:
        return rows_for_part_id(self.store, part_id)

    def __call__(self, doc: Document) -> Any:
        handler = getattr(self, f"_on_{doc['type']}", None)
        return None if handler is None else handler(doc)

    def _part(self, doc: Document) -> _OpenPart | None:
        part = self._open
        return part if part is not None and doc.get("start") == part.uid else None

    def _on_start(self, doc: Document) -> int:
        self._open = None
        row = self.store.begin_part(doc["part_id"], recipe_digest=doc["recipe_digest"],
                                    plan_digest=doc["plan_digest"], run_id=doc["run_id"],
                                    started_at=doc["started_at"], reason=doc["reason"])
        self._open = _OpenPart(doc["uid"], row)
        return row

    def _on_descriptor(self, doc: Document) -> None:
        part = self._part(doc)
        if part is not None:
            part.frames[tuple(doc["frame_key"])] = doc["frame"]

    def _on_event(self, doc: Document) -> None:
        part = self._part(doc)
        if part is not None:
            part.records.append((doc["seq_num"], MeasurementRecord(**doc["data"])))

    def _on_decision(self, doc: Document) -> None:
        part = self._part(doc)
        if part is None:
            raise RuntimeError(f"decision {doc['uid']} for a part this recorder did not start")
        finals = dict(doc["final"])
        records = []
        for seq, rec in part.records:
            if seq in finals:
                rec.final, rec.final_decision = True, finals[seq]
            records.append(rec)
        looked = {rec.frame_key for rec in records}
        frames = {k: f for k, f in part.frames.items() if k in looked}
        self.store.finalise_part(part.row, verdict=doc["verdict"], code=ResultCode(doc["code"]),
                                 reason=doc["reason"], measurements=records, frames=frames,
                                 ended_at=doc["ended_at"])
        part.frames, part.records = {}, []

    def _on_report(self, doc: Document) -> None:
        self.store.record_plc(doc["inspection_id"], verdict=doc["verdict"], code=ResultCode(doc["code"]),
                              part_id=doc["part_id"], acked=doc["acked"])

    def _on_amend(self, doc: Document) -> None:
        self.store.amend_fault(doc["inspection_id"], code=ResultCode(doc["code"]), reason=doc["reason"])

    def _on_stop(self, doc: Document) -> None:
        if self._part(doc) is not None:
            self._open = None
