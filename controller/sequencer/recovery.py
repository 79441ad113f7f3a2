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


def station_echo(plc, cfg: CycleConfig, seen: dict | None = None) -> tuple:
    """(part_id_out, inspection_id) as the PLC's memory held them before the station wrote its
    outputs to rest: the station's echo of the last inspection it armed. ``seen``: the outputs
    the engine read just before its Reset/Unhold rest write (``RunEngine.plc_outputs_seen``);
    None: read them from ``plc`` now (no rest write happened). A read that fails gives
    (None, None): nothing is proven."""
    sig = cfg.signals
    try:
        v = seen if seen is not None else plc.read_many([sig["part_id_out"], sig["inspection_id"]])
        return v[sig["part_id_out"]], v[sig["inspection_id"]]
    except Exception:            # any device error: no proof of what the PLC holds
        return None, None


def _echo_holds(echo: tuple, last: dict) -> bool:
    """Whether the PLC's memory still holds the echo of the row ``last`` (its part id and its
    inspection id): the PLC was not restarted or cleared since that inspection was armed."""
    part_out, iid = echo
    return part_out is not None and iid is not None and str(part_out) == str(last["part_id"]) \
        and int(iid) == int(last["id"])


def report_pending(store: ResultsStore | None, cfg: CycleConfig, clock: Callable[[], float] = time.monotonic,
                   echo: tuple | None = None):
    """Plan, at the start of every run (start, Reset, Unhold, restart), before the first part:

    - every station output goes to rest (a result_valid left by a fault or a dead
      process is withdrawn);
    - if the newest row never got the acknowledge and the PLC still presents that part
      id, it is told the stored verdict under the row's own inspection id instead of
      inspecting the part again (no duplicate row) -- unless a DIFFERENT verdict was
      raised for that inspection before: a verdict is never replaced, and the part is
      then a repeated id for the cell's policy. A stored PASS is told again only if the PLC's
      memory still holds that inspection's echo (``echo``, from :func:`station_echo` before
      Reset: part_id_out and inspection_id as the station left them): a PLC restarted (or
      its memory cleared) meanwhile that presents the same id again may present another
      part (a reused id), which no stored pass may reach; the part is then inspected anew
      (a repeated id) and the row is what the PLC was told (``_unconfirmed_pass``).
      ``echo`` None: not checked (a stored reject is told again either way: fail safe).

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
    if echo is not None and last["verdict"] == "pass" and not _echo_holds(echo, last):
        _unconfirmed_pass(store, last, trig, why=(
            f"the PLC presents part id {trig.part_id} again, but its memory no longer holds this "
            f"inspection's echo (part_id_out {echo[0]}, inspection_id {echo[1]}; the station left "
            f"{last['part_id']}, {last['id']}): the PLC restarted or was cleared, and the part it presents "
            f"is not provably the one inspected (it is inspected anew)"))
        return None, True
    yield from hs.arm(cfg, trig, last["id"], clock)

    def told():
        store.record_plc(last["id"], verdict=last["verdict"], code=code, part_id=trig.part_id, acked=False)

    rep = yield from hs.report_to_plc(cfg, trig, last["id"], last["verdict"], code, clock, on_told=told)
    acked = rep.acked
    if not acked and rep.told is not None and rep.withdrawn is None:
        acked = yield from hs.retract(cfg, trig)
    if acked:
        shown = rep.shown or (last["verdict"], code)     # what the PLC's memory held at its acknowledge
        store.record_plc(last["id"], verdict=shown[0], code=shown[1], part_id=trig.part_id, acked=True)
        if rep.shown is not None and isinstance(rep.error, StepFault):
            store.amend_fault(last["id"], code=rep.error.code, reason=rep.error.reason)
    if not acked:
        _retold_unacked(store, last, trig, rep)
    if rep.withdrawn is not None:
        yield msgs.write(cfg.rest_outputs())
        return None, True
    if rep.error is not None:       # (acknowledged with an error: read back wrong, or the link failed)
        raise rep.error
    if acked:
        # As between parts (see production): the PLC drops start before it presents the
        # next part. Without this wait a torn read (part_present and start of the old part,
        # ack of the new state) took the recovered part for a new one and recorded it twice
        # (found by tests/system/test_restart_hil.py). A PLC that never re-arms is starved.
        rearmed = yield from hs.rearmed(cfg, trig.part_id)
        return last["id"], rearmed
    return last["id"], True


def _unconfirmed_pass(store: ResultsStore, last: dict, trig: Trigger, why: str | None = None) -> None:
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
      the pass; recording a reject would contradict the part that shipped).

    ``why``: what the PLC shows instead (default: it no longer presents the part)."""
    if last["verdict"] != "pass":
        return
    presents = trig.part_id if trig.raw else "none"
    why = why or f"the PLC no longer presents part {last['part_id']} (it presents {presents})"
    try:
        if last["plc_verdict"] is None:
            store.amend_fault(last["id"], code=RC.ABORTED_RESTART,
                              reason=f"no acknowledge from the PLC: the station restarted before telling this "
                                     f"verdict (never told) and {why}: its fail-safe default rejected the part")
        else:
            store.append_reason(last["id"], f"{UNCONFIRMED}: the station restarted after telling the PLC "
                                            f"{last['plc_verdict']} and before its acknowledge; {why}: it latched "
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
