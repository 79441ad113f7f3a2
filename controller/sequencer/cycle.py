"""One part's inspection as a plan, and the production loop around it.

:func:`part_cycle` is a plan (a generator of messages for
:class:`controller.sequencer.engine.RunEngine`); :func:`run_parts` is what ``viper run``
wraps. The PLC handshake (names are the cell's named signals, see
:class:`CycleConfig.signals`):

  1. wait until part_present = 1, start = 1 and ack = 0 (timeout: starved);
  2. read part_id; write busy = 1, result_valid = 0; the part row is written
     ``in_progress``;
  3. every setting in the plan's order: move (robot state checked, arm located,
     reached pose verified), set lens focus and aperture (read back), capture
     (frame checked), measure; decide every entity, re-measure undecided ones
     (bounded), decide the part. A setting with a time window ``window_s``
     [t0, t1] (s after the part trigger, from a schedule around moving
     obstacles) captures no earlier than t0 (the engine waits) and must start its
     capture before t1; otherwise its entities fail once with
     REJECT_SCHEDULE_MISSED and the part is rejected;
  4. finalise the part row (durable) -- then tell the PLC: pass, fail,
     result_code, part_id, then result_valid = 1 and busy = 0;
  5. wait for ack = 1 (timeout); clear result_valid, pass and fail. The PLC
     drops start (and ack) before presenting the next part; the station waits for
     start = 0 before it looks for the next trigger (edge-triggered start), also
     after a fault and after a run's last part, so the next run finds no stale trigger.

Any fault: the engine has stopped what moved; the part is rejected with the
code naming the cause, persisted, and the PLC told (best effort); then the
fault leaves the plan and the machine goes to Held or Aborted. A part whose
acknowledge never came is re-finalised as a reject in the same row.
"""
from __future__ import annotations

import math
import time
import uuid
from dataclasses import dataclass, field, fields
from typing import Any, Callable

from controller.sequencer import messages as msgs
from controller.decision import ACCEPT, FAILED, REJECT
from controller.sequencer.engine import RunEngine
from controller.measure.records import EntityMeasurement
from controller.sequencer.messages import Interrupted, StepFault
from controller.sequencer.packml import State
from controller.plan_model import Plan, Setting, check_plan_for_recipe
from controller.sequencer.result_codes import ResultCode
from controller.store import MeasurementRecord, ResultsStore, StoreError
from drivers.errors import ConfigError

RC = ResultCode

DEFAULT_SIGNALS = {
    "part_present": "part_present", "start": "start", "part_id_in": "part_id",
    "part_id_out": None, "busy": "busy", "result_valid": "result_valid",
    "pass": "pass", "fail": "fail", "result_code": "result_code", "ack": "ack",
}


@dataclass
class CycleConfig:
    """Cell- and recipe-level numbers of the cycle (units in the names)."""
    speed_mm_s: float = 250.0
    acceleration_mm_s2: float = 1200.0
    move_timeout_s: float = 30.0
    pose_tol_mm: float = 0.1
    pose_tol_rad: float = 0.002
    focus_tol_counts: int = 0
    f_number_tol: float = 0.05          # relative
    capture_timeout_s: float = 2.0
    black_level: float = 2.0            # DN: a frame whose max is at or below is black
    min_std: float = 0.5                # DN: a frame flatter than this is refused
    part_timeout_s: float = 30.0        # wait for part_present + start (then: starved)
    ack_timeout_s: float = 5.0
    max_remeasure: int = 2
    signals: dict = field(default_factory=lambda: dict(DEFAULT_SIGNALS))

    @classmethod
    def from_cell_config(cls, cell_cfg, **overrides) -> "CycleConfig":
        """Take the cell's pose tolerance and timeouts (drivers.cell_config.CellConfig,
        read by attribute), then ``overrides`` (CycleConfig fields)."""
        kw: dict[str, Any] = {}
        tol = getattr(cell_cfg, "pose_tolerance", None)
        if tol is not None:
            kw["pose_tol_mm"] = float(tol.translation_mm)
            kw["pose_tol_rad"] = float(tol.rotation_rad)
        robot = getattr(cell_cfg, "robot", None)
        if robot is not None and getattr(robot, "move_timeout_s", None):
            kw["move_timeout_s"] = float(robot.move_timeout_s)
        cam = getattr(cell_cfg, "camera", None)
        if cam is not None and getattr(cam, "capture_timeout_s", None):
            kw["capture_timeout_s"] = float(cam.capture_timeout_s)
        kw.update(overrides)
        return cls(**kw)

    @classmethod
    def from_dict(cls, data: dict, source: str = "<cycle>") -> "CycleConfig":
        if not isinstance(data, dict):
            raise ConfigError(source, "(top level)", "expected a mapping")
        known = {f.name: f for f in fields(cls)}
        kw: dict[str, Any] = {}
        for k, v in data.items():
            if k not in known:
                raise ConfigError(source, str(k), f"unknown key (allowed: {', '.join(known)})")
            if k == "signals":
                if not isinstance(v, dict) or not all((isinstance(x, str) and x) or
                                                      (r == "part_id_out" and x is None) for r, x in v.items()):
                    raise ConfigError(source, "signals", "expected a mapping of role -> signal name")
                bad = sorted(set(v) - set(DEFAULT_SIGNALS))
                if bad:
                    raise ConfigError(source, f"signals.{bad[0]}",
                                      f"unknown role (roles: {', '.join(DEFAULT_SIGNALS)})")
                kw[k] = dict(DEFAULT_SIGNALS) | v
                continue
            integer = k in ("focus_tol_counts", "max_remeasure")
            if isinstance(v, bool) or not isinstance(v, int if integer else (int, float)) \
                    or not math.isfinite(v):
                raise ConfigError(source, k, f"expected {'an integer' if integer else 'a number'}, got {v!r}")
            if v < 0 or (v == 0 and k.endswith("_s")):
                raise ConfigError(source, k, f"{v!r} must be {'> 0' if k.endswith('_s') else '>= 0'}")
            kw[k] = v
        return cls(**kw)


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

    @property
    def worst_entity(self) -> EntityResult | None:
        if not self.entities:
            return None
        return min(self.entities.values(),
                   key=lambda r: -1.0 if not math.isfinite(r.p_conform) else r.p_conform)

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
        ack = "" if self.plc_acked else "  [PLC did not acknowledge]"
        return (f"part {self.part_id:>8}  {self.verdict.upper():6}  {self.code.name:26}  "
                f"worst {worst}  {self.cycle_time_s * 1e3:.0f} ms{ack}")


class _WindowMissed(Exception):
    """A windowed setting could not capture inside its window (the message says why)."""


def _acquire(setting: Setting, cfg: CycleConfig, st: "_PartState"):
    """move, set lens, capture, measure one setting -> (frame, {entity: EntityMeasurement}).
    A setting with a time window [t0, t1] (s after the part trigger) is not moved to once
    t1 has passed, waits (through the engine) until t0 after the lens, and captures only
    if the capture starts before t1; else raises _WindowMissed."""
    window = setting.window_s
    if window is not None and st.elapsed() >= window[1]:
        raise _WindowMissed(f"window [{window[0]:g}, {window[1]:g}] s of setting {setting.index} already "
                            f"past at {st.elapsed():.3f} s (not moved there)")
    yield msgs.move(setting.base_T_tcp, speed=cfg.speed_mm_s, acceleration=cfg.acceleration_mm_s2,
                    timeout=cfg.move_timeout_s, tol_mm=cfg.pose_tol_mm, tol_rad=cfg.pose_tol_rad)
    yield msgs.set_lens(setting.focus_counts, f_number=setting.f_number, step=setting.aperture_step,
                        focus_tol=cfg.focus_tol_counts, f_number_tol=cfg.f_number_tol)
    if window is not None:
        yield from _wait_for_window(setting, cfg, st)
    frame = yield msgs.capture(timeout=cfg.capture_timeout_s, black_level=cfg.black_level,
                               min_std=cfg.min_std)
    results = yield msgs.measure(frame, setting)
    return frame, results


def _wait_for_window(setting: Setting, cfg: CycleConfig, st: "_PartState"):
    """Wait until the cycle time reaches the window's t0 (engine wait, timeout t0 - now);
    raise _WindowMissed if the capture cannot start before t1."""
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


class _PartState:
    """Bookkeeping of one part: records, frames, final decisions; the cycle clock
    (``elapsed()``: s since the part trigger) and the missed windows."""

    def __init__(self, plan: Plan, clock: Callable[[], float] = time.monotonic, t_start: float | None = None):
        self.plan = plan
        self.clock = clock
        self.t_start = clock() if t_start is None else t_start
        self.missed: dict[str, str] = {}           # entity -> why its setting's window was missed
        self.records: list[MeasurementRecord] = []
        self.frames: dict = {}
        self.final: dict[str, MeasurementRecord | None] = {e: None for e in plan.entities}
        self.last: dict[str, MeasurementRecord | None] = {e: None for e in plan.entities}
        self.attempts: dict[int, int] = {}
        self.acquisitions = 0

    def next_attempt(self, setting: Setting) -> int:
        a = self.attempts.get(setting.index, -1) + 1
        self.attempts[setting.index] = a
        return a

    def pending(self) -> list[str]:
        return [e for e, r in self.final.items() if r is None]

    def elapsed(self) -> float:
        return self.clock() - self.t_start

    def usable(self, setting: Setting) -> bool:
        """A re-measure may use the setting: no window, or its window still open."""
        return setting.window_s is None or self.elapsed() < setting.window_s[1]


def _record_missed(st: _PartState, setting: Setting, why: str) -> None:
    """A missed window fails the setting's entities: one final (reject) record each."""
    reason = f"{RC.REJECT_SCHEDULE_MISSED.name}: {why}"
    for name in setting.entities:
        if st.final[name] is not None:
            continue
        spec = st.plan.entities[name]
        err = setting.entities[name].error
        rec = MeasurementRecord(
            entity=name, setting_index=setting.index, attempt=st.attempts.get(setting.index, 0), ok=False,
            length_px=math.nan, length_mm=math.nan, quality={}, p_conform=math.nan, decision=FAILED,
            nominal_mm=spec.nominal_mm, tolerance_mm=spec.tolerance_mm, threshold=spec.threshold,
            planned_mean_mm=err.mean_mm, planned_sd_mm=err.sd_mm, reason=reason)
        rec.final, rec.final_decision = True, REJECT
        st.records.append(rec)
        st.final[name] = st.last[name] = rec
        st.missed[name] = why


def _record_and_decide(st: _PartState, setting: Setting, attempt: int, frame, results: dict,
                       entities: list[str]):
    """Decide each listed entity from this acquisition (plan messages)."""
    key = (setting.index, attempt)
    st.frames[key] = frame
    for name in entities:
        spec = st.plan.entities[name]
        err = setting.entities[name].error
        m = results.get(name)
        if not isinstance(m, EntityMeasurement):
            m = EntityMeasurement.failed("measurement routine returned no result for this entity"
                                         if m is None else f"not an EntityMeasurement: {type(m).__name__}")
        if m.usable:
            d = yield msgs.decide(m.length_mm, spec, err)
        else:
            d = None
        verdict = d.verdict if d is not None else FAILED
        rec = MeasurementRecord(
            entity=name, setting_index=setting.index, attempt=attempt, ok=m.usable,
            length_px=m.length_px, length_mm=m.length_mm, quality=m.quality,
            p_conform=d.p_conform if d is not None else math.nan, decision=verdict,
            nominal_mm=spec.nominal_mm, tolerance_mm=spec.tolerance_mm, threshold=spec.threshold,
            planned_mean_mm=err.mean_mm, planned_sd_mm=err.sd_mm, reason=m.reason, frame_key=key)
        st.records.append(rec)
        if st.final[name] is None:
            st.last[name] = rec
            if verdict in (ACCEPT, REJECT):
                rec.final, rec.final_decision = True, verdict
                st.final[name] = rec


def _inspect(plan: Plan, cfg: CycleConfig, st: _PartState):
    # main pass: every setting in the plan's order; for each entity the measurements
    # are then weighed best-planned-setting first, first decisive one wins
    main: dict[int, tuple] = {}
    for setting in plan.settings:
        attempt = st.next_attempt(setting)
        try:
            frame, results = yield from _acquire(setting, cfg, st)
        except _WindowMissed as e:
            _record_missed(st, setting, str(e))
            continue
        st.acquisitions += 1
        main[setting.index] = (setting, attempt, frame, results)
    for name in plan.entities:
        for s in plan.candidates(name):
            if s.index not in main:                   # its window was missed
                continue
            setting, attempt, frame, results = main[s.index]
            if st.final[name] is None:
                yield from _record_and_decide(st, setting, attempt, frame, results, [name])
    # (a main-pass measurement of an entity already decided by a better setting is not recorded)
    for rnd in range(cfg.max_remeasure):
        pending = st.pending()
        if not pending:
            break
        groups: dict[int, tuple[Setting, list[str]]] = {}
        for name in pending:
            cands = [c for c in plan.candidates(name) if st.usable(c)]
            if not cands:                             # only closed windows left: stays undecided
                continue
            s = cands[rnd % len(cands)]               # same setting first, then the next-best
            groups.setdefault(s.index, (s, []))[1].append(name)
        for s, names in groups.values():
            attempt = st.next_attempt(s)
            try:
                frame, results = yield from _acquire(s, cfg, st)
            except _WindowMissed:                     # closed meanwhile: no new look
                continue
            st.acquisitions += 1
            yield from _record_and_decide(st, s, attempt, frame, results, names)


def _part_verdict(st: _PartState) -> tuple[str, ResultCode, str]:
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
                problems.append(f"{name}: measurement failed ({rec.reason or 'no reason given'})")
                codes.append(RC.REJECT_MEASUREMENT_FAILED)
            else:
                problems.append(f"{name}: undecided (P conform {rec.p_conform:.3f})")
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


def _report_to_plc(sig: dict, part_id_raw, verdict: str, code: ResultCode, cfg: CycleConfig,
                   retract: bool = False):
    """Tell the PLC and wait for the acknowledge -> (told, acked, error).
    ``told`` is (verdict, code) once result_valid may have been raised with it.
    ``retract``: first drop result_valid (replacing an unacknowledged result)."""
    told = None
    try:
        if retract:
            yield msgs.write({sig["result_valid"]: False})
        out = {sig["pass"]: verdict == "pass", sig["fail"]: verdict != "pass",
               sig["result_code"]: int(code)}
        if sig.get("part_id_out"):
            out[sig["part_id_out"]] = part_id_raw        # echo, when the map has a station-side id
        yield msgs.write(out)
        told = (verdict, code)       # from here on the PLC may have seen it
        yield msgs.write({sig["result_valid"]: True, sig["busy"]: False})
        yield msgs.wait_signal({sig["ack"]: True}, timeout=cfg.ack_timeout_s)
        yield msgs.write({sig["result_valid"]: False, sig["pass"]: False, sig["fail"]: False})
        return told, True, None
    except (StepFault, Interrupted) as e:
        return told, False, e


def part_cycle(plan: Plan, store: ResultsStore, cfg: CycleConfig, run_id: str,
               wall_clock: Callable[[], float] = time.time, clock: Callable[[], float] = time.monotonic):
    """Plan for one part. Returns a PartOutcome (with ``fault`` set when the part
    ended in a fault), or None when no part arrived within cfg.part_timeout_s.
    ``clock``: the cycle clock (s, monotonic; give the engine's) -- cycle time and
    the settings' time windows count from the part trigger on it."""
    sig = cfg.signals
    arrived = yield msgs.wait_signal({sig["part_present"]: True, sig["start"]: True, sig["ack"]: False},
                                     timeout=cfg.part_timeout_s, on_timeout="return")
    if not arrived:
        return None
    t0 = clock()
    part_id_raw = yield msgs.read(sig["part_id_in"])
    part_id = str(part_id_raw)
    st = _PartState(plan, clock, t0)
    fault: BaseException | None = None
    try:
        row = store.begin_part(part_id, recipe_digest=plan.recipe_digest,
                               plan_digest=plan.plan_digest, run_id=run_id, started_at=wall_clock())
    except StoreError as e:
        # nothing durable: refuse the part and stop the cell
        fault = StepFault(RC.FAULT_STORE, str(e))
        told, acked, _ = yield from _report_to_plc(sig, part_id_raw, "reject", RC.FAULT_STORE, cfg)
        return PartOutcome(-1, part_id, "reject", RC.FAULT_STORE, fault.reason, {},
                           clock() - t0, 0, acked, fault)
    try:
        yield msgs.write({sig["busy"]: True, sig["result_valid"]: False})
        yield from _inspect(plan, cfg, st)
        verdict, code, reason = _part_verdict(st)
    except (StepFault, Interrupted) as e:
        fault = e
        verdict, code = "reject", e.code
        reason = e.reason if isinstance(e, StepFault) else f"{code.name}: {e}"
    except Exception as e:                                     # a bug: still fail safe
        fault = StepFault(RC.FAULT_INTERNAL, f"{type(e).__name__}: {e}")
        verdict, code, reason = "reject", RC.FAULT_INTERNAL, fault.reason
    try:
        store.finalise_part(row, verdict=verdict, code=code, reason=reason,
                            measurements=st.records, frames=st.frames, ended_at=wall_clock())
    except StoreError as e:
        verdict, code, reason = "reject", RC.FAULT_STORE, f"{RC.FAULT_STORE.name}: {e}"
        fault = fault or StepFault(RC.FAULT_STORE, str(e))
    told, acked, plc_err = yield from _report_to_plc(sig, part_id_raw, verdict, code, cfg)
    if not acked:
        why = plc_err.reason if isinstance(plc_err, StepFault) else str(plc_err)
        if verdict == "pass":
            code = plc_err.code if plc_err is not None else RC.FAULT_PLC
            verdict = "reject"
            try:
                store.amend_fault(row, code=code, reason=f"no acknowledge from the PLC: {why}")
            except StoreError:
                pass
            # best effort: take the pass back (the link may be down)
            told2, _, _ = yield from _report_to_plc(sig, part_id_raw, verdict, code,
                                                    _no_wait(cfg), retract=True)
            told = told2 or told
        else:
            try:
                store.amend_fault(row, code=code, reason=f"no acknowledge from the PLC: {why}")
            except StoreError:
                pass
        fault = fault or plc_err
    try:
        if told is not None:
            store.record_plc(row, verdict=told[0], code=told[1], part_id=part_id, acked=acked)
    except StoreError:
        pass
    entities = {}
    for name in plan.entities:
        rec = st.final[name] or st.last[name]
        if rec is None:
            continue
        n_att = sum(1 for r in st.records if r.entity == name)
        entities[name] = EntityResult(name, rec.final_decision or rec.decision, rec.p_conform,
                                      rec.length_mm, n_att, rec.decision)
    return PartOutcome(row, part_id, verdict, code, reason, entities, clock() - t0,
                       st.acquisitions, acked, fault)


def _no_wait(cfg: CycleConfig) -> CycleConfig:
    c = CycleConfig(**{f.name: getattr(cfg, f.name) for f in fields(CycleConfig)})
    c.ack_timeout_s = min(cfg.ack_timeout_s, 0.05)
    return c


def _rearmed(cfg: CycleConfig, part_id: str, timeout_s: float | None = None):
    """Plan step after an acknowledged part: wait (``timeout_s``, default part_timeout_s)
    until the PLC drops start, or presents another part id (a drop too short to be
    polled). -> False on the timeout."""
    sig = cfg.signals
    rearmed = yield msgs.wait_signal({sig["start"]: False},
                                     timeout=cfg.part_timeout_s if timeout_s is None else timeout_s,
                                     on_timeout="return", or_differs=(sig["part_id_in"], part_id))
    return bool(rearmed)


def production(plan: Plan, store: ResultsStore, cfg: CycleConfig, n_parts: int, run_id: str,
               outcomes: list, on_part: Callable | None = None, clock: Callable[[], float] = time.monotonic):
    """Plan: n parts, with a checkpoint (Hold/Suspend point) between parts.
    Returns 'done', 'starved', or the Hold/Suspend taken at a checkpoint."""
    done = 0
    while done < n_parts:
        soft = yield msgs.checkpoint()
        if soft:
            return soft
        out = yield from part_cycle(plan, store, cfg, run_id, clock=clock)
        if out is None:
            return "starved"
        outcomes.append(out)
        if on_part is not None:
            on_part(out)
        last = out.fault is not None or done + 1 >= n_parts
        if out.plc_acked:
            # The trigger is edge-triggered: after the acknowledge the PLC drops start before
            # presenting the next part. Wait for that (or for a new part id, if the drop was
            # too short to be polled), so a torn read of the old part's still-raised
            # part_present/start (three separate Modbus reads) cannot be taken for a new
            # part and its id read again. Also after a fault or the run's last part, so
            # that the next run does not find this part's stale trigger (then bounded by
            # the acknowledge timeout, and the run ends as it would anyway).
            rearmed = yield from _rearmed(cfg, out.part_id, cfg.ack_timeout_s if last else cfg.part_timeout_s)
            if not rearmed and not last:
                return "starved"
        if out.fault is not None:
            raise out.fault
        done += 1
    return "done"


def report_pending(store: ResultsStore, cfg: CycleConfig):
    """Plan, before the first part: if the newest part row never got the PLC's
    acknowledge (the process died mid-cycle, or the PLC link failed) and the PLC
    still presents that part id, tell it the stored verdict instead of
    inspecting the part again (no duplicate row). Returns (row id or None, re-armed):
    re-armed False when the PLC kept presenting that part after its acknowledge."""
    last = store.last_part()
    if last is None or last["state"] != "done" or last["plc_acked"] == 1:
        return None, True
    sig = cfg.signals
    present = yield msgs.read(sig["part_present"])
    start = yield msgs.read(sig["start"])
    raw = yield msgs.read(sig["part_id_in"])
    if not (present and start) or str(raw) != str(last["part_id"]):
        return None, True
    code = ResultCode(last["result_code"])
    told, acked, err = yield from _report_to_plc(sig, raw, last["verdict"], code, cfg)
    if told is not None:
        store.record_plc(last["id"], verdict=last["verdict"], code=code, part_id=str(raw), acked=acked)
    if err is not None:
        raise err
    if acked:
        # As between parts (see production): the PLC drops start before it presents the
        # next part. Without this wait a torn read (part_present and start of the old part,
        # ack of the new state) took the recovered part for a new one and recorded it twice
        # (found by tests/system/test_restart_hil.py). A PLC that never re-arms is starved.
        rearmed = yield from _rearmed(cfg, str(raw))
        return last["id"], rearmed
    return last["id"], True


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


def _recipe_digest(recipe) -> str | None:
    if recipe is None:
        return None
    if isinstance(recipe, str):
        return recipe
    if isinstance(recipe, dict):
        return recipe.get("digest")
    return getattr(recipe, "digest", None)


def run_parts(cell, plan: Plan, recipe, store: ResultsStore, measure: Callable, n_parts: int,
              on_part: Callable[[PartOutcome], None] | None = None, *,
              config: CycleConfig | None = None, engine: RunEngine | None = None,
              run_id: str | None = None) -> RunSummary:
    """Run up to ``n_parts`` parts on ``cell`` (robot, lens, camera, plc).

    Before any motion: the plan is checked against the recipe's digest (a
    ConfigError naming the plan's field), in-progress parts of a dead process
    are marked ABORTED_RESTART, the machine is brought to Execute, and if the
    newest part was never acknowledged and the PLC still presents it, the PLC
    is told its stored verdict (:func:`report_pending`). Execute is reached by
    Reset/Start, Unhold or Unsuspend; from Aborted the operator must Clear
    first (IllegalCommand).
    Returns when the parts are done (state Complete), when starved (Suspended),
    at an operator Hold/Suspend, or at a fault (Held/Aborted).
    The cycle clock (cycle time, settings' time windows) is the engine's ``clock``."""
    cfg = config or CycleConfig()
    if n_parts < 0:
        raise ValueError(f"n_parts {n_parts} must be >= 0")
    digest = _recipe_digest(recipe)
    if digest is not None:
        check_plan_for_recipe(plan, digest)
    run_id = run_id or time.strftime("%Y%m%dT%H%M%S") + "-" + uuid.uuid4().hex[:6]
    eng = engine or RunEngine(cell, measure=measure)
    if eng.measure is None:
        eng.measure = measure
    recovered = store.recover_in_progress()
    eng.to_execute()
    outcomes: list[PartOutcome] = []
    error: BaseException | None = None
    try:
        _, rearmed = eng.run(report_pending(store, cfg))
        ended = (eng.run(production(plan, store, cfg, n_parts, run_id, outcomes, on_part, clock=eng.clock))
                 if rearmed else "starved")
    except Interrupted as e:
        ended, error = ("aborted" if eng.state is State.ABORTED else "stopped"), e
    except Exception as e:          # StepFault, or a bug (the engine has Aborted with its reason)
        ended, error = "fault", e
    if ended == "done":
        eng.complete_execute()
    elif ended == "starved":
        eng.suspend(f"starved: no part within {cfg.part_timeout_s:g} s")
    return RunSummary(outcomes, ended, eng.state, eng.machine.reason or eng.last_fault, recovered, run_id,
                      error)
