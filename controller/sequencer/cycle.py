"""One part's inspection as a plan, and the production loop around it.

:func:`part_cycle` is a plan (a generator of messages for
:class:`controller.sequencer.engine.RunEngine`); :func:`run_parts` is what ``viper run``
wraps. The verdict handshake binds every verdict to one inspection (names are the
cell's named signals, see :class:`CycleConfig.signals`; the timing diagram is in
docs/drivers.md, "Station <-> PLC handshake"):

  1. every station output at rest (result_valid, pass, fail, busy = 0, result_code,
     part_id_out, inspection_id = 0) -- before arming for each trigger, and at the
     start of every run (after Reset, Unhold, a restart);
  2. wait until part_present = 1, start = 1 and ack = 0, every poll ONE consistent
     read of part_present, start, ack and part_id (timeout: starved). That read is
     the trigger; its part id is the part's;
  3. a part id the results store already holds is a repeated id: the cell's policy
     (``plc.repeated_part_id``) either re-inspects it as a new attempt or reports the
     stored verdict without inspecting; the new row says which and why;
  4. the part row is written ``in_progress``; its row id is the **inspection id**
     (monotonic, kept by the results store across restarts). The station posts
     part_id_out = part id and inspection_id, then busy = 1;
  5. every setting in the plan's order: move (robot state checked, arm located,
     reached pose verified), set lens focus and aperture (read back), capture
     (frame checked), measure; decide every entity, re-measure undecided ones
     (bounded), decide the part. A setting with a time window ``window_s``
     [t0, t1] (s after the part trigger, from a schedule around moving
     obstacles) captures no earlier than t0 (the engine waits) and must start its
     capture before t1; otherwise its entities fail once with
     REJECT_SCHEDULE_MISSED and the part is rejected;
  6. finalise the part row (durable) -- then tell the PLC: pass, fail,
     result_code, part_id_out, inspection_id; re-read part_present, start, ack and
     part_id in one consistent read: if the part is gone or another is presented
     the part gets NO verdict (its row says it was withdrawn, REJECT_WITHDRAWN);
     an ack still 1 is waited out (it must be seen 0 after the verdict is posted);
     only then result_valid = 1 and busy = 0;
  7. wait for ack = 1 (timeout); clear result_valid, pass and fail. The PLC
     drops start (and ack) before presenting the next part; the station waits for
     start = 0 before it looks for the next trigger (edge-triggered start), also
     after a fault and after a run's last part, so the next run finds no stale trigger.

A verdict once raised is never replaced by another for the same inspection: without
the acknowledge the station withdraws it (result_valid = 0) and records what it
raised; the PLC's fail-safe default (no valid verdict = reject) covers the part.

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
from controller.sequencer import remeasure
from controller.decision import ACCEPT, FAILED, MOVE_AWAY, NEXT_SETTING, REJECT
from controller.sequencer.engine import RunEngine
from controller.measure.records import EntityMeasurement
from controller.sequencer.messages import Interrupted, StepFault
from controller.sequencer.packml import State
from controller.plan_model import Plan, Setting, check_plan_for_recipe
from controller.sequencer.result_codes import ResultCode
from controller.store import MeasurementRecord, ResultsStore, StoreError, rows_for_part_id
from drivers.errors import ConfigError

RC = ResultCode

DEFAULT_SIGNALS = {
    "part_present": "part_present", "start": "start", "part_id_in": "part_id", "ack": "ack",
    "busy": "busy", "result_valid": "result_valid", "pass": "pass", "fail": "fail",
    "result_code": "result_code", "part_id_out": "part_id_out", "inspection_id": "inspection_id",
}
REPEATED_PART_ID_POLICIES = ("reinspect", "report_stored")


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
    poll_s: float = 0.005               # PLC polling period of the handshake's own waits
    repeated_part_id: str = "reinspect"  # reinspect | report_stored (a part id the store holds)
    remeasure_away_mm: float = 20.0     # retract along the flange's -z to move away and back
    signals: dict = field(default_factory=lambda: dict(DEFAULT_SIGNALS))

    def rest_outputs(self) -> dict:
        """Every station output of the handshake at rest, result_valid first."""
        sig = self.signals
        return {sig["result_valid"]: False, sig["pass"]: False, sig["fail"]: False, sig["busy"]: False,
                sig["result_code"]: 0, sig["part_id_out"]: 0, sig["inspection_id"]: 0}

    def trigger_signals(self) -> list[str]:
        """What the one consistent read of the trigger reads."""
        sig = self.signals
        return [sig["part_present"], sig["start"], sig["ack"], sig["part_id_in"]]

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
        plc = getattr(cell_cfg, "plc", None)
        if plc is not None and getattr(plc, "repeated_part_id", None):
            kw["repeated_part_id"] = str(plc.repeated_part_id)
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
            if k == "repeated_part_id":
                if v not in REPEATED_PART_ID_POLICIES:
                    raise ConfigError(source, k, f"unknown policy {v!r} (choose one of: "
                                                 f"{', '.join(REPEATED_PART_ID_POLICIES)})")
                kw[k] = v
                continue
            if k == "signals":
                if not isinstance(v, dict) or not all(isinstance(x, str) and x for x in v.values()):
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


class _WindowMissed(Exception):
    """A windowed setting could not capture inside its window (the message says why)."""


def _acquire(setting: Setting, cfg: CycleConfig, st: "_PartState", mode: str | None = None):
    """move, set lens, capture, measure one setting -> (frame, {entity: EntityMeasurement}).
    A setting with a time window [t0, t1] (s after the part trigger) is not moved to once
    t1 has passed, waits (through the engine) until t0 after the lens, and captures only
    if the capture starts before t1; else raises _WindowMissed."""
    window = setting.window_s
    if window is not None and st.elapsed() >= window[1]:
        raise _WindowMissed(f"window [{window[0]:g}, {window[1]:g}] s of setting {setting.index} already "
                            f"past at {st.elapsed():.3f} s (not moved there)")
    here = st.at == setting.index            # the arm and lens are still at this setting
    if here and mode == MOVE_AWAY:           # re-measure: move away and back (draws repeatability anew)
        st.at = None
        yield msgs.move(remeasure.away_pose(setting.base_T_tcp, cfg.remeasure_away_mm), speed=cfg.speed_mm_s,
                        acceleration=cfg.acceleration_mm_s2, timeout=cfg.move_timeout_s,
                        tol_mm=cfg.pose_tol_mm, tol_rad=cfg.pose_tol_rad)
    if not (here and mode not in (None, MOVE_AWAY)):  # in place: capture again without moving
        st.at = None
        yield msgs.move(setting.base_T_tcp, speed=cfg.speed_mm_s, acceleration=cfg.acceleration_mm_s2,
                        timeout=cfg.move_timeout_s, tol_mm=cfg.pose_tol_mm, tol_rad=cfg.pose_tol_rad)
        yield msgs.set_lens(setting.focus_counts, f_number=setting.f_number, step=setting.aperture_step,
                            focus_tol=cfg.focus_tol_counts, f_number_tol=cfg.f_number_tol)
        st.at = setting.index
    if window is not None:
        yield from _wait_for_window(setting, cfg, st)
    frame = yield msgs.capture(timeout=cfg.capture_timeout_s, black_level=cfg.black_level,
                               min_std=cfg.min_std)
    results = yield msgs.measure(frame, setting)
    return frame, results


def _wait_for_window(setting: Setting, cfg: CycleConfig, st: "_PartState"):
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
        self.at: int | None = None                  # the setting the arm and lens are at
        self.looks: dict[tuple[str, int], list[float]] = {}   # (entity, setting) -> usable lengths
        self.modes: dict[tuple[str, int], str] = {}  # (entity, setting) -> re-measure mode there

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
        err = setting.entities[name].decision_error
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
        err = setting.entities[name].decision_error
        m = results.get(name)
        if not isinstance(m, EntityMeasurement):
            m = EntityMeasurement.failed("measurement routine returned no result for this entity"
                                         if m is None else f"not an EntityMeasurement: {type(m).__name__}")
        quality = m.quality
        if m.usable:
            looks = st.looks.setdefault((name, setting.index), [])
            looks.append(m.length_mm)       # a repeated look at a setting decides on the looks' mean
            length, dist, note = remeasure.decision_input(setting, name, looks,
                                                          st.modes.get((name, setting.index)))
            if note is not None:
                quality = {**(m.quality or {}), "remeasure": note}
            d = yield msgs.decide(length, spec, dist)
        else:
            d = None
        verdict = d.verdict if d is not None else FAILED
        rec = MeasurementRecord(
            entity=name, setting_index=setting.index, attempt=attempt, ok=m.usable,
            length_px=m.length_px, length_mm=m.length_mm, quality=quality,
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
        groups: dict[tuple[int, str], tuple[Setting, list[str]]] = {}
        for name in pending:
            chosen = remeasure.choose(plan, name, rnd, st.usable)
            if chosen is None:                        # only closed windows left: stays undecided
                continue
            s, mode = chosen                          # best setting again (in place / away and back)
            if mode != NEXT_SETTING:                  # or the next-best (remeasure.py)
                st.modes[(name, s.index)] = mode
            groups.setdefault((s.index, mode), (s, []))[1].append(name)
        for (_, mode), (s, names) in groups.items():
            attempt = st.next_attempt(s)
            try:
                frame, results = yield from _acquire(s, cfg, st, mode)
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


class _Trigger:
    """The trigger as the one consistent read saw it: part id (raw and text)."""

    def __init__(self, cfg: CycleConfig, snap: dict):
        sig = cfg.signals
        self.raw = snap[sig["part_id_in"]]
        self.part_id = str(self.raw)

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
class _Report:
    told: tuple | None          # (verdict, code) once result_valid may have been raised with it
    acked: bool
    error: BaseException | None = None
    withdrawn: str | None = None   # the part was gone before result_valid: why (nothing told)


def _poll(cfg: CycleConfig, trig: _Trigger, clock, until: str, timeout_s: float):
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


def _arm(cfg: CycleConfig, trig: _Trigger, inspection_id: int):
    """The station takes the trigger: the part id echo and the inspection id, then busy."""
    sig = cfg.signals
    yield msgs.write({sig["part_id_out"]: trig.raw, sig["inspection_id"]: int(inspection_id)})
    yield msgs.write({sig["busy"]: True})


def _report_to_plc(cfg: CycleConfig, trig: _Trigger, inspection_id: int, verdict: str, code: ResultCode,
                   clock: Callable[[], float], on_told: Callable[[], None] | None = None):
    """Post the verdict, re-check the trigger in one consistent read (and see ack 0), record
    that it is being told (``on_told``: durable before result_valid rises), raise
    result_valid, wait for the acknowledge -> _Report. A part gone or replaced before the
    acknowledge is ``withdrawn`` (before result_valid: nothing was told)."""
    sig = cfg.signals
    told = None
    try:
        yield msgs.write({sig["pass"]: verdict == "pass", sig["fail"]: verdict != "pass",
                          sig["result_code"]: int(code), sig["part_id_out"]: trig.raw,
                          sig["inspection_id"]: int(inspection_id)})
        same, info = yield from _poll(cfg, trig, clock, "ack_low", cfg.ack_timeout_s)
        if not same:
            yield msgs.write(cfg.rest_outputs())         # nothing was told: take the posted data back
            return _Report(None, False, None, info)
        if on_told is not None:
            try:
                on_told()
            except StoreError as e:
                yield msgs.write(cfg.rest_outputs())
                return _Report(None, False, StepFault(RC.FAULT_STORE, f"cannot record the report: {e}"))
        told = (verdict, code)       # from here on the PLC may have seen it
        yield msgs.write({sig["result_valid"]: True, sig["busy"]: False})
        acked, info = yield from _poll(cfg, trig, clock, "ack_high", cfg.ack_timeout_s)
        if not acked:
            # the PLC took the part away (or presented another) without acknowledging: it
            # refuses a verdict that does not carry its part's id; withdraw ours
            yield msgs.write({sig["result_valid"]: False, sig["pass"]: False, sig["fail"]: False})
            return _Report(told, False, None, f"{info}, after result_valid was raised, not acknowledged")
        yield msgs.write({sig["result_valid"]: False, sig["pass"]: False, sig["fail"]: False})
        return _Report(told, True)
    except (StepFault, Interrupted) as e:
        return _Report(told, False, e)


def _retract(cfg: CycleConfig, trig: _Trigger):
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


def _tell(store: ResultsStore, cfg: CycleConfig, trig: _Trigger, row: int, verdict: str, code: ResultCode,
          clock: Callable[[], float]):
    """Tell the PLC a finalised row's verdict and record what happened ->
    (verdict, code, acked, withdrawn note, error)."""
    def told():
        store.record_plc(row, verdict=verdict, code=code, part_id=trig.part_id, acked=False)

    rep = yield from _report_to_plc(cfg, trig, row, verdict, code, clock, on_told=told)
    if rep.withdrawn is not None:
        when = "before its verdict was told" if rep.told is None else "before acknowledging its verdict"
        note = (f"withdrawn by the PLC {when} ({rep.withdrawn}): no verdict given "
                f"(measured {verdict} {code.name})")
        try:
            store.amend_fault(row, code=RC.REJECT_WITHDRAWN, reason=note)
        except StoreError:
            pass
        return "reject", RC.REJECT_WITHDRAWN, False, note, None
    acked, err = rep.acked, rep.error
    if not acked and rep.told is not None:
        # (acknowledged after all: recorded so; a link fault on the way still stops the cell)
        acked = yield from _retract(cfg, trig)
    if not acked:
        why = err.reason if isinstance(err, StepFault) else str(err)
        if rep.told is not None:
            why += (f"; the raised verdict ({rep.told[0]}) was withdrawn (result_valid 0), not replaced: "
                    f"unless the PLC latched it, its fail-safe default rejects the part")
        if verdict == "pass":
            code = err.code if err is not None else RC.FAULT_PLC
            verdict = "reject"
        try:
            store.amend_fault(row, code=code, reason=f"no acknowledge from the PLC: {why}")
        except StoreError:
            pass
    try:
        if acked:
            store.record_plc(row, verdict=rep.told[0], code=rep.told[1], part_id=trig.part_id, acked=True)
    except StoreError:
        pass
    return verdict, code, acked, "", err


def _store_fault(cfg: CycleConfig, trig: _Trigger, e: StoreError, t0: float, clock):
    """Nothing durable: no inspection id, so no verdict (the PLC's fail-safe default
    rejects the part); the cell stops."""
    fault = StepFault(RC.FAULT_STORE, str(e))
    try:
        yield msgs.write(cfg.rest_outputs())
    except (StepFault, Interrupted):
        pass
    return PartOutcome(-1, trig.part_id, "reject", RC.FAULT_STORE, fault.reason, {}, clock() - t0, 0,
                       False, fault)


def _report_stored(store: ResultsStore, cfg: CycleConfig, trig: _Trigger, prior: list[dict], run_id: str,
                   plan: Plan, t0: float, clock, wall_clock):
    """Policy ``report_stored``: a new row that carries the stored verdict and says why,
    told to the PLC with its own inspection id; nothing moves."""
    stored = prior[-1]
    s_code = ResultCode(stored["result_code"])
    verdict = stored["verdict"] if stored["verdict"] in ("pass", "reject") else "reject"
    if verdict == "pass" and s_code is not RC.OK:
        verdict = "reject"
    note = (f"repeated part id {trig.part_id}: reported the stored verdict of row {stored['id']} "
            f"({stored['verdict']} {s_code.name}), not inspected again (plc.repeated_part_id: report_stored; "
            f"rows before: {', '.join(str(r['id']) for r in prior)})")
    try:
        row = store.begin_part(trig.part_id, recipe_digest=plan.recipe_digest, plan_digest=plan.plan_digest,
                               run_id=run_id, started_at=wall_clock())
        store.finalise_part(row, verdict=verdict, code=s_code, reason=note, ended_at=wall_clock())
    except StoreError as e:
        return (yield from _store_fault(cfg, trig, e, t0, clock))
    yield from _arm(cfg, trig, row)
    verdict, code, acked, wnote, err = yield from _tell(store, cfg, trig, row, verdict, s_code, clock)
    return PartOutcome(row, trig.part_id, verdict, code, note + (f"; {wnote}" if wnote else ""), {},
                       clock() - t0, 0, acked, err, note=note + (f"; {wnote}" if wnote else ""))


def part_cycle(plan: Plan, store: ResultsStore, cfg: CycleConfig, run_id: str,
               wall_clock: Callable[[], float] = time.time, clock: Callable[[], float] = time.monotonic):
    """Plan for one part. Returns a PartOutcome (with ``fault`` set when the part
    ended in a fault), or None when no part arrived within cfg.part_timeout_s.
    ``clock``: the cycle clock (s, monotonic; give the engine's) -- cycle time and
    the settings' time windows count from the part trigger on it."""
    sig = cfg.signals
    yield msgs.write(cfg.rest_outputs())                 # every output at rest before arming
    snap = yield msgs.wait_signal({sig["part_present"]: True, sig["start"]: True, sig["ack"]: False},
                                  timeout=cfg.part_timeout_s, on_timeout="return",
                                  also=(sig["part_id_in"],))
    if not snap:
        return None
    t0 = clock()
    trig = _Trigger(cfg, snap)
    part_id = trig.part_id
    st = _PartState(plan, clock, t0)
    fault: BaseException | None = None
    note = ""
    try:
        prior = rows_for_part_id(store, part_id)
        if prior and cfg.repeated_part_id == "report_stored":
            return (yield from _report_stored(store, cfg, trig, prior, run_id, plan, t0, clock, wall_clock))
        if prior:
            note = (f"repeated part id {part_id}: inspected again as attempt {len(prior) + 1} "
                    f"(plc.repeated_part_id: reinspect; rows before: {', '.join(str(r['id']) for r in prior)}, "
                    f"last {prior[-1]['verdict']} {prior[-1]['result_name']})")
        row = store.begin_part(part_id, recipe_digest=plan.recipe_digest, plan_digest=plan.plan_digest,
                               run_id=run_id, started_at=wall_clock(), reason=note or None)
    except StoreError as e:
        return (yield from _store_fault(cfg, trig, e, t0, clock))
    try:
        yield from _arm(cfg, trig, row)
        yield from _inspect(plan, cfg, st)
        verdict, code, reason = _part_verdict(st)
    except (StepFault, Interrupted) as e:
        fault = e
        verdict, code = "reject", e.code
        reason = e.reason if isinstance(e, StepFault) else f"{code.name}: {e}"
    except Exception as e:                                     # a bug: still fail safe
        fault = StepFault(RC.FAULT_INTERNAL, f"{type(e).__name__}: {e}")
        verdict, code, reason = "reject", RC.FAULT_INTERNAL, fault.reason
    if note:
        reason = f"{note}; {reason}" if reason else note
    try:
        store.finalise_part(row, verdict=verdict, code=code, reason=reason,
                            measurements=st.records, frames=st.frames, ended_at=wall_clock())
    except StoreError as e:
        verdict, code, reason = "reject", RC.FAULT_STORE, f"{RC.FAULT_STORE.name}: {e}"
        fault = fault or StepFault(RC.FAULT_STORE, str(e))
    verdict, code, acked, wnote, plc_err = yield from _tell(store, cfg, trig, row, verdict, code, clock)
    if wnote:
        reason = f"{reason}; {wnote}" if reason else wnote
        note = f"{note}; {wnote}" if note else wnote
    fault = fault or plc_err
    entities = {}
    for name in plan.entities:
        rec = st.final[name] or st.last[name]
        if rec is None:
            continue
        n_att = sum(1 for r in st.records if r.entity == name)
        entities[name] = EntityResult(name, rec.final_decision or rec.decision, rec.p_conform,
                                      rec.length_mm, n_att, rec.decision)
    return PartOutcome(row, part_id, verdict, code, reason, entities, clock() - t0,
                       st.acquisitions, acked, fault, note=note)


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
            # too short to be polled), so the old part's still-raised part_present/start
            # cannot be taken for a new part and its id read again. Also after a fault or
            # the run's last part, so that the next run does not find this part's stale
            # trigger (then bounded by the acknowledge timeout, and the run ends as it
            # would anyway).
            rearmed = yield from _rearmed(cfg, out.part_id, cfg.ack_timeout_s if last else cfg.part_timeout_s)
            if not rearmed and not last:
                return "starved"
        if out.fault is not None:
            raise out.fault
        done += 1
    return "done"


def report_pending(store: ResultsStore, cfg: CycleConfig, clock: Callable[[], float] = time.monotonic):
    """Plan, at the start of every run (start, Reset, Unhold, restart), before the first part:

    - every station output goes to rest (a result_valid left by a fault or a dead
      process is withdrawn);
    - if the newest row never got the acknowledge and the PLC still presents that part
      id, it is told the stored verdict under the row's own inspection id instead of
      inspecting the part again (no duplicate row) -- unless a DIFFERENT verdict was
      raised for that inspection before: a verdict is never replaced, and the part is
      then a repeated id for the cell's policy.

    Returns (row id or None, re-armed): re-armed False when the PLC kept presenting that
    part after its acknowledge."""
    sig = cfg.signals
    last = store.last_part()
    yield msgs.write(cfg.rest_outputs())
    if last is None or last["state"] != "done" or last["plc_acked"] == 1:
        return None, True
    code = ResultCode(last["result_code"])
    if last["plc_verdict"] is not None and (last["plc_verdict"], last["plc_result_code"]) != \
            (last["verdict"], last["result_code"]):
        return None, True
    snap = yield msgs.read_many(cfg.trigger_signals())
    trig = _Trigger(cfg, snap)
    if not (snap[sig["part_present"]] and snap[sig["start"]]) or trig.part_id != str(last["part_id"]):
        _unconfirmed_pass(store, last, trig)
        return None, True
    yield from _arm(cfg, trig, last["id"])

    def told():
        store.record_plc(last["id"], verdict=last["verdict"], code=code, part_id=trig.part_id, acked=False)

    rep = yield from _report_to_plc(cfg, trig, last["id"], last["verdict"], code, clock, on_told=told)
    acked = rep.acked
    if not acked and rep.told is not None and rep.withdrawn is None:
        acked = yield from _retract(cfg, trig)
    if acked:
        store.record_plc(last["id"], verdict=last["verdict"], code=code, part_id=trig.part_id, acked=True)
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
        rearmed = yield from _rearmed(cfg, trig.part_id)
        return last["id"], rearmed
    return last["id"], True


def _unconfirmed_pass(store: ResultsStore, last: dict, trig: _Trigger) -> None:
    """The newest row passed but its verdict was never acknowledged (the process died before
    or while telling it) and the PLC no longer presents the part: its fail-safe default
    rejected it. The row becomes a reject as :func:`_tell` records an unacknowledged
    verdict, saying why (found by benchmarks/soak.py: the PLC's watchdog had rejected the
    part of a station killed after its row was final, and the row still said pass)."""
    if last["verdict"] != "pass":
        return
    told = "never told" if last["plc_verdict"] is None else f"told {last['plc_verdict']}, not acknowledged"
    try:
        store.amend_fault(last["id"], code=RC.ABORTED_RESTART,
                          reason=f"no acknowledge from the PLC: the station restarted before the PLC acknowledged "
                                 f"this verdict ({told}) and the PLC no longer presents part {last['part_id']} "
                                 f"(it presents {trig.part_id if trig.raw else 'none'}): unless the PLC latched "
                                 f"it, its fail-safe default rejected the part")
    except StoreError:
        pass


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
    eng.plc_rest_outputs = cfg.rest_outputs()       # written at Reset and Unhold
    eng.to_execute()
    outcomes: list[PartOutcome] = []
    error: BaseException | None = None
    try:
        _, rearmed = eng.run(report_pending(store, cfg, clock=eng.clock))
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
