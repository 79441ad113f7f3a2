"""What every soak phase checks, from the PLC's side, and what they share: the fault kinds,
the parts' true lengths (benchmarks/soak.py, soaklib/kill.py, soaklib/station.py)."""
from __future__ import annotations

import collections

import numpy as np

from controller.sequencer.cycle import UNCONFIRMED
from controller.sequencer.result_codes import ResultCode as RC
from sim.sim_plc import verdict_violations

PLC_FAULTS = ("withdraw", "disconnect_before_ack", "disconnect_after_ack", "ack_loss", "slow_ack", "no_ack",
              "duplicate_trigger", "restart_reuse_ids")
# device faults, injected through the fakes' own hooks (tests/unit/test_cycle_fakes.py) as the
# drivers raise them (drivers/errors.py): kind -> (device, fault, the result code it must give)
DEVICE_FAULTS = {
    "robot_drop": ("robot", "drop", RC.FAULT_ROBOT_CONNECTION),
    "protective_stop": ("robot", "protective_stop", RC.FAULT_PROTECTIVE_STOP),
    "lens_error": ("lens", "error", RC.FAULT_LENS),
    "lens_timeout": ("lens", "timeout", RC.FAULT_LENS_TIMEOUT),
    "camera_timeout": ("camera", "timeout", RC.FAULT_CAMERA_TIMEOUT),
}
CALLS_PER_PART = {"robot": 2, "lens": 4, "camera": 2}     # the soak plan: 2 settings (moves, lens moves, captures)


def true_lengths(entities: dict, seed: int, part_id: int) -> dict[str, float]:
    """The part's true lengths ({entity: spec with nominal_mm, tolerance_mm}): drawn per
    (seed, part id), sd 0.6 tolerance -- about 10 % out of tolerance."""
    rng = np.random.default_rng([seed, part_id])
    return {n: e.nominal_mm + rng.normal(0.0, 0.6 * e.tolerance_mm) for n, e in entities.items()}


def device_fault_violations(fired: list[dict], results, rows: list[dict], fault_states: dict | None,
                            killed: frozenset = frozenset(), outage: frozenset = frozenset()) -> list[str]:
    """Fail safe for every device fault that fired: the part's row is finalised, rejected
    with the fault's result code (or REJECT_WITHDRAWN when the PLC withdrew the part, or
    ABORTED_RESTART if the station was killed before it finished the part: ``killed``
    inspection ids); the PLC latched no pass for that
    inspection (it was told the reject, or the part was withdrawn/timed out: its
    fail-safe default); the cell ended in the code's state (Held or Aborted;
    ``fault_states`` inspection id -> state, None: not checked). For an inspection during
    which the results server went away (``outage``), FAULT_STORE is also a right code (a
    store write of the part failed, and the part was rejected for it), and so is
    ABORTED_RESTART (its verdict could not be written: the row stayed in progress until the
    next run recovered it)."""
    by_id = {int(r["id"]): r for r in rows}
    by_iid = {iid: r for r in results for iid in [*r.taken, r.inspection_id] if iid}   # (a busy pulse
    #                                     shorter than a PLC scan is not seen: the latched id counts too)
    out = []
    for f in fired:
        kind, code = f["kind"], DEVICE_FAULTS[f["kind"]][2]
        row = by_id.get(f["iid"]) if f["iid"] is not None else None
        what = f"{kind} on part {f['part_id']} (inspection {f['iid']})"
        if row is None:
            out.append(f"{what}: no row for the inspection")
            continue
        # the fault's code; REJECT_WITHDRAWN if the PLC took the part away before its verdict
        # (the row's reason keeps the fault); ABORTED_RESTART if the station was killed first
        codes = ((int(code), int(RC.REJECT_WITHDRAWN)) + ((int(RC.ABORTED_RESTART),) if f["iid"] in killed else ())
                 + ((int(RC.FAULT_STORE), int(RC.ABORTED_RESTART)) if f["iid"] in outage else ()))
        if row["state"] != "done" or row["verdict"] != "reject" or row["result_code"] not in codes:
            out.append(f"{what}: row {row['state']} {row['verdict']} code {row['result_code']}, "
                       f"expected done reject {code.name}")
        plc = by_iid.get(f["iid"])
        if row["result_code"] == int(RC.REJECT_WITHDRAWN) and plc is None:
            continue                             # withdrawn: the PLC never took this inspection
        if plc is None or plc.verdict == "pass":
            out.append(f"{what}: the PLC booked {plc.verdict if plc else 'nothing'}")
        elif plc.latched and plc.result_code not in codes:
            out.append(f"{what}: the PLC latched code {plc.result_code}, expected {int(code)}")
        state = None if fault_states is None else fault_states.get(f["iid"])
        if fault_states is not None and state != code.fault_state:
            out.append(f"{what}: the cell ended {state}, expected {code.fault_state}")
    return out


def _row_text(row: dict | None) -> str:
    if row is None:
        return "no such row"
    return (f"row part {row['part_id']} {row['state']} {row['verdict']} {row['result_name']}: "
            f"{(row['reason'] or '')[:160]}")


def check_record(results, rows: list[dict]) -> dict:
    """The PLC-side checks shared by every soak phase: invariant violations, records lost
    (an inspection the station took -- busy with an inspection id -- without a finished
    row of that part), rows in progress, duplicates (a second final verdict for a part id
    whose row does not say why)."""
    by_id = {int(r["id"]): r for r in rows}
    lost = [(r.part_id, iid, _row_text(by_id.get(iid))) for r in results for iid in r.taken
            if iid not in by_id or by_id[iid]["part_id"] != str(r.part_id) or by_id[iid]["state"] != "done"]
    per_id: dict[str, list[dict]] = collections.defaultdict(list)
    for r in rows:
        per_id[r["part_id"]].append(r)
    duplicates = [r for rs in per_id.values() for r in rs[1:] if "repeated part id" not in (r["reason"] or "")]
    latched_pass = {r.inspection_id for r in results if r.latched and r.verdict == "pass"}
    # a row that says pass for an inspection whose pass the PLC never latched (its fail-safe
    # default rejected the part): the record says a rejected part passed (found by the kill
    # soak after a restart; a live run records an unacknowledged verdict as a reject)
    # -- unless the row itself says the PLC never confirmed it (told, then the station was
    # killed before the acknowledge: controller.sequencer.recovery._unconfirmed_pass); those are
    # counted apart, as declared
    not_latched = [r for r in rows if r["verdict"] == "pass" and int(r["id"]) not in latched_pass]
    declared = [int(r["id"]) for r in not_latched if not r["plc_acked"] and UNCONFIRMED in (r["reason"] or "")]
    unconfirmed = [int(r["id"]) for r in not_latched if int(r["id"]) not in declared]
    return dict(violations=verdict_violations(results, rows), records_lost=lost, pass_not_latched=unconfirmed,
                pass_unconfirmed_declared=declared,
                in_progress=sum(1 for r in rows if r["state"] != "done"), duplicates=len(duplicates),
                repeated_ids=sum(len(rs) - 1 for rs in per_id.values()),
                latched=sum(1 for r in results if r.latched), acknowledged=sum(1 for r in results if r.acknowledged),
                plc_outcomes=collections.Counter(r.verdict for r in results),
                row_codes=collections.Counter(r["result_name"] for r in rows),
                refused=sum(len(r.refused) for r in results), presentations=len(results), rows=len(rows))
