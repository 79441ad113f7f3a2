"""A truth run's records (benchmarks/truth_run.py): the verdicts against the truth, the results
database against the truth and against what the simulated PLC recorded."""
from __future__ import annotations

import json
import math
import sqlite3
from collections import Counter
from pathlib import Path

import numpy as np


def _verdicts_vs_truth(outcomes: list, supply) -> dict:
    """Each part's verdict against its true conformance: agreement, false accepts and
    rejects (with the part ids), result codes, parts rejected as undecided."""
    fa = fr = agree = n_nonconf = 0
    fa_ids, fr_ids = [], []
    for o in outcomes:
        truth = all(supply.conforms(int(o.part_id)).values())
        passed = o.verdict == "pass"
        n_nonconf += not truth
        agree += truth == passed
        if passed and not truth:
            fa += 1
            fa_ids.append(o.part_id)
        if truth and not passed:
            fr += 1
            fr_ids.append(o.part_id)
    codes = Counter(o.code.name for o in outcomes)
    undecided = sum(1 for o in outcomes if o.code.name == "REJECT_UNDECIDED")
    return dict(result_codes=dict(codes), true_nonconforming=n_nonconf, agree=agree, false_accepts=fa,
                false_reject_count=fr, false_accept_ids=fa_ids, false_reject_ids=fr_ids,
                undecided_rejected=undecided)


def _database_figures(db: Path, supply, cellobj, outcomes: list) -> dict:
    """The results database: its rows and measurements, the measured lengths' errors against
    the truth per entity, and the rows against what the simulated PLC recorded and against
    the run's outcomes."""
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    rows = [dict(r) for r in con.execute("SELECT * FROM parts ORDER BY id")]
    meas = [dict(r) for r in con.execute(
        "SELECT p.part_id, m.* FROM measurements m JOIN parts p ON p.id = m.part_row ORDER BY m.id")]
    con.close()
    ids = Counter(r["part_id"] for r in rows)
    remeasured = len({m["part_row"] for m in meas if m["attempt"] > 0})
    errs: dict[str, list[tuple[float, float, float]]] = {}
    settings: dict[str, Counter] = {}
    uncorrected: Counter = Counter()
    imprecise: Counter = Counter()
    failed_meas = 0
    for m in meas:
        if not m["ok"] or m["length_mm"] is None:
            failed_meas += 1
            continue
        if (m["reason"] or "").startswith("imprecise reading"):
            imprecise[m["entity"]] += 1     # the rule's guard (controller.decision.imprecise_reading): not
            continue                        # decided, re-measured; the certificate claims nothing for it
        true = supply.true_lengths(int(m["part_id"]))[m["entity"]]
        corner = (json.loads(m["quality"]) if m["quality"] else {}).get("corner_correction") or {}
        if "correction_mm" in corner and corner["correction_mm"] is None:
            uncorrected[m["entity"]] += 1   # not corrected, not decided (a neighbour missing or out of range):
            continue                        # its length is the raw one, no reading the certificate covers
        settings.setdefault(m["entity"], Counter())[int(m["setting_index"])] += 1
        raw = corner.get("raw_mm", m["length_mm"])      # the shared-corner correction's input, if any
        errs.setdefault(m["entity"], []).append((m["length_mm"] - true, m["planned_sd_mm"] or math.nan,
                                                 (raw if raw is not None else math.nan) - true))
    err_stats = {}
    for name, v in sorted(errs.items()):
        e, r = np.array([x[0] for x in v]), np.array([x[2] for x in v])
        sd_plan = float(np.sqrt(np.nanmean(np.array([x[1] for x in v]) ** 2)))
        err_stats[name] = dict(n=int(e.size), mean_mm=float(e.mean()),
                               sd_mm=float(e.std(ddof=1)) if e.size > 1 else math.nan,
                               raw_sd_mm=float(np.nanstd(r, ddof=1)) if e.size > 1 else math.nan,
                               planned_sd_mm=sd_plan, max_abs_z=float(np.max(np.abs(e)) / sd_plan),
                               setting=settings[name].most_common(1)[0][0], uncorrected=uncorrected[name],
                               imprecise=imprecise[name])
    # paired by the inspection id (the row id): a type-1 run presents one part id every time
    results = cellobj.plc.feeder.results
    plc = {int(r.inspection_id): r for r in results if r.inspection_id is not None}
    db_vs_plc_mismatch = []
    for r in rows:
        t = plc.get(int(r["id"]))
        want = "pass" if r["verdict"] == "pass" else "fail"
        ok = (t is not None and int(t.part_id) == int(r["part_id"]) and t.verdict == want and t.result_code == r["result_code"]
              and r["plc_verdict"] == r["verdict"] and r["plc_result_code"] == r["result_code"]
              and str(r["plc_part_id"]) == str(r["part_id"]) and r["plc_acked"] == 1 and t.acknowledged)
        if not ok:
            db_vs_plc_mismatch.append(r["part_id"])
    outcome_vs_db = [o.part_id for o, r in zip(outcomes, rows)
                     if (o.part_id, o.verdict, int(o.code)) != (r["part_id"], r["verdict"], r["result_code"])]
    return dict(rows=rows, meas=meas, ids=ids, parts_remeasured=remeasured, failed_measurements=failed_meas,
                measurement_error=err_stats, plc_results=len(results), db_vs_plc_mismatch=db_vs_plc_mismatch,
                outcome_vs_db_mismatch=outcome_vs_db)
