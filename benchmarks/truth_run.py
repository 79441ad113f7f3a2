"""The truth run: ``viper run`` on the simulated cell with the REAL renderer and
measurement, N parts of known true size, every verdict checked against the truth.

    python benchmarks/truth_run.py [--parts 200] [--recipe config/recipes/stepped_block.yaml]
                                   [--out results/truth_run] [--replan] [--seed S]
                                   [--study N] [--json]

``--study N`` certifies the cached plan first (``viper study --repeats N`` on the same
cell, into ``<out>/plan_certified.yaml``, reused while it certifies the current plan) and
runs the certified plan. ``--json`` prints the issue-13 keys (``json_figures``) on stdout
and the full figures on stderr.

The run goes through ``controller.cli.run.run`` itself (the command's own argument
parser, cell wiring, heartbeat, store and truth report); two of its helpers are
wrapped for the duration of the call only to *observe* what they build: the
simulated part supply (true size per part id) and the run summary. Nothing is
replaced. The plan is computed once into ``<out>/plan.yaml`` and reused (``--replan``
recomputes it); the results database is fresh on every run.

Printed: parts, verdict and result-code counts, agreement with the truth, false
accepts, false rejects, parts rejected as undecided, the measured error against the
truth per entity, the rule's implied risks (controller.decision.rule_risks with the
known prior of the simulated parts and the plan's error distribution; and what
controller.report estimates from the database alone), the binomial check of the
false accepts (and rejects) at 99 %, database rows vs parts, database vs what the
simulated PLC recorded, wall time and time per part.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sqlite3
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
RECIPE = ROOT / "config" / "recipes" / "stepped_block.yaml"
CELL = ROOT / "config" / "cells" / "sim.yaml"
CONFIDENCE = 0.99


@contextlib.contextmanager
def _observe_run():
    """Wrap cmd_run's sim wiring and truth report to keep what they are given/build."""
    from controller import run_setup
    from controller.cli import run as cmd_run

    seen: dict = {}
    wire, report = run_setup.wire_sim_cell, cmd_run._truth_report

    def wire_and_keep(cell, cell_cfg, recipe, calibration, seed, *args):
        supply = wire(cell, cell_cfg, recipe, calibration, seed, *args)
        seen.update(cell=cell, supply=supply, seed=seed)
        return supply

    def report_and_keep(summary, supply):
        seen["summary"] = summary
        return report(summary, supply)

    # the sim wiring viper run and viper hmi share (controller/run_setup.py build_run_cell)
    run_setup.wire_sim_cell, cmd_run._truth_report = wire_and_keep, report_and_keep
    try:
        yield seen
    finally:
        run_setup.wire_sim_cell, cmd_run._truth_report = wire, report


def cached_plan(recipe_path: Path, cell_path: Path, out: Path, *, seed: int | None = None,
                replan: bool = False) -> Path:
    """``<out>/plan.yaml``: planned once (as ``viper run`` plans), reused while its recipe
    digest matches the recipe's."""
    from controller.cli import run as cmd_run
    from controller.plan_model import Plan
    from controller.recipe import load_recipe

    recipe = load_recipe(recipe_path)
    path = out / "plan.yaml"
    if path.is_file() and not replan:
        try:
            if Plan.load(path).recipe_digest == recipe.digest:
                return path
        except Exception:            # unreadable or stale cache: plan again
            pass
    ns = argparse.Namespace(plan=None, cell=str(cell_path), db=str(out / "viper.db"),
                            optimizer="default", seed=seed)
    _, src = cmd_run._plan_now(ns, recipe)
    return Path(src)


def part_risks(plan, supply, max_remeasure: int) -> dict:
    """The rule's risks per entity (decision.correlated_rule_risks: repeated looks share
    their error as the split of the entity's best setting says, certified or planned; all
    shared without a split) with the simulated parts' known prior: true length = s * (CAD
    length), s ~ N(1, scale_sd); error = the decision's distribution at the entity's best
    setting (the one measured first). A re-measure the rule takes at the next setting is
    scored as a look at the best one (for an all-shared split: no gain, so the predicted
    false rejects are an upper estimate). Per part, the
    union bound over the entities: P(part falsely accepted) <= sum of the entities'
    false-accept risks (a part is falsely accepted only if some nonconforming entity
    was accepted), likewise for false rejects."""
    from controller import decision as dc

    per = {}
    for name, spec in plan.entities.items():
        a, b, _, _ = supply.entities[name]
        cad = float(np.linalg.norm(np.subtract(b, a)))
        prior = dc.Gaussian(cad, float(np.hypot(cad * supply.scale_sd, (supply.entity_sd or {}).get(name, 0.0))))
        se = plan.candidates(name)[0].entities[name]
        per[name] = dc.correlated_rule_risks(spec.nominal_mm, spec.tolerance_mm, spec.threshold, prior,
                                             se.decision_split, max_remeasure=max_remeasure,
                                             single=se.decision_error.distribution)
    return dict(per_entity=per,
                false_accept=min(1.0, sum(r.false_accept for r in per.values())),
                false_reject=min(1.0, sum(r.false_reject for r in per.values())))


def part_risks_exact(plan, supply, max_remeasure: int, n_scale: int = 4001, n_error: int = 2000) -> dict:
    """The part-level risks without the union bound. The simulated part's entities share
    one scale s ~ N(1, scale_sd), so they are not independent; given s every true length
    is fixed and (assumption) the measurement errors of different entities are independent;
    an entity's repeated looks share their error as its split says. Per entity k and scale
    s: P_k(accepted | s) = decision.accept_given_true(s L_k) (the rule with correlated
    looks); the part is accepted with prod_k of that and conforms when every T_k = s L_k is
    within tolerance.
    false accept = E[P(acc | s); s nonconforming], false reject = E[1 - P(acc | s); s conforming].
    Also returns each entity's marginal false accept, an independent check of
    decision.rule_risks (different grid and summation). Grids: s over +-7 sd in
    ``n_scale`` cells plus, as extra cell edges, every entity's tolerance limits
    (s = (nominal +- tol) / L), so no cell straddles a limit (without them the marginal
    was 4.6 % low at scale sd 0.004 on 2001 cells); the error between its 1e-9 quantiles
    in ``n_error`` cells. Shapes: (S,) scale cells, (S, E) measured lengths per entity."""
    from controller import decision as dc

    if supply.scale_sd == 0:
        # no common scale: the entities' true lengths are independent (per-entity process
        # spread), so the part's risks are products of the entities' (decision.rule_risks)
        per = part_risks(plan, supply, max_remeasure)["per_entity"]
        pc = float(np.prod([r.p_conforming for r in per.values()]))
        keep = float(np.prod([1.0 - r.false_reject_given_conforming for r in per.values()]))
        pa = float(np.prod([r.p_accept for r in per.values()]))
        acc_conf = float(np.prod([(1.0 - r.false_reject_given_conforming) * r.p_conforming for r in per.values()]))
        return dict(false_accept=max(pa - acc_conf, 0.0), false_reject=pc * (1.0 - keep), p_conforming=pc,
                    p_accept=pa, marginal_false_accept={n: r.false_accept for n, r in per.items()})
    cad = {}
    breaks = []
    for name, spec in plan.entities.items():
        a_, b_, _, _ = supply.entities[name]
        cad[name] = float(np.linalg.norm(np.subtract(b_, a_)))
        for lim in (spec.nominal_mm - spec.tolerance_mm, spec.nominal_mm + spec.tolerance_mm):
            breaks.append((lim / cad[name] - 1.0) / supply.scale_sd)
    z_edges = np.linspace(-7.0, 7.0, n_scale + 1)
    z_edges = np.union1d(z_edges, [z for z in breaks if -7.0 < z < 7.0])
    w = np.diff(stats.norm.cdf(z_edges))                          # (S,)
    s = 1.0 + supply.scale_sd * (z_edges[:-1] + z_edges[1:]) / 2  # (S,)
    p_acc = np.ones_like(s)
    conf = np.ones(s.shape, bool)
    marginal = {}
    for name, spec in plan.entities.items():
        T = s * cad[name]                                         # (S,)
        se = plan.candidates(name)[0].entities[name]
        pa = dc.accept_given_true(T, spec.nominal_mm, spec.tolerance_mm, spec.threshold, se.decision_split,
                                  max_remeasure, single=se.decision_error.distribution)
        ck = np.abs(T - spec.nominal_mm) <= spec.tolerance_mm
        marginal[name] = float(np.sum(w[~ck] * pa[~ck]))
        p_acc = p_acc * pa
        conf &= ck
    return dict(false_accept=float(np.sum(w[~conf] * p_acc[~conf])),
                false_reject=float(np.sum(w[conf] * (1.0 - p_acc[conf]))),
                p_conforming=float(np.sum(w[conf])), p_accept=float(np.sum(w * p_acc)),
                marginal_false_accept=marginal)


def binomial_check(observed: int, n: int, p: float, confidence: float = CONFIDENCE) -> dict:
    """Is ``observed`` events in ``n`` consistent with probability ``p`` at ``confidence``:
    observed <= the binomial's ``confidence`` quantile; also P(X >= observed) and the
    two-sided p-value 2 min(P(X <= observed), P(X >= observed)) (capped at 1)."""
    limit = int(stats.binom.ppf(confidence, n, p))
    p_value = float(stats.binom.sf(observed - 1, n, p)) if observed > 0 else 1.0
    two = min(1.0, 2 * min(float(stats.binom.cdf(observed, n, p)), p_value))
    return dict(observed=observed, n=n, p=p, expected=n * p, limit=limit, p_value=p_value,
                p_two_sided=two, consistent=observed <= limit)


def certified_plan(recipe_path: Path, cell_path: Path, plan_path: Path, repeats: int, *,
                   seed: int | None = None) -> Path:
    """``<plan>_certified.yaml``: the plan after ``viper study --repeats N`` on the cell,
    reused while it certifies the current plan with that many repeats."""
    from controller.cli.main import main as viper
    from controller.plan_model import Plan

    out = plan_path.with_name(plan_path.stem + "_certified.yaml")
    if out.is_file():
        try:
            p = Plan.load(out)
            if (p.certification["certifies"] == Plan.load(plan_path).uncertified_digest()
                    and p.certification["n"] == repeats):
                return out
        except Exception:
            pass
    argv = ["study", str(recipe_path), "--plan", str(plan_path), "--cell", str(cell_path),
            "--repeats", str(repeats), "-o", str(out)]
    if seed is not None:
        argv += ["--seed", str(seed)]
    if viper(argv) != 0:
        raise RuntimeError("viper study failed; see above")
    return out


def truth_run(n_parts: int, *, recipe: Path = RECIPE, cell: Path = CELL, out: Path,
              seed: int | None = None, scale_sd: float | None = None, replan: bool = False,
              quiet: bool = False, study_repeats: int = 0) -> dict:
    """Run ``viper run`` for ``n_parts`` on the simulated cell and compare with the truth.
    Returns the figures (see :func:`format_figures`)."""
    from controller.sequencer.cycle import CycleConfig
    from controller.plan_model import Plan
    from controller.report import build_report
    from controller.store import ResultsStore
    from drivers.cell_config import load_cell_config

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_plan = time.perf_counter()
    plan_path = cached_plan(recipe, cell, out, seed=seed, replan=replan)
    if study_repeats:
        with contextlib.redirect_stdout(io.StringIO() if quiet else sys.stdout):
            plan_path = certified_plan(recipe, cell, plan_path, study_repeats, seed=seed)
    t_plan = time.perf_counter() - t_plan
    db = out / "run" / "viper.db"
    for p in (db, db.with_name(db.name + "-wal"), db.with_name(db.name + "-shm")):
        p.unlink(missing_ok=True)
    code, seen, wall = _run_viper(recipe, cell, plan_path, n_parts, db, seed=seed, scale_sd=scale_sd, quiet=quiet)

    summary, supply, cellobj = seen["summary"], seen["supply"], seen["cell"]
    plan = Plan.load(plan_path)
    cfg = CycleConfig.from_cell_config(load_cell_config(cell))
    outcomes = summary.outcomes
    n = len(outcomes)
    vt = _verdicts_vs_truth(outcomes, supply)
    dbf = _database_figures(db, supply, cellobj, outcomes)
    rows, meas, ids = dbf["rows"], dbf["meas"], dbf["ids"]

    # -- the rule's risks: known prior (the sim's truth) and the report's estimate from the db
    risks = part_risks(plan, supply, cfg.max_remeasure)
    exact = part_risks_exact(plan, supply, cfg.max_remeasure)
    store = ResultsStore(str(db), image_policy="none")
    try:
        rep = build_report(store, max_remeasure=cfg.max_remeasure)
    finally:
        store.close()
    report_risks = {k: v.get("risks") for k, v in rep.summary["entities"].items()}
    drift = {k: _drift_figures(v) for k, v in rep.summary["entities"].items()}
    fa, fr = vt["false_accepts"], vt["false_reject_count"]

    return dict(
        exit_code=code, scale_sd=supply.scale_sd, entity_spread=bool(supply.entity_sd), parts=n, asked=n_parts, ended_by=summary.ended_by,
        verdicts=dict(Counter(o.verdict for o in outcomes)), result_codes=vt["result_codes"],
        true_nonconforming=vt["true_nonconforming"], agree=vt["agree"], false_accepts=fa, false_reject_count=fr,
        false_accept_ids=vt["false_accept_ids"], false_reject_ids=vt["false_reject_ids"],
        undecided_rejected=vt["undecided_rejected"],
        parts_remeasured=dbf["parts_remeasured"], failed_measurements=dbf["failed_measurements"],
        measurement_error=dbf["measurement_error"],
        risks=risks, part_risks=exact, report_risks=report_risks, drift=drift,
        binomial_fa=binomial_check(fa, n, exact["false_accept"]),
        binomial_fr=binomial_check(fr, n, exact["false_reject"]),
        binomial_fa_union=binomial_check(fa, n, risks["false_accept"]),
        db_rows=len(rows), db_distinct_ids=len(ids), db_duplicate_ids=[k for k, c in ids.items() if c > 1],
        db_not_done=[r["part_id"] for r in rows if r["state"] != "done"],
        plc_results=dbf["plc_results"], db_vs_plc_mismatch=dbf["db_vs_plc_mismatch"],
        outcome_vs_db_mismatch=dbf["outcome_vs_db_mismatch"],
        wall_s=wall, s_per_part=wall / max(n, 1), plan_s=t_plan, plan=str(plan_path), db=str(db),
        certified=plan.certified, remeasure_modes=dict(Counter(
            (m["quality"] and json.loads(m["quality"]).get("remeasure", {}).get("mode")) or "-"
            for m in meas if m["attempt"] > 0)),
        cycle_median_ms=1e3 * float(np.median([o.cycle_time_s for o in outcomes])) if outcomes else math.nan,
        cycle_max_ms=1e3 * float(max(o.cycle_time_s for o in outcomes)) if outcomes else math.nan)


def _drift_figures(e: dict) -> dict:
    """The report's drift flag of one entity and what set it: per type-1 group (one part id
    measured often: the feeder's ``same_part`` mode) the scatter against the planned sd
    (ratio, chi2 p-value), and production's."""
    t1 = {pid: {"n": g["vs_planned"]["n"], "ratio": g["vs_planned"]["ratio"], "p": g["vs_planned"]["p_value"],
                "flag": g["vs_planned"]["flag"]} for pid, g in (e.get("type1") or {}).items()}
    pr = e.get("production_vs_planned") or {}
    return {"flag": bool(e.get("drift_flag")), "type1": t1,
            "production": {"n": pr.get("n"), "ratio": pr.get("ratio"), "p": pr.get("p_value"), "flag": pr.get("flag")}}


def _run_viper(recipe: Path, cell: Path, plan_path: Path, n_parts: int, db: Path, *, seed: int | None,
               scale_sd: float | None, quiet: bool) -> tuple[int, dict, float]:
    """``viper run`` through the command's own parser, observed (:func:`_observe_run`).
    -> (exit code, what it built: cell, supply, seed, summary; wall time s)."""
    from controller.cli import run as cmd_run

    parser = argparse.ArgumentParser(prog="viper")
    cmd_run.register(parser.add_subparsers(dest="cmd"))
    argv = ["run", str(recipe), "--cell", str(cell), "--plan", str(plan_path), "--parts", str(n_parts),
            "--db", str(db), "--images", "none"]
    if seed is not None:
        argv += ["--seed", str(seed)]
    if scale_sd is not None:
        argv += ["--scale-sd", repr(float(scale_sd))]
    args = parser.parse_args(argv)

    stdout = io.StringIO() if quiet else sys.stdout
    t0 = time.perf_counter()
    with _observe_run() as seen, contextlib.redirect_stdout(stdout):
        code = args.func(args)
    return code, seen, time.perf_counter() - t0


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
    errs: dict[str, list[tuple[float, float]]] = {}
    failed_meas = 0
    for m in meas:
        if not m["ok"] or m["length_mm"] is None:
            failed_meas += 1
            continue
        e = m["length_mm"] - supply.true_lengths(int(m["part_id"]))[m["entity"]]
        errs.setdefault(m["entity"], []).append((e, m["planned_sd_mm"] or math.nan))
    err_stats = {}
    for name, v in sorted(errs.items()):
        e = np.array([x[0] for x in v])
        sd_plan = float(np.sqrt(np.nanmean(np.array([x[1] for x in v]) ** 2)))
        err_stats[name] = dict(n=int(e.size), mean_mm=float(e.mean()),
                               sd_mm=float(e.std(ddof=1)) if e.size > 1 else math.nan,
                               planned_sd_mm=sd_plan, max_abs_z=float(np.max(np.abs(e)) / sd_plan))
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
                     f"(planned sd {e['planned_sd_mm']:.4f}), max |err|/planned sd {e['max_abs_z']:.2f}")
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--parts", type=int, default=200)
    ap.add_argument("--recipe", default=str(RECIPE))
    ap.add_argument("--cell", default=str(CELL))
    ap.add_argument("--out", default=str(ROOT / "results" / "truth_run"))
    ap.add_argument("--seed", type=int, default=None, help="planning and part seed (default: the recipe's)")
    ap.add_argument("--scale-sd", type=float, default=None,
                    help="relative sd of the parts' true size (default: viper run's, 0.0015)")
    ap.add_argument("--replan", action="store_true", help="recompute the cached plan")
    ap.add_argument("--quiet", action="store_true", help="no per-part lines")
    ap.add_argument("--study", type=int, default=0, metavar="N",
                    help="certify the plan first with `viper study --repeats N` (default: run the plan as planned)")
    ap.add_argument("--json", action="store_true", help="print the run's counts and predictions as JSON")
    a = ap.parse_args(argv)
    if a.parts < 1:
        print(f"truth_run: --parts must be >= 1, got {a.parts}", file=sys.stderr)
        return 2
    f = truth_run(a.parts, recipe=Path(a.recipe), cell=Path(a.cell), out=Path(a.out), seed=a.seed,
                  scale_sd=a.scale_sd, replan=a.replan, quiet=a.quiet or a.json, study_repeats=a.study)
    if a.json:
        print(format_figures(f), file=sys.stderr)        # the full figures, for the record
        print(json.dumps(json_figures(f), indent=1))
        return 0
    print("=" * 72)
    print(format_figures(f))
    return 0


def json_figures(f: dict) -> dict:
    """The issue-13 keys: counts of the run and the rule's predictions. predicted_false_rejects
    = parts x the exact per-part false-reject risk (common scale); binomial_p_false_rejects =
    two-sided binomial p-value of the observed count at that risk; per_entity planned_sd_mm
    = RMS of the stored rows' decision sd (certified when the plan is), observed_sd_mm = sd
    of measured - true over every ok record."""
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
                           "mean_error_mm": clean(e["mean_mm"]), "n": e["n"]}
                       for k, e in f["measurement_error"].items()},
        "drift_flag": any(d["flag"] for d in f["drift"].values()),
        "drift": {k: {"flag": d["flag"], "type1": {p: {kk: clean(vv) for kk, vv in g.items()} for p, g in d["type1"].items()}}
                  for k, d in f["drift"].items()},
        "wall_s": f["wall_s"], "plan": f["plan"],
    }


if __name__ == "__main__":
    sys.exit(main())
