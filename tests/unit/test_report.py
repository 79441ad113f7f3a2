"""Report figures against independent computations; CLI behaviour."""
from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from controller.cli import report as cmd_report
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.plan_model import Plan
from controller.report import build_report, gauge_type1, process_capability, write_report
from controller.store import ResultsStore
from test_cycle_fakes import FakeCell, FakeMeasure, FakePart, make_plan_dict

CFG = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2)


def make_db(path, rng, error_scale=1.0, n_prod=40, n_rep=25):
    parts = [FakePart(1000 + k, {"width": 25.0 + rng.normal(0, 0.003), "height": 12.0 + rng.normal(0, 0.004)})
             for k in range(n_prod)]
    parts += [FakePart(7, {"width": 25.001, "height": 12.0})] * n_rep
    cell = FakeCell(parts, rng)
    plan = Plan.from_dict(make_plan_dict())
    meas = FakeMeasure(cell, rng)
    if error_scale != 1.0:
        base = meas.__call__

        def scaled(frame, setting):
            out = base(frame, setting)
            part = cell.plc.current
            return {k: type(v)(True, v.length_px, part.truth_mm[k] + (v.length_mm - part.truth_mm[k]) * error_scale,
                               v.quality) for k, v in out.items()}
        meas_fn = scaled
    else:
        meas_fn = meas
    with ResultsStore(path) as store:
        s = run_parts(cell, plan, None, store, meas_fn, n_prod + n_rep, config=CFG)
        assert s.ended_by == "done"
    return plan


def test_indices_match_hand_formulas():
    x = np.array([10.001, 10.003, 9.999, 10.002, 10.000, 10.004])
    s = np.std(x, ddof=1)
    g = gauge_type1(x, 0.01, 10.0)
    assert g["cg"] == pytest.approx(0.2 * 0.02 / (6 * s))
    assert g["cgk"] == pytest.approx((0.1 * 0.02 - abs(x.mean() - 10.0)) / (3 * s))
    c = process_capability(x, 9.99, 10.01)
    assert c["cp"] == pytest.approx(0.02 / (6 * s))
    assert c["cpk"] == pytest.approx(min(10.01 - x.mean(), x.mean() - 9.99) / (3 * s))


def test_report_end_to_end(tmp_path, rng):
    db = tmp_path / "r.db"
    make_db(db, rng)
    with ResultsStore(db) as store:
        rep = build_report(store, references={"width": 25.001})
    s = rep.summary
    assert s["n_parts"] == 65 and 0 < s["yield_"] <= 1
    w = s["entities"]["width"]
    assert list(w["type1"]) == ["7"] and w["type1"]["7"]["n"] == 25
    assert w["production"]["n"] == 40
    g = w["type1"]["7"]
    assert not g["reference_is_nominal"] and abs(g["bias_z"]) < 4
    assert 0.5 < g["vs_planned"]["ratio"] < 1.6
    assert not w["drift_flag"]
    r = w["risks"]
    assert 0 <= r["false_accept"] < 0.05 and 0 <= r["false_reject"] < 1
    files = write_report(rep, tmp_path / "out")
    names = {f.name for f in files}
    assert {"summary.json", "parts.csv", "measurements.csv", "yield.png", "hist_width.png",
            "run_height.png"} <= names
    assert (tmp_path / "out" / "hist_width.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    js = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert js["n_parts"] == 65 and "yield" in js


def test_drift_flag_when_error_larger_than_planned(tmp_path, rng):
    db = tmp_path / "r.db"
    make_db(db, rng, error_scale=3.0, n_prod=5)
    with ResultsStore(db) as store:
        rep = build_report(store)
    g = rep.summary["entities"]["width"]["type1"]["7"]
    assert g["vs_planned"]["flag"] and g["vs_planned"]["ratio"] > 2
    assert rep.summary["entities"]["width"]["drift_flag"]


def _cli(argv):
    ap = argparse.ArgumentParser(prog="viper")
    sub = ap.add_subparsers()
    cmd_report.register(sub)
    args = ap.parse_args(argv)
    return args.func(args)


def test_cli(tmp_path, rng, capsys):
    assert _cli(["report", "--db", str(tmp_path / "none.db")]) == 2
    assert "viper: results database not found" in capsys.readouterr().err
    db = tmp_path / "r.db"
    make_db(db, rng, n_prod=8, n_rep=0)
    assert _cli(["report", "--db", str(db), "--since", "yesterday"]) == 2
    assert "--since 'yesterday'" in capsys.readouterr().err
    assert _cli(["report", "--db", str(db), "--since", "1h", "-o", str(tmp_path / "rep")]) == 0
    out = capsys.readouterr().out
    assert "parts 8" in out and (tmp_path / "rep" / "run_width.png").exists()
    assert _cli(["report", "--db", str(db), "--since", "2099-01-01", "-o", str(tmp_path / "rep2")]) == 0
    assert "no parts" in capsys.readouterr().out


def test_parse_since():
    assert cmd_report.parse_since("2h", now=10_000.0) == 10_000.0 - 7200
    assert cmd_report.parse_since(None) is None
    assert math.isfinite(cmd_report.parse_since("2026-12-01T08:00"))


def test_report_counts_the_remeasure_modes(tmp_path, rng):
    from controller.measure.records import EntityMeasurement
    parts = [FakePart(1, {"width": 25.01, "height": 12.0})]
    cell = FakeCell(parts, rng)
    plan = Plan.from_dict(make_plan_dict())
    meas = FakeMeasure(cell, rng)
    meas.hook = lambda e, s: EntityMeasurement(True, 0.0, 25.0105, {}) if e == "width" else None
    with ResultsStore(tmp_path / "r.db") as store:
        run_parts(cell, plan, None, store, meas, 1, config=CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2,
                                                                        max_remeasure=2))
        rep = build_report(store)
    assert rep.summary["entities"]["width"]["remeasure_modes"] == {"move_away": 2}
    assert rep.summary["entities"]["height"]["remeasure_modes"] == {}


def _master_rows(values, planned_sd, repeat_sd=None):
    q = {} if repeat_sd is None else {"planned_repeat_sd_mm": repeat_sd}
    return [{"id": i, "length_mm": float(v), "nominal_mm": 75.0, "tolerance_mm": 0.3, "threshold": 0.95,
             "planned_sd_mm": planned_sd, "planned_mean_mm": 0.0, "quality": dict(q)} for i, v in enumerate(values)]


def test_type1_scatter_is_tested_against_the_planned_repeat_sd():
    """A master part measured 30 times: its scatter is what changes between cycles (the
    records' planned_repeat_sd_mm), not the planned total (which holds the part's form and
    the pose's systematic error, one bias on a master). chi2 p-values against scipy."""
    from scipy import stats

    from controller.report import _entity_figures
    rng = np.random.default_rng(11)
    z = rng.standard_normal(30)
    z = (z - z.mean()) / z.std(ddof=1)                      # sample sd exactly 1
    for sd, repeat, flag in ((0.004, 0.004, False), (0.008, 0.004, True), (0.004, None, True)):
        rows = _master_rows(75.0 + sd * z, 0.035, repeat)
        g = _entity_figures(rows, {r["id"]: "7" for r in rows}, None, 0.01, 2)["type1"]["7"]["vs_planned"]
        ref = 0.035 if repeat is None else repeat
        lower = stats.chi2.cdf(29 * sd ** 2 / ref ** 2, 29)
        assert g["planned_sd"] == pytest.approx(ref) and g["ratio"] == pytest.approx(sd / ref)
        assert g["p_value"] == pytest.approx(min(1.0, 2 * min(lower, 1 - lower)), rel=1e-9)
        assert g["flag"] is flag


def test_one_part_prints_no_nan(tmp_path, rng, capsys):
    """An sd, Cp or Cpk of one value does not exist: the text summary says n/a (it printed nan),
    like the HTML report and summary.json (null)."""
    db = tmp_path / "r.db"
    make_db(db, rng, n_prod=1, n_rep=0)
    assert _cli(["report", "--db", str(db), "-o", str(tmp_path / "rep")]) == 0
    out = capsys.readouterr().out
    assert "parts 1" in out and " nan" not in out.lower()
    assert "sd n/a mm, Cp n/a, Cpk n/a (n 1)" in out
    js = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert js["entities"]["width"]["sd_mm"] is None
