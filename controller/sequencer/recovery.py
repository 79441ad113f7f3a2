"""Restart recovery at the start of every run (controller/sequencer/cycle.py run_parts): the
station's outputs to rest, and the newest row a dead process never got acknowledged told to
the PLC again, or, with the part gone, recorded as what the PLC was told (docs/sequencer.md)."""
from __future__ import annotations

import time
from typing import Callable

from controller.sequencer import handshake as hs
from controller.sequencer import messages as msgs
from controller.sequencer.cycle_config import CycleConfig
from controller.sequencer.handshake import Trigger
from controller.sequencer.messages import StepFault
from controller.sequencer.result_codes import ResultCode
from controller.store import ResultsStore, StoreError

RC = ResultCode


def report_pending(store: ResultsStore | None, cfg: CycleConfig, clock: Callable[[], float] = time.monotonic):
    """Plan, at the start of every run (start, Reset, Unhold, restart), before the first part:

    - every station output goes to rest (a result_valid left by a fault or a dead
      process is withdrawn);
    - if the newest row never got the acknowledge and the PLC still presents that part
      id, it is told the stored verdict under the row's own inspection id instead of
      inspecting the part again (no duplicate row) -- unless a DIFFERENT verdict was
      raised for that inspection before: a verdict is never replaced, and the part is
      then a repeated id for the cell's policy.

    Returns (row id or None, re-armed): re-armed False when the PLC kept presenting that
    part after its acknowledge. This recovery works on the results store itself (its
    newest row, not the document stream); with no store there is nothing to recover and
    only the outputs go to rest."""
    sig = cfg.signals
    last = store.last_part() if store is not None else None
    yield msgs.write(cfg.rest_outputs())
    if store is None:
        return None, True
    if last is None or last["state"] != "done" or last["plc_acked"] == 1:
        return None, True
    code = ResultCode(last["result_code"])
    if last["plc_verdict"] is not None and (last["plc_verdict"], last["plc_result_code"]) != \
            (last["verdict"], last["result_code"]):
        return None, True
    snap = yield msgs.read_many(cfg.trigger_signals())
    trig = Trigger(cfg, snap)
    if not (snap[sig["part_present"]] and snap[sig["start"]]) or trig.part_id != str(last["part_id"]):
        _unconfirmed_pass(store, last, trig)
        return None, True
    yield from hs.arm(cfg, trig, last["id"])

    def told():
        store.record_plc(last["id"], verdict=last["verdict"], code=code, part_id=trig.part_id, acked=False)

    rep = yield from hs.report_to_plc(cfg, trig, last["id"], last["verdict"], code, clock, on_told=told)
    acked = rep.acked
    if not acked and rep.told is not None and rep.withdrawn is None:
        acked = yield from hs.retract(cfg, trig)
    if acked:
        store.record_plc(last["id"], verdict=last["verdict"], code=code, part_id=trig.part_id, acked=True)
    if not acked:
        _retold_unacked(store, last, trig, rep)
    if rep.withdrawn is not None:
        yield msgs.write(cfg.rest_outputs())
        return None, True
    if not acked and rep.error is not None:
        raise rep.error
    if acked:
        # As between parts (see production): the PLC drops start before it presents the
        # next part. Without this wait a torn read (part_present and start of the old part,
        # ack of the new state) took the recovered part for a new one and recorded it twice
        # (found by tests/system/test_restart_hil.py). A PLC that never re-arms is starved.
        rearmed = yield from hs.rearmed(cfg, trig.part_id)
        return last["id"], rearmed
    return last["id"], True


def _unconfirmed_pass(store: ResultsStore, last: dict, trig: Trigger) -> None:
    """The newest row passed but its verdict was never acknowledged (the process died before
    or while telling it) and the PLC no longer presents the part.

    - Never told (no ``result_valid`` was raised for it): the PLC cannot have latched the
      pass, its fail-safe default rejected the part; the row becomes a reject saying why
      (found by benchmarks/soak.py: the PLC's watchdog had rejected the part of a station
      killed after its row was final, and the row still said pass).
    - Told, not acknowledged (killed with ``result_valid`` up): a correct PLC program may
      have latched that verdict (part id and inspection id match) or rejected the part on
      its heartbeat watchdog; the station cannot tell which. The row keeps the inspection's
      verdict and what the PLC was told (``plc_acked`` 0) and says that the disposition is
      the PLC's to confirm (tests/system/test_verdict_handshake_modbus.py: the PLC latched
      the pass; recording a reject would contradict the part that shipped)."""
    if last["verdict"] != "pass":
        return
    presents = trig.part_id if trig.raw else "none"
    try:
        if last["plc_verdict"] is None:
            store.amend_fault(last["id"], code=RC.ABORTED_RESTART,
                              reason=f"no acknowledge from the PLC: the station restarted before telling this "
                                     f"verdict (never told) and the PLC no longer presents part {last['part_id']} "
                                     f"(it presents {presents}): its fail-safe default rejected the part")
        else:
            store.append_reason(last["id"], f"{UNCONFIRMED}: the station restarted after telling the PLC "
                                            f"{last['plc_verdict']} and before its acknowledge; the PLC no longer "
                                            f"presents part {last['part_id']} (it presents {presents}): it latched "
                                            f"this verdict or its fail-safe default rejected the part")
    except StoreError:
        pass


# the note on a row whose told verdict the PLC never acknowledged (a station killed in between)
UNCONFIRMED = "verdict unconfirmed by the PLC"


def _retold_unacked(store: ResultsStore, last: dict, trig: Trigger, rep: hs.Report) -> None:
    """The restart told the newest row's stored pass to the PLC that still presented the part,
    and got no acknowledge. As a live run does (``_tell``), the row never stays an unqualified
    pass (found by the kill soak under load: the PLC's watchdog moved on while the restarted
    station was telling the pass again, and the row said pass for a part the PLC rejected):

    - raised, then the part was taken away (withdrawn): a reject REJECT_WITHDRAWN saying why;
    - raised, no acknowledge (timeout, link fault): a reject with the fault's code, saying
      that unless the PLC latched the raised verdict its fail-safe default rejects the part;
    - taken away before it was raised this time: what the PLC was told before the restart
      decides, as when the part is already gone at the start (``_unconfirmed_pass``);
    - an error before anything was raised: left for the next start's recovery."""
    if last["verdict"] != "pass":
        return
    if rep.told is None:
        if rep.withdrawn is not None:
            _unconfirmed_pass(store, last, trig)
        return
    err = rep.error
    if rep.withdrawn is not None:
        code, why = RC.REJECT_WITHDRAWN, f"withdrawn by the PLC before acknowledging it ({rep.withdrawn})"
    else:
        code = err.code if isinstance(err, StepFault) else RC.FAULT_PLC
        why = err.reason if isinstance(err, StepFault) else str(err)
    try:
        store.amend_fault(last["id"], code=code,
                          reason=f"no acknowledge from the PLC: the stored pass was told again after a restart "
                                 f"and {why}; the raised verdict was withdrawn, not replaced: unless the PLC "
                                 f"latched it, its fail-safe default rejects the part")
    except StoreError:
        pass
