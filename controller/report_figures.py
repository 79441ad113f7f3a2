"""The report's figures (controller/report.py): yield by result code, per entity a histogram
against the tolerance and a run chart with its limits, as matplotlib Figures (no pyplot: no
global state, no display), saved as PNG files and embedded in the report's HTML and PDF.

Run chart: the entity's primary measurement per part, the part ids on x (integer ticks, at
most ~12 labels), the tolerance limits (LSL/USL), the nominal, and the control limits of the
measurement the plan predicts (the mean measured +- 3 planned sd); a value outside the
tolerance is drawn red. Counts always have integer ticks.
"""
from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator


def safe_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


def figures(rep) -> list[tuple[str, str, Figure]]:
    """(file name, title, figure) of every figure of the report, in the document's order."""
    out: list[tuple[str, str, Figure]] = []
    if rep.parts:
        out.append(("yield.png", "yield by result code", yield_figure(rep.summary)))
    part_of = {p["id"]: p for p in rep.parts}
    for name, e in rep.summary["entities"].items():
        rows = rep.finals[name]
        x = np.array([r["length_mm"] for r in rows])
        ids = [str(part_of.get(r["part_row"], {}).get("part_id", r["part_row"])) for r in rows]
        safe = safe_name(name)
        out.append((f"hist_{safe}.png", f"{name}: histogram", histogram(name, e, x)))
        out.append((f"run_{safe}.png", f"{name}: run chart", run_chart(name, e, x, ids)))
    return out


def save_png(fig: Figure, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=100)
    return path


def png_bytes(fig: Figure) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()


def yield_figure(summary: dict) -> Figure:
    fig = Figure(figsize=(7, 3.2), layout="constrained")
    ax = fig.add_subplot()
    codes = summary["by_result_code"]
    ax.barh(list(codes), list(codes.values()), color=["tab:green" if c == "OK" else "tab:red" for c in codes])
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("parts")
    ax.set_title(f"{summary['n_parts']} parts, yield {100 * summary['yield_']:.1f} %")
    return fig


def histogram(name: str, e: dict, x: np.ndarray) -> Figure:
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    lo = min(x.min(), e["lsl_mm"] - 0.2 * e["tolerance_mm"])
    hi = max(x.max(), e["usl_mm"] + 0.2 * e["tolerance_mm"])
    ax.hist(x, bins=max(10, min(60, int(math.sqrt(x.size)) * 2)), range=(lo, hi), color="tab:blue", alpha=0.8)
    for v, style in ((e["lsl_mm"], "r--"), (e["usl_mm"], "r--"), (e["nominal_mm"], "k:")):
        ax.axvline(v, color=style[0], linestyle=style[1:])
    zone = (e.get("risks") or {}).get("acceptance_zone_mm")
    if zone and all(z is not None and math.isfinite(z) for z in zone):
        ax.axvspan(zone[0], zone[1], color="tab:green", alpha=0.1, label="acceptance zone")
        ax.legend(loc="upper right")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(f"{name} measured (mm)")
    ax.set_ylabel("parts")
    ax.set_title(f"{name}: n={e['n']}, mean {e['mean_mm']:.4f}, sd {e['sd_mm']:.4f} mm"
                 + ("  DRIFT" if e["drift_flag"] else ""))
    return fig


def run_chart(name: str, e: dict, x: np.ndarray, ids: list[str]) -> Figure:
    """Values in measurement order, the part ids on x; tolerance and planned control limits."""
    fig = Figure(figsize=(8, 3.8), layout="constrained")
    ax = fig.add_subplot()
    k = np.arange(1, x.size + 1)
    ax.plot(k, x, "-", lw=0.6, color="tab:blue")
    out = (x < e["lsl_mm"]) | (x > e["usl_mm"])
    ax.plot(k[~out], x[~out], ".", ms=4, color="tab:blue", label="measured")
    if out.any():
        ax.plot(k[out], x[out], "o", ms=5, color="tab:red", label="outside the tolerance")
    ax.axhline(e["lsl_mm"], color="r", linestyle="--", label=f"tolerance +-{e['tolerance_mm']:g} mm")
    ax.axhline(e["usl_mm"], color="r", linestyle="--")
    ax.axhline(e["nominal_mm"], color="k", linestyle=":", lw=0.8)
    sd = e.get("planned_sd_mm") or 0.0
    if sd > 0 and x.size:
        centre = float(np.mean(x))
        ax.axhline(centre, color="tab:gray", lw=0.8)
        for v in (centre - 3 * sd, centre + 3 * sd):
            ax.axhline(v, color="tab:orange", linestyle="-.", lw=1.0)
        ax.lines[-1].set_label(f"mean +-3 planned sd ({sd * 1e3:.1f} um)")
    step = max(1, int(math.ceil(x.size / 12)))
    ticks = k[::step]
    ax.set_xticks(ticks, [ids[i - 1] for i in ticks], rotation=45 if x.size > 6 else 0, fontsize=8)
    ax.set_xlabel("part id (order measured)")
    ax.set_ylabel(f"{name} (mm)")
    ax.set_title(f"run chart: {name}")
    ax.legend(loc="best", fontsize=7, ncols=2, framealpha=0.7)
    return fig
