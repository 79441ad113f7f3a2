"""What the operator's page shows, kept up to date from two sources:

- the cycle's documents (controller/sequencer/documents.py), as a subscriber of the run's
  Dispatcher, like ``viper run``'s live line: the part in progress (per setting: acquired,
  and each entity's look: length, P, decision, reason; the main pass acquires every setting
  before it decides, so the looks arrive at the end of it, then the re-measures), kept
  with its verdict until the next part starts, and from each part's ``stop`` the counters
  (parts, passes, rejects, yield, cycle time);
- the PackML machine's transitions (its listener): the state and the reason;

plus the alarms the station raises (every fault with time, device, code and text, until an
operator acknowledges it). Every change bumps :attr:`LiveState.version`; the web socket
sends a new snapshot when it moved. Thread-safe (the run thread writes, the server reads).
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import asdict, dataclass
from typing import Any, Callable


@dataclass
class Alarm:
    id: int
    time: float
    device: str
    code: str
    text: str
    acked_by: str | None = None
    acked_at: float | None = None


class LiveState:
    MAX_ALARMS = 200

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.version = 0
        self.settings: list[list[str]] = []      # per plan setting, its entity names
        self.truth: Callable[[int], dict[str, bool]] | None = None   # sim: part id -> entity in tolerance
        self.current: dict | None = None
        self.last_part: dict | None = None
        self.finished: dict | None = None
        self.counters: dict[str, Any] = {"parts": 0, "passes": 0, "rejects": 0, "cycle_time_s": None,
                                         "mean_cycle_time_s": None, "truth": None}
        self._cycle_sum = 0.0
        self.alarms: list[Alarm] = []
        self._next_alarm = 1
        self.transitions: list[dict] = []

    def _bump(self) -> None:
        self.version += 1

    # ------------------------------------------------------------------ sources
    def set_plan(self, plan, truth: Callable[[int], dict[str, bool]] | None = None) -> None:
        """The selected plan's settings; ``truth``: on the simulated cell, which parts really are
        in tolerance (sim.sim_cell.PartSupply.conforms), for the observed false rejects."""
        with self._lock:
            self.settings = [sorted(s.entities) for s in plan.settings]
            self.current, self.truth = None, truth
            self._bump()

    def on_transition(self, tr) -> None:
        """PackMLMachine listener."""
        with self._lock:
            self.transitions.append({"time": tr.time, "source": str(tr.source), "target": str(tr.target),
                                     "cause": tr.cause, "reason": tr.reason})
            del self.transitions[:-50]
            self._bump()

    def __call__(self, doc: dict) -> None:
        """Dispatcher subscriber."""
        kind = doc["type"]
        with self._lock:
            if kind == "start":
                self.current = {"part_id": doc["part_id"], "inspection_id": doc.get("inspection_id"),
                                "started_at": time.time(),
                                "settings": [{"index": i, "status": "pending", "attempts": 0,
                                              "entities": {n: None for n in names}}
                                             for i, names in enumerate(self.settings)]}
            elif kind == "descriptor" and self.current is not None:
                s = self._setting(doc["setting_index"])
                if s is not None:
                    s["status"], s["attempts"] = "acquired", s["attempts"] + 1
            elif kind == "event" and self.current is not None:
                self._look(doc["data"])
            elif kind == "stop":
                self._stop(doc)
            else:
                return
            self._bump()

    def _setting(self, index) -> dict | None:
        assert self.current is not None
        ss = self.current["settings"]
        return ss[index] if isinstance(index, int) and 0 <= index < len(ss) else None

    def _look(self, m: dict) -> None:
        s = self._setting(m.get("setting_index"))
        if s is None:
            return
        # a failed or undecided-without-P look has NaN length/P: None, so /api/state stays strict JSON
        s["entities"][m["entity"]] = {"decision": m["decision"], "length_mm": _finite(m.get("length_mm")),
                                      "p_conform": _finite(m.get("p_conform")), "reason": m.get("reason"),
                                      "attempt": m.get("attempt")}
        if all(v is not None for v in s["entities"].values()):
            s["status"] = "measured"

    def _stop(self, doc: dict) -> None:
        c = self.counters
        c["parts"] += 1
        c["passes" if doc["verdict"] == "pass" else "rejects"] += 1
        ct = doc.get("cycle_time_s")
        if ct is not None:
            self._cycle_sum += float(ct)
            c["cycle_time_s"] = float(ct)
            c["mean_cycle_time_s"] = self._cycle_sum / c["parts"]
        if self.truth is not None and doc.get("exit_status") == "success":
            self._against_truth(doc)
        self.last_part = {k: doc.get(k) for k in ("inspection_id", "part_id", "verdict", "code_name", "reason",
                                                  "cycle_time_s", "fault")}
        if self.current is not None and self.current["inspection_id"] == doc.get("inspection_id"):
            self.current.update(ended=True, verdict=doc["verdict"], code_name=doc.get("code_name"),
                                reason=doc.get("reason"))
            self.finished = self.current       # the last part's looks, shown beside the next one
        self.current = None

    def _against_truth(self, doc: dict) -> None:
        """Decided parts (no fault, no operator stop) against the simulated truth."""
        assert self.truth is not None
        try:
            good = all(self.truth(int(doc["part_id"])).values())
        except (KeyError, ValueError):
            return
        t = self.counters["truth"] or {"decided": 0, "good": 0, "false_rejects": 0, "false_accepts": 0}
        t["decided"] += 1
        t["good"] += good
        t["false_rejects"] += good and doc["verdict"] != "pass"
        t["false_accepts"] += (not good) and doc["verdict"] == "pass"
        self.counters["truth"] = t

    # ------------------------------------------------------------------ alarms
    def alarm(self, device: str, code: str, text: str) -> Alarm:
        with self._lock:
            a = Alarm(self._next_alarm, time.time(), device or "cell", code, text)
            self._next_alarm += 1
            self.alarms.append(a)
            del self.alarms[:-self.MAX_ALARMS]
            self._bump()
            return a

    def ack(self, alarm_id: int, user: str) -> Alarm | None:
        with self._lock:
            for a in self.alarms:
                if a.id == alarm_id:
                    if a.acked_by is None:
                        a.acked_by, a.acked_at = user, time.time()
                        self._bump()
                    return a
            return None

    def changed(self) -> None:
        with self._lock:
            self._bump()

    def snapshot(self) -> dict:
        with self._lock:
            c = dict(self.counters)
            c["truth"] = dict(c["truth"]) if c["truth"] else None
            c["yield"] = c["passes"] / c["parts"] if c["parts"] else None
            return {"counters": c, "current": _copy(self.current), "finished": _copy(self.finished), "last_part": dict(self.last_part or {}) or None,
                    "alarms": [asdict(a) for a in reversed(self.alarms)],
                    "unacked_alarms": sum(a.acked_by is None for a in self.alarms),
                    "settings": [list(s) for s in self.settings], "version": self.version}


def _finite(v: Any) -> Any:
    return None if isinstance(v, float) and not math.isfinite(v) else v


def _copy(cur: dict | None) -> dict | None:
    if cur is None:
        return None
    return {**cur, "settings": [{**s, "entities": [{"name": n, **(v or {"decision": None})}
                                                   for n, v in s["entities"].items()]}
                                for s in cur["settings"]]}
