"""The truth run: ``viper run`` on the simulated cell with the REAL renderer and
measurement, N parts of known true size, every verdict checked against the truth.

    python benchmarks/truth_run.py [--parts 200] [--recipe config/recipes/stepped_block.yaml]
                                   [--out results/truth_run] [--replan] [--seed S]
                                   [--study N] [--json] [--plan FILE | --part-form | --corner-correction]

``--study N`` certifies the cached plan first (``viper study --repeats N`` on the same
cell, into ``<out>/plan_certified.yaml``, reused while it certifies the current plan) and
runs the certified plan. ``--json`` prints the issue-13 keys (``json_figures``) on stdout
and the full figures on stderr; the part lines are replaced by a progress line on stderr every
10 parts (counts so far against the truth). ``--plan FILE`` runs that plan; ``--part-form``
plans with ``viper plan --part-form`` (the form-aware cover and the shared-corner correction,
planner/part_form.py), ``--corner-correction`` with ``viper plan --corner-correction`` (the
default cover and the correction). The pieces are in benchmarks/truthlib/ (risks, records, figures).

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
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from truthlib.consistency import certificate_consistency  # noqa: E402
from truthlib.figures import format_figures, json_figures  # noqa: E402
from truthlib.records import _database_figures, _verdicts_vs_truth  # noqa: E402
from truthlib.risks import CONFIDENCE, binomial_check, part_risks, part_risks_exact  # noqa: E402

RECIPE = ROOT / "config" / "recipes" / "stepped_block.yaml"
CELL = ROOT / "config" / "cells" / "sim.yaml"
__all__ = ["CONFIDENCE", "binomial_check", "format_figures", "json_figures", "part_risks", "part_risks_exact",
           "truth_run", "main"]


@contextlib.contextmanager
def _observe_run():
    """Wrap cmd_run's sim wiring and truth report to keep what they are given/build."""
    from controller import run_setup
    from controller.cli import run as cmd_run

    seen: dict = {}
    wire, report = run_setup.wire_sim_cell, cmd_run._truth_report

    def wire_and_keep(cell, cell_cfg, recipe, calibration, seed, *args, **kwargs):
        supply = wire(cell, cell_cfg, recipe, calibration, seed, *args, **kwargs)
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


def part_form_plan(recipe_path: Path, cell_path: Path, out: Path, *, seed: int | None = None,
                   replan: bool = False, option: str = "--part-form") -> Path:
    """``<out>/plan_part_form.yaml`` (``option`` "--part-form": the form-aware cover and the
    shared-corner correction) or ``<out>/plan_corner_correction.yaml`` ("--corner-correction":
    the default cover and the correction), by ``viper plan OPTION``; reused while its recipe
    digest matches and it has the correction."""
    from controller.cli.main import main as viper
    from controller.plan_model import Plan
    from controller.recipe import load_recipe

    path = out / f"plan_{option.strip('-').replace('-', '_')}.yaml"
    if path.is_file() and not replan:
        try:
            p = Plan.load(path)
            if p.recipe_digest == load_recipe(recipe_path).digest and (p.model or {}).get("corner_correction"):
                return path
        except Exception:            # unreadable or stale cache: plan again
            pass
    argv = ["plan", str(recipe_path), "--cell", str(cell_path), option, "-o", str(path)]
    if seed is not None:
        argv += ["--seed", str(seed)]
    with contextlib.redirect_stdout(sys.stderr):
        if viper(argv) != 0:
            raise RuntimeError(f"viper plan {option} failed; see above")
    return path


class _Progress(io.TextIOBase):
    """Stands in for stdout while ``viper run`` prints its part lines: every ``every``-th part
    (and the last) one line on stderr with the counts so far against the simulated truth
    (from the live line's verdict and ``truth:`` note)."""

    def __init__(self, n_parts: int, every: int = 10):
        self.n, self.every = n_parts, every
        self.parts = self.conforming = self.false_rejects = self.false_accepts = 0
        self.t0 = time.perf_counter()
        self._buf = ""

    def write(self, text: str) -> int:
        self._buf += text
        while "\n" in self._buf:
            line, self._buf = self._buf.split("\n", 1)
            self._line(line)
        return len(text)

    def _line(self, line: str) -> None:
        if not (line.startswith("[") and "truth:" in line):
            return
        self.parts += 1
        passed = "  PASS  " in line
        good = "truth: in tolerance" in line
        self.conforming += good
        self.false_rejects += good and not passed
        self.false_accepts += passed and not good
        if self.parts % self.every == 0 or self.parts == self.n:
            print(f"truth_run: {self.parts}/{self.n} parts, {self.false_rejects} false rejects of {self.conforming} "
                  f"conforming, {self.false_accepts} false accepts ({time.perf_counter() - self.t0:.0f} s)",
                  file=sys.stderr, flush=True)


def certified_plan(recipe_path: Path, cell_path: Path, plan_path: Path, repeats: int, *,
                   seed: int | None = None, folder: Path | None = None) -> Path:
    """``<folder>/<plan>_certified.yaml`` (default folder: the plan's): the plan after ``viper
    study --repeats N`` on the cell, reused while it certifies the current plan with that
    many repeats."""
    from controller.cli.main import main as viper
    from controller.plan_model import Plan

    out = (folder or plan_path.parent) / (plan_path.stem + "_certified.yaml")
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
              quiet: bool = False, study_repeats: int = 0, plan_file: Path | None = None,
              part_form: bool = False, corner_correction: bool = False) -> dict:
    """Run ``viper run`` for ``n_parts`` on the simulated cell and compare with the truth.
    ``plan_file``: run (and certify) that plan instead of planning; ``part_form``: plan with
    ``viper plan --part-form``; ``corner_correction``: with ``viper plan --corner-correction``. Returns the figures (see :func:`format_figures`)."""
    from controller.sequencer.cycle import CycleConfig
    from controller.plan_model import Plan
    from controller.report import build_report
    from controller.store import ResultsStore
    from drivers.cell_config import load_cell_config

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_plan = time.perf_counter()
    if plan_file is not None:
        plan_path = Path(plan_file)
    elif part_form or corner_correction:
        plan_path = part_form_plan(recipe, cell, out, seed=seed, replan=replan,
                                   option="--part-form" if part_form else "--corner-correction")
    else:
        plan_path = cached_plan(recipe, cell, out, seed=seed, replan=replan)
    if study_repeats:
        with contextlib.redirect_stdout(io.StringIO() if quiet else sys.stdout):
            plan_path = certified_plan(recipe, cell, plan_path, study_repeats, seed=seed, folder=out)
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
        consistency=certificate_consistency(plan, dbf["measurement_error"]),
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

    stdout = _Progress(n_parts) if quiet else sys.stdout
    t0 = time.perf_counter()
    with _observe_run() as seen, contextlib.redirect_stdout(stdout):
        code = args.func(args)
    return code, seen, time.perf_counter() - t0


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
    ap.add_argument("--plan", default=None, metavar="FILE", help="run this plan (not planned here; --study certifies it)")
    ap.add_argument("--part-form", action="store_true",
                    help="plan with `viper plan --part-form` (form-aware cover, shared-corner correction) into "
                         "<out>/plan_part_form.yaml")
    ap.add_argument("--corner-correction", action="store_true",
                    help="plan with `viper plan --corner-correction` (default cover, shared-corner correction) into "
                         "<out>/plan_corner_correction.yaml")
    a = ap.parse_args(argv)
    if sum(map(bool, (a.plan, a.part_form, a.corner_correction))) > 1:
        print("truth_run: give one of --plan, --part-form, --corner-correction (a plan file says itself what it has)",
              file=sys.stderr)
        return 2
    if a.parts < 1:
        print(f"truth_run: --parts must be >= 1, got {a.parts}", file=sys.stderr)
        return 2
    f = truth_run(a.parts, recipe=Path(a.recipe), cell=Path(a.cell), out=Path(a.out), seed=a.seed,
                  scale_sd=a.scale_sd, replan=a.replan, quiet=a.quiet or a.json, study_repeats=a.study,
                  plan_file=Path(a.plan) if a.plan else None, part_form=a.part_form,
                  corner_correction=a.corner_correction)
    if a.json:
        print(format_figures(f), file=sys.stderr)        # the full figures, for the record
        print(json.dumps(json_figures(f), indent=1))
        return 0
    print("=" * 72)
    print(format_figures(f))
    return 0


if __name__ == "__main__":
    sys.exit(main())
