"""Production report from the results store.

:func:`build_report` reads parts and measurements (optionally since a time),
computes the figures and :func:`write_report` writes PNG plots, CSV and JSON.

Figures, per entity, from the *primary* measurement of each part: the first
look at the best planned setting (attempt 0). Not the final one: re-measuring
only undecided entities selects the finals, and their scatter would understate
the measurement error. Parts whose primary measurement failed are left out of
the statistics (they are in the yield and the CSV).
- yield and counts by result code;
- histogram against the tolerance, run chart in part order;
- type-1 gauge study (Cg, Cgk) for every part id measured at least
  ``type1_min`` times (the same part run repeatedly): Cg = 0.2 T / (6 s),
  Cgk = (0.1 T - |mean - ref|) / (3 s), T = 2 tol, ref the calibrated value of
  the master if given, else the nominal (said so in the output);
- Cp = (USL - LSL) / (6 s), Cpk = min(USL - mean, mean - LSL) / (3 s) over
  production (the other parts);
- planned vs observed error: in a type-1 group the scatter is the measurement
  error alone, what varies between cycles on one part (sigma_plan: the records'
  ``planned_repeat_sd_mm``, the decision split's move and per-capture parts, when they
  carry it, else the planned sd), so (n-1) s^2 / sigma_plan^2 ~ chi2(n-1); a two-sided p-value
  below ``alpha`` sets the drift flag. If a reference is given, the observed bias
  is compared with the planned mean (|z| > 3 flags). In production, a total
  scatter significantly *below* the planned error (lower chi2 tail) also flags:
  the plan overstates the error there;
- the false-accept and false-reject risks the decision rule implies
  (:func:`controller.decision.rule_risks`) for the tolerance, with the process
  spread estimated as sqrt(s_total^2 - sigma_plan^2) and the planned error as a
  Gaussian (planned mean, planned sd).
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from controller import decision
from controller.store import ResultsStore


def _sd(x: np.ndarray) -> float:
    return float(np.std(x, ddof=1)) if x.size >= 2 else math.nan


# The fewest values a capability figure stands on: Cp/Cpk, AIAG SPC manual (2nd ed., ch. III:
# 25 or more subgroups, about 100 readings); Cg/Cgk, VDA 5 (2011) sec. 5 / Bosch booklet 10
# type-1 study (at least 25 measurements of the master, 50 preferred). Below it the figure is
# printed with a warning: its confidence interval is too wide to certify anything.
MIN_N_CAPABILITY = 25
MIN_N_GAUGE = 25


def small_sample_warning(n: int, kind: str) -> str:
    """'' when ``n`` values are enough for a ``kind`` figure ('Cp/Cpk' or 'Cg/Cgk'), else why not."""
    need, source = ((MIN_N_GAUGE, "VDA 5 / Bosch booklet 10: >= 25 measurements") if kind == "Cg/Cgk"
                    else (MIN_N_CAPABILITY, "AIAG SPC: >= 25 subgroups"))
    if n >= need:
        return ""
    return f"n {n} < {need}: {kind} from too few values to certify anything ({source})"


def iso_time(t: float | None) -> str | None:
    """An epoch time as local ISO 8601 with its offset (2026-12-24T18:02:11+00:00)."""
    if t is None or not math.isfinite(float(t)):
        return None
    from datetime import datetime

    return datetime.fromtimestamp(float(t)).astimezone().isoformat(timespec="seconds")


def gauge_type1(values, tolerance_mm: float, reference_mm: float) -> dict:
    """Cg/Cgk of a type-1 study (VDA 5 / Bosch booklet 10 form, 20 % of T)."""
    x = np.asarray(values, dtype=float)
    s = _sd(x)
    t_width = 2 * tolerance_mm
    mean = float(np.mean(x)) if x.size else math.nan
    warning = small_sample_warning(int(x.size), "Cg/Cgk")
    if not (s > 0):
        return dict(n=int(x.size), mean=mean, sd=s, cg=math.nan, cgk=math.nan, warning=warning)
    return dict(n=int(x.size), mean=mean, sd=s, cg=0.2 * t_width / (6 * s),
                cgk=(0.1 * t_width - abs(mean - reference_mm)) / (3 * s), warning=warning)


def process_capability(values, lsl: float, usl: float) -> dict:
    x = np.asarray(values, dtype=float)
    s = _sd(x)
    mean = float(np.mean(x)) if x.size else math.nan
    warning = small_sample_warning(int(x.size), "Cp/Cpk")
    if not (s > 0):
        return dict(n=int(x.size), mean=mean, sd=s, cp=math.nan, cpk=math.nan, warning=warning)
    return dict(n=int(x.size), mean=mean, sd=s, cp=(usl - lsl) / (6 * s),
                cpk=min(usl - mean, mean - lsl) / (3 * s), warning=warning)


def scatter_vs_planned(values, planned_sd: float, alpha: float, two_sided: bool = True) -> dict:
    """chi2 test of the observed variance against the planned error variance."""
    x = np.asarray(values, dtype=float)
    n = x.size
    if n < 3 or not (planned_sd > 0):
        return dict(n=int(n), observed_sd=_sd(x), planned_sd=planned_sd, ratio=math.nan,
                    p_value=math.nan, flag=False)
    s = _sd(x)
    stat = (n - 1) * s ** 2 / planned_sd ** 2
    lower = stats.chi2.cdf(stat, n - 1)
    p = 2 * min(lower, 1 - lower) if two_sided else lower
    return dict(n=int(n), observed_sd=s, planned_sd=planned_sd, ratio=s / planned_sd,
                p_value=float(min(p, 1.0)), flag=bool(p < alpha))


@dataclass
class Report:
    summary: dict
    parts: list[dict]
    measurements: list[dict]
    finals: dict[str, list[dict]]     # entity -> primary measurement rows, part order


def build_report(store: ResultsStore, since: float | None = None, *, type1_min: int = 10,
                 references: dict[str, float] | None = None, alpha: float = 0.01,
                 max_remeasure: int = 2, cell: str | None = None, run_id: str | None = None) -> Report:
    """``cell``: that cell's parts only (default: every cell of the store); ``run_id``: that
    run's parts only. A type-1 group is one part id of one cell (two cells' part ids are not
    the same part)."""
    references = references or {}
    parts = store.parts(since, cell=cell)
    ms = store.measurements(since, cell=cell)
    if run_id is not None:
        parts = [p for p in parts if p.get("run_id") == run_id]
        in_run = {p["id"] for p in parts}
        ms = [m for m in ms if m["part_row"] in in_run]
    n = len(parts)
    n_pass = sum(1 for p in parts if p["verdict"] == "pass")
    by_code: dict[str, int] = {}
    for p in parts:
        key = p["result_name"] or "IN_PROGRESS"
        by_code[key] = by_code.get(key, 0) + 1
    by_cell: dict[str, int] = {}
    for p in parts:
        by_cell[p.get("cell", "")] = by_cell.get(p.get("cell", ""), 0) + 1
    several = len(by_cell) > 1

    def group(p: dict) -> str:                # the type-1 group of a part row: its id in its cell
        return f"{p.get('cell', '')}:{p['part_id']}" if several else str(p["part_id"])

    id_count: dict[str, int] = {}
    for p in parts:
        id_count[group(p)] = id_count.get(group(p), 0) + 1
    part_of = {p["id"]: p for p in parts}
    finals = _primary_records(ms)
    modes = _remeasure_modes(ms)
    entities: dict[str, Any] = {}
    for name, rows in finals.items():
        type1_of = {r["id"]: group(part_of[r["part_row"]]) for r in rows
                    if id_count[group(part_of[r["part_row"]])] >= type1_min}
        entities[name] = _entity_figures(rows, type1_of, references.get(name), alpha, max_remeasure)
        entities[name]["remeasure_modes"] = modes.get(name, {})
    summary = dict(n_parts=n, n_pass=n_pass, yield_=(n_pass / n if n else math.nan),
                   by_result_code=by_code, since=iso_time(since), cell=cell, run_id=run_id, by_cell=by_cell,
                   runs=sorted({str(p.get("run_id")) for p in parts}),
                   first_start=iso_time(parts[0]["started_at"]) if parts else None,
                   last_start=iso_time(parts[-1]["started_at"]) if parts else None,
                   type1_min=type1_min, alpha=alpha, max_remeasure_assumed=max_remeasure,
                   entities=entities)
    return Report(summary, parts, ms, finals)


def _primary_records(ms) -> dict[str, list[dict]]:
    """entity -> each part's primary measurement (the first record of the part and entity,
    the best setting's, attempt 0, ok), in measurement order."""
    finals: dict[str, list[dict]] = {}
    seen: set[tuple[int, str]] = set()
    for m in ms:                      # ordered by id: the first record is the best setting's
        key = (m["part_row"], m["entity"])
        if key in seen:
            continue
        seen.add(key)
        if m["attempt"] == 0 and m["ok"] and m["length_mm"] is not None:
            finals.setdefault(m["entity"], []).append(m)
    return finals


def _remeasure_modes(ms) -> dict[str, dict[str, int]]:
    """entity -> re-measure mode -> looks (the cycle rule's notes on repeated looks)."""
    modes: dict[str, dict[str, int]] = {}
    for m in ms:
        note = (m.get("quality") or {}).get("remeasure") if isinstance(m.get("quality"), dict) else None
        if note:                                   # a repeated look at a setting (cycle rule)
            modes.setdefault(m["entity"], {}).setdefault(note["mode"], 0)
            modes[m["entity"]][note["mode"]] += 1
    return modes


def _entity_figures(rows, type1_of: dict, ref, alpha: float, max_remeasure: int) -> dict:
    """One entity's figures from its primary records: type-1 groups (``type1_of``: record id ->
    part id, for the part ids measured often enough), production capability, planned vs
    observed, the rule's risks, the drift flag."""
    nominal, tol = rows[-1]["nominal_mm"], rows[-1]["tolerance_mm"]
    lsl, usl = nominal - tol, nominal + tol
    x = np.array([r["length_mm"] for r in rows])
    planned_sd = float(np.sqrt(np.mean([(r["planned_sd_mm"] or 0.0) ** 2 for r in rows])))
    planned_mean = float(np.mean([r["planned_mean_mm"] or 0.0 for r in rows]))
    groups: dict[str, list[float]] = {}
    prod: list[float] = []
    for r in rows:
        if r["id"] in type1_of:
            groups.setdefault(type1_of[r["id"]], []).append(r["length_mm"])
        else:
            prod.append(r["length_mm"])
    type1 = {pid: _type1_group(vals, nominal, tol, ref, planned_mean, planned_sd, alpha,
                               repeat_sd=_repeat_sd(rows, type1_of, pid, planned_sd)) for pid, vals in groups.items()}
    prod_x = np.array(prod)
    cap = process_capability(prod_x, lsl, usl)
    prod_vs = scatter_vs_planned(prod_x, planned_sd, alpha, two_sided=False)
    risks = None
    if prod_x.size >= 3 and planned_sd > 0:
        process_sd = math.sqrt(max(cap["sd"] ** 2 - planned_sd ** 2, (planned_sd * 1e-3) ** 2))
        try:
            rr = decision.rule_risks(nominal, tol, rows[-1]["threshold"],
                                     decision.Gaussian(cap["mean"], process_sd),
                                     decision.Gaussian(planned_mean, planned_sd),
                                     max_remeasure=max_remeasure)
            risks = rr.as_dict() | {"process_mean_mm": cap["mean"], "process_sd_mm": process_sd}
        except ValueError as e:
            risks = {"error": str(e)}
    drift = any(g["vs_planned"]["flag"] or g.get("bias_flag", False) for g in type1.values()) \
        or prod_vs["flag"]
    return dict(
        nominal_mm=nominal, tolerance_mm=tol, lsl_mm=lsl, usl_mm=usl, threshold=rows[-1]["threshold"],
        n=int(x.size), mean_mm=float(x.mean()), sd_mm=_sd(x),
        n_out_of_tolerance_measured=int(np.sum((x < lsl) | (x > usl))),
        planned_mean_mm=planned_mean, planned_sd_mm=planned_sd,
        type1=type1, production=cap, production_vs_planned=prod_vs, drift_flag=bool(drift),
        risks=risks)


def _repeat_sd(rows, type1_of: dict, pid, planned_sd: float) -> float:
    """The planned sd a type-1 group's scatter is tested against: what varies between cycles
    on one part (the decision split's move and per-capture parts, the records'
    ``quality.planned_repeat_sd_mm``, RMS over the group); the planned sd when the records do
    not say (the part's own form and the pose's systematic error are one bias for a master)."""
    grp = [r for r in rows if type1_of.get(r["id"]) == pid]
    v = [r["quality"].get("planned_repeat_sd_mm") if isinstance(r.get("quality"), dict) else None for r in grp]
    if grp and all(isinstance(x, (int, float)) and math.isfinite(x) and x > 0 for x in v):
        return float(np.sqrt(np.mean(np.square(np.asarray(v, float)))))
    return planned_sd


def _type1_group(vals, nominal, tol, ref, planned_mean, planned_sd, alpha, repeat_sd=None) -> dict:
    """A type-1 group (one part id measured repeatedly): Cg/Cgk against the reference (the
    nominal, said so, if none), its scatter against the planned sd, its bias against the
    planned mean when a reference is given (|z| > 3 flags)."""
    g = gauge_type1(vals, tol, nominal if ref is None else ref)
    g["reference_mm"] = nominal if ref is None else ref
    g["reference_is_nominal"] = ref is None
    g["vs_planned"] = scatter_vs_planned(vals, planned_sd if repeat_sd is None else repeat_sd, alpha)
    if ref is not None and planned_sd > 0:
        z = (np.mean(vals) - ref - planned_mean) / (planned_sd / math.sqrt(len(vals)))
        g["bias_mm"] = float(np.mean(vals) - ref)
        g["bias_z"] = float(z)
        g["bias_flag"] = bool(abs(z) > 3)
    return g


def _json_clean(o):
    if isinstance(o, dict):
        return {str(k).rstrip("_"): _json_clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_json_clean(v) for v in o]
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def write_report(rep: Report, out_dir: str | Path) -> list[Path]:
    """summary.json, parts.csv, measurements.csv (times in ISO 8601), the PNG plots
    (controller/report_figures.py) and the one document to hand over, report.html (the
    figures embedded) and report.pdf (controller/report_doc.py); returns the paths."""
    from controller.report_doc import write_html, write_pdf
    from controller.report_figures import figures, save_png

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    p = out / "summary.json"
    p.write_text(json.dumps(_json_clean(rep.summary), indent=2, sort_keys=True))
    written.append(p)
    for name, rows in (("parts.csv", rep.parts), ("measurements.csv", rep.measurements)):
        p = out / name
        with open(p, "w", newline="") as fh:
            if rows:
                keys = list(rows[0])
                w = csv.DictWriter(fh, fieldnames=keys)
                w.writeheader()
                for r in rows:
                    w.writerow({k: _csv_value(k, v) for k, v in r.items()})
        written.append(p)
    for fname, _title, fig in figures(rep):
        written.append(save_png(fig, out / fname))
    written += [write_html(rep, out / "report.html"), write_pdf(rep, out / "report.pdf")]
    return written


def _csv_value(key: str, v):
    if isinstance(v, dict):
        return json.dumps(v)
    if key.endswith("_at") and isinstance(v, (int, float)):
        return iso_time(v)
    return v


def _txt(v, digits: int) -> str:
    """A figure of the text summary; n/a where it does not exist (an sd, Cp or Cpk of one value)."""
    return f"{v:.{digits}f}" if isinstance(v, (int, float)) and math.isfinite(v) else "n/a"


def format_summary(rep: Report) -> str:
    s = rep.summary
    if not s["n_parts"]:
        return "no parts in the selection"
    lines = [f"parts {s['n_parts']}, pass {s['n_pass']}, yield {100 * s['yield_']:.1f} %"
             + (f" (cell {s['cell']})" if s.get("cell") else "") + (f" (run {s['run_id']})" if s.get("run_id") else ""),
             f"from {s['first_start']} to {s['last_start']}",
             "by result code: " + ", ".join(f"{k} {v}" for k, v in sorted(s["by_result_code"].items()))]
    if len(s.get("by_cell", {})) > 1:
        lines.append("by cell: " + ", ".join(f"{k or '(none)'} {v}" for k, v in sorted(s["by_cell"].items())))
    for name, e in s["entities"].items():
        c = e["production"]
        lines.append(f"{name}: n {e['n']}, mean {_txt(e['mean_mm'], 4)} mm, sd {_txt(e['sd_mm'], 4)} mm, "
                     f"Cp {_txt(c['cp'], 2)}, Cpk {_txt(c['cpk'], 2)} (n {c['n']}), planned error sd "
                     f"{e['planned_sd_mm']:.4f} mm" + ("  DRIFT FLAG" if e["drift_flag"] else ""))
        if c.get("warning"):
            lines.append(f"  warning: Cp/Cpk: {c['warning']}")
        for pid, g in e["type1"].items():
            ref = "nominal" if g["reference_is_nominal"] else f"{g['reference_mm']:g} mm"
            lines.append(f"  type-1 part {pid}: n {g['n']}, Cg {_txt(g['cg'], 2)}, Cgk {_txt(g['cgk'], 2)} "
                         f"(reference {ref}), observed/planned sd {_txt(g['vs_planned']['ratio'], 2)}"
                         + (f"  warning: {g['warning']}" if g.get("warning") else ""))
        if e.get("remeasure_modes"):
            lines.append("  re-measure looks: " + ", ".join(f"{k} {v}" for k, v in sorted(e["remeasure_modes"].items())))
        r = e["risks"]
        if r and "false_accept" in r:
            lines.append(f"  rule risks: false accept {r['false_accept']:.2e}, false reject "
                         f"{r['false_reject']:.2e} per part (process sd {r['process_sd_mm']:.4f} mm)")
    return "\n".join(lines)
