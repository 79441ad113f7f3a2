"""The edge localisation viper's measurement really achieves at the committed plans' settings,
against the planner's prediction without a floor: the calibration of
``planner.measurement_noise.floor_px`` (planner/error_model/measurement_noise.py floor_from_calibration).

For each committed plan (config/plans/stepped_block.yaml on config/cells/sim.yaml and
config/plans/sim_motion/*.yaml on config/cells/sim_motion.yaml) and each of its settings: the
part at CAD size rendered as ``viper run`` renders it (sim/render.py with the recipe's 5 MP
camera, the setting's focus and f-number, the cell's exposure, the default sensor: shot, read
noise, 8 bits), from a pose displaced by the cell's whole robot error (repeatability plus the
per-pose systematic part, sd per axis: the sub-pixel phase of every edge is then random, as it
is from one pose to the next in production); measured as ``viper run`` measures
(controller/measure/engine.py make_measure: targets and CAD corner candidates predicted at the
*planned* pose). Per entity, from the measured and the rendered (true) image endpoints:

    observed_px = RMS(length error in px) / sqrt(2)   (bias included; px per endpoint coordinate,
                                                       the unit of sigma_px and floor_px)
    bound_px    = planner.assessment.edge_sigma at the setting with floor_px 0
                  (Cramer-Rao-type bound x EFFICIENCY_FACTOR: the budget's prediction without floor)
    implied floor = sqrt(max(observed^2 - bound^2, 0))

The length error in px is independent of the pose error (both endpoints against the
renderer's truth of the same frame). Failed measurements are counted, not used.

    python benchmarks/localisation_floor.py [renders per setting = 12] [--seed S] [--write FILE]
    python benchmarks/localisation_floor.py --merge A.json B.json ... --write FILE

``--write`` stores the per-entity records (JSON) that floor_from_calibration reads:
benchmarks/data/localisation_floor.json is the committed calibration. ``--merge`` pools the
records of runs with different seeds (same plans) and prints the table of the pool.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PLANS = [("config/plans/stepped_block.yaml", "config/cells/sim.yaml"),
         ("config/plans/sim_motion/stepped_block.yaml", "config/cells/sim_motion.yaml"),
         ("config/plans/sim_motion/pocket_block.yaml", "config/cells/sim_motion.yaml"),
         ("config/plans/sim_motion/shiny_part.yaml", "config/cells/sim_motion.yaml")]


def _recipe_without_floor(recipe):
    import dataclasses

    pl = recipe.planner
    return dataclasses.replace(recipe, planner=dataclasses.replace(
        pl, measurement_noise=dataclasses.replace(pl.measurement_noise, floor_px=0.0)))


def plan_records(plan_path: str, cell_path: str, renders: int, seed: int = 0) -> list[dict]:
    """Per (setting, entity) of the plan: bound_px, the measured length errors (px), fails."""
    from controller.measure.engine import make_measure
    from controller.plan_model import Plan
    from drivers.cell_config import load_cell_config
    from drivers.protocols import Frame
    from planner.assessment import edge_sigma
    from planner.geometry import image_distance_thin_lens, invert, matrix_from_pose6
    from planner.mesh import mesh_from_recipe
    from sim.render import Scene, render

    plan = Plan.load(ROOT / plan_path)
    cell = load_cell_config(ROOT / cell_path)
    recipe = _recipe_for(plan)
    pm = mesh_from_recipe(recipe)
    bare = _recipe_without_floor(recipe)
    cam, lens = recipe.camera, cell.lens.calibration
    tcp_T_cam = matrix_from_pose6(np.asarray(cell.tcp_T_cam, float))
    base_T_part = matrix_from_pose6(np.asarray(cell.base_T_part, float))
    err = cell.robot_error or {}
    st = math.hypot(err.get("translation_sd_mm", 0.0), err.get("systematic_translation_sd_mm", 0.0))
    sr = math.hypot(err.get("rotation_sd_rad", 0.0), err.get("systematic_rotation_sd_rad", 0.0))
    names = [e.name for e in recipe.entities]
    measure = make_measure({e.name: (e.a, e.b) for e in recipe.entities}, cam, tcp_T_cam, base_T_part,
                           focus_distance_mm=lambda s: lens.distance_from_counts(s.focus_counts), part=pm)
    scene = Scene(pm.mesh.vertices, pm.mesh.faces, entities={e.name: (e.a, e.b) for e in recipe.entities})
    out = []
    for s in plan.settings:
        T = invert(np.asarray(s.base_T_tcp, float) @ tcp_T_cam) @ base_T_part
        D = float(lens.distance_from_counts(s.focus_counts))
        N = float(lens.f_number_from_step(s.aperture_step))
        scale = float(s.exposure[0]) if s.exposure is not None else 1.0    # all committed plans: f/8
        exposure_us = float(cell.camera.exposure_us) * scale
        js = [names.index(n) for n in s.entities]
        bound = edge_sigma(T[None], bare, pm, entities=js, image_distance_mm=image_distance_thin_lens(
            cam.focal_length_mm, D), f_number=N, exposure_scale=scale)[0]
        recs = {n: dict(plan=plan_path, setting=s.index, entity=n, bound_px=float(b), length_err_px=[], fails=[])
                for n, b in zip(s.entities, bound)}
        for k in range(renders):
            g = np.random.default_rng([seed, s.index, k])
            dT = matrix_from_pose6(np.r_[g.normal(0, st, 3), g.normal(0, sr, 3)])
            res = render(scene, cam, dT @ T, focus_distance_mm=D, f_number=N, exposure_us=exposure_us, rng=g)
            got = measure(Frame(image=res.image, timestamp=0.0, exposure_us=exposure_us, gain_db=0.0, frame_id=k), s)
            for n in s.entities:
                m, tr = got[n], res.truth["entities"][n]
                if not m.ok:
                    recs[n]["fails"].append(m.reason[:80])
                    continue
                L_m = math.dist(m.quality["p1_px"], m.quality["p2_px"])
                recs[n]["length_err_px"].append(L_m - math.dist(tr["p1_px"], tr["p2_px"]))
        out += list(recs.values())
    return out


def summarise(rec: dict) -> dict:
    e = np.asarray(rec["length_err_px"], float)
    obs = float(np.sqrt(np.mean(e ** 2)) / math.sqrt(2.0)) if e.size else math.nan
    return dict(n=int(e.size), fails=len(rec["fails"]), bound_px=rec["bound_px"], observed_px=obs,
                ratio=obs / rec["bound_px"], implied_floor_px=math.sqrt(max(obs ** 2 - rec["bound_px"] ** 2, 0.0)),
                mean_px=float(e.mean() / math.sqrt(2.0)) if e.size else math.nan)


def sd_at_floor(plan_path: str, cell_path: str, floor_px: float) -> dict:
    """The plan's (uncertified) sd per entity at its own settings had it been planned with
    ``floor_px``: the budget's localisation term rescaled by hypot(bound, floor) /
    hypot(bound, the plan's floor) (the term is linear in the sd per endpoint coordinate), the
    other terms kept. -> {entity: (sd_mm now, sd_mm at floor_px, localisation now, at floor_px)}."""
    from controller.plan_model import Plan
    from drivers.cell_config import load_cell_config
    from planner.assessment import edge_sigma
    from planner.geometry import image_distance_thin_lens, invert, matrix_from_pose6
    from planner.mesh import mesh_from_recipe

    plan = Plan.load(ROOT / plan_path if not Path(plan_path).is_absolute() else plan_path)
    cell = load_cell_config(ROOT / cell_path)
    recipe = _recipe_for(plan)
    bare, pm, lens = _recipe_without_floor(recipe), mesh_from_recipe(recipe), cell.lens.calibration
    f_old = float(plan.model["parameters"]["measurement_noise"]["floor_px"])      # the floor it was planned with
    tcp_T_cam = matrix_from_pose6(np.asarray(cell.tcp_T_cam, float))
    base_T_part = matrix_from_pose6(np.asarray(cell.base_T_part, float))
    names = [e.name for e in recipe.entities]
    cap = plan.model["capability"]["entities"]
    out = {}
    for s in plan.settings:
        T = invert(np.asarray(s.base_T_tcp, float) @ tcp_T_cam) @ base_T_part
        D = float(lens.distance_from_counts(s.focus_counts))
        b = edge_sigma(T[None], bare, pm, entities=[names.index(n) for n in s.entities],
                       image_distance_mm=image_distance_thin_lens(recipe.camera.focal_length_mm, D),
                       f_number=float(lens.f_number_from_step(s.aperture_step)),
                       exposure_scale=float(s.exposure[0]) if s.exposure is not None else 1.0)[0]
        for n, bn in zip(s.entities, b):
            c = cap[n]
            if c["setting"] != s.index:
                continue
            loc = c["budget"]["localisation"]
            loc_new = loc * math.hypot(bn, floor_px) / math.hypot(bn, f_old)
            out[n] = (c["sd_mm"], math.sqrt(max(c["sd_mm"] ** 2 - loc ** 2, 0.0) + loc_new ** 2), loc, loc_new)
    return out


def _recipe_for(plan):
    from controller.recipe import load_recipe

    rs = [load_recipe(p) for p in sorted((ROOT / "config" / "recipes").glob("*.yaml"))]
    for r in rs:
        if r.digest == plan.recipe_digest:
            return r
    for r in rs:        # planned before the recipe's floor changed: same part and entities (floor 0 used here)
        if r.name == plan.recipe_name and [e.name for e in r.entities] == list(plan.entities):
            return r
    raise SystemExit(f"no recipe in config/recipes/ has the plan's recipe_digest {plan.recipe_digest[:12]} or name")


def merge(datas: list[dict]) -> dict:
    """One calibration from runs of other seeds: per (plan, setting, entity) the lengths pooled."""
    pooled: dict = {}
    for d in datas:
        for r in d["records"]:
            k = (r["plan"], r["setting"], r["entity"])
            if k not in pooled:
                pooled[k] = dict(r, length_err_px=[], fails=[])
            pooled[k]["length_err_px"] += r["length_err_px"]
            pooled[k]["fails"] += r["fails"]
    return {"renders_per_setting": sum(d["renders_per_setting"] for d in datas),
            "seed": [d["seed"] for d in datas], "records": list(pooled.values())}


def print_table(recs: list[dict]) -> None:
    for plan_path in dict.fromkeys(r["plan"] for r in recs):
        print(f"{plan_path}:")
        print(f"  {'setting':>7s} {'entity':13s} {'n':>3s} {'bound px':>9s} {'observed px':>11s} {'ratio':>6s} "
              f"{'mean px':>8s} {'implied floor':>13s}")
        for r in (r for r in recs if r["plan"] == plan_path):
            f = summarise(r)
            print(f"  {r['setting']:7d} {r['entity']:13s} {f['n']:3d} {f['bound_px']:9.4f} {f['observed_px']:11.4f} "
                  f"{f['ratio']:6.2f} {f['mean_px']:+8.4f} {f['implied_floor_px']:13.4f}"
                  + (f"  failed {f['fails']}x: {r['fails'][0]}" if f["fails"] else ""))


def main(argv=None) -> int:
    from planner.error_model.measurement_noise import floor_from_calibration

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("renders", nargs="?", type=int, default=12, help="renders per setting (default 12)")
    ap.add_argument("--write", default=None, metavar="FILE", help="store the per-entity records (JSON)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--merge", nargs="+", default=None, metavar="JSON", help="pool the records of earlier runs")
    ap.add_argument("--sd-at-floor", nargs=3, default=None, metavar=("PLAN", "CELL", "FLOOR_PX"),
                    help="print the plan's sd per entity at its settings had it been planned with FLOOR_PX")
    a = ap.parse_args(argv)
    if a.sd_at_floor:
        for n, (sd, sd_f, loc, loc_f) in sd_at_floor(a.sd_at_floor[0], a.sd_at_floor[1], float(a.sd_at_floor[2])).items():
            print(f"  {n:13s} sd {sd:.4f} -> {sd_f:.4f} mm (localisation {loc:.4f} -> {loc_f:.4f})")
        return 0
    t0 = time.perf_counter()
    if a.merge:
        data = merge([json.loads(Path(f).read_text()) for f in a.merge])
    else:
        recs = []
        for plan_path, cell_path in PLANS:
            recs += plan_records(plan_path, cell_path, a.renders, a.seed)
        data = {"renders_per_setting": a.renders, "seed": a.seed, "records": recs}
    print_table(data["records"])
    cal = floor_from_calibration(data)
    print(f"calibrated floor_px {cal['floor_px']:.4f} (the {cal['quantile']:.0%} quantile of the implied floor "
          f"{cal['quantile_px']:.4f} px x margin {cal['margin']}; pooled RMS implied {cal['pooled_px']:.4f} px; "
          f"{cal['entities']} entity-settings, {cal['lengths']} measured lengths)")
    print(f"{time.perf_counter() - t0:.0f} s")
    if a.write:
        Path(a.write).write_text(json.dumps(data, indent=1) + "\n")
        print(f"wrote {a.write}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
