"""``viper run``: plan (or load a plan), run the cell, decide every part, record, tell the PLC.

While it runs, the station toggles the PLC's ``heartbeat`` signal (when the cell's
map has one) every ``plc.heartbeat_period_s`` (controller/sequencer/heartbeat.py); it stops
when the run ends.

Default cell: the in-process simulated cell (config/cells/sim.yaml). There the simulated
PLC presents parts whose true sizes are drawn around nominal (sim/sim_cell.py), the
rendering camera renders each part from the pose the arm actually reached, and the
summary compares every verdict with the truth.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

DEFAULT_CELL = "config/cells/sim.yaml"


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="run the inspection cell (default: the simulated cell)")
    p.add_argument("recipe")
    p.add_argument("--cell", default=None, help=f"cell config (default {DEFAULT_CELL})")
    p.add_argument("--plan", help="a plan file from `viper plan` (default: plan now)")
    p.add_argument("--parts", type=int, default=5, help="number of parts (default 5)")
    p.add_argument("--db", default="results/viper.db", help="SQLite results store (default results/viper.db)")
    p.add_argument("--images", choices=("all", "failures", "none"), default="failures",
                   help="which images to keep (default: failures)")
    p.add_argument("--image-dir", default=None, help="image folder (default: next to the database)")
    p.add_argument("--optimizer", default="default", help="planner optimizer when planning now")
    p.add_argument("--seed", type=int, default=None, help="seed for planning and the simulated parts")
    p.add_argument("--scale-sd", type=float, default=0.0015,
                   help="sim only: relative spread of the simulated parts' true size (default 0.0015)")
    p.set_defaults(func=run)


def _cell_path(args) -> str:
    if args.cell:
        return args.cell
    here = Path(DEFAULT_CELL)
    if here.is_file():
        return str(here)
    return str(Path(__file__).resolve().parents[1] / DEFAULT_CELL)


def _plan(args, recipe, cell_cfg):
    """The plan the sequencer runs (controller.plan_model.Plan), planning now if needed."""
    from controller.plan_model import Plan

    if args.plan:
        return Plan.load(args.plan), args.plan
    from controller.cli.plan import load_cell
    from planner.coverage import plan_recipe

    kin, tables = load_cell(_cell_path(args))
    print(f"planning {recipe.name} ...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    planned = plan_recipe(recipe, cell=kin, optimizer=args.optimizer, seed=args.seed, lens_tables=tables)
    if not planned.complete:
        missing = ", ".join(u.name for u in planned.unmeasured) or "?"
        raise ValueError(f"the plan is incomplete: no setting measures {missing} at the threshold; "
                         f"run `viper plan` for the report. Nothing was moved.")
    out = Path(args.db).with_name("plan.yaml")
    out.parent.mkdir(parents=True, exist_ok=True)
    planned.dump(out)
    print(f"planned {len(planned.settings)} settings in {time.perf_counter() - t0:.1f} s -> {out}",
          file=sys.stderr, flush=True)
    return Plan.load(out), str(out)


def _check_camera(recipe, cell_cfg):
    """A real camera must be the one the recipe (and so the plan) was computed for."""
    if cell_cfg.camera.backend == "sim":
        return
    intr = getattr(cell_cfg.camera, "intrinsics", None)
    if intr is None:
        return
    rc = recipe.camera
    pairs = [("width_px", rc.width_px), ("height_px", rc.height_px), ("focal_length_mm", rc.focal_length_mm)]
    for fld, want in pairs:
        have = getattr(intr, fld, None)
        if have is not None and not math.isclose(float(have), float(want), rel_tol=1e-6):
            from drivers.errors import ConfigError
            raise ConfigError(cell_cfg.source if hasattr(cell_cfg, "source") else "cell",
                              f"camera.intrinsics.{fld}", f"{have} differs from the recipe's {want}")


def _check_plan_cell(plan, cell_cfg, plan_src: str) -> None:
    """A plan's flange poses hold only for the hand-eye and fixture it was planned with:
    refuse a plan from another cell geometry before anything moves."""
    from controller.sequencer.engine import pose_error
    from drivers.errors import ConfigError
    from planner.geometry import matrix_from_pose6

    checks = [("tcp_T_cam", "tcp_T_cam", plan.tcp_T_cam, cell_cfg.tcp_T_cam),
              ("model.base_T_part", "base_T_part", (plan.model or {}).get("base_T_part"), cell_cfg.base_T_part)]
    for fld, name, planned, cell_pose in checks:
        if planned is None:
            continue
        dt, dr = pose_error(np.asarray(planned, float), matrix_from_pose6(np.asarray(cell_pose, float)))
        if dt > 1e-3 or dr > 1e-6:
            raise ConfigError(plan_src, fld, f"planned for another cell: differs from {cell_cfg.file}'s {name} "
                                             f"by {dt:.3f} mm / {dr:.2e} rad; re-plan with this cell")


def run(args) -> int:
    from controller.sequencer.cycle import CycleConfig, run_parts
    from controller.sequencer.engine import RunEngine, stop_on_sigint
    from controller.sequencer.heartbeat import Heartbeat
    from controller.measure.engine import make_measure
    from planner.geometry import matrix_from_pose6
    from planner.mesh import mesh_from_recipe
    from controller.recipe import load_recipe
    from controller.store import ResultsStore
    from drivers.cell_config import load_cell_config
    from drivers.factory import build_cell

    if args.parts < 1:
        raise ValueError(f"--parts: must be >= 1, got {args.parts}")
    recipe = load_recipe(args.recipe)
    cell_path = _cell_path(args)
    cell_cfg = load_cell_config(cell_path)
    _check_camera(recipe, cell_cfg)
    plan, plan_src = _plan(args, recipe, cell_cfg)
    _check_plan_cell(plan, cell_cfg, plan_src)
    seed = recipe.planner.seed if args.seed is None else args.seed

    cell = build_cell(cell_cfg)
    calibration = cell_cfg.lens.calibration
    supply = None
    if cell_cfg.camera.backend == "sim":
        supply = _wire_sim_cell(cell, cell_cfg, recipe, calibration, seed, args)

    Path(args.db).parent.mkdir(parents=True, exist_ok=True)
    image_dir = args.image_dir or str(Path(args.db).with_name("images"))
    store = ResultsStore(args.db, image_dir=image_dir, image_policy=args.images)
    measure = make_measure({e.name: (e.a, e.b) for e in recipe.entities}, recipe.camera,
                           matrix_from_pose6(np.asarray(cell_cfg.tcp_T_cam, float)),
                           matrix_from_pose6(np.asarray(cell_cfg.base_T_part, float)),
                           focus_distance_mm=lambda s: calibration.distance_from_counts(s.focus_counts),
                           part=mesh_from_recipe(recipe))   # CAD corners for the endpoints
    config = CycleConfig.from_cell_config(cell_cfg)
    engine = RunEngine(cell, measure=measure)
    seen = []

    def on_part(outcome):
        line = outcome.line()
        if supply is not None:
            good = all(supply.conforms(int(outcome.part_id)).values())
            line += f"   truth: {'in' if good else 'OUT of'} tolerance"
        seen.append(outcome.part_id)
        print(f"[{len(seen):>3}/{args.parts}] {line}", flush=True)

    heartbeat = Heartbeat.for_cell(cell)
    beat = f"; PLC heartbeat every {heartbeat.period_s:g} s" if heartbeat is not None else ""
    print(f"running {args.parts} part(s) on {cell_cfg.name} with {plan_src} "
          f"({len(plan.settings)} settings); results -> {args.db}{beat}", flush=True)
    try:
        if heartbeat is not None:
            heartbeat.start()         # writes once the engine has connected the PLC (Reset)
        with stop_on_sigint(engine):
            summary = run_parts(cell, plan, recipe, store, measure, args.parts, on_part=on_part,
                                config=config, engine=engine)
    finally:
        try:
            if heartbeat is not None:
                heartbeat.stop()      # before the PLC link closes: leaves the bit at 0
        finally:
            cell.close()
            store.close()
    print(summary.text())
    if heartbeat is not None and heartbeat.failures:
        print(f"PLC heartbeat: {heartbeat.failures} write(s) failed, {heartbeat.writes} succeeded",
              file=sys.stderr)
    if supply is not None:
        _truth_report(summary, supply)
    return 0 if summary.ended_by == "done" else 1


def _wire_sim_cell(cell, cell_cfg, recipe, calibration, seed, args):
    """Sim camera: parts of known true size (a function of the part id the PLC presents),
    rendered with the recipe's camera from the arm's true pose. The wiring belongs to sim
    (``viper.sim_cell`` entry point: sim.sim_cell.wire_run); this passes it what only the
    controller knows (the recipe's mesh, entities and camera, the cell's frames)."""
    from importlib.metadata import entry_points

    from planner.geometry import matrix_from_pose6
    from planner.mesh import mesh_from_recipe

    mesh = mesh_from_recipe(recipe)
    if mesh is None:
        raise ValueError(f"{recipe.source}: part.mesh: the simulated cell needs the part's mesh to render it")
    wiring = [ep for ep in entry_points(group="viper.sim_cell") if ep.name == "wire_run"]
    if not wiring:
        raise ValueError("camera.backend: a sim camera needs the simulated cell (package sim), "
                         "which is not installed")
    ents = {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in recipe.entities}
    return wiring[0].load()(cell, cell_cfg, vertices=np.asarray(mesh.mesh.vertices),
                            faces=np.asarray(mesh.mesh.faces), entities=ents, camera_model=recipe.camera,
                            calibration=calibration,
                            tcp_T_cam=matrix_from_pose6(np.asarray(cell_cfg.tcp_T_cam, float)),
                            base_T_part=matrix_from_pose6(np.asarray(cell_cfg.base_T_part, float)),
                            seed=seed, parts=args.parts, scale_sd=args.scale_sd)


def _truth_report(summary, supply):
    agree = 0
    false_accept = false_reject = 0
    n = 0
    for o in summary.outcomes:
        truth = all(supply.conforms(int(o.part_id)).values())
        passed = o.verdict == "pass"
        n += 1
        agree += truth == passed
        false_accept += passed and not truth
        false_reject += truth and not passed
    if n:
        print(f"against the simulated truth: {agree}/{n} verdicts right, {false_accept} false accept(s), "
              f"{false_reject} false reject(s)")
