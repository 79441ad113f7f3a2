"""``viper plan``: the inspection plan of a recipe (sensor settings, lens, order).

Exit codes: 0 a complete plan was written; 2 bad input (recipe, cell, options);
3 the recipe cannot be fully planned (some entity has no setting meeting the
threshold; the report names it, its best probability and the binding
constraint), or with --window no schedule of full settings (reachable, P at the
threshold, lens settable) covers the window -- no plan file is written then, so
nothing claims success.

--window T0,T1: the scheduled entities (--schedule-entities, default all) are
measured by settings scheduled around the cell's moving obstacles, each with its
time window (s after the part trigger) in the plan (``window_s``); they replace
the ordinary settings for those entities and run first, sorted by t0.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from controller.cli.defaults import DEFAULT_CELL, cell_path  # noqa: E402
from controller.cli.text import fail as _fail  # noqa: E402
from controller.cli.text import seed_value  # noqa: E402
from planner.optimize.result import OPTIMIZERS  # noqa: E402


def register(subparsers) -> None:
    p = subparsers.add_parser("plan", help="plan the sensor settings of a recipe", description=__doc__)
    p.add_argument("recipe", help="recipe file (config/recipes/*.yaml)")
    p.add_argument("--cell", help="cell config (config/cells/*.yaml): reachability, clearance, flange poses, "
                                  f"lens commands and the tour from the home pose (default {DEFAULT_CELL}, the "
                                  "cell `viper run` uses)")
    p.add_argument("--no-cell", action="store_true",
                   help="plan for no cell: no reachability, flange poses or lens commands (a plan the sequencer "
                        "refuses; for studying the optics alone)")
    p.add_argument("-o", "--output", default="plan.yaml", help="plan file to write (default plan.yaml; "
                                                                ".json for JSON)")
    p.add_argument("--optimizer", choices=OPTIMIZERS, default=None,
                   help="pose optimizer (default: the recipe's planner.optimizer, else 'default')")
    p.add_argument("--seed", type=seed_value, default=None, help="random seed (default: the recipe's planner.seed)")
    p.add_argument("--groups", choices=("auto", "aspect", "none"), default="auto",
                   help="entity groups the optimizer also plans for: auto (every pair, for 3-5 entities), "
                        "aspect (the candidate groups of the part's aspect graph, seed 001 sec. 3.4), none")
    p.add_argument("--json", action="store_true", help="print the plan summary as JSON on stdout")
    p.add_argument("--part-form", action="store_true",
                   help="form-aware cover: a setting must meet the threshold with the budget's part_form term "
                        "too, else be within 0.02 of the best P with it (docs/planning.md); and each entity is "
                        "corrected for its shared corners' move from its neighbours' measured lengths "
                        "(model.corner_correction, docs/planning.md)")
    p.add_argument("--corner-correction", dest="corner_correction", action="store_true", default=True,
                   help="the shared-corner correction (the default): each entity is corrected for its shared "
                        "corners' move from its neighbours' measured lengths (docs/planning.md)")
    p.add_argument("--no-corner-correction", dest="corner_correction", action="store_false",
                   help="decide on the raw lengths (the part_form term uncorrected)")
    p.add_argument("--window", metavar="T0,T1",
                   help="time window (s) of the cycle: schedule settings around the cell's moving obstacles "
                        "(seed 002 sec. 3; needs --cell with obstacles)")
    p.add_argument("--min-interval", type=float, default=1.0, metavar="S",
                   help="shortest interval the temporal search may halve to (s, > 0; default 1)")
    p.add_argument("--schedule-entities", metavar="NAMES",
                   help="entities to schedule: comma-separated groups, each scheduled on its own; '+' joins "
                        "entities that must share the scheduled settings (e.g. a+b,c; default: all, jointly)")
    p.set_defaults(func=run)


def _Progress():
    """The planner's progress on stderr: the tqdm bar `viper run` shows too
    (controller/cli/progress.py:PlanningBar)."""
    from controller.cli.progress import PlanningBar

    return PlanningBar()




def planning_cell(path: str):
    """What planning takes from a cell config file, read once: (planner.kinematics.Cell, lens
    tables dict, the calibration sd for the budget or None: controller/calibrate/budget.py).
    ConfigError on bad input, an unreachable home pose included. `viper plan`, `viper run` and `viper plan-batch` plan from it alike."""
    from controller.calibrate.budget import budget_calibration
    from controller.plan_checks import cell_kinematics
    from drivers.cell_config import load_cell_config
    c = load_cell_config(path)
    kin, cal = cell_kinematics(c), budget_calibration(c)
    if c.raw.get("fiducials") is not None:   # image-referenced settings: planner/fiducial_view.py
        import dataclasses

        from controller.measure.fiducial_pose import Fiducials
        from planner.calibration_term import CalibrationSd
        layout = Fiducials.from_section(c.raw["fiducials"]).layout()
        kin, cal = dataclasses.replace(kin, fiducials=layout), dataclasses.replace(cal or CalibrationSd(), fiducials=layout)
    return kin, c.lens.calibration.as_tables(), cal


def load_cell(path: str):
    """(planner.kinematics.Cell, lens tables dict) of a cell config file (:func:`planning_cell`)."""
    kin, tables, _ = planning_cell(path)
    return kin, tables


def warn_mesh(recipe, path, out=None) -> None:
    """Print the part mesh's problems the loader worked around (holes, winding, normals), once:
    the planner's own MeshWarnings about the same mesh are silenced afterwards."""
    import warnings

    from planner.mesh import MeshWarning

    inline = f"{recipe.source}: part: "
    for w in recipe.extra.get("mesh_warnings", []):
        print(f"viper: warning: {path}: part.mesh: {w.removeprefix(inline)}", file=out or sys.stderr)
    warnings.simplefilter("ignore", MeshWarning)


def summary(plan, seconds: float) -> dict:
    import numpy as np
    from planner.geometry import invert
    cap = plan.model.get("capability", {}) or {}
    tol = {e.name: e.tolerance_mm for e in plan.entities}
    out = {"recipe": plan.recipe_name, "complete": plan.complete, "settings": [], "unmeasured": [],
           "worst_probability": (plan.worst_probability if np.isfinite(plan.worst_probability) else None),
           "planning_time_s": seconds,
           "n_settings": len(plan.settings)}
    recipe_n = ((plan.model.get("parameters") or {}).get("camera") or {}).get("f_number")   # the recipe's stop
    for s in plan.settings:
        W = invert(np.asarray(s.cam_T_part))
        out["settings"].append({
            "index": s.index, "camera_position_mm": W[:3, 3].round(2).tolist(),
            "viewing_direction": W[:3, 2].round(4).tolist(), "focus_distance_mm": s.focus_distance_mm,
            "f_number": s.f_number, "focus_counts": s.focus_counts, "aperture_step": s.aperture_step,
            "window_s": None if s.window_s is None else [float(v) for v in s.window_s],
            "exposure_scale": s.exposure_scale,          # x the cell's camera.exposure_us (None: fixed)
            # stopped down from the recipe's f-number to hold the depth range in focus (planner/optics.py lens_stop)
            "stopped_down_from": (recipe_n if recipe_n and s.f_number and s.f_number > recipe_n * (1 + 1e-12)
                                  else None),
            "entities": [{"name": e.name, "probability": e.probability, "binding": e.binding,
                          **_capability_keys(cap.get("entities", {}).get(e.name, {}))}
                         for e in s.entities]})
    for u in plan.unmeasured:
        out["unmeasured"].append({"name": u.name, "best_probability": u.best_probability,
                                  "binding": u.binding, "reason": u.reason,
                                  "best_u95_mm": u.best_u95_mm, "requirement_mm": u.requirement_mm,
                                  "tolerance_mm": tol.get(u.name)})
    out["part_form"] = bool(plan.model.get("part_form"))      # planned with --part-form (form-aware cover)
    out["corner_correction"] = bool(plan.model.get("corner_correction"))   # --part-form / --corner-correction
    for key in ("certified", "false_reject_rate", "false_accept_rate", "p_conforming", "basis", "k"):
        if key in cap:
            out[key] = cap[key]
    return out


CAPABILITY_KEYS = ("basis", "tolerance_mm", "k", "requirement_mm", "u95_mm", "tur", "predicted_cg", "budget",
                   "shared_sd_mm", "independent_sd_mm", "process_sd_mm", "false_reject_rate", "false_accept_rate",
                   "part_form_uncorrected_mm", "corner_correction")


def _capability_keys(rec: dict) -> dict:
    """The per-entity keys of `viper plan --json` from the plan's capability record."""
    return {k: rec[k] for k in CAPABILITY_KEYS if k in rec}


def print_table(summ: dict, out=None) -> None:
    out = sys.stdout if out is None else out
    for s in summ["settings"]:
        x, y, z = s["camera_position_mm"]
        vx, vy, vz = s["viewing_direction"]
        lens = f"focus {s['focus_distance_mm']:.1f} mm  f/{s['f_number']:.3g}"
        if s["focus_counts"] is not None:
            lens += f"  (counts {s['focus_counts']}, aperture step {s['aperture_step']})"
        if s.get("window_s"):
            lens += f"; window [{s['window_s'][0]:g}, {s['window_s'][1]:g}] s"
        if s.get("exposure_scale") is not None:
            lens += f"; exposure x {s['exposure_scale']:.3g}"
        if s.get("stopped_down_from"):
            lens += f"; stopped down from the recipe's f/{s['stopped_down_from']:g} to hold its entities' depth range in focus"
        print(f"setting {s['index']}: camera at ({x:.1f}, {y:.1f}, {z:.1f}) mm looking ({vx:+.3f}, {vy:+.3f}, "
              f"{vz:+.3f}); {lens}", file=out)
        print(f"    {'entity':<16} {'tol mm':>7} {'bound mm':>9} {'P':>9} {'U95 mm':>8} {'TUR':>6} {'Cg':>6}  "
              f"budget sd um (robot rep/sys, localisation, quantization, part form, calibration)  binding", file=out)
        for e in s["entities"]:
            b = e.get("budget") or {}
            bud = "/".join(_fmt_um(b.get(t)) for t in ("robot_repeatability", "robot_systematic", "localisation",
                                                       "quantization", "part_form", "calibration"))
            print(f"    {e['name']:<16} {_fmt(e.get('tolerance_mm'), '7.3f')} {_fmt(e.get('requirement_mm'), '9.4f')} "
                  f"{e['probability']:>9.6f} {_fmt(e.get('u95_mm'), '8.4f')} {_fmt(e.get('tur'), '6.1f')} "
                  f"{_fmt(e.get('predicted_cg'), '6.2f')}  {bud:<57} {e['binding']}", file=out)
            if "fiducial_pose" in b:     # image-referenced (the cell's fiducials): the PnP pose, not the arm
                print(f"    {'':<16} pose from the fixture's markers: PnP term {_fmt_um(b['fiducial_pose'])} um in "
                      f"place of the robot terms", file=out)
            if e.get("false_reject_rate") is not None:
                print(f"    {'':<16} process sd {e['process_sd_mm']:.4f} mm: predicted false rejects "
                      f"{100 * e['false_reject_rate']:.3g} % of good parts, false accepts "
                      f"{e['false_accept_rate']:.2e} per part", file=out)
    for u in summ["unmeasured"]:
        extra = ""
        if u.get("requirement_mm") is not None:
            u95 = "inf (lost endpoints)" if u.get("best_u95_mm") is None else f"{u['best_u95_mm']:.4f} mm"
            extra = (f"; best achievable U95 {u95} against the bound {u['requirement_mm']:.4f} mm "
                     f"(tolerance {u['tolerance_mm']:g} mm)")
        print(f"NOT MEASURABLE: {u['name']}: best P {u['best_probability']:.4f}, binding {u['binding']}{extra}: "
              f"{u['reason']}", file=out)
    if summ.get("false_reject_rate") is not None:
        print(f"per part: this plan scraps {100 * summ['false_reject_rate']:.3g} % of good parts and accepts "
              f"{summ['false_accept_rate']:.2e} nonconforming parts per part inspected (predicted, process "
              f"spread of the recipe; {'certified' if summ.get('certified') else 'not yet certified by a study'})",
              file=out)
    wp = summ["worst_probability"]
    wp = "-" if wp is None else f"{wp:.6f}"
    print(f"total: {summ['n_settings']} settings, worst P {wp}, planning time {summ['planning_time_s']:.1f} s, "
          f"{'complete' if summ['complete'] else 'INCOMPLETE'}", file=out)


def _fmt(v, spec: str) -> str:
    width = int(spec.split(".")[0]) if spec.split(".")[0] else 0
    return format(v, spec) if isinstance(v, (int, float)) and v == v else "-".rjust(width)


def _fmt_um(v) -> str:
    return "-" if v is None else f"{v * 1e3:.1f}"


def run(args) -> int:
    from drivers.errors import ConfigError
    from controller.recipe import load_recipe
    try:
        recipe = load_recipe(args.recipe)
    except ConfigError as exc:
        return _fail(str(exc))
    warn_mesh(recipe, args.recipe)
    cell = tables = camera_calibration = None
    if args.cell and args.no_cell:
        return _fail("--cell and --no-cell: give one")
    if not args.no_cell:
        if not args.cell:
            print(f"viper: planning for the default cell {DEFAULT_CELL} (--cell FILE for another)", file=sys.stderr)
        try:
            cell, tables, camera_calibration = planning_cell(cell_path(args.cell))
        except ConfigError as exc:
            return _fail(str(exc))
    optimizer = args.optimizer or recipe.planner.optimizer      # the recipe's is checked at load
    why = _unwritable_output(args.output)   # checked before the (long) planning
    if why:
        return _fail(f"-o {args.output}: cannot write the plan there: {why}; nothing planned")
    window = None
    if args.window:                          # checked before the (long) planning
        window = _window_args(args, recipe)
        if isinstance(window, int):
            return window
    from planner.coverage import plan_recipe
    correct = args.part_form or args.corner_correction     # the shared-corner correction (planner/corner_plan.py)
    t0 = time.perf_counter()
    try:
        bar = _Progress()
        try:
            plan = plan_recipe(recipe, cell=cell, optimizer=optimizer, seed=args.seed, progress=bar,
                               lens_tables=tables, groups=args.groups, camera_calibration=camera_calibration,
                               part_form=args.part_form, corner_correction=correct)
        finally:
            bar.close()
    except ValueError as exc:       # mesh problems (MeshError), bad geometry
        return _fail(f"{args.recipe}: {exc}")
    seconds = time.perf_counter() - t0
    summ = summary(plan, seconds)
    if window is None or not plan.complete:  # with --window: the plan as written, once scheduled
        _show(summ, args.json)
    if not plan.complete:
        names = ", ".join(_unmeasured_text(u, plan) for u in plan.unmeasured) or "(no setting found)"
        return _fail(f"{args.recipe}: cannot plan every entity ({names}); no plan written", 3)
    if window is not None:
        t0w, t1w, groups, obstacles = window
        plan, code = _schedule(args, recipe, plan, cell, tables, t0w, t1w, groups, obstacles,
                               calibration=camera_calibration)
        if code:
            return code
        if correct:                          # the capability record was rebuilt for the windowed settings
            from planner.corner_plan import correct_plan
            correct_plan(plan, recipe, cover=args.part_form)
        summ = summary(plan, time.perf_counter() - t0)   # the plan as written: windowed settings included
        _show(summ, args.json)
    try:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        plan.dump(args.output)
    except OSError as exc:
        return _fail(f"cannot write {args.output}: {exc.strerror or exc}")
    if cell is None:
        print("viper: note: planned without a cell (--no-cell): no reachability check, flange poses or lens "
              "commands; the sequencer will refuse this plan", file=sys.stderr)
    print(f"plan written to {args.output}", file=sys.stderr)
    return 0


def _unwritable_output(output: str) -> str | None:
    """Why the plan file ``output`` cannot be written (its folder made if missing), or None;
    nothing is left behind (controller/cli/folders.py)."""
    from controller.cli.folders import unwritable_folder

    out = Path(output)
    if out.is_dir():
        return "it is a folder"
    if out.exists():
        try:
            with open(out, "a"):            # opened, not written: the file is left as it was
                pass
        except OSError as exc:
            return exc.strerror or str(exc)
        return None
    return unwritable_folder(out.parent)


def _show(summ: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(summ, indent=1, default=float))
    else:
        print_table(summ)


def _unmeasured_text(u, plan) -> str:
    """One unmeasured entity for the exit-3 line: its name, best P and, when the probability
    binds, the best achievable U95 against the bound and the tolerance."""
    if u.requirement_mm is None:
        return f"{u.name}: best P {u.best_probability:.4f}, binding {u.binding}"
    tol = next((e.tolerance_mm for e in plan.entities if e.name == u.name), float("nan"))
    u95 = "inf" if u.best_u95_mm is None else f"{u.best_u95_mm:.4f} mm"
    return (f"{u.name}: best P {u.best_probability:.4f} of |error| <= {u.requirement_mm:.4f} mm, best U95 {u95}, "
            f"tolerance {tol:g} mm")


def _window_args(args, recipe):
    """--window, --min-interval, --schedule-entities, --cell checked -> (t0, t1, entities,
    obstacles), or the exit code of a failure."""
    from drivers.errors import ConfigError
    from drivers.cell_config import load_cell_config
    from planner.obstacles import check_min_interval, obstacles_from_cell

    if not args.cell:
        return _fail("--window: needs --cell (the obstacles and their trajectories are in the cell config)")
    try:
        t0, t1 = (float(v) for v in args.window.split(","))
    except ValueError:
        return _fail(f"--window: expected T0,T1 in seconds, got {args.window!r}")
    if not (t0 >= 0 and t1 > t0 and t1 < float("inf")):
        return _fail(f"--window: need 0 <= T0 < T1 (seconds after the part trigger), got {args.window!r}")
    try:
        check_min_interval(args.min_interval, "<arguments>", "--min-interval")
        obstacles = obstacles_from_cell(load_cell_config(args.cell))
    except ConfigError as exc:
        return _fail(str(exc))
    if args.schedule_entities:
        groups = [[e.strip() for e in g.split("+") if e.strip()] for g in args.schedule_entities.split(",")]
    else:
        groups = [[x.name for x in recipe.entities]]
    flat = [e for g in groups for e in g]
    unknown = [e for e in flat if e not in {x.name for x in recipe.entities}]
    if unknown:
        return _fail(f"--schedule-entities: unknown entit{'y' if len(unknown) == 1 else 'ies'} {', '.join(unknown)}")
    if not all(groups) or len(set(flat)) != len(flat):
        return _fail(f"--schedule-entities: an empty group or an entity named twice in {args.schedule_entities!r}")
    return t0, t1, groups, obstacles


def _schedule(args, recipe, plan, cell, tables, t0, t1, groups, obstacles, calibration=None):
    """--window: the temporal interval search against the cell's moving obstacles for each
    group of entities, each viewpoint made a full sequencer setting
    (planner.optimize.mvp.setting_for_viewpoint); the scheduled settings replace the
    ordinary ones for their entities (planner.plan.apply_schedule) and the schedule is
    recorded in ``model.schedule``. -> (plan, 0) or (None, exit code)."""
    from drivers.errors import ConfigError
    from planner.schedule import schedule_for_recipe
    from planner.coverage import capability_of
    from planner.plan import apply_schedule

    say = sys.stderr if args.json else sys.stdout      # --json: stdout holds the JSON summary only
    if not obstacles:
        print(f"viper: note: {args.cell} declares no obstacles: each group gets one setting over the "
              "whole window", file=sys.stderr)
    entries, dicts = [], []
    for group in groups:
        try:
            seed = recipe.planner.seed if args.seed is None else args.seed
            sched, d = schedule_for_recipe(recipe, obstacles, t0, t1, args.min_interval, entities=group, cell=cell,
                                           lens_tables=tables, seed=seed, rng=seed)
        except ConfigError as exc:
            return None, _fail(str(exc))
        except ValueError as exc:
            return None, _fail(f"--window: {exc}")
        print(f"schedule over [{t0:g}, {t1:g}] s against {len(obstacles)} moving obstacle(s) for "
              f"{', '.join(d['entities'])}:", file=say)
        for e in sched.entries:
            st = e.setting.setting
            pos = [round(float(v), 1) for v in e.setting.viewpoint.position]
            ps = ", ".join(f"{x.name} P {x.probability:.4f}" for x in st.entities)
            print(f"  [{e.t0:g}, {e.t1:g}] s  camera at {pos}  focus counts {st.focus_counts}, aperture step "
                  f"{st.aperture_step}; {ps}", file=say)
        if not d["complete"]:
            return None, _fail(f"{args.recipe}: no schedule for {'+'.join(group)} covers [{t0:g}, {t1:g}] s down "
                               f"to {args.min_interval:g} s intervals ({d.get('message', '')}); no plan written", 3)
        for entry in d["settings"]:
            entry["entities"] = list(d["entities"])
        entries += sched.entries
        dicts.append(d)
    names = [n for d in dicts for n in d["entities"]]
    out = apply_schedule(plan, [e.setting.setting for e in entries], names)
    # the capability record describes the settings as written: the windowed ones at their own
    # poses, the ordinary ones under their new indices (a stale record would name settings
    # that no longer measure its entities, and the decision reads its split there)
    out.model["capability"] = capability_of(out.settings, recipe, calibration)
    flat = [entry for d in dicts for entry in d["settings"]]
    for entry, e in zip(flat, entries):
        entry["setting_index"] = next(s.index for s in out.settings if s.window_s == e.setting.setting.window_s
                                      and [x.name for x in s.entities] == entry["entities"])
    out.model["schedule"] = {
        "window_s": [float(t0), float(t1)], "min_interval_s": float(args.min_interval), "complete": True,
        "entities": names, "groups": [list(d["entities"]) for d in dicts],
        "message": "; ".join(d["message"] for d in dicts), "failed_at": None,
        "settings": sorted(flat, key=lambda x: x["setting_index"])}
    print(f"plan order: {len(entries)} windowed setting(s) first (by t0), then "
          f"{len(out.settings) - len(entries)} ordinary setting(s)", file=say)
    for msg in occluded_unwindowed(out, recipe, obstacles, t0, t1):
        print(f"viper: warning: {msg}", file=sys.stderr)
    return out, 0


def occluded_unwindowed(plan, recipe, obstacles, t0: float, t1: float, n_points: int = 5) -> list[str]:
    """Ordinary (unwindowed) settings whose sight lines to an entity (n_points along it) meet
    a moving obstacle's swept volume over [t0, t1]: such a setting may be occluded when it
    runs (the planner does not know when). One message per setting and entity."""
    import numpy as np
    from planner.geometry import invert
    from planner.obstacles import swept_volumes

    vols = swept_volumes(obstacles, t0, t1)
    ends = {e.name: (np.asarray(e.a, float), np.asarray(e.b, float)) for e in recipe.entities}
    s_ = np.linspace(0.0, 1.0, n_points)[:, None]
    out = []
    for st in plan.settings:
        if st.window_s is not None:
            continue
        W = invert(np.asarray(st.cam_T_part, float))[:3, 3]
        for e in st.entities:
            a, b = ends[e.name]
            targets = a + s_ * (b - a)
            hit = [v.name for v in vols if v.occludes(np.repeat(W[None], n_points, 0), targets).any()]
            if hit:
                out.append(f"setting {st.index} (no time window) sees {e.name} through the swept volume of "
                           f"{', '.join(hit)} over [{t0:g}, {t1:g}] s: it may be occluded when it runs; "
                           f"schedule it (--schedule-entities) to be sure")
    return out


def main(argv=None) -> int:          # for running this command alone: python -m controller.cli.plan
    import argparse
    ap = argparse.ArgumentParser(prog="viper")
    sub = ap.add_subparsers(dest="cmd", required=True)
    register(sub)
    args = ap.parse_args(["plan"] + list(sys.argv[1:] if argv is None else argv))
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
