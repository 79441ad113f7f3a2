"""One part's inspection (plan messages): every setting in the plan's order -- move, lens,
capture, measure -- then decide every entity, re-measure undecided ones (bounded), decide
the part (step 5 of the handshake in controller/sequencer/cycle.py's module doc).

Every acquisition emits a ``descriptor`` and every look (one entity's measurement and
decision) an ``event`` through the part's document stream (controller/sequencer/documents.py).
"""
from __future__ import annotations

import logging
import math
import time
from typing import Callable

from controller.decision import (ACCEPT, CORRECTION_RANGE_TOL, FAILED, MOVE_AWAY, NEXT_SETTING, REJECT, UNDECIDED,
                                 corner_correction, corner_terms, imprecise_reading, linearity_corrected,
                                 linearity_terms)
from controller.measure.records import EntityMeasurement
from controller.plan_model import Plan, Setting
from controller.sequencer import messages as msgs
from controller.sequencer import remeasure
from controller.sequencer.cycle_config import CycleConfig, setting_exposure
from controller.sequencer.documents import Dispatcher, Document
from controller.sequencer.result_codes import ResultCode
from controller.store import MeasurementRecord

RC = ResultCode
log = logging.getLogger("viper.remeasure")
RECORD_FIELDS = tuple(MeasurementRecord.__dataclass_fields__)


class _WindowMissed(Exception):
    """A windowed setting could not capture inside its window (the message says why)."""


def _move_in(setting: Setting, cfg: CycleConfig):
    """Plan messages: the moves into ``setting``: its via-points (the planned way in,
    model.motion, planner/collision/), then the setting."""
    for T in (*setting.via_base_T_tcp, setting.base_T_tcp):
        yield msgs.move(T, speed=cfg.speed_mm_s, acceleration=cfg.acceleration_mm_s2,
                        timeout=cfg.move_timeout_s, tol_mm=cfg.pose_tol_mm, tol_rad=cfg.pose_tol_rad)


def _along_tour(plan: Plan, cfg: CycleConfig, st: "PartState", hops):
    """Plan messages: through the settings ``hops`` (the plan's tour: each move its own checked
    one), no capture; the arm is at the last."""
    byi = {s.index: s for s in plan.settings}
    for t in hops:
        st.at = None
        yield from _move_in(byi[t], cfg)
        st.at = t


def _acquire(setting: Setting, cfg: CycleConfig, st: "PartState", mode: str | None = None):
    """move, set lens, capture, measure one setting -> (frame, {entity: EntityMeasurement}).
    A setting with a time window [t0, t1] (s after the part trigger) is not moved to once
    t1 has passed, waits (through the engine) until t0 after the lens, and captures only
    if the capture starts before t1; else raises _WindowMissed."""
    window = setting.window_s
    why = _window_past(setting, st)
    if why is not None:
        raise _WindowMissed(why)
    here = st.at == setting.index            # the arm and lens are still at this setting
    if here and mode == MOVE_AWAY:           # re-measure: move away and back (draws repeatability anew)
        st.at = None
        yield msgs.move(remeasure.away_pose(setting.base_T_tcp, cfg.remeasure_away_mm), speed=cfg.speed_mm_s,
                        acceleration=cfg.acceleration_mm_s2, timeout=cfg.move_timeout_s,
                        tol_mm=cfg.pose_tol_mm, tol_rad=cfg.pose_tol_rad)
    if not (here and mode not in (None, MOVE_AWAY)):  # in place: capture again without moving
        st.at = None
        yield from _move_in(setting, cfg)
        yield msgs.set_lens(setting.focus_counts, f_number=setting.f_number, step=setting.aperture_step,
                            focus_tol=cfg.focus_tol_counts, f_number_tol=cfg.f_number_tol)
        st.at = setting.index
    if window is not None:
        yield from _wait_for_window(setting, cfg, st)
    exposure_us, exposure_f_number = setting_exposure(setting, cfg)
    frame = yield msgs.capture(timeout=cfg.capture_timeout_s, black_level=cfg.black_level,
                               min_std=cfg.min_std, exposure_us=exposure_us, exposure_f_number=exposure_f_number)
    results = yield msgs.measure(frame, setting)
    return frame, results


def _window_past(setting: Setting, st: "PartState") -> str | None:
    """Why the arm is not even moved to ``setting`` (its window's end already past), or None."""
    w = setting.window_s
    if w is None or st.elapsed() < w[1]:
        return None
    return f"window [{w[0]:g}, {w[1]:g}] s of setting {setting.index} already past at {st.elapsed():.3f} s (not moved there)"


def _past_skipped(plan: Plan, cfg: CycleConfig, st: "PartState", i: int):
    """Plan messages: before the pass's move into ``plan.settings[i]`` on a cell with a collision
    model, where settings before it were skipped (a missed window: not moved there), so the arm is
    not at its tour predecessor and the move from where it is was never checked by the plan. The
    move a -> s is checked (MoveCheck, as a re-measure move); refused, the arm goes along the
    plan's tour through the skipped settings' poses, no capture (each hop the plan's own checked
    move). At the part's start (``st.at`` None: where the previous part left the arm, the plan's
    or park's checked start for the first setting) the arm goes along the tour from the first
    setting."""
    s = plan.settings[i]
    if cfg.moves is None or i == 0 or _window_past(s, st) is not None or st.at == plan.settings[i - 1].index:
        return
    if st.at is None:
        hops = [t.index for t in plan.settings[:i]]
        why = "the move from the part's start is checked only to the first setting"
    else:
        ok, why = cfg.moves.allowed(plan, st.at, s.index)
        if ok:
            return
        hops = remeasure.tour(plan, st.at, s.index)
        why = f"the move {st.at} -> {s.index} refused ({why})"
    log.info("past a missed window: %s; to setting %d along the tour through %s (no capture)", why, s.index, hops)
    yield from _along_tour(plan, cfg, st, hops)


def _wait_for_window(setting: Setting, cfg: CycleConfig, st: "PartState"):
    """Wait until the cycle time reaches the window's t0 (engine wait, timeout t0 - now);
    raise _WindowMissed if the capture cannot start before t1."""
    assert setting.window_s is not None            # the caller waits only for a windowed setting
    t0, t1 = setting.window_s
    for _ in range(3):         # the engine times the wait with its clock; re-check on the cycle's
        now = st.elapsed()
        if now >= t0:
            break
        yield msgs.timed_wait(t0 - now)
    now = st.elapsed()
    if now < t0:
        raise _WindowMissed(f"setting {setting.index}: the wait for its window [{t0:g}, {t1:g}] s ended at "
                            f"{now:.3f} s (the engine's clock runs slower than the cycle's)")
    if now >= t1:
        raise _WindowMissed(f"setting {setting.index}: capture could not start before the end of its window "
                            f"[{t0:g}, {t1:g}] s (ready at {now:.3f} s)")


class PartState:
    """Bookkeeping of one part: records, final decisions; the cycle clock (``elapsed()``:
    s since the part trigger) and the missed windows; the part's documents (``docs``, under
    its ``start`` document): a descriptor per acquisition, an event per record."""

    def __init__(self, plan: Plan, clock: Callable[[], float] = time.monotonic, t_start: float | None = None,
                 docs: Dispatcher | None = None, start: Document | None = None):
        self.plan = plan
        self.docs, self.start = docs, start
        self.descriptors: dict[tuple[int, int], str] = {}    # (setting, attempt) -> descriptor uid
        self.clock = clock
        self.t_start = clock() if t_start is None else t_start
        self.missed: dict[str, str] = {}           # entity -> why its setting's window was missed
        self.records: list[MeasurementRecord] = []
        self.final: dict[str, MeasurementRecord | None] = {e: None for e in plan.entities}
        self.last: dict[str, MeasurementRecord | None] = {e: None for e in plan.entities}
        self.attempts: dict[int, int] = {}
        self.acquisitions = 0
        self.at: int | None = None                  # the setting the arm and lens are at
        self.looks: dict[tuple[str, int], list[float]] = {}   # (entity, setting) -> usable lengths
        self.modes: dict[tuple[str, int], str] = {}  # (entity, setting) -> re-measure mode there
        self.raw: dict[tuple[str, int], list[float]] = {}    # (entity, setting) -> every usable length
        self.corner = corner_terms(plan)            # (setting, entity) -> shared-corner neighbours
        self.linearity = linearity_terms(plan)      # (setting, entity) -> the study's linearity slope
        self.motion_notes: dict[str, list[str]] = {}   # entity -> re-measure moves refused (MoveCheck)

    def note_list(self, name: str) -> list[str]:
        """The refused re-measure moves of entity ``name`` so far (each once)."""
        return self.motion_notes.setdefault(name, [])

    def measured(self, setting: Setting, results) -> None:
        """Keep every usable length of an acquisition (the neighbours a shared-corner
        correction reads, decided or not)."""
        for name in setting.entities:
            m = results.get(name) if isinstance(results, dict) else None
            if isinstance(m, EntityMeasurement) and m.usable and _imprecise(setting, name, m) is None:
                self.raw.setdefault((name, setting.index), []).append(m.length_mm)

    def next_attempt(self, setting: Setting) -> int:
        a = self.attempts.get(setting.index, -1) + 1
        self.attempts[setting.index] = a
        return a

    def acquired(self, setting: Setting, attempt: int, mode: str | None, frame) -> None:
        """One acquisition done: its descriptor (the frame goes with it, in process)."""
        self.acquisitions += 1
        if self.docs is not None:
            key = (setting.index, attempt)
            doc = self.docs.emit("descriptor", self.start, setting_index=setting.index, attempt=attempt,
                                 mode=mode, frame_key=key, frame=frame, elapsed_s=self.elapsed())
            self.descriptors[key] = doc["uid"]

    def add(self, rec: MeasurementRecord) -> None:
        """One record (a look, or a missed window's failure): kept, and emitted as an event
        (``seq_num``: its place in the part's records, from 1; ``data``: its fields now)."""
        self.records.append(rec)
        if self.docs is not None:
            self.docs.emit("event", self.start, descriptor=self.descriptors.get(rec.frame_key),
                           seq_num=len(self.records), data={f: getattr(rec, f) for f in RECORD_FIELDS})

    def finals(self) -> list[tuple[int, str | None]]:
        """(seq_num, final decision) of every final record (for the decision document)."""
        return [(i, r.final_decision) for i, r in enumerate(self.records, 1) if r.final]

    def failed_at(self, name: str) -> set[int]:
        """The settings where a look at entity ``name`` failed (from its records)."""
        return {r.setting_index for r in self.records if r.entity == name and r.decision == FAILED}

    def pending(self) -> list[str]:
        return [e for e, r in self.final.items() if r is None]

    def elapsed(self) -> float:
        return self.clock() - self.t_start

    def usable(self, setting: Setting) -> bool:
        """A re-measure may use the setting: no window, or its window still open."""
        return setting.window_s is None or self.elapsed() < setting.window_s[1]


def _record_missed(st: PartState, setting: Setting, why: str) -> None:
    """A missed window fails the setting's entities: one final (reject) record each."""
    reason = f"{RC.REJECT_SCHEDULE_MISSED.name}: {why}"
    for name in setting.entities:
        if st.final[name] is not None:
            continue
        spec = st.plan.entities[name]
        err = setting.entities[name].decision_error
        rec = MeasurementRecord(
            entity=name, setting_index=setting.index, attempt=st.attempts.get(setting.index, 0), ok=False,
            length_px=math.nan, length_mm=math.nan, quality={}, p_conform=math.nan, decision=FAILED,
            nominal_mm=spec.nominal_mm, tolerance_mm=spec.tolerance_mm, threshold=spec.threshold,
            planned_mean_mm=err.mean_mm, planned_sd_mm=err.sd_mm, reason=reason)
        rec.final, rec.final_decision = True, REJECT
        st.add(rec)
        st.final[name] = st.last[name] = rec
        st.missed[name] = why


def _record_and_decide(st: PartState, setting: Setting, attempt: int, results: dict, entities: list[str]):
    """Decide each listed entity from this acquisition (plan messages)."""
    key = (setting.index, attempt)
    for name in entities:
        spec = st.plan.entities[name]
        err = setting.entities[name].decision_error
        m = results.get(name)
        if not isinstance(m, EntityMeasurement):
            m = EntityMeasurement.failed("measurement routine returned no result for this entity"
                                         if m is None else f"not an EntityMeasurement: {type(m).__name__}")
        quality = m.quality
        split = setting.entities[name].decision_split
        if split.source != "all-shared fallback":      # what varies between cycles on one part (report: type 1)
            quality = {**(quality or {}), "planned_repeat_sd_mm": math.hypot(split.move_sd_mm, split.independent_sd_mm)}
        d, length_mm, reason = None, m.length_mm, m.reason
        verdict = FAILED
        imprecise = _imprecise(setting, name, m) if m.usable else None
        if imprecise is not None:           # outside what the certificate describes: re-measured
            verdict, reason = UNDECIDED, imprecise
        elif m.usable:
            looks = st.looks.setdefault((name, setting.index), [])
            looks.append(m.length_mm)       # a repeated look at a setting decides on the looks' mean
            length, dist, note = remeasure.decision_input(setting, name, looks,
                                                          st.modes.get((name, setting.index)))
            if note is not None:
                if st.motion_notes.get(name):   # why this look was made as it was (MoveCheck)
                    note = {**note, "moves_refused": list(st.motion_notes[name])}
                quality = {**(quality or {}), "remeasure": note}
            corr, quality, why = _corner(st, setting, name, quality)
            if why is not None:             # a neighbour not measured: not decided (fail safe)
                verdict, reason = UNDECIDED, why
            else:
                length, length_mm = length - corr, m.length_mm - corr
                if (setting.index, name) in st.corner:
                    quality["corner_correction"].update(raw_mm=m.length_mm, corrected_mm=length_mm)
                slope = st.linearity.get((setting.index, name))
                if slope is not None:       # the study's linearity (controller.decision.linearity_corrected)
                    quality = {**(quality or {}), "linearity": {"slope": slope, "uncorrected_mm": length_mm}}
                    length = linearity_corrected(length, spec.nominal_mm, slope)
                    length_mm = linearity_corrected(length_mm, spec.nominal_mm, slope)
                d = yield msgs.decide(length, spec, dist)
                verdict = d.verdict
        rec = MeasurementRecord(
            entity=name, setting_index=setting.index, attempt=attempt, ok=m.usable,
            length_px=m.length_px, length_mm=length_mm, quality=quality,
            p_conform=d.p_conform if d is not None else math.nan, decision=verdict,
            nominal_mm=spec.nominal_mm, tolerance_mm=spec.tolerance_mm, threshold=spec.threshold,
            planned_mean_mm=err.mean_mm, planned_sd_mm=err.sd_mm, reason=reason, frame_key=key)
        if st.final[name] is None:
            st.last[name] = rec
            if verdict in (ACCEPT, REJECT):
                rec.final, rec.final_decision = True, verdict
                st.final[name] = rec
        st.add(rec)


def _imprecise(setting: Setting, name: str, m: EntityMeasurement) -> str | None:
    """Why the usable reading ``m`` of ``name`` is too imprecise to decide on the plan's
    distribution (controller.decision.imprecise_reading), or None. Such a reading is neither
    decided, nor averaged with later looks, nor used by a neighbour's shared-corner correction."""
    split = setting.entities[name].decision_split
    if split.source == "all-shared fallback":
        return None
    return imprecise_reading((m.quality or {}).get("length_sd_px"), m.length_px, m.length_mm,
                             math.hypot(split.move_sd_mm, split.independent_sd_mm), n=split.n)


def _corner(st: PartState, setting: Setting, name: str, quality):
    """The shared-corner correction of ``name`` at ``setting`` (the plan's
    model.corner_correction; controller.decision.corner_correction) from its neighbours'
    looks so far -> (correction mm, quality with ``corner_correction``: the neighbours used,
    their g, mean length and looks, the correction; why not, or None). No correction for the
    setting: (0, quality, None)."""
    terms = st.corner.get((setting.index, name))
    if not terms:
        return 0.0, quality, None
    limits = {t.entity: CORRECTION_RANGE_TOL * st.plan.entities[t.entity].tolerance_mm
              for t in terms if t.entity in st.plan.entities}
    corr, details = corner_correction(terms, lambda e, s: st.raw.get((e, s)), limits)
    note = {"neighbours": details, "correction_mm": corr}
    quality = {**(quality or {}), "corner_correction": note}
    if corr is None and details.get("missing"):
        return 0.0, quality, (f"corner correction: no usable look of neighbour {', '.join(details['missing'])}; "
                              "not decided uncorrected (fail safe)")
    if corr is None:
        return 0.0, quality, (f"corner correction: neighbour {', '.join(details['beyond'])}, outside the range "
                              f"the correction holds in ({CORRECTION_RANGE_TOL:g} x its tolerance); not decided "
                              "(fail safe)")
    return corr, quality, None


def inspect(plan: Plan, cfg: CycleConfig, st: PartState):
    """Plan messages: inspect the part of ``st`` (its records and final decisions)."""
    # main pass: every setting in the plan's order; for each entity the measurements
    # are then weighed best-planned-setting first, first decisive one wins
    main: dict[int, tuple] = {}
    for i, setting in enumerate(plan.settings):
        attempt = st.next_attempt(setting)
        try:
            yield from _past_skipped(plan, cfg, st, i)      # a missed window before: a checked way on
            frame, results = yield from _acquire(setting, cfg, st)
        except _WindowMissed as e:
            _record_missed(st, setting, str(e))
            continue
        st.acquired(setting, attempt, None, frame)
        st.measured(setting, results)
        main[setting.index] = (setting, attempt, results)
    for name in plan.entities:
        for s in plan.candidates(name):
            if s.index not in main:                   # its window was missed
                continue
            setting, attempt, results = main[s.index]
            if st.final[name] is None:
                yield from _record_and_decide(st, setting, attempt, results, [name])
    # (a main-pass measurement of an entity already decided by a better setting is not recorded)
    for rnd in range(cfg.max_remeasure):
        pending = st.pending()
        if not pending:
            break
        groups: dict[tuple[int, str], tuple[Setting, list[str]]] = {}
        for name in pending:
            # a failed measurement is not re-measured at the view it failed at (the same
            # image geometry fails the same way); only at another setting that measures it
            failed = st.failed_at(name)
            chosen = remeasure.choose(plan, name, rnd, lambda c, failed=failed: st.usable(c) and c.index not in failed,
                                      st.at, cfg.moves, st.note_list(name))
            if chosen is None:                        # only closed windows, failed views or refused moves left
                continue
            s, mode = chosen                          # best setting again (in place / away and back)
            if mode != NEXT_SETTING:                  # or the next-best (remeasure.py)
                st.modes[(name, s.index)] = mode
            groups.setdefault((s.index, mode), (s, []))[1].append(name)
        for (_, mode), (s, names) in groups.items():
            if cfg.moves is not None:                 # an earlier group moved the arm: check from here
                hops, why = cfg.moves.path(plan, st.at, s.index, mode)
                for name in names if why is not None else ():
                    remeasure.add_note(st.note_list(name), why)
                if hops is None:                      # not made; chosen again next round from here
                    continue
                yield from _along_tour(plan, cfg, st, hops)
            attempt = st.next_attempt(s)
            try:
                frame, results = yield from _acquire(s, cfg, st, mode)
            except _WindowMissed:                     # closed meanwhile: no new look
                continue
            st.acquired(s, attempt, mode, frame)
            st.measured(s, results)         # a re-look of a neighbour updates its corrections
            yield from _record_and_decide(st, s, attempt, results, names)
    if cfg.moves is not None:                         # the next part's first move: a checked one
        hops, why = cfg.moves.park(plan, st.at)
        if why is not None:
            log.info("end of part: %s", why)
        yield from _along_tour(plan, cfg, st, hops)
    for name, notes in st.motion_notes.items():      # once per part and entity, not per look
        if notes:
            log.warning("re-measure of %s: %s", name, "; ".join(notes))


def part_verdict(st: PartState) -> tuple[str, ResultCode, str]:
    problems = []
    codes = []
    for name in st.plan.entities:
        if name in st.missed:
            problems.append(f"{name}: schedule missed ({st.missed[name]})")
            codes.append(RC.REJECT_SCHEDULE_MISSED)
            continue
        rec = st.final[name] or st.last[name]
        if rec is None:
            problems.append(f"{name}: not measured")
            codes.append(RC.REJECT_MEASUREMENT_FAILED)
            continue
        if st.final[name] is None:                  # never decisive: fail safe to reject
            rec.final, rec.final_decision = True, REJECT
            st.final[name] = rec
            if rec.decision == FAILED:
                problems.append(f"{name}: measurement failed ({rec.reason or 'no reason given'}; not re-measured "
                                f"at the view it failed at)")
                codes.append(RC.REJECT_MEASUREMENT_FAILED)
            else:
                why = f"; {rec.reason}" if (rec.reason or "").startswith("corner correction") else ""
                moves = st.motion_notes.get(name)
                why += f"; re-measure moves refused: {'; '.join(moves)}" if moves else ""
                problems.append(f"{name}: undecided (P conform {rec.p_conform:.3f}{why})")
                codes.append(RC.REJECT_UNDECIDED)
        elif rec.final_decision == REJECT:
            problems.append(f"{name}: out of tolerance ({rec.length_mm:.4f} mm, P conform {rec.p_conform:.3g})")
            codes.append(RC.REJECT_OUT_OF_TOLERANCE)
    if not codes:
        return "pass", RC.OK, ""
    for code in (RC.REJECT_OUT_OF_TOLERANCE, RC.REJECT_SCHEDULE_MISSED, RC.REJECT_MEASUREMENT_FAILED,
                 RC.REJECT_UNDECIDED):
        if code in codes:
            return "reject", code, "; ".join(problems)
    raise AssertionError("unreachable")
