"""The ``viper`` command line.

Subcommands are registered by small modules (``controller/cli/*.py``, each with
``register(subparsers)``); this file owns the common ones (evaluate, curve, check)
and turns every anticipated error into ``viper: <message>`` and a non-zero exit code.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from importlib.metadata import entry_points

import numpy as np

from controller.cli.text import plain_parser
from controller.cli import aspect as aspect_cmd
from controller.cli import hmi as hmi_cmd
from controller.cli import measure as measure_cmd
from controller.cli import plan as plan_cmd
from controller.cli import plan_batch as plan_batch_cmd
from controller.cli import report as report_cmd
from controller.cli import run as run_cmd
from controller.cli import setup as setup_cmd
from controller.cli import study as study_cmd
from controller.cli import calibrate as calibrate_cmd
from controller.cli import curve as curve_cmd
from controller.cli import view as view_cmd
from controller.cli.poses import add_pose_arguments, cam_T_part_from_args, load_cell_or_none
from controller.lease import LeaseError
from controller.store import StoreError
from drivers.errors import ConfigError, DeviceError

# 0 done; 1 a run or device failure; 2 bad input; 3 incomplete plan (viper plan); 4 internal error
EXIT_OK, EXIT_FAIL, EXIT_USAGE, EXIT_INCOMPLETE, EXIT_INTERNAL = 0, 1, 2, 3, 4

# Subcommand modules; each registers itself. Commands of packages outside the controller
# (``viper sim``: sim/cli.py) plug in through the ``viper.commands`` entry-point group.
COMMAND_MODULES = (plan_cmd, plan_batch_cmd, run_cmd, view_cmd, measure_cmd, report_cmd, setup_cmd, aspect_cmd, study_cmd,
                   calibrate_cmd, hmi_cmd)

# ------------------------------------------------------------- evaluate


def _fmt(v, spec):
    """``v`` formatted by ``spec``; "n/a" (right-aligned to the spec's width: the columns stay
    apart) for a missing or non-finite value."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        width = spec[:len(spec) - len(spec.lstrip("0123456789"))]
        return "n/a".rjust(int(width) if width else 0)
    return format(v, spec)


def _num(v):
    v = float(v)
    return v if math.isfinite(v) else None


def evaluate_pose(recipe, cam_T_part, model, optics=None):
    """The error model at one pose. ``optics`` (evaluate_constraints' record): the edge model's sd
    at the lens setting evaluate prints (its d_optimal and stop, and that stop's exposure), as
    the planner takes a setting's budget (planner/coverage.py _edge_at_setting); without it, or
    where no real image exists, at the recipe's f-number with the allowed blur circle (a
    candidate's budget)."""
    from planner.error_model.models import evaluate

    A, B = recipe.endpoints
    sig = None
    if recipe.planner.measurement_noise.model == "edge":      # the edge model's sd at this pose
        from planner.coverage import edge_sigma
        from planner.mesh import mesh_from_recipe
        part = mesh_from_recipe(recipe)
        d, n = (None, None) if optics is None else (optics.get("d_optimal_mm"), optics.get("f_number"))
        if d is None or n is None:
            sig = edge_sigma(cam_T_part[None], recipe, part)
        else:
            from planner.exposure import setting_exposure_scale
            sig = edge_sigma(cam_T_part[None], recipe, part, image_distance_mm=d, f_number=n,
                             exposure_scale=setting_exposure_scale(cam_T_part, recipe, part, n))
    res = evaluate(cam_T_part[None], A, B, recipe.camera, recipe.pose_error, recipe.planner.measurement_noise,
                   recipe.accuracy_for(), model, rng=np.random.default_rng(recipe.planner.seed), sigma_px=sig)
    thr = recipe.requirements.probability_threshold
    ents = []
    for j, e in enumerate(recipe.entities):
        P = float(res.probability[0, j])
        ents.append({
            "name": e.name,
            "image_length_mm": _num(res.image_length_mm[0, j]),
            "image_length_px": _num(res.image_length_px[0, j]),
            "dl_sensor_mm": _num(res.dL_mm[0, j]),   # the seeds' dL: the error bound on the sensor
            "mean_mm": _num(res.mean_mm[0, j]),
            "mse_mm2": _num(res.mse_mm2[0, j]),
            "probability": P,
            "p_lost": _num(res.p_lost[0, j]),
            "measurable": bool(res.measurable[0, j]),
            "meets_threshold": bool(P >= thr),
        })
        if model == "montecarlo":
            lo, hi = res.extra["probability_ci"][0, j]
            ents[-1]["probability_ci95"] = [float(lo), float(hi)]
        if res.measurable[0, j]:
            ents[-1].update(_capability(cam_T_part, recipe, j, res, None if sig is None else sig[0, j], model))
    return {"model": model, "threshold": thr, "accuracy": recipe.requirements.accuracy,
            "basis": recipe.requirements.basis, "k": recipe.requirements.capability,
            "entities": ents, "total_mse_mm2": _num(res.total_mse_mm2[0]),
            "all_meet_threshold": all(x["meets_threshold"] for x in ents)}


def _capability(cam_T_part, recipe, j, res, sigma_px, model):
    """Entity j's budget (object mm), U95, TUR and the bound P is taken on (object mm)."""
    from planner.capability import coverage_halfwidth, error_budget, split
    bud = error_budget(cam_T_part, recipe, j, model=model, sigma_px=sigma_px)
    sd, sh, ind = split(bud)
    u95 = coverage_halfwidth(cam_T_part, recipe, j, 0.95, model=model, sigma_px=sigma_px)
    opi = recipe.entities[j].length_mm / float(res.image_length_mm[0, j])
    tol = recipe.entities[j].tolerance_mm
    return {"basis": recipe.requirements.basis, "requirement_mm": _num(res.dL_mm[0, j] * opi),
            "u95_mm": _num(u95), "tur": _num(tol / u95) if 0 < u95 < math.inf else None, "budget": bud, "sd_mm": sd,
            "shared_sd_mm": sh, "independent_sd_mm": ind}


def cmd_evaluate(args) -> int:
    from controller.recipe import load_recipe

    recipe = load_recipe(args.recipe)
    cell = load_cell_or_none(getattr(args, "cell", None))
    T = cam_T_part_from_args(args, recipe, cell)
    from planner.constraints import evaluate_constraints

    # focus and the budget at the stop the lens is set to (with --cell: stopped down to hold focus)
    extra = evaluate_constraints(T, recipe, lens_table=cell)
    out = evaluate_pose(recipe, T, args.model or recipe.planner.model, extra["optics"])
    out["pose"] = {"cam_T_part": T.tolist()}
    # the optics behind the lens line: a_max_mm and f_number_min (seed 002 eqs. 11-12), depth range
    out.update({k: v for k, v in extra.items() if k in ("constraints", "lens", "optics")})
    out["all_constraints_met"] = bool(extra["constraints"].get("satisfied", False))
    out["verdict_ok"] = bool(out["all_meet_threshold"] and out.get("all_constraints_met", True))
    if args.json:
        print(json.dumps(out, indent=2, default=_json_default))
        return EXIT_OK
    req = recipe.requirements
    basis = (f"tolerance basis, k {req.capability}" if req.basis == "tolerance" else f"accuracy {req.accuracy}")
    print(f"recipe {recipe.name}: model {out['model']}, {basis}, threshold {out['threshold']} "
          f"(dL: the bound on the image length, mm)")
    hdr = f"{'entity':<12}{'L mm':>9}{'L px':>8}{'dL mm':>10}{'mean mm':>11}{'MSE mm2':>11}{'P':>9}{'lost':>7}  ok"
    print(hdr)
    print("-" * len(hdr))
    for e in out["entities"]:
        print(f"{e['name']:<12}{_fmt(e['image_length_mm'], '9.4f')}{_fmt(e['image_length_px'], '8.1f')}"
              f"{_fmt(e['dl_sensor_mm'], '10.5f')}{_fmt(e['mean_mm'], '11.2e')}{_fmt(e['mse_mm2'], '11.3e')}"
              f"{e['probability']:9.4f}{_fmt(e['p_lost'], '7.3f')}  {'yes' if e['meets_threshold'] else 'NO'}")
    print(f"capability ({recipe.requirements.basis} basis; object mm):")
    for e in out["entities"]:
        if "budget" in e:
            b = e["budget"]
            print(f"  {e['name']:<12} bound {_fmt(e['requirement_mm'], '.4f')}  U95 {_fmt(e['u95_mm'], '.4f')}  "
                  f"TUR {_fmt(e['tur'], '.1f')}  sd {e['sd_mm']:.4f} = robot rep {b['robot_repeatability']:.4f} "
                  f"/ sys {b['robot_systematic']:.4f}, localisation {b['localisation']:.4f}, quantization "
                  f"{b['quantization']:.4f}, lens {b['lens']:.1f}, calibration {b['calibration']:.1f}, "
                  f"part form {b.get('part_form', 0.0):.4f}")
    total = out["total_mse_mm2"]
    print("total MSE (seed 000 eq. 23, summed as eq. 17): " + (f"{total:.4e} mm^2" if total is not None else
          "none (an entity is not measurable, or its endpoints are never on the sensor: no total)"))
    if "constraints" in out:
        _print_constraints(out["constraints"], [e["name"] for e in out["entities"]])
    if "lens" in out:
        print("lens: " + ", ".join(f"{k} {_fmt_any(v)}" for k, v in out["lens"].items()))
    stop = out.get("optics", {}).get("stop")
    if stop:             # the stop focus and the budget are taken at, and why (planner/constraints.py)
        print(f"stop: f/{_fmt(stop['f_number'], '.3g')} ({stop['reason']}; focus margins and the edge "
              f"model at this stop)")
    why = [w for w, bad in (("some entity misses the threshold", not out["all_meet_threshold"]),
                            ("some constraint is not met (see the table)", not out.get("all_constraints_met", True)))
           if bad]
    print("verdict: " + ("every entity meets the threshold and every constraint holds" if not why
                         else "; ".join(why)))
    return EXIT_OK


def _print_constraints(cons: dict, names: list[str]) -> None:
    """Per-entity constraints as a table (rows: entities), set-level ones on a line each."""
    per = {k: v for k, v in cons.items() if isinstance(v, dict) and set(v) <= set(names) and v}
    print("constraints (margin <= 0 satisfied; visible: exact ray-cast test):")
    if per:
        cols = list(per)
        print(f"  {'entity':<14}" + "".join(f"{c[:12]:>13}" for c in cols))
        for n in names:
            cells = []
            for c in cols:
                v = per[c].get(n)
                cells.append(f"{('yes' if v else 'NO') if isinstance(v, bool) else _fmt_any(v):>13}")
            print(f"  {n:<14}" + "".join(cells))
    for k, v in cons.items():
        if k not in per:
            print(f"  {k:<28} {_fmt_margin(v)}")


def _fmt_margin(m):
    if isinstance(m, (list, tuple)):
        return "[" + ", ".join(_fmt_any(v) for v in m) + "]"
    if isinstance(m, dict):
        return ", ".join(f"{k} {_fmt_any(v)}" for k, v in m.items())
    return _fmt_any(m)


def _fmt_any(v):
    if isinstance(v, float):
        return _fmt(v, ".4g")
    return str(v)


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating,)):
        return _num(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


# ----------------------------------------------------------------- curve


def cmd_curve(args) -> int:
    """``viper curve`` (controller/cli/curve.py; the name kept for callers of main.cmd_curve)."""
    return curve_cmd.cmd_curve(args)


# ----------------------------------------------------------------- check


def cmd_check(args) -> int:
    from controller.recipe import check_recipe

    recipe, errors = check_recipe(args.recipe)
    cell = None
    if args.cell:
        from controller.plan_checks import cell_kinematics
        from drivers.cell_config import check_cell_config

        cell, cell_errors = check_cell_config(args.cell)
        errors += cell_errors
        if cell is not None:
            from planner.obstacles import check_obstacles
            obstacle_errors = check_obstacles(list(cell.obstacles), cell.file)[1]   # what `viper plan` reads
            errors += obstacle_errors
            try:
                cell_kinematics(cell)                  # a home pose the arm cannot reach
            except ConfigError as exc:
                errors.append(exc)
                cell = None
            if obstacle_errors:
                cell = None
            if cell is not None and recipe is not None:
                from controller.plan_checks import check_calibration
                try:
                    check_calibration(recipe, cell)    # as `viper run` refuses it
                except ConfigError as exc:
                    errors.append(exc)
                    cell = None
    if recipe is not None and "structured_light" in recipe.extra:
        from planner.structured_light import config as slc
        errors += slc.check(args.recipe)[1]    # the section `viper setup --sensor structured-light` reads
    if args.plan:
        errors += _check_plan_file(args.plan, recipe, cell, bool(args.cell), args.accept_certificate)
    if errors:
        for e in errors:
            print(f"viper: {e}", file=sys.stderr)
        print(f"{len(errors)} problem(s) found", file=sys.stderr)
        return EXIT_USAGE                           # bad input, as every command (README: exit codes)
    assert recipe is not None                   # check_recipe returns one when it found no problem
    from controller.cli.plan import warn_mesh
    warn_mesh(recipe, args.recipe)
    if cell is not None:
        from controller.calibrate.age import calibration_warning
        if (old_calibration := calibration_warning(cell)) is not None:
            print(old_calibration, file=sys.stderr)
    print(f"{args.recipe}: ok ({len(recipe.entities)} entities)" + (f"; {args.cell}: ok" if args.cell else "")
          + (f"; {args.plan}: ok" if args.plan else ""))
    if args.plan and not args.cell:
        print(f"viper: note: {args.plan}: set-points not checked against a cell (give --cell)", file=sys.stderr)
    return EXIT_OK


def _check_plan_file(path, recipe, cell, cell_given: bool, accept_certificate: bool = False) -> list:
    """The checks `viper run --plan` makes before anything moves, with a cell the same function
    (controller/run_setup.py plan_gates: the cell's geometry, the recipe's authority, set-points,
    collision model, fiducials, certificate); its warnings printed on stderr."""
    from controller.plan_checks import bind_to_recipe
    from controller.plan_model import Plan, check_plan_for_recipe
    from controller.run_setup import check_run_sensor, plan_gates

    try:
        plan = Plan.load(path)
        if recipe is None:
            return []                  # the recipe's own problems are listed already
        if cell is not None:
            check_run_sensor(recipe, cell)     # as viper run, before its plan gates
            _, warnings = plan_gates(plan, path, recipe, cell, accept_certificate=accept_certificate)
            for w in warnings:
                print(f"viper: {w}", file=sys.stderr)
        elif not cell_given:
            check_plan_for_recipe(plan, recipe.digest, path, recipe_name=(plan.model or {}).get("recipe_name"),
                                  recipe_source=recipe.source)
            bind_to_recipe(plan, recipe, path)
    except ConfigError as exc:
        return list(getattr(exc, "errors", [exc]))      # PlanErrors: every setting's problem
    return []


# ------------------------------------------------------------------ main


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="viper", description="Inspection planning and cell control for "
                                     "robotic dimensional gauging.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("evaluate", help="error model, constraints and lens settings of one camera pose")
    p.add_argument("recipe")
    add_pose_arguments(p)
    p.add_argument("--model", choices=("paper", "default", "montecarlo"), help="error model (default: the recipe's)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_evaluate)

    curve_cmd.register(sub, add_pose_arguments)

    p = sub.add_parser("check", help="validate a recipe (and a cell config, and a plan as `viper run` would), "
                                     "listing every problem")
    p.add_argument("recipe")
    p.add_argument("--cell")
    p.add_argument("--plan", help="a plan file: its digest, the recipe's authority and (with --cell) every "
                                  "set-point against the cell")
    p.add_argument("--accept-certificate", action="store_true",
                   help="with --plan and --cell: accept a plan whose gauge-study certificate was made on another "
                        "cell, or by a virtual study, on a real cell (as `viper run --accept-certificate`)")
    p.set_defaults(func=cmd_check)

    for m in COMMAND_MODULES:
        m.register(sub)
    for ep in entry_points(group="viper.commands"):
        ep.load()(sub)
    plain_parser(parser)              # no paper citations in the operator's --help (docstrings keep them)
    return parser


_NEGATIVE_VALUE = re.compile(r"^-[\d.][\d.eE+-]*(,[\d.eE+-]*)+$")     # a list: -1,2,3 (argparse takes a lone -1)


def _join_negative_values(argv: list[str]) -> list[str]:
    """``--pose -1,2,3,...`` -> ``--pose=-1,2,3,...``: argparse would take a value that starts
    with '-' (and is not a lone number) for an option; a number list never is one."""
    out: list[str] = []
    for a in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NEGATIVE_VALUE.match(a):
            out[-1] = f"{out[-1]}={a}"
        else:
            out.append(a)
    return out


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(list(sys.argv[1:] if argv is None else argv)))
    from drivers.factory import quiet_client_logs

    quiet_client_logs()           # the PLC driver's typed errors say what pymodbus would log
    try:
        from controller.cli.progress import compile_notice

        compile_notice(getattr(args, "command", None) or "")
        return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"viper: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, FileNotFoundError) as exc:
        print(f"viper: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except DeviceError as exc:
        print(f"viper: device error: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except (StoreError, LeaseError) as exc:
        print(f"viper: results store: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print("viper: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:          # a bug: never a traceback at the operator
        import os
        import tempfile
        import traceback

        if os.environ.get("VIPER_DEBUG"):
            raise
        fd, log = tempfile.mkstemp(prefix="viper-crash-", suffix=".log")
        with os.fdopen(fd, "w") as fh:
            traceback.print_exc(file=fh)
        print(f"viper: internal error ({type(exc).__name__}: {exc}); details in {log} "
              f"(set VIPER_DEBUG=1 to see the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
