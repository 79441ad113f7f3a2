"""What the cycle returns: a part's outcome (its live line) and a run's summary.

Re-exported by controller/sequencer/cycle.py. A part's ``stop`` document
(controller/sequencer/documents.py) carries :meth:`PartOutcome.document_fields`;
:meth:`PartOutcome.from_stop` rebuilds the outcome from it (the live line of ``viper run``).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from controller.sequencer.packml import State
from controller.sequencer.result_codes import ResultCode

RC = ResultCode


@dataclass
class EntityResult:
    entity: str
    decision: str              # accept | reject | undecided | failed (final record's)
    p_conform: float
    length_mm: float
    attempts: int
    last_verdict: str = ""     # the rule's verdict on the deciding/last look (undecided, failed, ...)


@dataclass
class PartOutcome:
    row: int
    part_id: str
    verdict: str               # pass | reject
    code: ResultCode
    reason: str
    entities: dict[str, EntityResult]
    cycle_time_s: float
    settings_run: int
    plc_acked: bool
    fault: BaseException | None = None
    note: str = ""             # repeated part id / withdrawn part: what the station did and why

    @property
    def inspection_id(self) -> int:
        """The inspection id the verdict carried (the row id; 0: no row, nothing told)."""
        return max(self.row, 0)

    @property
    def worst_entity(self) -> EntityResult | None:
        if not self.entities:
            return None
        return min(self.entities.values(),
                   key=lambda r: -1.0 if not math.isfinite(r.p_conform) else r.p_conform)

    def document_fields(self) -> dict[str, Any]:
        """The outcome as the fields of the part's ``stop`` document (plain values)."""
        fault = self.fault
        return {"inspection_id": self.inspection_id, "part_id": self.part_id, "verdict": self.verdict,
                "code": int(self.code), "code_name": self.code.name, "reason": self.reason,
                "entities": {n: asdict(e) for n, e in self.entities.items()},
                "cycle_time_s": self.cycle_time_s, "settings_run": self.settings_run,
                "plc_acked": self.plc_acked, "note": self.note,
                "exit_status": "success" if fault is None else "fault",
                "fault": None if fault is None else f"{type(fault).__name__}: {fault}"}

    @classmethod
    def from_stop(cls, doc: dict[str, Any]) -> "PartOutcome":
        """The outcome a ``stop`` document describes (``fault``: None; the document says it
        in words)."""
        ents = {n: EntityResult(**e) for n, e in doc["entities"].items()}
        return cls(doc["inspection_id"] or -1, doc["part_id"], doc["verdict"], ResultCode(doc["code"]),
                   doc["reason"], ents, doc["cycle_time_s"], doc["settings_run"], doc["plc_acked"],
                   note=doc["note"])

    def line(self) -> str:
        """One live line: id, verdict, result code, worst entity, cycle time."""
        w = self.worst_entity
        if w is None:
            worst = "-"
        else:
            how = w.decision if w.last_verdict in ("", w.decision) else f"{w.decision}: {w.last_verdict}"
            if math.isfinite(w.p_conform):
                worst = f"{w.entity} {w.length_mm:.4f} mm P={w.p_conform:.3f} ({how})"
            else:
                worst = f"{w.entity} ({how})"
        if self.code is RC.REJECT_WITHDRAWN:
            ack = "  [withdrawn by the PLC: no verdict given]"
        else:
            ack = "" if self.plc_acked else "  [PLC did not acknowledge]"
        return (f"part {self.part_id:>8}  {self.verdict.upper():6}  {self.code.name:26}  "
                f"worst {worst}  {self.cycle_time_s * 1e3:.0f} ms{ack}")


@dataclass
class RunSummary:
    outcomes: list[PartOutcome]
    ended_by: str              # done | starved | Hold | Suspend | fault | stopped | aborted
    state: State
    reason: str
    recovered: list[dict]
    run_id: str
    error: BaseException | None = None     # the exception that ended the run, if any

    @property
    def n_parts(self) -> int:
        return len(self.outcomes)

    @property
    def n_pass(self) -> int:
        return sum(1 for o in self.outcomes if o.verdict == "pass")

    def counts_by_code(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for o in self.outcomes:
            out[o.code.name] = out.get(o.code.name, 0) + 1
        return out

    def text(self) -> str:
        """End-of-run summary for the operator."""
        n = self.n_parts
        lines = [f"run {self.run_id}: {n} parts, {self.n_pass} pass, {n - self.n_pass} reject"
                 + (f" (yield {100 * self.n_pass / n:.1f} %)" if n else "")]
        if n:
            times = sorted(o.cycle_time_s for o in self.outcomes)
            lines.append(f"cycle time median {1e3 * times[n // 2]:.0f} ms, max {1e3 * times[-1]:.0f} ms")
            lines.append("by result code: " + ", ".join(f"{k} {v}" for k, v in sorted(self.counts_by_code().items())))
        if self.recovered:
            lines.append(f"recovered at start (ABORTED_RESTART): {', '.join(r['part_id'] for r in self.recovered)}")
        lines.append(f"ended: {self.ended_by}; machine state {self.state}"
                     + (f" ({self.reason})" if self.reason and self.ended_by != "done" else ""))
        return "\n".join(lines)
