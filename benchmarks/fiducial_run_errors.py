"""Issue 17 item 5's proof through ``viper run``: the stepped block's length errors from the
records of real cycles on the simulated cell, image-referenced (config/cells/sim_fiducial.yaml:
each image's camera pose by PnP from the fixture's markers) against plain back-projection with
the arm's pose, with the arm's per-pose systematic error at 10 x a UR5e's repeatability (0.3 mm,
5.8e-4 rad per axis), and against a cell with no arm error at all.

One plan, made by ``viper plan`` on the fiducial cell (its settings see enough markers: the
planner's fiducials constraint), runs on three cells written from sim_fiducial.yaml:

- ``image-referenced``: the cell as it is (markers drawn in every frame, PnP pose);
- ``plain``: its ``fiducials`` section removed (the markers are not drawn; the lengths are
  back-projected with the pose the arm was sent to, the sequencer's way);
- ``no arm error``: no fiducials and ``robot_error`` all zero (the arm reaches every pose exactly).

The arm's systematic error is one draw per pose and arm seed (``robot_error.seed``), the same at
every part, so each cell runs with ``SEEDS`` arm seeds x ``PARTS`` parts. The error of each length
is the record's ``length_mm`` minus the simulated part's true length (sim.sim_cell.PartSupply,
rebuilt from the recipe and ``--seed`` as ``viper run`` builds it). Printed per mode: the number of
lengths, their error RMS and sd, the ratio to the no-arm-error case, the failed measurements and
their reasons; for the image-referenced mode also the records' mean PnP length sd
(``pose_length_sd_mm``) and corners per image.

Per entity, the image-referenced length minus the no-arm-error one of the same part and arm seed
(their mean over the parts and seeds, and RMS): a constant offset there is the measurement's own
bias, not the arm's.

Usage: python benchmarks/fiducial_run_errors.py [SEEDS=3] [PARTS=3] [PLAN] [--recipe R] [--cell C]
(PLAN: a plan file of the fiducial cell, else ``viper plan`` makes one; R and C default to the
stepped block and config/cells/sim_fiducial.yaml; the pocket block:
``--recipe config/recipes/pocket_block.yaml --cell config/cells/sim_fiducial_pocket.yaml``.)
"""
from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
RECIPE = ROOT / "config/recipes/stepped_block.yaml"
CELL = ROOT / "config/cells/sim_fiducial.yaml"
VIPER = str(Path(sys.executable).with_name("viper"))
RUN_SEED = 0


def set_inputs(recipe: str | None, cell: str | None) -> None:
    """The recipe and fiducial cell of the comparison (module doc)."""
    global RECIPE, CELL
    RECIPE = Path(recipe).resolve() if recipe else RECIPE
    CELL = Path(cell).resolve() if cell else CELL


def cells(tmp: Path, arm_seed: int) -> dict[str, Path]:
    """The three cells of the comparison for one arm seed (module doc)."""
    base = yaml.safe_load(CELL.read_text())
    base["robot_error"]["seed"] = arm_seed
    plain = {k: v for k, v in base.items() if k != "fiducials"}
    exact = dict(plain, robot_error={k: (arm_seed if k == "seed" else 0.0) for k in base["robot_error"]})
    out = {}
    for name, cfg in (("image-referenced", base), ("plain", plain), ("no arm error", exact)):
        p = tmp / f"{name.replace(' ', '_')}_{arm_seed}.yaml"
        p.write_text(yaml.safe_dump(cfg, sort_keys=False))
        out[name] = p
    return out


def truth(parts: list[str]) -> dict[str, dict[str, float]]:
    """part id -> entity -> true length (mm), as ``viper run`` draws the simulated parts."""
    from controller.recipe import load_recipe
    from controller.run_setup import part_spread
    from planner.mesh import mesh_from_recipe
    from sim.sim_cell import PartSupply

    recipe = load_recipe(str(RECIPE))
    mesh = mesh_from_recipe(recipe)
    assert mesh is not None
    ents = {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in recipe.entities}
    supply = PartSupply(np.asarray(mesh.mesh.vertices), np.asarray(mesh.mesh.faces), ents, seed=RUN_SEED,
                        **part_spread(recipe, None))
    return {p: supply.true_lengths(int(p)) for p in parts}


def records(db: Path) -> list[tuple[str, str, int, float, dict]]:
    with sqlite3.connect(db) as c:
        rows = c.execute("select p.part_id, m.entity, m.ok, m.length_mm, m.quality, m.reason from measurements m "
                         "join parts p on p.id = m.part_row").fetchall()
    return [(str(p), e, int(ok), float("nan") if L is None else float(L), {**json.loads(q or "{}"), "reason": why or ""})
            for p, e, ok, L, q, why in rows]


def without_markers(plan: Path, tmp: Path) -> Path:
    """The plan as run on a cell without fiducials: `viper run` refuses a plan whose budget has
    the marker pose in place of the robot's error there (controller/run_setup.py
    check_plan_fiducials), so the plain modes run a copy without the ``fiducial_pose`` terms
    (its digest recomputed). The settings and poses are the same; only the lengths' pose differs."""
    doc = yaml.safe_load(plan.read_text())

    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if k != "fiducial_pose"}
        return [strip(v) for v in x] if isinstance(x, list) else x
    from planner.plan_records import content_digest

    doc = strip(doc)
    doc["plan_digest"] = content_digest(doc)
    out = tmp / "plan_without_markers.yaml"
    out.write_text(yaml.safe_dump(doc, sort_keys=False))
    return out


def run(plan: Path, cell: Path, parts: int, db: Path) -> None:
    cmd = [VIPER, "run", str(RECIPE), "--cell", str(cell), "--plan", str(plan), "--parts", str(parts),
           "--db", str(db), "--images", "none", "--seed", str(RUN_SEED)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    if r.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(cmd)}: exit {r.returncode}\n{r.stderr[-2000:]}")


def summary(rows_by_mode: dict[str, list]) -> None:
    parts = sorted({r[0] for rows in rows_by_mode.values() for r in rows})
    true = truth(parts)
    rms: dict[str, float] = {}
    for mode, rows in rows_by_mode.items():
        err = np.array([L - true[p][e] for p, e, ok, L, q in rows if ok and np.isfinite(L)])
        fails = Counter(f"{e}: {q['reason'][:70]}" for p, e, ok, L, q in rows if not ok)
        rms[mode] = float(np.sqrt(np.mean(err ** 2))) if err.size else float("nan")
        print(f"  {mode:17s} {err.size:3d} lengths: error RMS {rms[mode]:.4f} mm, sd {np.std(err, ddof=1):.4f}, "
              f"mean {np.mean(err):+.4f}; failed {sum(fails.values())}")
        for why, n in fails.items():
            print(f"      {n} x failed: {why}")
        sd = [q["pose_length_sd_mm"] for p, e, ok, L, q in rows if ok and "pose_length_sd_mm" in q]
        if sd:
            corners = [q["fiducial_corners"] for p, e, ok, L, q in rows if "fiducial_corners" in q]
            print(f"      records: PnP length sd mean {np.mean(sd):.4f} mm, corners per image {min(corners)}-{max(corners)}")
    ref = rms["no arm error"]
    for mode in ("image-referenced", "plain"):
        print(f"  {mode}: {rms[mode] / ref:.2f} x the no-arm-error RMS")
    raw_summary(rows_by_mode, true)
    paired(rows_by_mode)


def paired(rows_by_mode: dict[str, list]) -> None:
    """Per entity: image-referenced minus no-arm-error length of the same arm seed and part (module
    doc), corrected and uncorrected (``corner_correction.raw_mm``)."""
    def by_key(mode):
        return {(q["arm_seed"], p, e): (L, q.get("corner_correction", {}).get("raw_mm", L))
                for p, e, ok, L, q in rows_by_mode[mode] if ok and np.isfinite(L)}
    img, ref = by_key("image-referenced"), by_key("no arm error")
    print("  image-referenced minus no arm error, per entity (um): corrected mean / RMS, uncorrected mean / RMS, n")
    for e in sorted({k[2] for k in img}):
        d = np.array([np.subtract(img[k], ref[k]) for k in img if k[2] == e and k in ref]) * 1000.0
        if d.size:
            print(f"    {e:14s} {d[:, 0].mean():+6.2f} / {np.sqrt(np.mean(d[:, 0] ** 2)):5.2f}   "
                  f"{d[:, 1].mean():+6.2f} / {np.sqrt(np.mean(d[:, 1] ** 2)):5.2f}   {len(d)}")


def raw_summary(rows_by_mode: dict[str, list], true: dict) -> None:
    """The same figures on the lengths before the shared-corner correction (the record's
    ``corner_correction.raw_mm``, on a plan made with it, the default): the correction combines each
    length with its neighbours' from other settings, each with its own pose error."""
    rms: dict[str, float] = {}
    for mode, rows in rows_by_mode.items():
        err = np.array([q.get("corner_correction", {}).get("raw_mm", L) - true[p][e]
                        for p, e, ok, L, q in rows if ok and np.isfinite(L)])
        rms[mode] = float(np.sqrt(np.mean(err ** 2))) if err.size else float("nan")
        n = sum(1 for p, e, ok, L, q in rows if ok and "raw_mm" in q.get("corner_correction", {}))
        print(f"  {mode:17s} uncorrected ({n} corrected records): error RMS {rms[mode]:.4f} mm")
    for mode in ("image-referenced", "plain"):
        print(f"  {mode} uncorrected: {rms[mode] / rms['no arm error']:.2f} x the no-arm-error RMS")


def main(seeds: int, parts: int, plan_arg: str | None) -> None:
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="viper-fid-") as d:
        tmp = Path(d)
        plan = Path(plan_arg) if plan_arg else tmp / "plan.yaml"
        if not plan_arg:
            subprocess.run([VIPER, "plan", str(RECIPE), "--cell", str(CELL), "-o", str(plan)], check=True,
                           capture_output=True, timeout=1800)
        rows: dict[str, list] = {"no arm error": [], "plain": [], "image-referenced": []}
        plain = without_markers(plan, tmp)
        for s in range(seeds):
            for mode, cell in cells(tmp, s).items():
                db = tmp / f"{mode.replace(' ', '_')}_{s}.db"
                run(plan if mode == "image-referenced" else plain, cell, parts, db)
                rows[mode] += [(p, e, ok, L, {**q, "arm_seed": s}) for p, e, ok, L, q in records(db)]
        print(f"{RECIPE.stem}, plan {plan.name} on {CELL.name}: {seeds} arm seeds x {parts} parts per mode, "
              f"{time.perf_counter() - t0:.0f} s")
        summary(rows)


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description="issue 17's image-referenced proof through viper run (module doc)")
    ap.add_argument("seeds", nargs="?", type=int, default=3)
    ap.add_argument("parts", nargs="?", type=int, default=3)
    ap.add_argument("plan", nargs="?")
    ap.add_argument("--recipe")
    ap.add_argument("--cell")
    args = ap.parse_args()
    set_inputs(args.recipe, args.cell)
    main(args.seeds, args.parts, args.plan)
