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
  3. a part id the results store (the recorder) already holds is a repeated id: the cell's policy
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

The cycle writes no store: it emits documents (controller/sequencer/documents.py; start,
descriptor, event, decision, report, amend, stop) through a Dispatcher, whose recorder --
the results store, controller/sequencer/recorder.py -- commits each before ``emit``
returns. Steps 4 and 6 are the start and decision documents: the decision is durable
before the PLC is told, and a recorder that refuses it faults the part FAULT_STORE. With
no store the plan runs the same; the inspection id is then the dispatcher's counter.
Measuring and deciding (step 5) is controller/sequencer/inspection.py; the PLC steps are
controller/sequencer/handshake.py.
"""
from __future__ import annotations

import time
import uuid
from typing import Callable

from controller.plan_model import Plan, check_plan_for_recipe
from controller.sequencer import handshake as hs
from controller.sequencer.cycle_config import DEFAULT_SIGNALS, REPEATED_PART_ID_POLICIES, CycleConfig
from controller.sequencer.documents import MAX_INSPECTION_ID, Dispatcher, Document, Refused
from controller.sequencer.engine import RunEngine
from controller.sequencer.handshake import Trigger
from controller.sequencer.inspection import PartState, inspect, part_verdict
from controller.sequencer.messages import Interrupted, StepFault
from controller.sequencer import messages as msgs
from controller.sequencer.outcome import EntityResult, PartOutcome, RunSummary
from controller.sequencer.packml import State
from controller.sequencer.recorder import StoreRecorder
from controller.sequencer.recovery import UNCONFIRMED, report_pending, station_echo  # noqa: F401  (UNCONFIRMED: re-exported)
from controller.sequencer.result_codes import ResultCode
from controller.store import ResultsStore, StoreError

RC = ResultCode
__all__ = ["CycleConfig", "DEFAULT_SIGNALS", "REPEATED_PART_ID_POLICIES", "EntityResult", "PartOutcome",
           "RunSummary", "part_cycle", "production", "report_pending", "run_parts"]


def _codes(code: ResultCode) -> dict:
    return {"code": int(code), "code_name": code.name}


def _quietly(docs: Dispatcher, kind: str, start: Document | None, **fields) -> None:
    """Emit a document whose recording may fail without changing the part (as before: an
    amendment or the acknowledge that cannot be written leaves the row as it was)."""
    try:
        docs.emit(kind, start, **fields)
    except Refused:
        pass


def _tell(docs: Dispatcher, start: Document, cfg: CycleConfig, trig: Trigger, verdict: str,
          code: ResultCode, clock: Callable[[], float]):
    """Tell the PLC a recorded verdict and record what happened (report and amend
    documents) -> (verdict, code, acked, withdrawn note, error)."""
    iid = start["inspection_id"]

    def told():
        docs.emit("report", start, inspection_id=iid, verdict=verdict, **_codes(code), part_id=trig.part_id,
                  acked=False)

    rep = yield from hs.report_to_plc(cfg, trig, iid, verdict, code, clock, on_told=told)
    if rep.withdrawn is not None:
        when = "before its verdict was told" if rep.told is None else "before acknowledging its verdict"
        note = (f"withdrawn by the PLC {when} ({rep.withdrawn}): no verdict given "
                f"(measured {verdict} {code.name})")
        _quietly(docs, "amend", start, inspection_id=iid, **_codes(RC.REJECT_WITHDRAWN), reason=note)
        return "reject", RC.REJECT_WITHDRAWN, False, note, None
    acked, err = rep.acked, rep.error
    if not acked and rep.told is not None:
        # (acknowledged after all: recorded so; a link fault on the way still stops the cell)
        acked = yield from hs.retract(cfg, trig)
    if not acked:
        why = err.reason if isinstance(err, StepFault) else str(err)
        if rep.told is not None:
            why += (f"; the raised verdict ({rep.told[0]}) was withdrawn (result_valid 0), not replaced: "
                    f"unless the PLC latched it, its fail-safe default rejects the part")
        if verdict == "pass":
            code = err.code if err is not None else RC.FAULT_PLC
            verdict = "reject"
        _quietly(docs, "amend", start, inspection_id=iid, **_codes(code),
                 reason=f"no acknowledge from the PLC: {why}")
    if acked:
        assert rep.told is not None                 # an acknowledge answers a raised verdict
        shown = rep.shown or rep.told               # what the PLC's memory held when it acknowledged
        _quietly(docs, "report", start, inspection_id=iid, verdict=shown[0], **_codes(shown[1]),
                 part_id=trig.part_id, acked=True)
        if rep.shown is not None and isinstance(err, StepFault):
            verdict, code = "reject", err.code
            _quietly(docs, "amend", start, inspection_id=iid, **_codes(code), reason=err.reason)
    return verdict, code, acked, "", err


def _finish(docs: Dispatcher, start: Document | None, out: PartOutcome) -> PartOutcome:
    """The part's stop document (its outcome), then the outcome."""
    _quietly(docs, "stop", start, **out.document_fields())
    return out


def _store_fault(docs: Dispatcher, start: Document | None, cfg: CycleConfig, trig: Trigger,
                 e: Refused | StoreError, t0: float, clock):
    """Nothing durable: no inspection id, so no verdict (the PLC's fail-safe default
    rejects the part); the cell stops."""
    fault = StepFault(RC.FAULT_STORE, str(e))
    try:
        yield msgs.write(cfg.rest_outputs())
    except (StepFault, Interrupted):
        pass
    return _finish(docs, start, PartOutcome(-1, trig.part_id, "reject", RC.FAULT_STORE, fault.reason, {},
                                            clock() - t0, 0, False, fault))


def _start(docs: Dispatcher, plan: Plan, trig: Trigger, run_id: str, wall_clock, reason: str | None,
           policy: str) -> Document:
    return docs.emit("start", run_id=run_id, part_id=trig.part_id, recipe_digest=plan.recipe_digest,
                     plan_digest=plan.plan_digest, started_at=wall_clock(), reason=reason, policy=policy,
                     entities=list(plan.entities), settings=len(plan.settings))


def _store_name(docs: Dispatcher) -> str:
    store = getattr(docs.recorder, "store", None)
    return f"results store {store.name}" if store is not None else "dispatcher's inspection-id counter"


def _id_beyond_plc(docs: Dispatcher, start: Document, cfg: CycleConfig, trig: Trigger, t0: float, clock,
                   wall_clock):
    """The start got an inspection id the PLC's 32-bit inspection_id cannot hold (never wrapped:
    the PLC's id must be the store's). The part is not armed, not inspected and told nothing
    (the PLC's fail-safe default rejects it); its row is finalised a reject saying why, and the
    fault stops the cell (every later id is larger)."""
    iid = start["inspection_id"]
    why = (f"inspection id {iid} from the {_store_name(docs)} is beyond the PLC's inspection_id "
           f"(plc.signals.inspection_id, a 32-bit register pair: at most {MAX_INSPECTION_ID}): the part was "
           f"not inspected and no verdict was told (the PLC's fail-safe default rejects it); reset the store's "
           f"id sequence below the limit")
    fault = StepFault(RC.FAULT_STORE, why)
    try:
        yield msgs.write(cfg.rest_outputs())
    except (StepFault, Interrupted):
        pass
    try:
        docs.emit("decision", start, inspection_id=iid, verdict="reject", **_codes(RC.FAULT_STORE), reason=why,
                  final=[], ended_at=wall_clock())
    except Refused:
        pass                            # the row stays in progress: the next start rejects it ABORTED_RESTART
    return _finish(docs, start, PartOutcome(iid, trig.part_id, "reject", RC.FAULT_STORE, why, {}, clock() - t0, 0,
                                            False, fault))


def _report_stored(docs: Dispatcher, cfg: CycleConfig, trig: Trigger, prior: list[dict], run_id: str,
                   plan: Plan, t0: float, clock, wall_clock):
    """Policy ``report_stored``: a new part (row) that carries the stored verdict and says
    why, told to the PLC with its own inspection id; nothing moves."""
    stored = prior[-1]
    s_code = ResultCode(stored["result_code"])
    verdict = stored["verdict"] if stored["verdict"] in ("pass", "reject") else "reject"
    if verdict == "pass" and s_code is not RC.OK:
        verdict = "reject"
    note = (f"repeated part id {trig.part_id}: reported the stored verdict of row {stored['id']} "
            f"({stored['verdict']} {s_code.name}), not inspected again (plc.repeated_part_id: report_stored; "
            f"rows before: {', '.join(str(r['id']) for r in prior)})")
    try:
        start = _start(docs, plan, trig, run_id, wall_clock, None, "report_stored")
    except Refused as e:
        return (yield from _store_fault(docs, e.doc, cfg, trig, e, t0, clock))
    if start["inspection_id"] > MAX_INSPECTION_ID:
        return (yield from _id_beyond_plc(docs, start, cfg, trig, t0, clock, wall_clock))
    try:
        docs.emit("decision", start, inspection_id=start["inspection_id"], verdict=verdict, **_codes(s_code),
                  reason=note, final=[], ended_at=wall_clock())
    except Refused as e:
        return (yield from _store_fault(docs, start, cfg, trig, e, t0, clock))
    yield from hs.arm(cfg, trig, start["inspection_id"], clock)
    verdict, code, acked, wnote, err = yield from _tell(docs, start, cfg, trig, verdict, s_code, clock)
    note += f"; {wnote}" if wnote else ""
    return _finish(docs, start, PartOutcome(start["inspection_id"], trig.part_id, verdict, code, note, {},
                                            clock() - t0, 0, acked, err, note=note))


def _repeated_note(part_id: str, prior: list[dict]) -> str:
    return (f"repeated part id {part_id}: inspected again as attempt {len(prior) + 1} "
            f"(plc.repeated_part_id: reinspect; rows before: {', '.join(str(r['id']) for r in prior)}, "
            f"last {prior[-1]['verdict']} {prior[-1]['result_name']})")


def _inspected(plan: Plan, cfg: CycleConfig, st: PartState, iid: int, trig: Trigger):
    """Arm, inspect, decide -> (verdict, code, reason, fault); every fault is a reject."""
    try:
        yield from hs.arm(cfg, trig, iid, st.clock)
        yield from inspect(plan, cfg, st)
        verdict, code, reason = part_verdict(st)
        return verdict, code, reason, None
    except (StepFault, Interrupted) as e:
        reason = e.reason if isinstance(e, StepFault) else f"{e.code.name}: {e}"
        return "reject", e.code, reason, e
    except Exception as e:                                     # a bug: still fail safe
        fault = StepFault(RC.FAULT_INTERNAL, f"{type(e).__name__}: {e}")
        return "reject", RC.FAULT_INTERNAL, fault.reason, fault


def _entity_results(plan: Plan, st: PartState) -> dict[str, EntityResult]:
    entities = {}
    for name in plan.entities:
        rec = st.final[name] or st.last[name]
        if rec is None:
            continue
        n_att = sum(1 for r in st.records if r.entity == name)
        entities[name] = EntityResult(name, rec.final_decision or rec.decision, rec.p_conform,
                                      rec.length_mm, n_att, rec.decision)
    return entities


def part_cycle(plan: Plan, docs: Dispatcher, cfg: CycleConfig, run_id: str,
               wall_clock: Callable[[], float] = time.time, clock: Callable[[], float] = time.monotonic):
    """Plan for one part, emitting its documents through ``docs`` (controller/sequencer/
    documents.py). Returns a PartOutcome (with ``fault`` set when the part ended in a
    fault), or None when no part arrived within cfg.part_timeout_s. ``clock``: the cycle
    clock (s, monotonic; give the engine's) -- cycle time and the settings' time windows
    count from the part trigger on it. The decision document is recorded (the recorder's
    commit) before the PLC is told; a recorder that refuses it faults the part FAULT_STORE."""
    sig = cfg.signals
    yield msgs.write(cfg.rest_outputs())                 # every output at rest before arming
    snap = yield msgs.wait_signal({sig["part_present"]: True, sig["start"]: True, sig["ack"]: False},
                                  timeout=cfg.part_timeout_s, on_timeout="return",
                                  also=(sig["part_id_in"],))
    if not snap:
        return None
    t0 = clock()
    trig = Trigger(cfg, snap)
    try:
        prior = docs.history(trig.part_id)
        if prior and cfg.repeated_part_id == "report_stored":
            return (yield from _report_stored(docs, cfg, trig, prior, run_id, plan, t0, clock, wall_clock))
        note = _repeated_note(trig.part_id, prior) if prior else ""
        start = _start(docs, plan, trig, run_id, wall_clock, note or None, "inspect")
    except StoreError as e:               # the history could not be read: no start (a stop without one)
        return (yield from _store_fault(docs, None, cfg, trig, e, t0, clock))
    except Refused as e:
        return (yield from _store_fault(docs, e.doc, cfg, trig, e, t0, clock))
    iid = start["inspection_id"]
    if iid > MAX_INSPECTION_ID:
        return (yield from _id_beyond_plc(docs, start, cfg, trig, t0, clock, wall_clock))
    st = PartState(plan, clock, t0, docs, start)
    verdict, code, reason, fault = yield from _inspected(plan, cfg, st, iid, trig)
    if note:
        reason = f"{note}; {reason}" if reason else note
    try:
        docs.emit("decision", start, inspection_id=iid, verdict=verdict, **_codes(code), reason=reason,
                  final=st.finals(), ended_at=wall_clock())
    except Refused as e:
        verdict, code, reason = "reject", RC.FAULT_STORE, f"{RC.FAULT_STORE.name}: {e}"
        fault = fault or StepFault(RC.FAULT_STORE, str(e))
    verdict, code, acked, wnote, plc_err = yield from _tell(docs, start, cfg, trig, verdict, code, clock)
    if wnote:
        reason = f"{reason}; {wnote}" if reason else wnote
        note = f"{note}; {wnote}" if note else wnote
    return _finish(docs, start, PartOutcome(iid, trig.part_id, verdict, code, reason, _entity_results(plan, st),
                                            clock() - t0, st.acquisitions, acked, fault or plc_err, note=note))


def production(plan: Plan, docs: Dispatcher, cfg: CycleConfig, n_parts: int, run_id: str,
               outcomes: list, on_part: Callable | None = None, clock: Callable[[], float] = time.monotonic):
    """Plan: n parts, with a checkpoint (Hold/Suspend point) between parts.
    Returns 'done', 'starved', or the Hold/Suspend taken at a checkpoint."""
    done = 0
    while done < n_parts:
        soft = yield msgs.checkpoint()
        if soft:
            return soft
        out = yield from part_cycle(plan, docs, cfg, run_id, clock=clock)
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
            rearmed = yield from hs.rearmed(cfg, out.part_id, cfg.ack_timeout_s if last else cfg.part_timeout_s)
            if not rearmed and not last:
                return "starved"
        if out.fault is not None:
            raise out.fault
        done += 1
    return "done"


def _recipe_digest(recipe) -> str | None:
    if recipe is None:
        return None
    if isinstance(recipe, str):
        return recipe
    if isinstance(recipe, dict):
        return recipe.get("digest")
    return getattr(recipe, "digest", None)


def _check_start_joints(cell, plan: Plan, moves=None) -> None:
    """Issue 20: a robot that reports its joints starts where the plan's moves were checked from
    (planner/collision/plan_motion.py start_mismatch), or, on a cell with a move checker
    (``moves``: CycleConfig.moves), at a plan setting whose move to the first setting the checker
    allows -- where a part of an earlier run parked it (controller/sequencer/remeasure.py
    ``park``); ConfigError before any motion otherwise."""
    joints = getattr(cell.robot, "joints", None)
    if not callable(joints) or not (plan.model.get("motion") or {}).get("home_joints_rad"):
        return
    from common.errors import ConfigError
    from planner.collision.plan_motion import start_mismatch
    from drivers.errors import DeviceError
    try:
        cell.robot.connect()        # a robot on the wire reports its joints once connected (the Reset connects again)
        now = joints()
    except DeviceError as e:        # unreachable: the run's "cannot start ... Nothing was moved"
        raise StepFault(ResultCode.FAULT_ROBOT_CONNECTION, f"robot: {e}", device="robot") from e
    why = start_mismatch(plan.model, now)
    if why and moves is not None and plan.settings:
        from planner.collision.plan_motion import setting_at
        k, first = setting_at(plan.model, now), plan.settings[0].index
        if k is not None:
            ok, refused = moves.allowed(plan, k, first, 0.0 if k == first else None)
            if ok:
                return
            why += f"; they are setting {k}'s, whose move to the first setting {first} is refused ({refused})"
    if why:
        raise ConfigError(plan.source, "model.motion.home_joints_rad", f"{why}; nothing was moved")


def _check_inspection_ids(store: ResultsStore | None, docs: Dispatcher | None) -> None:
    """Before any motion: the next inspection id (the store's next row id; with no store, the
    dispatcher's counter) fits the PLC's inspection_id (a 32-bit register pair), else a
    ConfigError naming the database, the field and the limit (the id is never wrapped)."""
    if store is not None:
        try:
            nxt, where, field = store.next_part_id(), store.name, "parts.id"
        except StoreError:
            return                      # unreadable now: the part's own check holds the line
    elif docs is not None and docs.recorder is None:
        nxt, where, field = docs.next_inspection_id, "Dispatcher", "first_inspection_id"
    else:
        return
    if nxt > MAX_INSPECTION_ID:
        from common.errors import ConfigError
        raise ConfigError(where, field, f"the next inspection id is {nxt}, beyond the PLC's inspection_id "
                          f"(plc.signals.inspection_id, a 32-bit register pair: at most {MAX_INSPECTION_ID}); "
                          f"the id is never wrapped (the PLC's id must be the store's): reset the id sequence "
                          f"below the limit. Nothing was moved")


def run_parts(cell, plan: Plan, recipe, store: ResultsStore | None, measure: Callable, n_parts: int,
              on_part: Callable[[PartOutcome], None] | None = None, *,
              config: CycleConfig | None = None, engine: RunEngine | None = None,
              run_id: str | None = None, docs: Dispatcher | None = None) -> RunSummary:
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
    The cycle clock (cycle time, settings' time windows) is the engine's ``clock``.

    Every part's documents go through ``docs`` (a new Dispatcher if None). ``store``: the
    results store, the dispatcher's recorder (controller/sequencer/recorder.py) unless
    ``docs`` already has one; None runs with no store (no recovery, no repeated-id look-up;
    inspection ids from the dispatcher's counter)."""
    cfg = config or CycleConfig()
    if n_parts < 0:
        raise ValueError(f"n_parts {n_parts} must be >= 0")
    digest = _recipe_digest(recipe)
    if digest is not None:
        check_plan_for_recipe(plan, digest, plan.source)
    _check_inspection_ids(store, docs)
    _check_start_joints(cell, plan, cfg.moves)
    run_id = run_id or time.strftime("%Y%m%dT%H%M%S") + "-" + uuid.uuid4().hex[:6]
    eng = engine or RunEngine(cell, measure=measure)
    if eng.measure is None:
        eng.measure = measure
    docs = docs if docs is not None else Dispatcher()
    if store is not None and docs.recorder is None:
        docs.recorder = StoreRecorder(store)
    recovered = store.recover_in_progress() if store is not None else []
    eng.plc_rest_outputs = cfg.rest_outputs()       # written at Reset and Unhold
    eng.plc_outputs_seen = None                     # ... and read just before (the echo)
    resting = eng.state is not State.EXECUTE
    eng.to_execute()
    echo = None
    if store is not None:                           # the echo as the PLC held it before the rest write
        echo = station_echo(cell.plc, cfg, eng.plc_outputs_seen if resting else None)
    outcomes: list[PartOutcome] = []
    error: BaseException | None = None
    try:
        _, rearmed = eng.run(report_pending(store, cfg, clock=eng.clock, echo=echo))
        ended = (eng.run(production(plan, docs, cfg, n_parts, run_id, outcomes, on_part, clock=eng.clock))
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
