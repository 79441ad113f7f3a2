"""The outlier hunt (issue 13): gross readings of ``viper run`` on the simulated cell, against
the truth, down to the frame and the endpoint.

    python benchmarks/outlier_hunt.py run RECIPE --plan PLAN [--parts 200] [--seed 13] --out DIR
    python benchmarks/outlier_hunt.py hunt DIR [--k 5] [--json]
    python benchmarks/outlier_hunt.py frame DIR MEASUREMENT_ID [-o overlay.png]

``run`` is ``viper run RECIPE --cell config/cells/sim.yaml --plan PLAN --parts N --seed S
--db DIR/run.db --images all --image-dir DIR/img`` itself (controller.cli.main), with two of
the sim's builders wrapped to *observe* what they make: the part supply (the true lengths of
every part, DIR/lengths.json) and the render hook (every frame's truth: the true pose and
the entities' true endpoints in the image, DIR/truth.json, keyed by the frame id the stored
image's sidecar carries). Nothing is replaced: the readings are the run's.

``hunt`` lists every stored reading (ok measurement) more than ``k`` robust sd (1.4826 MAD,
per entity and setting) from its group's median error, with the reading's stated length sd
against its group's median stated sd, and where the error is: each endpoint's measured minus
true image position, along and across the line (px), the endpoint methods, corner counts and
spreads. ``frame`` measures one stored frame again with the engine's measure (as viper run
builds it), says whether the reading reproduces, and writes the overlay
(controller/measure/overlay.py) with the true endpoints marked.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import sqlite3
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CELL = ROOT / "config" / "cells" / "sim.yaml"


# ------------------------------------------------------------------------------------- run

@contextlib.contextmanager
def _observe(seen: dict):
    """Wrap the sim's supply wiring and render hook to keep the supply and every frame's truth."""
    import sim.sim_cell as sc
    from controller import run_setup

    wire, make_hook = run_setup.wire_sim_cell, sc.make_render_hook

    def wire_and_keep(*args, **kwargs):
        supply = wire(*args, **kwargs)
        seen["supply"] = supply
        return supply

    def hook_and_keep(**kwargs):
        hook = make_hook(**kwargs)

        def observed(exposure_us, gain_db, frame_id):
            image, meta = hook(exposure_us=exposure_us, gain_db=gain_db, frame_id=frame_id)
            tr = meta.get("truth") or {}
            seen.setdefault("frames", {})[int(frame_id)] = {
                "part_id": meta.get("part_id"), "true_cam_T_part": meta.get("true_cam_T_part"),
                "K": tr.get("K"), "entities": {n: {k: e[k] for k in ("p1_px", "p2_px", "length_px", "length_mm")}
                                               for n, e in (tr.get("entities") or {}).items()}}
            return image, meta
        return observed

    run_setup.wire_sim_cell, sc.make_render_hook = wire_and_keep, hook_and_keep
    try:
        yield seen
    finally:
        run_setup.wire_sim_cell, sc.make_render_hook = wire, make_hook


def cmd_run(args) -> int:
    from controller.cli.main import main as viper

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "args.json").write_text(json.dumps(vars(args), default=str))
    argv = ["run", args.recipe, "--cell", args.cell, "--plan", args.plan, "--parts", str(args.parts),
            "--seed", str(args.seed), "--db", str(out / "run.db"), "--images", "all", "--image-dir", str(out / "img")]
    seen: dict = {}
    with _observe(seen):
        rc = viper(argv)
    supply = seen.get("supply")
    if supply is not None:
        first = min((f["part_id"] for f in seen.get("frames", {}).values() if f["part_id"] is not None), default=1001)
        ids = range(int(first), int(first) + args.parts)
        (out / "lengths.json").write_text(json.dumps({str(i): supply.true_lengths(i) for i in ids}))
    (out / "truth.json").write_text(json.dumps(seen.get("frames", {})))
    return rc


# ------------------------------------------------------------------------------------ hunt

def readings(out: Path) -> list[dict]:
    """Every ok measurement of the run with its truth: error of the stored length and of the
    raw (uncorrected) one, the stated sd, and its frame's truth when kept."""
    run = json.loads((out / "args.json").read_text())
    lengths = _true_lengths(out, run)
    frames = json.loads((out / "truth.json").read_text()) if (out / "truth.json").is_file() else {}
    con = sqlite3.connect(out / "run.db")
    con.row_factory = sqlite3.Row
    rows = [dict(r) for r in con.execute(
        "SELECT p.part_id AS pid, m.* FROM measurements m JOIN parts p ON p.id = m.part_row ORDER BY m.id")]
    con.close()
    recs = []
    for m in rows:
        if not m["ok"] or m["length_mm"] is None:
            continue
        q = json.loads(m["quality"]) if m["quality"] else {}
        corner = q.get("corner_correction") or {}
        raw = corner.get("raw_mm", m["length_mm"])
        true = lengths[str(m["pid"])][m["entity"]]
        fid = None
        if m["image_ref"]:
            side = (out / "img" / m["image_ref"]).with_suffix(".json")
            if side.is_file():
                fid = json.loads(side.read_text()).get("frame_id")
        fr = frames.get(str(fid)) if fid is not None else None
        recs.append(dict(id=m["id"], part_id=m["pid"], entity=m["entity"], setting=int(m["setting_index"]),
                         attempt=m["attempt"], decision=m["decision"], length_mm=m["length_mm"],
                         raw_mm=raw if raw is not None else math.nan, true_mm=true, err_mm=m["length_mm"] - true,
                         raw_err_mm=(raw - true) if raw is not None else math.nan,
                         sd_px=q.get("length_sd_px", math.nan), length_px=m["length_px"], frame_id=fid,
                         image_ref=m["image_ref"], quality=q,
                         truth=(fr or {}).get("entities", {}).get(m["entity"]), frame=fr))
        recs[-1]["ends"] = endpoint_errors(recs[-1])
        recs[-1]["px_err"] = recs[-1]["ends"]["length_err_px"] if recs[-1]["ends"] else math.nan
    return recs


def _true_lengths(out: Path, run: dict):
    """{part id (str): {entity: true length}}: lengths.json of a finished run, else the supply
    rebuilt as viper run builds it (sim.sim_cell.PartSupply, controller.run_setup.part_spread)."""
    if (out / "lengths.json").is_file():
        return json.loads((out / "lengths.json").read_text())
    from controller.recipe import load_recipe
    from controller.run_setup import part_spread
    from planner.mesh import mesh_from_recipe
    from sim.sim_cell import PartSupply

    recipe = load_recipe(run["recipe"])
    mesh = mesh_from_recipe(recipe).mesh
    supply = PartSupply(np.asarray(mesh.vertices), np.asarray(mesh.faces),
                        {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in recipe.entities},
                        seed=int(run["seed"]), **part_spread(recipe, None))

    class _Lazy(dict):
        def __missing__(self, key):
            self[key] = supply.true_lengths(int(key))
            return self[key]
    return _Lazy()


def robust(v: np.ndarray) -> tuple[float, float]:
    med = float(np.median(v))
    return med, float(1.4826 * np.median(np.abs(v - med)))


def endpoint_errors(rec: dict) -> dict | None:
    """Measured minus true endpoint (px), along (+ outward from the other end) and across the
    measured line, per endpoint; the truth's endpoints in its frame."""
    tr, q = rec["truth"], rec["quality"]
    if not tr or "p1_px" not in q:
        return None
    m1, m2 = np.asarray(q["p1_px"], float), np.asarray(q["p2_px"], float)
    t1, t2 = np.asarray(tr["p1_px"], float), np.asarray(tr["p2_px"], float)
    u = (m2 - m1) / max(np.hypot(*(m2 - m1)), 1e-9)
    n = np.array([-u[1], u[0]])
    e1, e2 = m1 - t1, m2 - t2
    return dict(along1=float(-(e1 @ u)), across1=float(e1 @ n), along2=float(e2 @ u), across2=float(e2 @ n),
                length_err_px=float(np.hypot(*(m2 - m1)) - np.hypot(*(t2 - t1))))


def hunt(recs: list[dict], k: float = 5.0, key: str = "px_err") -> tuple[dict, list[dict]]:
    """Per (entity, setting): n, median error, robust sd, median stated sd; and the readings
    beyond k robust sd, worst first."""
    groups: dict[tuple, list[dict]] = {}
    for r in recs:
        if np.isfinite(r[key]):
            groups.setdefault((r["entity"], r["setting"]), []).append(r)
    stats, flagged = {}, []
    for g, rs in sorted(groups.items()):
        e = np.array([r[key] for r in rs])
        sd = np.array([r["sd_px"] for r in rs], float)
        med, rsd = robust(e)
        st = dict(n=len(rs), median_mm=med, robust_sd_mm=rsd, sd_mm=float(e.std(ddof=1)) if e.size > 1 else math.nan,
                  max_abs_z=float(np.max(np.abs(e - med)) / rsd) if rsd > 0 else math.nan,
                  median_stated_sd_px=float(np.nanmedian(sd)) if np.any(np.isfinite(sd)) else math.nan)
        stats[f"{g[0]}@{g[1]}"] = st
        for r in rs:
            z = (r[key] - med) / rsd if rsd > 0 else 0.0
            if abs(z) > k:
                flagged.append(dict(r, z=float(z), sd_ratio=float(r["sd_px"] / st["median_stated_sd_px"])
                                    if st["median_stated_sd_px"] > 0 else math.nan))
    flagged.sort(key=lambda r: -abs(r["z"]))
    return stats, flagged


def _fmt_flag(r: dict) -> str:
    q = r["quality"]
    e = r["ends"] or {}
    ends = (f"end1 along {e['along1']:+.3f} across {e['across1']:+.3f} px, end2 along {e['along2']:+.3f} "
            f"across {e['across2']:+.3f} px (length {e['length_err_px']:+.3f} px)" if e else "no frame truth")
    return (f"  id {r['id']} part {r['part_id']} {r['entity']}@{r['setting']} attempt {r['attempt']} "
            f"{r['decision']}: {r['z']:+.1f} rsd; raw {r['raw_err_mm']:+.4f} mm, stored {r['err_mm']:+.4f} mm, "
            f"stated sd {r['sd_px']:.3f} px ({r['sd_ratio']:.2f}x median); {ends}; "
            f"methods {q.get('endpoint_method')}, corners {q.get('corners_found')}, spread "
            f"{[round(s, 3) for s in q.get('corner_spread_px', [])]}, blur {q.get('blur_px', math.nan):.2f}, "
            f"rms {q.get('fit_rms_dn', math.nan):.2f} DN, rejected {q.get('n_rejected')}/{q.get('n_pixels')}; "
            f"image {r['image_ref']}")


def cmd_hunt(args) -> int:
    recs = readings(Path(args.out))
    stats, flagged = hunt(recs, args.k, key=args.key)
    if args.json:
        print(json.dumps(dict(stats=stats, flagged=[{k: v for k, v in f.items() if k not in ("frame", "quality")}
                                                     for f in flagged]), default=float, indent=1))
        return 0
    print(f"{len(recs)} readings; per entity@setting: n, median, robust sd, sd (mm), max |z|, median stated sd (px)")
    for g, s in stats.items():
        print(f"  {g:6s} n {s['n']:4d}  median {s['median_mm']:+.4f}  rsd {s['robust_sd_mm']:.4f}  sd {s['sd_mm']:.4f}"
              f"  max|z| {s['max_abs_z']:5.1f}  stated {s['median_stated_sd_px']:.4f}")
    print(f"{len(flagged)} reading(s) beyond {args.k:g} robust sd ({args.key}):")
    for r in flagged:
        print(_fmt_flag(r))
    return 0


# ----------------------------------------------------------------------------------- frame

def engine_measure(recipe_path: str, cell_path: str):
    """The engine's measure as viper run builds it (controller/run_setup.py build_run_cell)."""
    from controller.measure.engine import make_measure
    from controller.recipe import load_recipe
    from drivers.cell_config import load_cell_config
    from planner.geometry import matrix_from_pose6
    from planner.mesh import mesh_from_recipe

    recipe = load_recipe(recipe_path)
    cfg = load_cell_config(cell_path)
    cal = cfg.lens.calibration
    return make_measure({e.name: (e.a, e.b) for e in recipe.entities}, recipe.camera,
                        matrix_from_pose6(np.asarray(cfg.tcp_T_cam, float)),
                        matrix_from_pose6(np.asarray(cfg.base_T_part, float)),
                        focus_distance_mm=lambda s: cal.distance_from_counts(s.focus_counts),
                        part=mesh_from_recipe(recipe), calibration=cfg.camera.calibration)


def read_pgm(path: Path) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError(f"{path}: cannot read the image")
    return img


def write_crops(img, q: dict, truth: dict | None, path: str, half: int = 12, zoom: int = 16) -> None:
    """Both endpoints' neighbourhoods side by side, ``zoom`` x: the measured endpoint and line
    (green), the true endpoints (magenta)."""
    import cv2

    a = np.asarray(img, float)
    a = np.clip((a - a.min()) * 255.0 / max(float(np.ptp(a)), 1.0), 0, 255).astype(np.uint8)
    tiles = []
    ends = [np.asarray(q["p1_px"], float), np.asarray(q["p2_px"], float)]
    trues = [np.asarray(truth[k], float) for k in ("p1_px", "p2_px")] if truth else [None, None]
    for P, Tp in zip(ends, trues):
        cx, cy = int(round(P[0])), int(round(P[1]))
        x0, y0 = max(cx - half, 0), max(cy - half, 0)
        crop = a[y0:cy + half + 1, x0:cx + half + 1]
        big = cv2.cvtColor(cv2.resize(crop, None, fx=zoom, fy=zoom, interpolation=cv2.INTER_NEAREST),
                           cv2.COLOR_GRAY2BGR)

        def at(X):
            return (int(round((X[0] - x0 + 0.5) * zoom)), int(round((X[1] - y0 + 0.5) * zoom)))
        cv2.line(big, at(ends[0]), at(ends[1]), (0, 200, 0), 1, cv2.LINE_AA)
        cv2.drawMarker(big, at(P), (0, 200, 0), cv2.MARKER_CROSS, 24, 2)
        if Tp is not None:
            cv2.drawMarker(big, at(Tp), (255, 0, 255), cv2.MARKER_TILTED_CROSS, 24, 2)
        tiles.append(big)
    h = max(t.shape[0] for t in tiles)
    tiles = [np.pad(t, ((0, h - t.shape[0]), (0, 8), (0, 0))) for t in tiles]
    cv2.imwrite(path, np.concatenate(tiles, axis=1))


def cmd_frame(args) -> int:
    from controller.plan_model import Plan
    from drivers.protocols import Frame

    out = Path(args.out)
    run = json.loads((out / "args.json").read_text())
    recs = {r["id"]: r for r in readings(out)}
    r = recs.get(args.id)
    if r is None:
        print(f"no ok measurement {args.id}", file=sys.stderr)
        return 2
    plan = Plan.load(run["plan"])
    setting = next(s for s in plan.settings if s.index == r["setting"])
    img = read_pgm(out / "img" / r["image_ref"])
    meas = engine_measure(run["recipe"], run["cell"])(Frame(image=img, timestamp=0.0, exposure_us=0.0, gain_db=0.0,
                                                            frame_id=int(r["frame_id"] or 0)), setting)
    m = meas[r["entity"]]
    print(f"stored: {r['length_px']:.4f} px, raw {r['raw_mm']:.4f} mm; again: ok {m.ok}, {m.length_px:.4f} px, "
          f"{m.length_mm:.4f} mm; true {r['true_mm']:.4f} mm")
    print(json.dumps({k: v for k, v in m.quality.items()}, default=float))
    if args.o:
        write_crops(img, m.quality, r["truth"], args.o)
        print(f"crops of the endpoints -> {args.o}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("run")
    p.add_argument("recipe")
    p.add_argument("--plan", required=True)
    p.add_argument("--cell", default=str(CELL))
    p.add_argument("--parts", type=int, default=200)
    p.add_argument("--seed", type=int, default=13)
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("hunt")
    p.add_argument("out")
    p.add_argument("--k", type=float, default=5.0)
    p.add_argument("--key", choices=("px_err", "raw_err_mm", "err_mm"), default="px_err",
                   help="the error hunted: the image length (measured - true, px; the measurement alone), the "
                        "raw length in mm (the measurement and the part's form), the stored one (after the "
                        "shared-corner correction)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_hunt)
    p = sub.add_parser("frame")
    p.add_argument("out")
    p.add_argument("id", type=int)
    p.add_argument("-o", default=None)
    p.set_defaults(func=cmd_frame)
    args = ap.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())
