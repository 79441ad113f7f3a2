"""The one document to hand over per run or date range (``viper report``): report.html, self
contained (the figures embedded as base64 PNG, the style inline: no other file, no network),
and report.pdf (matplotlib's PdfPages: the summary pages as text, then every figure). Both
carry the selection (cell, run, first and last part in ISO 8601), the plans used, the yield,
per entity the capability with its sample size and the small-sample warnings, the rule's
risks and the figures (controller/report_figures.py).

The HTML is a string.Template with every value escaped (html.escape): no template engine is
needed for one page.
"""
from __future__ import annotations

import base64
import html
import math
from datetime import datetime
from pathlib import Path
from string import Template

from controller.report_figures import figures, png_bytes

_PAGE = Template("""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>$title</title>
<style>
body{font-family:system-ui,sans-serif;margin:2em auto;max-width:60em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1em}td,th{border:1px solid #bbb;padding:.2em .6em;text-align:right}
th{background:#eee}td.l,th.l{text-align:left}.warn{color:#a40;font-weight:600}.flag{color:#b00;font-weight:700}
img{max-width:100%;display:block;margin:.5em 0 1.5em}
</style></head><body>
<h1>$title</h1>
$body
</body></html>
""")


def summary_lines(rep) -> list[tuple[str, list[list[str]]]]:
    """The document's text as (section heading, table rows; the first row the header)."""
    s = rep.summary
    sections: list[tuple[str, list[list[str]]]] = []
    sel = [["selection", "value"],
           ["cell", s.get("cell") or ", ".join(sorted(k or "(none)" for k in s.get("by_cell", {}))) or "-"],
           ["run", s.get("run_id") or (", ".join(s.get("runs", [])) or "-")],
           ["first part started", s.get("first_start") or "-"], ["last part started", s.get("last_start") or "-"],
           ["since", s.get("since") or "-"]]
    sections.append(("Selection", sel))
    digests = sorted({str(p.get("plan_digest") or "") for p in rep.parts} - {""})
    sections.append(("Plans used", [["plan digest", "parts"]]
                     + [[d[:19], str(sum(1 for p in rep.parts if p.get("plan_digest") == d))] for d in digests]))
    y = [["result", "parts"], ["parts", str(s["n_parts"])], ["pass", str(s["n_pass"])],
         ["yield", _pct(s["yield_"])]] + [[k, str(v)] for k, v in sorted(s["by_result_code"].items())]
    sections.append(("Yield", y))
    ent = [["entity", "nominal mm", "tol mm", "threshold", "planned sd um", "n", "mean mm", "sd um",
            "Cp", "Cpk", "n (Cp/Cpk)", "drift"]]
    warnings: list[list[str]] = [["entity", "warning"]]
    gauge = [["entity", "master part", "n", "Cg", "Cgk", "reference", "observed/planned sd"]]
    risks = [["entity", "false accept / part", "false reject / part", "acceptance zone mm", "process sd um"]]
    for name, e in s["entities"].items():
        c = e["production"]
        ent.append([name, f"{e['nominal_mm']:g}", f"{e['tolerance_mm']:g}", f"{e['threshold']:g}",
                    _num(e["planned_sd_mm"] * 1e3, 2), str(e["n"]), _num(e["mean_mm"], 4),
                    _num(e["sd_mm"] * 1e3, 2), _num(c["cp"], 2), _num(c["cpk"], 2), str(c["n"]),
                    "DRIFT" if e["drift_flag"] else "no"])
        if c.get("warning"):
            warnings.append([name, "Cp/Cpk: " + c["warning"]])
        for pid, g in e["type1"].items():
            ref = "nominal" if g["reference_is_nominal"] else f"{g['reference_mm']:g} mm"
            gauge.append([name, str(pid), str(g["n"]), _num(g["cg"], 2), _num(g["cgk"], 2), ref,
                          _num(g["vs_planned"]["ratio"], 2)])
            if g.get("warning"):
                warnings.append([name, f"Cg/Cgk (part {pid}): " + g["warning"]])
        r = e.get("risks") or {}
        if "false_accept" in r:
            zone = r.get("acceptance_zone_mm") or [math.nan, math.nan]
            risks.append([name, f"{r['false_accept']:.2e}", f"{r['false_reject']:.2e}",
                          f"{_num(zone[0], 4)} .. {_num(zone[1], 4)}", _num(r["process_sd_mm"] * 1e3, 2)])
        else:
            risks.append([name, "-", "-", "-", r.get("error", "too few parts (n < 3)")])
    sections.append(("Failed measurements", failed_rows(rep)))
    sections += [("Entities: production capability", ent), ("Warnings", warnings),
                 ("Gauge (type-1) studies", gauge), ("The decision rule's risks", risks)]
    return sections


def failed_rows(rep) -> list[list[str]]:
    """Per entity, the looks whose measurement failed and the most frequent reason (an entity
    that never measured has no figures, only this)."""
    counts: dict[str, dict[str, int]] = {}
    looks: dict[str, int] = {}
    for m in rep.measurements:
        looks[m["entity"]] = looks.get(m["entity"], 0) + 1
        if not m["ok"]:
            why = str(m.get("reason") or "no reason given")
            counts.setdefault(m["entity"], {}).setdefault(why, 0)
            counts[m["entity"]][why] += 1
    rows = [["entity", "failed looks", "of looks", "most frequent reason"]]
    for name, reasons in counts.items():
        top = max(reasons, key=lambda r: reasons[r])
        rows.append([name, str(sum(reasons.values())), str(looks[name]), top])
    return rows


def _num(v, d: int) -> str:
    return f"{v:.{d}f}" if isinstance(v, (int, float)) and math.isfinite(v) else "n/a"


def _pct(v) -> str:
    return f"{100 * v:.1f} %" if isinstance(v, (int, float)) and math.isfinite(v) else "n/a"


def title_of(rep) -> str:
    s = rep.summary
    what = f"run {s['run_id']}" if s.get("run_id") else f"{s.get('first_start') or '-'} to {s.get('last_start') or '-'}"
    return f"viper inspection report: {what}" + (f", cell {s['cell']}" if s.get("cell") else "")


def _table(rows: list[list[str]]) -> str:
    head = "".join(f'<th class="{"l" if i == 0 else ""}">{html.escape(c)}</th>' for i, c in enumerate(rows[0]))
    body = "".join("<tr>" + "".join(f'<td class="{_cls(i, c)}">{html.escape(c)}</td>' for i, c in enumerate(r))
                   + "</tr>" for r in rows[1:])
    return f"<table><tr>{head}</tr>{body}</table>"


def _cls(i: int, c: str) -> str:
    if c == "DRIFT":
        return "flag"
    if c.startswith(("Cp/Cpk", "Cg/Cgk")):
        return "l warn"
    return "l" if i == 0 else ""


def write_html(rep, path: Path) -> Path:
    """report.html: one file; every figure a data: URI (base64 PNG)."""
    parts = [f"<p>written {html.escape(_now())} by viper report</p>"]
    for heading, rows in summary_lines(rep):
        if heading == "Warnings" and len(rows) == 1:
            continue
        parts.append(f"<h2>{html.escape(heading)}</h2>" + (_table(rows) if len(rows) > 1 else "<p>none</p>"))
    parts.append("<h2>Figures</h2>")
    for _fname, title, fig in figures(rep):
        data = base64.b64encode(png_bytes(fig)).decode("ascii")
        parts.append(f"<h3>{html.escape(title)}</h3><img alt=\"{html.escape(title)}\" "
                     f"src=\"data:image/png;base64,{data}\">")
    path.write_text(_PAGE.substitute(title=html.escape(title_of(rep)), body="\n".join(parts)), encoding="utf-8")
    return path


def write_pdf(rep, path: Path) -> Path:
    """report.pdf: the summary as text pages (A4), then a page per figure."""
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure

    lines = [title_of(rep), f"written {_now()} by viper report", ""]
    for heading, rows in summary_lines(rep):
        if len(rows) == 1:
            continue
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        lines += [heading] + ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows] + [""]
    with PdfPages(path, metadata={"Title": title_of(rep), "Creator": "viper report"}) as pdf:
        per_page = 60
        for start in range(0, len(lines), per_page):
            page = Figure(figsize=(8.27, 11.69))
            page.text(0.04, 0.97, "\n".join(lines[start:start + per_page]), family="monospace", fontsize=6.5,
                      va="top", ha="left")
            pdf.savefig(page)
        for _fname, _title, fig in figures(rep):
            pdf.savefig(fig)
    return path


def _now() -> str:
    return datetime.now().astimezone().isoformat(timespec="seconds")
