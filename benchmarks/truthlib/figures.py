"""A truth run's figures as printed (benchmarks/truth_run.py): the text report and the issue-13 JSON keys."""
from __future__ import annotations

import math

from truthlib.risks import CONFIDENCE


def format_figures(f: dict) -> str:
    r = f["risks"]
    lines = [
        f"parts: {f['parts']} of {f['asked']} asked (ended: {f['ended_by']}, exit code {f['exit_code']})",
        f"verdicts: {f['verdicts']}; result codes: {f['result_codes']}",
        f"truth: {f['parts'] - f['true_nonconforming']} conforming, {f['true_nonconforming']} nonconforming "
        f"(true size s * CAD, s ~ N(1, {f['scale_sd']:g}){', plus per-entity deviations of the recipe process sd' if f.get('entity_spread') else ''})",
        f"agreement with the truth: {f['agree']}/{f['parts']}",
        f"false accepts: {f['false_accepts']} {f['false_accept_ids'] or ''}",
        f"false rejects: {f['false_reject_count']} {f['false_reject_ids'] or ''}",
        f"rejected as undecided (after re-measuring): {f['undecided_rejected']}; parts with a re-measure: "
        f"{f['parts_remeasured']}; failed measurements: {f['failed_measurements']}",
        "measured - true length per entity (all ok records):",
    ]
    for name, e in f["measurement_error"].items():
        lines.append(f"  {name}: n {e['n']}, mean {e['mean_mm']:+.4f} mm, sd {e['sd_mm']:.4f} mm "
                     f"(planned sd {e['planned_sd_mm']:.4f}; before the shared-corner correction {e['raw_sd_mm']:.4f}), "
                     f"max |err|/planned sd {e['max_abs_z']:.2f}"
                     + (f"; {e['uncorrected']} not corrected (not decided) left out" if e.get("uncorrected") else "")
                     + (f"; {e['imprecise']} imprecise (not decided, re-measured) left out" if e.get("imprecise") else ""))
    for name, c in (f.get("consistency") or {}).items():
        lin = f", linearity slope {c['linearity_slope']:+.4f}" if c["linearity_slope"] is not None else ""
        lines.append(f"  {name} against its certificate (setting {c['setting']}, n {c['certified_n']}{lin}): "
                     f"observed/certified sd {c['ratio']:.2f}, F test p {c['ratio_p']:.3f}")
    lines.append("rule's implied risks (known prior s ~ N(1, scale_sd), plan's error), per entity:")
    for name, x in r["per_entity"].items():
        lines.append(f"  {name}: P(conf) {x.p_conforming:.4f}, false accept {x.false_accept:.2e}, "
                     f"false reject {x.false_reject:.2e}, P(undecided first) {x.p_undecided_first:.3f}")
    lines.append(f"per part (union bound): false accept <= {r['false_accept']:.2e}, "
                 f"false reject <= {r['false_reject']:.2e}")
    x = f["part_risks"]
    lines.append(f"per part (common scale, exact): P(conforming) {x['p_conforming']:.4f}, P(accept) "
                 f"{x['p_accept']:.4f}, false accept {x['false_accept']:.2e}, false reject {x['false_reject']:.3f}")
    lines.append("  cross-check, marginal false accept per entity vs rule_risks: " + ", ".join(
        f"{k} {v:.2e}/{r['per_entity'][k].false_accept:.2e}" for k, v in x["marginal_false_accept"].items()))
    lines.append("report's drift flag per entity: " + ", ".join(
        f"{k} {'ON' if d['flag'] else 'off'}" + "".join(f" (type-1 {p}: n {g['n']}, sd/planned {g['ratio']:.2f}, "
                                                         f"p {g['p']:.3g})" for p, g in d["type1"].items())
        for k, d in f["drift"].items()))
    rr = {k: v for k, v in f["report_risks"].items() if isinstance(v, dict) and "false_accept" in v}
    if rr:
        lines.append("report's estimate from the db alone (controller.report): false accept per entity "
                     + ", ".join(f"{k} {v['false_accept']:.1e}" for k, v in rr.items())
                     + f"; sum {sum(v['false_accept'] for v in rr.values()):.2e}")
    for key, what in (("binomial_fa", "false accepts"), ("binomial_fr", "false rejects"),
                      ("binomial_fa_union", "false accepts against the union bound")):
        b = f[key]
        lines.append(f"binomial check of {what} at {CONFIDENCE:.0%}: observed {b['observed']}, expected "
                     f"{b['expected']:.3f}, limit {b['limit']} -> "
                     f"{'consistent' if b['consistent'] else 'NOT consistent'} (P(X >= obs) {b['p_value']:.3g})")
    lines += [
        f"db rows: {f['db_rows']} for {f['parts']} parts ({f['db_distinct_ids']} distinct ids, duplicates "
        f"{f['db_duplicate_ids'] or 'none'}, not done {f['db_not_done'] or 'none'})",
        f"db vs sim PLC record: {f['plc_results']} PLC results, mismatches {f['db_vs_plc_mismatch'] or 'none'}; "
        f"outcomes vs db mismatches {f['outcome_vs_db_mismatch'] or 'none'}",
        f"wall time {f['wall_s']:.1f} s, {f['s_per_part']:.2f} s/part (cycle median {f['cycle_median_ms']:.0f} ms, "
        f"max {f['cycle_max_ms']:.0f} ms); plan {f['plan_s']:.1f} s ({f['plan']})",
    ]
    return "\n".join(lines)


def json_figures(f: dict) -> dict:
    """The issue-13 keys: counts of the run and the rule's predictions. predicted_false_rejects
    = parts x the exact per-part false-reject risk (common scale); binomial_p_false_rejects =
    two-sided binomial p-value of the observed count at that risk; per_entity planned_sd_mm
    = RMS of the stored rows' decision sd (certified when the plan is), observed_sd_mm = sd
    of measured - true over every ok record (but the ones not corrected and not decided, a
    neighbour out of the correction's range, and the imprecise ones the rule's guard re-measures,
    counted in imprecise_left_out); with a certificate, ratio = observed / certified
    sd, ratio_p its two-sided F test, certified_n, linearity_slope (truthlib.consistency)."""
    def clean(v):
        return v if not isinstance(v, float) or math.isfinite(v) else None
    return {
        "parts": f["parts"], "conforming": f["parts"] - f["true_nonconforming"],
        "false_accepts": f["false_accepts"], "false_rejects": f["false_reject_count"],
        "predicted_false_rejects": f["binomial_fr"]["expected"],
        "predicted_false_accepts": f["binomial_fa"]["expected"],
        "binomial_p_false_rejects": f["binomial_fr"]["p_two_sided"],
        "binomial_p_false_accepts": f["binomial_fa"]["p_two_sided"],
        "certified": f["certified"], "scale_sd": f["scale_sd"], "ended_by": f["ended_by"],
        "result_codes": f["result_codes"], "remeasure_modes": f["remeasure_modes"],
        "per_entity": {k: {"planned_sd_mm": clean(e["planned_sd_mm"]), "observed_sd_mm": clean(e["sd_mm"]),
                           "observed_raw_sd_mm": clean(e["raw_sd_mm"]),
                           "mean_error_mm": clean(e["mean_mm"]), "n": e["n"],
                           "imprecise_left_out": e.get("imprecise", 0),
                           **{kk: clean(vv) for kk, vv in (f.get("consistency") or {}).get(k, {}).items()
                              if kk in ("ratio", "ratio_p", "certified_n", "linearity_slope")}}
                       for k, e in f["measurement_error"].items()},
        "drift_flag": any(d["flag"] for d in f["drift"].values()),
        "drift": {k: {"flag": d["flag"], "type1": {p: {kk: clean(vv) for kk, vv in g.items()} for p, g in d["type1"].items()}}
                  for k, d in f["drift"].items()},
        "wall_s": f["wall_s"], "plan": f["plan"],
    }
