"""The PLC program of the verdict handshake (``PartFeeder``), its faults and its invariant.

``PartFeeder`` is the PLC program of the verdict handshake (docs/drivers.md,
"Station <-> PLC handshake"), one part after another, as a step function over a
signal store: the same logic drives the in-process ``SimPlc`` (stepped on every
read/write) and the Modbus server (stepped by a task in the server's event loop).

Per part it sets ``part_id`` and ``part_present``, raises ``start``; when the
station raises ``busy`` it takes the ``inspection_id`` the station posted with it (or,
when busy's low between two parts was shorter than a scan, the first new inspection id
seen with ``busy`` and this part's ``part_id_out``);
it accepts a verdict only

- on a fresh toggle of ``result_valid`` (seen 0 after the trigger, then 1: a
  ``result_valid`` left high by a dead or faulted station is never a verdict),
- with ``part_id_out`` equal to the part's id,
- with a non-zero ``inspection_id`` equal to the one taken with ``busy`` for this part
  and never latched before by this PLC (a part whose ``busy`` the PLC never saw has no
  inspection: its verdict is refused, whatever id it carries),

and then latches it (``PartResult.latched``) and raises ``ack``; when the station
drops ``result_valid`` it clears ``start``, ``ack`` and ``part_present``. A verdict it
refuses is noted (``PartResult.refused``) and not acknowledged. Fail safe: no valid
verdict within ``result_timeout_s`` means reject (``no_result``); pass and fail both
set or both clear is a reject.

With ``heartbeat_timeout_s`` it watches the station's ``heartbeat``: once it has seen
the bit change, a heartbeat frozen for longer than that is a station fault: the part
in the station is rejected (``station_fault``) and withdrawn, and the next part waits
for the heartbeat to come back.

Faults (``fault=`` for every part, or ``faults=`` per presentation: a mapping
presentation number (0-based) -> fault, or a callable ``(n, part_id) -> fault | None``):

=========================  ==============================================================
``no_ack``                 latches the verdict but never acknowledges
``ack_loss``               latches the verdict, the acknowledge never reaches the station
                           (ack stays 0); the part is finished when result_valid drops
``slow_ack``               acknowledges ``slow_ack_s`` after the verdict, if it is still
                           valid and unchanged then (else the verdict was withdrawn)
``disconnect_before_ack``  calls ``disconnect_hook`` (drops every client link) when the
                           verdict arrives, then acknowledges
``disconnect_after_ack``   acknowledges, then drops every client link
``withdraw``               withdraws the part ``withdraw_after_s`` after the station took
                           the trigger (``busy``): no verdict, the next part follows
``duplicate_trigger``      after the part's handshake, presents the same part id again
``restart_reuse_ids``      after the part, the PLC restarts: every output 0 for
                           ``restart_s``, its memory of latched inspection ids lost, and
                           its part counter starts again at the first id (``reuse_ids``
                           ids are presented a second time)
=========================  ==============================================================
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol


FAULTS = ("no_ack", "ack_loss", "slow_ack", "disconnect_before_ack", "disconnect_after_ack", "withdraw",
          "duplicate_trigger", "restart_reuse_ids")


class SignalStore(Protocol):
    def get(self, name: str) -> int | bool: ...
    def set(self, name: str, value: int | bool) -> None: ...


@dataclass
class PartResult:
    part_id: int
    verdict: str                 # "pass" | "fail" | "no_result" | "withdrawn" | "station_fault"
    result_code: int | None
    acknowledged: bool
    t_start: float
    t_end: float
    note: str = ""
    inspection_id: int | None = None   # the station's inspection id of the latched verdict
    latched: bool = False              # the PLC took the verdict as this part's (pass/fail)
    n: int = 0                         # presentation number (part ids may repeat)
    fault: str | None = None           # the fault injected for this presentation
    refused: list[str] = field(default_factory=list)   # verdicts the PLC refused, and why
    taken: list[int] = field(default_factory=list)     # inspection ids the station posted with busy


class _Current:
    def __init__(self, part_id: int, n: int, fault: str | None, t0: float, rv_low: bool, repeat: bool):
        self.part_id, self.n, self.fault, self.t0 = part_id, n, fault, t0
        self.rv_low = rv_low            # result_valid seen 0 since the trigger (a fresh toggle may come)
        self.repeat = repeat            # a duplicate trigger's second presentation
        self.iid_busy: int | None = None    # the inspection id posted with busy's last rising edge
        self.busy_last = False
        self.taken: list[int] = []
        self.t_busy: float | None = None
        self.refused: list[str] = []
        self.pending: PartResult | None = None
        self.fields: tuple | None = None
        self.drop_pending = False


@dataclass
class PartFeeder:
    part_ids: list[int]
    result_timeout_s: float = 30.0
    ack_timeout_s: float = 5.0
    interval_s: float = 0.1                      # gap between parts (start low)
    fault: str | None = None                     # for every part, one of FAULTS
    disconnect_hook: Callable[[], None] | None = None
    results: list[PartResult] = field(default_factory=list)
    faults: dict | Callable | None = None        # per presentation: {n: fault} or fn(n, part_id)
    heartbeat_timeout_s: float | None = None     # None: the heartbeat is not watched
    withdraw_after_s: float = 0.0
    slow_ack_s: float = 1.0
    reuse_ids: int = 2
    restart_s: float = 0.2

    def __post_init__(self):
        if self.fault is not None and self.fault not in FAULTS:
            raise ValueError(f"unknown feeder fault {self.fault!r} (faults: {', '.join(FAULTS)})")
        if isinstance(self.faults, dict):
            bad = sorted({f for f in self.faults.values() if f is not None and f not in FAULTS})
            if bad:
                raise ValueError(f"unknown feeder fault {bad[0]!r} (faults: {', '.join(FAULTS)})")
        self.part_ids = list(self.part_ids)
        self._state = "idle"
        self._t = None
        self._cur: _Current | None = None
        self._n = 0
        self._presented: list[int] = []          # ids presented since the PLC's last (re)start
        self._latched_iids: set[int] = set()
        self._taken_iids: set[int] = set()       # inspection ids taken with busy since the (re)start
        self._hb_last = None
        self._hb_t: float | None = None
        self._hb_alive_seen = False
        self.station_faults: list[tuple[float, int | None]] = []
        self.restarts = 0
        self._lock = threading.Lock()

    @classmethod
    def from_config(cls, feeder_cfg: dict, **kw) -> "PartFeeder":
        n = int(feeder_cfg.get("parts", 0))
        first = int(feeder_cfg.get("first_part_id", 1001))
        hb = feeder_cfg.get("heartbeat_timeout_s")
        kw.setdefault("heartbeat_timeout_s", None if hb is None else float(hb))
        ids = [first] * n if feeder_cfg.get("same_part") else list(range(first, first + n))   # type-1: one master
        return cls(ids,
                   result_timeout_s=float(feeder_cfg.get("result_timeout_s", 30.0)),
                   ack_timeout_s=float(feeder_cfg.get("ack_timeout_s", 5.0)),
                   interval_s=float(feeder_cfg.get("interval_s", 0.1)), **kw)

    @property
    def done(self) -> bool:
        return self._state == "idle" and not self.part_ids

    @property
    def state(self) -> str:
        return self._state

    @property
    def current_part_id(self) -> int | None:
        return self._cur.part_id if self._cur is not None else None

    @property
    def current_presentation(self) -> tuple[int, int, list[int]] | None:
        """(presentation number, part id, inspection ids the station took with busy) of
        the part presented now; None between parts."""
        cur = self._cur
        return None if cur is None else (cur.n, cur.part_id, list(cur.taken))

    @property
    def current_refused(self) -> list[str]:
        """The verdicts refused so far for the part presented now, and why (empty between parts)."""
        cur = self._cur
        return [] if cur is None else list(cur.refused)

    def latched(self) -> list[PartResult]:
        """The verdicts this PLC took (one per part it booked pass or fail), oldest first."""
        return [r for r in list(self.results) if r.latched]

    def step(self, sig: SignalStore, now: float | None = None) -> None:
        """Advance the PLC program by reading/writing ``sig`` (call it often: one PLC scan)."""
        now = time.monotonic() if now is None else now
        with self._lock:
            self._watch_heartbeat(sig, now)
            self._step(sig, now)

    # ------------------------------------------------------------------ heartbeat watchdog
    def _watch_heartbeat(self, sig: SignalStore, now: float) -> None:
        if self.heartbeat_timeout_s is None:
            return
        hb = bool(sig.get("heartbeat"))
        if self._hb_last is None:
            self._hb_last = hb                   # first look: no change seen yet
        elif hb != self._hb_last:
            self._hb_last, self._hb_t = hb, now

    def _station_alive(self, now: float) -> bool:
        """The watchdog is armed by the first change it sees: from then on a heartbeat that
        has not changed for heartbeat_timeout_s is a station fault (a station that never
        came up is covered by the result timeout)."""
        if self.heartbeat_timeout_s is None or self._hb_t is None:
            return True
        return now - self._hb_t <= self.heartbeat_timeout_s

    # ------------------------------------------------------------------ program
    def _fault_for(self, n: int, part_id: int) -> str | None:
        f = self.fault
        if callable(self.faults):
            f = self.faults(n, part_id) or f
        elif isinstance(self.faults, dict):
            f = self.faults.get(n, f)
        if f is not None and f not in FAULTS:
            raise ValueError(f"unknown feeder fault {f!r}")
        return f

    def _step(self, sig: SignalStore, now: float) -> None:
        st = self._state
        if st == "idle":
            self._present(sig, now)
            return
        t = self._t
        assert t is not None                        # set by every state change out of idle
        if st == "offline":
            if now - t >= self.restart_s:
                self._state, self._t = "idle", now
            return
        cur = self._cur
        assert cur is not None                      # a part is presented in every other state
        if not self._station_alive(now):
            self.station_faults.append((now, cur.part_id))
            if cur.pending is not None and cur.pending.latched:
                self._finish(sig, now, cur.pending)      # latched before the station died
            else:
                self._finish(sig, now, self._result(cur, "station_fault", now,
                                                    f"heartbeat frozen for more than {self.heartbeat_timeout_s:g} s: "
                                                    f"station fault, part rejected (fail safe)"))
            return
        if st == "wait_result":
            self._wait_result(sig, now, cur)
        elif st == "slow_ack":
            if not sig.get("result_valid") or self._fields(sig) != cur.fields:
                cur.refused.append("the verdict was withdrawn or changed before the PLC acknowledged it")
                cur.pending, cur.fields = None, None
                cur.rv_low = not sig.get("result_valid")
                self._state = "wait_result"
            elif now - t >= self.slow_ack_s:
                self._latch(sig, now, cur, ack=True)
        elif st == "wait_clear":
            if cur.drop_pending:
                cur.drop_pending = False
                if self.disconnect_hook is not None:
                    self.disconnect_hook()
            if not sig.get("result_valid") or now - t > self.ack_timeout_s:
                assert cur.pending is not None      # latched on the way into wait_clear
                self._finish(sig, now, cur.pending)
        elif st == "no_ack":
            if now - t > self.ack_timeout_s:
                assert cur.pending is not None      # latched on the way into no_ack
                self._finish(sig, now, cur.pending)

    def _present(self, sig: SignalStore, now: float) -> None:
        if not self.part_ids or (self._t is not None and now - self._t < self.interval_s):
            return
        if not self._station_alive(now):
            return                                   # the PLC waits for a live station
        pid = self.part_ids.pop(0)
        repeat = isinstance(pid, _Repeat)
        pid = int(pid)
        n = self._n
        self._n += 1
        self._presented.append(pid)
        self._cur = _Current(pid, n, None if repeat else self._fault_for(n, pid), now,
                             rv_low=not sig.get("result_valid"), repeat=repeat)
        self._cur.busy_last = bool(sig.get("busy"))    # a busy still high from before is no edge
        sig.set("part_id", pid)
        sig.set("part_present", True)
        sig.set("ack", False)
        sig.set("start", True)
        self._state, self._t = "wait_result", now

    def _fields(self, sig: SignalStore) -> tuple:
        return (bool(sig.get("pass")), bool(sig.get("fail")), int(sig.get("result_code")),
                int(sig.get("part_id_out")), int(sig.get("inspection_id")))

    def _wait_result(self, sig: SignalStore, now: float, cur: _Current) -> None:
        busy = bool(sig.get("busy"))
        iid_now = int(sig.get("inspection_id"))
        echo = busy and cur.iid_busy is None and int(sig.get("part_id_out")) == cur.part_id \
            and iid_now != 0 and iid_now not in self._taken_iids
        if (busy and not cur.busy_last) or echo:
            # busy rising: the station took the trigger; or busy seen with this part's echo and
            # a new inspection id (busy's low between a withdrawn part and this one can be
            # shorter than a scan)
            cur.iid_busy, cur.t_busy = iid_now, now
            cur.taken.append(cur.iid_busy)
            self._taken_iids.add(iid_now)
        cur.busy_last = busy
        if cur.fault == "withdraw" and cur.t_busy is not None and now - cur.t_busy >= self.withdraw_after_s:
            self._finish(sig, now, self._result(cur, "withdrawn", now, "withdrawn by the PLC mid-cycle "
                                                "(fault withdraw): no verdict, rejected"))
            return
        rv = bool(sig.get("result_valid"))
        if now - cur.t0 > self.result_timeout_s:
            self._finish(sig, now, self._result(cur, "no_result", now, "no valid verdict in time: rejected "
                                                "(fail safe)"))
            return
        if not rv:
            cur.rv_low = True
        elif cur.rv_low:                               # a fresh toggle: a verdict to check
            cur.rv_low = False
            passed, failed, code, pid_out, iid = self._fields(sig)
            why = []
            if pid_out != cur.part_id:
                why.append(f"part_id_out {pid_out} is not the part's id {cur.part_id}")
            if iid == 0:
                why.append("no inspection id (0)")
            elif cur.iid_busy is None:
                why.append(f"inspection id {iid} was never posted with busy for this part (busy not seen since "
                           f"the part was presented): the station took no trigger for it")
            elif iid != cur.iid_busy:
                why.append(f"inspection id {iid} is not the one posted with busy ({cur.iid_busy})")
            elif iid in self._latched_iids:
                why.append(f"inspection id {iid} was latched before (a verdict told twice)")
            if why:
                cur.refused.append("; ".join(why))
                return
            verdict = "pass" if passed and not failed else "fail"
            note = "" if passed != failed else "pass and fail both set or both clear: rejected"
            cur.pending = PartResult(cur.part_id, verdict, code, False, cur.t0, now, note, inspection_id=iid,
                                     latched=False, n=cur.n, fault=cur.fault)
            cur.fields = (passed, failed, code, pid_out, iid)
            f = cur.fault
            if f == "slow_ack":
                self._state, self._t = "slow_ack", now
            elif f == "no_ack":
                self._latch(sig, now, cur, ack=False)
                self._state = "no_ack"
            elif f == "ack_loss":
                self._latch(sig, now, cur, ack=False)
                cur.pending.note = (cur.pending.note + "; " if cur.pending.note else "") + \
                    "acknowledge lost (fault ack_loss)"
            else:
                if f == "disconnect_before_ack" and self.disconnect_hook is not None:
                    self.disconnect_hook()
                self._latch(sig, now, cur, ack=True)
                cur.drop_pending = f == "disconnect_after_ack"

    def _latch(self, sig: SignalStore, now: float, cur: _Current, *, ack: bool) -> None:
        r = cur.pending
        assert r is not None and r.inspection_id is not None   # a verdict taken with its inspection id
        r.latched, r.acknowledged, r.t_end = True, ack, now
        self._latched_iids.add(r.inspection_id)
        if ack:
            sig.set("ack", True)
        self._state, self._t = "wait_clear", now

    def _result(self, cur: _Current, verdict: str, now: float, note: str) -> PartResult:
        return PartResult(cur.part_id, verdict, None, False, cur.t0, now, note, n=cur.n, fault=cur.fault)

    def _finish(self, sig: SignalStore, now: float, result: PartResult) -> None:
        cur = self._cur
        assert cur is not None
        sig.set("start", False)
        sig.set("ack", False)
        sig.set("part_present", False)
        result.t_end = now
        result.refused = list(cur.refused)
        result.taken = list(cur.taken)
        self.results.append(result)
        self._cur = None
        self._state, self._t = "idle", now
        if cur.fault == "duplicate_trigger" and not cur.repeat:
            self.part_ids.insert(0, _Repeat(cur.part_id))
        elif cur.fault == "restart_reuse_ids":
            self._restart(sig, now)

    def _restart(self, sig: SignalStore, now: float) -> None:
        """The PLC restarts: outputs 0, memory lost, the part counter from the first id again."""
        for name in ("part_id",):
            sig.set(name, 0)
        self.restarts += 1
        self.part_ids[:0] = self._presented[:self.reuse_ids]
        self._presented = []
        self._latched_iids = set()
        self._taken_iids = set()
        self._hb_last, self._hb_t = None, None
        self._state, self._t = "offline", now


class _Repeat(int):
    """A part id presented again by a duplicate trigger (never duplicated once more)."""


def verdict_violations(results: list[PartResult], rows: list[dict]) -> list[str]:
    """The verdict invariant checked from the PLC's side (tests, benchmarks/soak.py):
    every verdict the PLC latched belongs to exactly one results-store row (plain dicts of
    the parts table) with its inspection id, the same part id, and a told verdict and
    code equal to what the PLC latched; every row that says the PLC acknowledged it has
    its latched verdict. -> the violations, one line each (empty: none)."""
    by_id = {int(r["id"]): r for r in rows}
    out: list[str] = []
    seen: dict[int | None, PartResult] = {}
    for r in results:
        if not r.latched:
            continue
        iid = r.inspection_id
        if iid in seen:
            out.append(f"inspection {iid} latched twice: parts {seen[iid].part_id} and {r.part_id}")
            continue
        seen[iid] = r
        row = by_id.get(iid) if iid is not None else None
        if row is None:
            out.append(f"part {r.part_id}: latched {r.verdict} under inspection {iid}, which has no row")
            continue
        if row["part_id"] != str(r.part_id):
            out.append(f"part {r.part_id}: latched the verdict of inspection {iid}, a row of part {row['part_id']}")
        told = {"pass": "pass", "reject": "fail"}.get(row["plc_verdict"])
        if told != r.verdict or row["plc_result_code"] != r.result_code:
            out.append(f"part {r.part_id}: latched {r.verdict} {r.result_code}, row {iid} says it told "
                       f"{row['plc_verdict']} {row['plc_result_code']}")
    for row in rows:
        if row.get("plc_acked") == 1 and int(row["id"]) not in seen:
            out.append(f"row {row['id']} (part {row['part_id']}) says the PLC acknowledged it; the PLC latched "
                       f"no verdict under that inspection")
    return out
