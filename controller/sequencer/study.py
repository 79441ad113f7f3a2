"""The gauge study as a plan for the run engine (messages only; statistics in
controller/measure/study.py).

Per repeat, for every planned setting in the plan's order, three looks of its entities:
``tour`` (move there from the previous setting, set the lens, capture), ``in_place``
(capture again, nothing moves) and ``away`` (retract ``cfg.remeasure_away_mm`` along the
flange's -z, come back, capture): what a repeated look shares and what it draws anew. At a
setting in ``no_away`` (a cell whose collision model refuses that move away and back,
controller/cli/study.py check_study_moves) the away look is not made: the study then gives
moving away no credit there (controller/measure/study.py: no pairs, move_sd_mm 0), and the
sequencer re-measures there in place or elsewhere, never away (remeasure.MoveCheck).

Parts come through the PLC handshake, as in production (cycle.py's trigger, arm and
report steps): the trigger's consistent read, part id echo and inspection id, busy; after
its looks the part is reported **fail** with REJECT_UNDECIDED (a study part is never
released as good), acknowledged, and the PLC re-arms. A study part is not a results-store
row, so its inspection ids come from their own range (``STUDY_ID_BASE`` + a per-study
offset). ``new_part_each_repeat``: a virtual study takes a new simulated
part per repeat (sampled part); a type-1 study measures the one master part N times.
"""
from __future__ import annotations

import math
import time

from controller.sequencer import messages as msgs
from controller.sequencer import remeasure
from controller.sequencer.result_codes import ResultCode


class StudyAborted(Exception):
    """The study could not go on (no part presented, no acknowledge); the message says why."""


# A study part is no results-store row: its inspection ids come from their own range of the
# 32-bit register, distinct per study (seconds since the epoch) and repeat, never 0.
STUDY_ID_BASE = 0x40000000


def study_inspection_ids(now_s: float, repeats: int) -> list[int]:
    base = STUDY_ID_BASE + (int(now_s) * 64) % (0x3FFFFFFF - 64 - max(repeats, 1))
    return [base + 1 + k for k in range(repeats)]


def _handshake_in(cfg, iid: int):
    """Outputs at rest, the trigger (one consistent read), then the station takes it (part id
    echo, inspection id, busy) as in production (controller/sequencer/cycle.py)."""
    from controller.sequencer import handshake as hs

    sig = cfg.signals
    yield msgs.write(cfg.rest_outputs())
    snap = yield msgs.wait_signal({sig["part_present"]: True, sig["start"]: True, sig["ack"]: False},
                                  timeout=cfg.part_timeout_s, on_timeout="return", also=(sig["part_id_in"],))
    if not snap:
        raise StudyAborted(f"no part presented within {cfg.part_timeout_s:g} s")
    trig = hs.Trigger(cfg, snap)
    yield from hs.arm(cfg, trig, iid)
    return trig


def _handshake_out(cfg, trig, iid: int, clock):
    """Report the study part as a reject (REJECT_UNDECIDED), wait for the acknowledge and the
    PLC's re-arm, as production does."""
    from controller.sequencer import handshake as hs

    rep = yield from hs.report_to_plc(cfg, trig, iid, "reject", ResultCode.REJECT_UNDECIDED, clock)
    if not rep.acked:
        why = rep.withdrawn or (getattr(rep.error, "reason", None) or str(rep.error) if rep.error else "no acknowledge")
        raise StudyAborted(f"the PLC did not take the study part's result: {why}")
    if rep.error is not None:          # acknowledged, but read back as another verdict (or the link failed)
        raise StudyAborted(f"the PLC's acknowledge of the study part's result: {getattr(rep.error, 'reason', rep.error)}")
    if not (yield from hs.rearmed(cfg, trig.part_id)):
        raise StudyAborted(f"the PLC did not re-arm (start stayed 1) within {cfg.part_timeout_s:g} s")


def _move_lens(setting, cfg, pose=None):
    yield msgs.move(setting.base_T_tcp if pose is None else pose, speed=cfg.speed_mm_s,
                    acceleration=cfg.acceleration_mm_s2, timeout=cfg.move_timeout_s,
                    tol_mm=cfg.pose_tol_mm, tol_rad=cfg.pose_tol_rad)


def _look(setting, cfg):
    frame = yield msgs.capture(timeout=cfg.capture_timeout_s, black_level=cfg.black_level, min_std=cfg.min_std)
    return (yield msgs.measure(frame, setting))


def study(plan, cfg, repeats: int, *, new_part_each_repeat: bool = True, on_look=None, on_repeat=None,
          clock=time.monotonic, inspection_ids=None, no_away=frozenset()):
    """Plan: ``repeats`` rounds of the three looks at every setting (the away look not at the
    settings whose index is in ``no_away``). ``on_look(repeat,
    part_id, setting, look, results)`` gets every measurement ({entity: EntityMeasurement});
    ``on_repeat(repeat)`` after each round. ``clock``: the engine's. Returns the rounds done."""
    ids = inspection_ids or study_inspection_ids(time.time(), repeats)
    trig = None
    for r in range(repeats):
        if new_part_each_repeat or r == 0:
            trig = yield from _handshake_in(cfg, ids[r])
        assert trig is not None
        pid = trig.part_id
        for setting in plan.settings:
            yield from _move_lens(setting, cfg)
            yield msgs.set_lens(setting.focus_counts, f_number=setting.f_number, step=setting.aperture_step,
                                focus_tol=cfg.focus_tol_counts, f_number_tol=cfg.f_number_tol)
            res = yield from _look(setting, cfg)
            on_look and on_look(r, pid, setting, "tour", res)
            res = yield from _look(setting, cfg)
            on_look and on_look(r, pid, setting, "in_place", res)
            if setting.index in no_away:
                continue
            yield from _move_lens(setting, cfg, remeasure.away_pose(setting.base_T_tcp, cfg.remeasure_away_mm))
            yield from _move_lens(setting, cfg)
            res = yield from _look(setting, cfg)
            on_look and on_look(r, pid, setting, "away", res)
        if new_part_each_repeat or r == repeats - 1:
            yield from _handshake_out(cfg, trig, ids[r], clock)
        on_repeat and on_repeat(r)
    return repeats


def length_or_nan(m) -> float:
    return float(m.length_mm) if m is not None and getattr(m, "usable", False) else math.nan
