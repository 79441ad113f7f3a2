"""The report to hand over (controller/report_doc.py, report_figures.py): one self-contained
HTML file and a PDF per selection, capability with sample sizes and small-sample warnings,
ISO times, run charts with the part ids and the limits."""
from __future__ import annotations

import csv
import re

import numpy as np

from controller.report import MIN_N_CAPABILITY, build_report, small_sample_warning, write_report
from controller.report_figures import figures
from controller.store import ResultsStore
from test_report import _cli, make_db

ISO = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d[+-]\d\d:\d\d")


def test_small_samples_are_flagged_with_the_minimum_cited():
    assert small_sample_warning(MIN_N_CAPABILITY, "Cp/Cpk") == ""
    w = small_sample_warning(3, "Cp/Cpk")
    assert w.startswith("n 3 < 25") and "AIAG" in w
    assert "VDA 5" in small_sample_warning(10, "Cg/Cgk")


def test_the_html_report_is_one_self_contained_file(tmp_path, rng):
    """Every image is a data: URI (no src= or href= to a file), the figures are all there, the
    capability carries its n and, from 8 production parts and a 10-look master, the warnings."""
    db = tmp_path / "r.db"
    make_db(db, rng, n_prod=8, n_rep=10)
    with ResultsStore(db) as store:
        rep = build_report(store, type1_min=10)
    files = write_report(rep, tmp_path / "out")
    page = (tmp_path / "out" / "report.html").read_text()
    assert tmp_path / "out" / "report.html" in files and tmp_path / "out" / "report.pdf" in files
    srcs = re.findall(r'src="([^"]*)"', page)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert not re.findall(r'href="(?!#)', page) and "<link" not in page and "<script" not in page
    assert len(srcs) == len(figures(rep)) == 1 + 2 * len(rep.summary["entities"])
    assert "width" in page and "height" in page and "width: run chart" in page
    assert "Cp/Cpk: n 8 &lt; 25" in page and "Cg/Cgk (part 7): n 10 &lt; 25" in page
    assert ISO.search(page) and "The decision rule" in page
    pdf = (tmp_path / "out" / "report.pdf").read_bytes()
    assert pdf.startswith(b"%PDF") and pdf.count(b"/Type /Page\n") + pdf.count(b"/Type /Page ") >= 1 + len(srcs)


def test_no_warning_from_enough_values(tmp_path, rng):
    db = tmp_path / "r.db"
    make_db(db, rng, n_prod=30, n_rep=25)
    with ResultsStore(db) as store:
        rep = build_report(store)
    w = rep.summary["entities"]["width"]
    assert w["production"]["n"] == 30 and w["production"]["warning"] == ""
    assert w["type1"]["7"]["warning"] == ""


def test_times_are_iso_in_the_summary_and_the_csv(tmp_path, rng):
    db = tmp_path / "r.db"
    make_db(db, rng, n_prod=4, n_rep=0)
    with ResultsStore(db) as store:
        rep = build_report(store)
    assert ISO.fullmatch(rep.summary["first_start"]) and ISO.fullmatch(rep.summary["last_start"])
    write_report(rep, tmp_path / "out")
    rows = list(csv.DictReader(open(tmp_path / "out" / "parts.csv")))
    assert rows and all(ISO.fullmatch(r["started_at"]) for r in rows)


def test_the_run_chart_shows_part_ids_and_its_limits(tmp_path, rng):
    db = tmp_path / "r.db"
    make_db(db, rng, n_prod=8, n_rep=0)
    with ResultsStore(db) as store:
        rep = build_report(store)
    (fname, _title, fig), = [f for f in figures(rep) if f[0] == "run_width.png"]
    ax = fig.axes[0]
    ids = {str(p["part_id"]) for p in rep.parts}
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels and set(labels) <= ids and "1000" in labels
    e = rep.summary["entities"]["width"]
    levels = sorted(round(ln.get_ydata()[0], 9) for ln in ax.lines if len(set(ln.get_ydata())) == 1)
    x = np.array([r["length_mm"] for r in rep.finals["width"]])
    for v in (e["lsl_mm"], e["usl_mm"], x.mean() - 3 * e["planned_sd_mm"], x.mean() + 3 * e["planned_sd_mm"]):
        assert any(abs(v - lv) < 1e-9 for lv in levels), (v, levels)
    (_f, _t, hist), = [f for f in figures(rep) if f[0] == "hist_width.png"]
    assert all(float(t).is_integer() for t in hist.axes[0].get_yticks())      # counts: integer ticks


def test_one_report_per_run(tmp_path, rng, capsys):
    db = tmp_path / "r.db"
    make_db(db, rng, n_prod=3, n_rep=0)
    make_db(db, rng, n_prod=5, n_rep=0)
    with ResultsStore(db) as store:
        runs = sorted({p["run_id"] for p in store.parts()})
        assert len(runs) == 2
        sizes = sorted(len(build_report(store, run_id=r).parts) for r in runs)
    assert sizes == [3, 5]
    assert _cli(["report", "--db", str(db), "--run", runs[0], "-o", str(tmp_path / "one")]) == 0
    out = capsys.readouterr().out
    assert f"(run {runs[0]})" in out and (tmp_path / "one" / "report.html").is_file()
    assert runs[0] in (tmp_path / "one" / "report.html").read_text()
    assert _cli(["report", "--db", str(db), "--run", "nope", "-o", str(tmp_path / "none")]) == 2
    assert "--run 'nope': no part of that run" in capsys.readouterr().err


def test_failed_measurements_are_listed_with_their_reason(tmp_path, rng):
    """An entity whose measurements failed appears in the document with the count and reason."""
    from controller.report_doc import failed_rows

    db = tmp_path / "r.db"
    make_db(db, rng, n_prod=4, n_rep=0)
    with ResultsStore(db) as store:
        rep = build_report(store)
    rep.measurements[0] = dict(rep.measurements[0], ok=0, reason="no adjacent edge found for a corner")
    rows = failed_rows(rep)
    name = rep.measurements[0]["entity"]
    assert rows[1][0] == name and rows[1][1] == "1" and rows[1][3] == "no adjacent edge found for a corner"
    write_report(rep, tmp_path / "out")
    assert "no adjacent edge found for a corner" in (tmp_path / "out" / "report.html").read_text()
