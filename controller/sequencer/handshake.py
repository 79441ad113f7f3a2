"""The verdict handshake's PLC steps (plan messages), shared by the production cycle
(controller/sequencer/cycle.py, whose module doc gives the handshake step by step) and the
gauge study (controller/sequencer/study.py): the trigger's consistent read, arming, posting
a verdict and waiting for the acknowledge, withdrawing an unacknowledged verdict, re-arming.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from controller.sequencer import messages as msgs
from controller.sequencer.cycle_config import CycleConfig
from controller.sequencer.messages import Interrupted, StepFault
from controller.sequencer.result_codes import ResultCode
from controller.sequencer.documents import Refused
from controller.store import StoreError

RC = ResultCode


class Trigger:
    """The trigger as the one consistent read saw it: part id (raw and text)."""

    def __init__(self, cfg: CycleConfig, snap: dict):
        sig = cfg.signals
        self.raw = snap[sig["part_id_in"]]
        self.part_id = str(self.raw)
        self.armed_at: float | None = None      # when arm raised busy (on the cycle clock), if it was told

    def changed(self, cfg: CycleConfig, snap: dict) -> str | None:
        """Why ``snap`` is no longer this trigger (None: unchanged)."""
        sig = cfg.signals
        why = []
        if not snap[sig["part_present"]]:
            why.append("part_present 0")
        if not snap[sig["start"]]:
            why.append("start 0")
        if str(snap[sig["part_id_in"]]) != self.part_id:
            why.append(f"part id {snap[sig['part_id_in']]} presented")
        return ", ".join(why) or None


@dataclass
class Report:
    told: tuple | None          # (verdict, code) once result_valid may have been raised with it
    acked: bool
    error: BaseException | None = None
    withdrawn: str | None = None   # the part was gone before result_valid: why (nothing told)
    shown: tuple | None = None     # acknowledged, but the PLC's memory showed another verdict: (verdict, code)


def poll(cfg: CycleConfig, trig: Trigger, clock, until: str, timeout_s: float):
    """Poll the trigger's consistent read (one ``read_many`` each ``cfg.poll_s``) until ack
    is 0 (``until="ack_low"``) or 1 (``"ack_high"``). -> (True, snapshot), or (False, why)
    when the part is no longer the trigger's; StepFault FAULT_PLC_TIMEOUT on the timeout."""
    sig = cfg.signals
    want = until == "ack_high"
    deadline = clock() + timeout_s
    while True:
        snap = yield msgs.read_many(cfg.trigger_signals())
        if want and bool(snap[sig["ack"]]):
            return True, snap
        gone = trig.changed(cfg, snap)
        if gone:
            return False, gone
        if not want and not snap[sig["ack"]]:
            return True, snap
        if clock() >= deadline:
            what = ("the PLC did not acknowledge" if want else
                    "ack stayed 1 from an earlier verdict (it must be seen 0 before a verdict is raised)")
            raise StepFault(RC.FAULT_PLC_TIMEOUT, f"{what} within {timeout_s:g} s (part {trig.part_id})",
                            device="plc")
        yield msgs.delay(cfg.poll_s)


def arm(cfg: CycleConfig, trig: Trigger, inspection_id: int, clock: Callable[[], float] | None = None):
    """The station takes the trigger: the part id echo and the inspection id, then busy
    (``clock``: when busy rose is kept on ``trig``, for report_to_plc's shortest busy)."""
    sig = cfg.signals
    yield msgs.write({sig["part_id_out"]: trig.raw, sig["inspection_id"]: int(inspection_id)})
    yield msgs.write({sig["busy"]: True})
    if clock is not None:
        trig.armed_at = clock()


def report_to_plc(cfg: CycleConfig, trig: Trigger, inspection_id: int, verdict: str, code: ResultCode,
                   clock: Callable[[], float], on_told: Callable[[], None] | None = None):
    """Post the verdict, re-check the trigger in one consistent read (and see ack 0), record
    that it is being told (``on_told``: durable before result_valid rises), raise
    result_valid, wait for the acknowledge -> Report. A part gone or replaced before the
    acknowledge is ``withdrawn`` (before result_valid: nothing was told)."""
    sig = cfg.signals
    told = None
    try:
        lost = yield from armed_lost(cfg, trig, inspection_id)
        if lost:
            yield msgs.write(cfg.rest_outputs())
            return Report(None, False, None, lost)
        yield msgs.write({sig["pass"]: verdict == "pass", sig["fail"]: verdict != "pass",
                          sig["result_code"]: int(code), sig["part_id_out"]: trig.raw,
                          sig["inspection_id"]: int(inspection_id)})
        held = None if trig.armed_at is None else clock() - trig.armed_at
        if held is not None and held < cfg.busy_min_s:     # busy up long enough for the PLC's scan to see
            yield msgs.delay(cfg.busy_min_s - held)       # it (the PLC refuses a verdict without
                                                          # it); the trigger re-read after it
        same, info = yield from poll(cfg, trig, clock, "ack_low", cfg.ack_timeout_s)
        if not same:
            yield msgs.write(cfg.rest_outputs())         # nothing was told: take the posted data back
            return Report(None, False, None, info)
        if on_told is not None:
            try:
                on_told()
            except (StoreError, Refused) as e:
                yield msgs.write(cfg.rest_outputs())
                return Report(None, False, StepFault(RC.FAULT_STORE, f"cannot record the report: {e}"))
        told = (verdict, code)       # from here on the PLC may have seen it
        yield msgs.write({sig["result_valid"]: True, sig["busy"]: False})
        acked, info = yield from poll(cfg, trig, clock, "ack_high", cfg.ack_timeout_s)
        if not acked:
            # the PLC took the part away (or presented another) without acknowledging: it
            # refuses a verdict that does not carry its part's id; withdraw ours
            yield msgs.write({sig["result_valid"]: False, sig["pass"]: False, sig["fail"]: False})
            return Report(told, False, None, f"{info}, after result_valid was raised, not acknowledged")
        try:
            shown, why = yield from read_back(cfg, trig, inspection_id, verdict, code)
        except StepFault as e:          # acknowledged; what it was shown is unknown: the link's fault
            return Report(told, True, e)
        yield msgs.write({sig["result_valid"]: False, sig["pass"]: False, sig["fail"]: False})
        if shown is not None:
            return Report(told, True, StepFault(RC.FAULT_PLC, why, device="plc"), shown=shown)
        return Report(told, True)
    except (StepFault, Interrupted) as e:
        return Report(told, False, e)


def armed_lost(cfg: CycleConfig, trig: Trigger, inspection_id: int):
    """Before a verdict is posted: does the PLC's memory still hold what ``arm`` wrote (busy 1,
    part_id_out, inspection_id)? The driver reconnects on its next request after a link loss,
    so a PLC restarted during the inspection (its memory zero) is not seen otherwise, and the
    part it presents may not be the one armed. -> '' if it holds, else why not."""
    sig = cfg.signals
    snap = yield msgs.read_many([sig["busy"], sig["part_id_out"], sig["inspection_id"]])
    want = {sig["busy"]: 1, sig["part_id_out"]: int(trig.raw), sig["inspection_id"]: int(inspection_id)}
    wrong = [f"{n} {int(snap[n])} (written {v})" for n, v in want.items() if int(snap[n]) != v]
    if not wrong:
        return ""
    return (f"the PLC's memory no longer holds this inspection ({', '.join(wrong)}): the PLC restarted "
            f"or was cleared during the inspection")


def read_back(cfg: CycleConfig, trig: Trigger, inspection_id: int, verdict: str, code: ResultCode):
    """After the acknowledge: the posted verdict as the PLC's memory holds it, read back in one
    consistent read. A PLC program that wrote the station's outputs (they are station-owned)
    latched something else than the station told. -> (None, "") when they are what the station
    wrote, else ((verdict, code) as shown, why)."""
    sig = cfg.signals
    names = [sig["pass"], sig["fail"], sig["result_code"], sig["part_id_out"], sig["inspection_id"]]
    snap = yield msgs.read_many(names)
    want = {sig["pass"]: verdict == "pass", sig["fail"]: verdict != "pass", sig["result_code"]: int(code),
            sig["part_id_out"]: int(trig.raw), sig["inspection_id"]: int(inspection_id)}
    wrong = [f"{n} {int(snap[n])} (written {int(v)})" for n, v in want.items() if int(snap[n]) != int(v)]
    if not wrong:
        return None, ""
    shown = "pass" if snap[sig["pass"]] and not snap[sig["fail"]] else "reject"
    try:
        shown_code = ResultCode(int(snap[sig["result_code"]]))
    except ValueError:
        shown_code = code
    return (shown, shown_code), (f"the verdict read back after the PLC's acknowledge is not the one told: "
                                 f"{', '.join(wrong)}; the station's outputs were written from the PLC side, "
                                 f"and the PLC latched {shown} for part {trig.part_id}")


def retract(cfg: CycleConfig, trig: Trigger):
    """No acknowledge seen: withdraw the raised verdict (result_valid = 0), never replace it.
    -> True if the PLC had acknowledged it after all (ack 1 for the same part: a PLC raises
    ack only while result_valid is 1)."""
    sig = cfg.signals
    try:
        yield msgs.write({sig["result_valid"]: False})
        snap = yield msgs.read_many(cfg.trigger_signals())
        return bool(snap[sig["ack"]]) and trig.changed(cfg, snap) is None
    except (StepFault, Interrupted):
        return False



def rearmed(cfg: CycleConfig, part_id: str, timeout_s: float | None = None):
    """Plan step after an acknowledged part: wait (``timeout_s``, default part_timeout_s)
    until the PLC drops start, or presents another part id (a drop too short to be
    polled). -> False on the timeout."""
    sig = cfg.signals
    rearmed = yield msgs.wait_signal({sig["start"]: False},
                                     timeout=cfg.part_timeout_s if timeout_s is None else timeout_s,
                                     on_timeout="return", or_differs=(sig["part_id_in"], part_id))
    return bool(rearmed)
