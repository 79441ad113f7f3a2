"""The gauge study as a plan for the run engine (messages only; statistics in
controller/measure/study.py).

Per repeat, for every planned setting in the plan's order, three looks of its entities:
``tour`` (move there from the previous setting, set the lens, capture), ``in_place``
(capture again, nothing moves) and ``away`` (retract ``cfg.remeasure_away_mm`` along the
flange's -z, come back, capture): what a repeated look shares and what it draws anew.

Parts come through the PLC handshake, as in production: wait for part_present + start
(``cfg.part_timeout_s``), read the part id, busy; after its looks the part is reported
**fail** with REJECT_UNDECIDED (a study part is never released as good), acknowledged,
and the PLC re-arms. ``new_part_each_repeat``: a virtual study takes a new simulated
part per repeat (sampled part); a type-1 study measures the one master part N times.
"""
from __future__ import annotations

import math

from controller.sequencer import messages as msgs
from controller.sequencer import remeasure
from controller.sequencer.result_codes import ResultCode


class StudyAborted(Exception):
    """The study could not go on (no part presented, no acknowledge); the message says why."""


def _handshake_in(sig, cfg):
    ok = yield msgs.wait_signal({sig["part_present"]: True, sig["start"]: True, sig["ack"]: False},
                                timeout=cfg.part_timeout_s, on_timeout="return")
    if not ok:
        raise StudyAborted(f"no part presented within {cfg.part_timeout_s:g} s")
    pid = yield msgs.read(sig["part_id_in"])
    yield msgs.write({sig["busy"]: True, sig["result_valid"]: False})
    return pid


def _handshake_out(sig, cfg):
    code = int(ResultCode.REJECT_UNDECIDED)
    yield msgs.write({sig["pass"]: False, sig["fail"]: True, sig["result_code"]: code})
    yield msgs.write({sig["result_valid"]: True, sig["busy"]: False})
    acked = yield msgs.wait_signal({sig["ack"]: True}, timeout=cfg.ack_timeout_s, on_timeout="return")
    yield msgs.write({sig["result_valid"]: False, sig["pass"]: False, sig["fail"]: False})
    if not acked:
        raise StudyAborted(f"the PLC did not acknowledge within {cfg.ack_timeout_s:g} s")
    # the PLC drops start before it presents the next part
    yield msgs.wait_signal({sig["start"]: False}, timeout=cfg.part_timeout_s, on_timeout="return")


def _move_lens(setting, cfg, pose=None):
    yield msgs.move(setting.base_T_tcp if pose is None else pose, speed=cfg.speed_mm_s,
                    acceleration=cfg.acceleration_mm_s2, timeout=cfg.move_timeout_s,
                    tol_mm=cfg.pose_tol_mm, tol_rad=cfg.pose_tol_rad)


def _look(setting, cfg):
    frame = yield msgs.capture(timeout=cfg.capture_timeout_s, black_level=cfg.black_level, min_std=cfg.min_std)
    return (yield msgs.measure(frame, setting))


def study(plan, cfg, repeats: int, *, new_part_each_repeat: bool = True, on_look=None, on_repeat=None):
    """Plan: ``repeats`` rounds of the three looks at every setting. ``on_look(repeat,
    part_id, setting, look, results)`` gets every measurement ({entity: EntityMeasurement});
    ``on_repeat(repeat)`` after each round. Returns the number of rounds done."""
    sig = cfg.signals
    pid = None
    for r in range(repeats):
        if new_part_each_repeat or r == 0:
            pid = yield from _handshake_in(sig, cfg)
        for setting in plan.settings:
            yield from _move_lens(setting, cfg)
            yield msgs.set_lens(setting.focus_counts, f_number=setting.f_number, step=setting.aperture_step,
                                focus_tol=cfg.focus_tol_counts, f_number_tol=cfg.f_number_tol)
            res = yield from _look(setting, cfg)
            on_look and on_look(r, pid, setting, "tour", res)
            res = yield from _look(setting, cfg)
            on_look and on_look(r, pid, setting, "in_place", res)
            yield from _move_lens(setting, cfg, remeasure.away_pose(setting.base_T_tcp, cfg.remeasure_away_mm))
            yield from _move_lens(setting, cfg)
            res = yield from _look(setting, cfg)
            on_look and on_look(r, pid, setting, "away", res)
        if new_part_each_repeat or r == repeats - 1:
            yield from _handshake_out(sig, cfg)
        on_repeat and on_repeat(r)
    return repeats


def length_or_nan(m) -> float:
    return float(m.length_mm) if m is not None and getattr(m, "usable", False) else math.nan
