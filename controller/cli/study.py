"""``viper study``: a gauge study of a plan's settings, certifying the error distribution the
decision then uses.

On the simulated cell (camera backend ``sim``) it is a virtual study: every repeat takes a
new simulated part of known true size (sim.sim_cell via the ``viper.sim_cell`` entry point,
as ``viper run`` wires it), the arm's sampled positioning error and rendered images; the
error of a look is measured minus true. On a real cell it is a type-1 study: the master
part of known size (``--master ENTITY=MM`` for every entity) measured N times. Either way
each setting is looked at three times per repeat (controller/sequencer/study.py), the
errors fitted (controller/measure/study.py), compared with the plan, and written into the
plan as its ``certification`` block (kind, date, n, cell, the plan digest it certifies).

Refused before anything moves: a plan for another recipe (digest), for another cell's
hand-eye or fixture, a real camera that differs from the recipe's, a real cell without a
master size for every entity.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import yaml

from controller.cli.text import seed_value
from controller.run_setup import cell_measurement_digest

def register(subparsers) -> None:
    p = subparsers.add_parser("study", help="gauge study of a plan on the cell; certifies its error distribution")
    p.add_argument("recipe")
    p.add_argument("--plan", required=True, help="the plan file to study and certify (written in place unless -o)")
    p.add_argument("--cell", default=None, help="cell config (default config/cells/sim.yaml)")
    p.add_argument("--repeats", type=int, default=10, help="repeats of every setting (default 10, >= 2)")
    p.add_argument("--master", action="append", default=[], metavar="ENTITY=MM",
                   help="real cell: the master part's certified length of an entity (give every entity)")
    p.add_argument("-o", "--output", default=None, help="write the certified plan here instead of --plan")
    p.add_argument("--seed", type=seed_value, default=None, help="sim: seed of the simulated parts")
    p.add_argument("--scale-sd", type=float, default=None,
                   help="sim: parts with a common relative scale only (default: per-entity deviations drawn "
                        "from the recipe's process spread, as viper run draws them)")
    p.add_argument("--json", action="store_true", help="per entity figures as JSON")
    p.set_defaults(func=run)


def _masters(items, plan) -> dict[str, float]:
    out = {}
    for it in items:
        name, sep, val = it.partition("=")
        if not sep:
            raise ValueError(f"--master: expected ENTITY=MM, got {it!r}")
        if name not in plan.entities:
            raise ValueError(f"--master: {name!r} is not an entity of the plan ({', '.join(plan.entities)})")
        try:
            v = float(val)
        except ValueError:
            raise ValueError(f"--master {name}: expected a length in mm, got {val!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"--master {name}: the length must be finite and > 0, got {val!r}")
        out[name] = v
    return out


def _load_raw(path: Path) -> dict:
    text = path.read_text()
    return json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)


def certify_plan_file(src: Path, dst: Path, block: dict) -> str:
    """Write the plan ``src`` with ``block`` as its certification to ``dst`` (digest
    recomputed); returns the new plan digest."""
    from controller.plan_model import Plan
    from planner.plan import content_digest
    from planner.plan_certification import as_studied

    raw = _load_raw(src)
    raw.pop("certification", None)
    raw.pop("plan_digest", None)
    block = dict(block, certifies=content_digest(as_studied(raw)))     # the plan as planned, as Plan.load sees it
    cap = (raw.get("model") or {}).get("capability")
    if isinstance(cap, dict) and "certified" in cap:       # the planner's record says so too
        cap["certified"] = True                             # (docs/planning.md)
    raw["certification"] = block
    raw["plan_digest"] = content_digest(raw)                # what Plan.load checks
    Plan.from_dict(raw, str(dst))                           # the certified plan loads
    text = (json.dumps(raw, indent=1) + "\n" if dst.suffix.lower() == ".json"
            else yaml.safe_dump(raw, sort_keys=False, default_flow_style=None, width=120))
    tmp = dst.with_name(dst.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(dst)
    return raw["plan_digest"]


def run(args) -> int:
    if args.repeats < 2:
        raise ValueError(f"--repeats: a study needs at least 2 repeats, got {args.repeats}")
    ctx = _checked_inputs(args)
    cells, failed_looks = _measure(args, ctx)
    if cells is None:
        return 1
    fits, block_settings = _fits(ctx.plan, cells, ctx.no_away)
    if not block_settings:
        print("viper: no entity had two usable looks: nothing certified, the plan was not changed", file=sys.stderr)
        return 1
    notes, refused = _certificate_notes(ctx.plan, fits, args.repeats)
    notes += no_away_notes(ctx.no_away)
    if refused:
        print(f"viper: {refused}: nothing certified, the plan was not changed", file=sys.stderr)
        return 1
    for note in notes:
        print(f"viper: warning: {note}", file=sys.stderr)
    block = {"kind": ctx.kind, "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
             "n": int(args.repeats), "cell": str(ctx.cell_path), "cell_name": ctx.cell_cfg.name,
             "cell_digest": cell_measurement_digest(ctx.cell_cfg), "certifies": "", "settings": block_settings}
    if notes:
        block["note"] = "; ".join(notes)
    if ctx.plan.certification:           # replaced: a certificate describes the cell and study it came from
        old = ctx.plan.certification
        print(f"viper: note: {ctx.plan_path}'s certificate ({old.get('kind')}, n {old.get('n')}, {old.get('date')}, "
              f"cell {old.get('cell_name') or old.get('cell')}) is replaced by this study's", file=sys.stderr)
    if ctx.virtual:
        block["seed"] = int(ctx.seed)
    else:
        block["reference"] = {k: float(v) for k, v in ctx.masters.items()}
    out = Path(args.output) if args.output else ctx.plan_path
    digest = certify_plan_file(ctx.plan_path, out, block)
    _print_results(args, ctx, fits, failed_looks, out, digest)
    return 0


def _checked_inputs(args) -> SimpleNamespace:
    """Recipe, cell and plan, refused before motion through viper run's gate (another camera,
    another cell geometry, another recipe: digest, entities, tolerances; set-points outside
    the cell), and the study's kind: virtual on the sim cell, type-1 with --master."""
    from controller.cli import run as run_cmd
    from controller.plan_checks import check_camera
    from controller.plan_model import Plan
    from controller.recipe import load_recipe
    from controller.run_setup import plan_gates
    from drivers.cell_config import load_cell_config

    recipe = load_recipe(args.recipe)
    cell_path = run_cmd._cell_path(args)
    cell_cfg = load_cell_config(cell_path)
    plan_path = Path(args.plan)
    plan = Plan.load(plan_path)
    check_camera(recipe, cell_cfg)
    # viper run's gates (controller/run_setup.py), but for the certificate, which the study replaces
    plan, _ = plan_gates(plan, str(plan_path), recipe, cell_cfg, certificate=False)
    no_away = check_study_moves(plan, recipe, cell_cfg, str(plan_path))
    virtual = cell_cfg.camera.backend == "sim"
    masters = _masters(args.master, plan)
    if virtual and masters:
        raise ValueError("--master: the simulated cell knows every part's true size; give no master")
    if not virtual:
        missing = [n for n in plan.entities if n not in masters]
        if missing:
            raise ValueError(f"--master: a type-1 study on a real cell needs the master part's length of every "
                             f"entity; missing {', '.join(missing)}. Nothing was moved.")
    seed = recipe.planner.seed if args.seed is None else args.seed
    return SimpleNamespace(recipe=recipe, cell_path=cell_path, cell_cfg=cell_cfg, plan_path=plan_path, plan=plan,
                           virtual=virtual, masters=masters, seed=seed, kind="virtual" if virtual else "type1",
                           no_away=no_away)


def check_study_moves(plan, recipe, cell_cfg, plan_src: str) -> dict[int, str]:
    """On a cell with a collision model, the study's own moves (controller/sequencer/study.py)
    beyond the plan's checked tour, checked before any motion as the sequencer's re-measures are
    (controller/sequencer/remeasure.py MoveCheck, planner/collision/remeasure.py): the move away
    (``remeasure_away_mm``) and back at every setting -> {setting index: why refused}, the
    settings where the study makes no away look (the sequencer never moves away there either,
    so the certificate gives moving away no credit there). And the study moves straight into
    each setting, not through its via-points (the planned way in, which the inspection
    follows): a plan with via-points is refused, ConfigError naming the setting; nothing moved."""
    from common.errors import ConfigError
    from controller.run_setup import cell_collision_model
    from controller.sequencer.cycle import CycleConfig
    from controller.sequencer.remeasure import MoveCheck

    model = cell_collision_model(cell_cfg, recipe)
    if model is None:
        return {}
    for i, s in enumerate(plan.settings):
        if s.via_base_T_tcp:
            raise ConfigError(plan_src, f"settings[{i}].via",
                              f"setting {s.index} is reached through {len(s.via_base_T_tcp)} via-point(s), and "
                              f"the gauge study moves straight into every setting: its move is not the one "
                              f"checked against {cell_cfg.file}'s collision model. Nothing was moved")
    away = CycleConfig.from_cell_config(cell_cfg).remeasure_away_mm
    check = MoveCheck(model, away)
    refused = {}
    for s in plan.settings:
        ok, why = check.allowed(plan, s.index, s.index)
        if not ok:
            refused[s.index] = (f"the move {away:g} mm away from setting {s.index} and back is refused by "
                                f"{cell_cfg.file}'s collision model ({why})")
    return refused


def no_away_notes(refused: dict[int, str]) -> list[str]:
    """The certificate's words for the settings studied without their away look."""
    return [f"setting {i}: no away look, {why}: the certificate gives moving away and back no credit "
            f"there (move_sd_mm 0) and the sequencer re-measures it in place or at another setting"
            for i, why in sorted(refused.items())]


def _measure(args, ctx):
    """The looks of the study on the cell -> ({(setting, entity): Cell}, failed looks), or
    (None, n) when the study stopped (said on stderr; the plan is not changed)."""
    from controller.cli import run as run_cmd
    from controller.cli.progress import Eta
    from controller.decision import corner_terms
    from controller.measure import study as st
    from controller.measure.engine import make_measure
    from controller.sequencer.cycle import CycleConfig
    from controller.sequencer.engine import RunEngine
    from controller.sequencer.study import StudyAborted, length_or_nan, study
    from drivers.factory import build_cell
    from planner.geometry import matrix_from_pose6
    from planner.mesh import mesh_from_recipe

    recipe, cell_cfg, plan = ctx.recipe, ctx.cell_cfg, ctx.plan
    cell = build_cell(cell_cfg)
    calibration = cell_cfg.lens.calibration
    supply = None
    if ctx.virtual:
        from controller.run_setup import plan_home_joints

        ns = SimpleNamespace(parts=args.repeats, scale_sd=args.scale_sd, start_joints=plan_home_joints(plan))
        supply = run_cmd._wire_sim_cell(cell, cell_cfg, recipe, calibration, ctx.seed, ns)
    measure = make_measure({e.name: (e.a, e.b) for e in recipe.entities}, recipe.camera,
                           matrix_from_pose6(np.asarray(cell_cfg.tcp_T_cam, float)),
                           matrix_from_pose6(np.asarray(cell_cfg.base_T_part, float)),
                           focus_distance_mm=lambda s: calibration.distance_from_counts(s.focus_counts),
                           part=mesh_from_recipe(recipe), calibration=cell_cfg.camera.calibration)
    cfg = CycleConfig.from_cell_config(cell_cfg)
    cells: dict[tuple[int, str], st.Cell] = {}
    failed_looks = [0]

    corner = corner_terms(plan)
    repeat: dict = {}                # this repeat's lengths: (look, setting, entity) -> mm; and the part

    def on_look(r, pid, setting, look, results):
        repeat["pid"] = pid
        for name in setting.entities:
            length = length_or_nan(results.get(name) if isinstance(results, dict) else None)
            failed_looks[0] += not math.isfinite(length)
            repeat[(look, setting.index, name)] = length

    def end_of_repeat():
        pid = repeat.pop("pid", None)
        if pid is not None:
            truth = supply.true_lengths(int(pid)) if supply is not None else ctx.masters
            for (look, si, name), length in _corrected(repeat, corner).items():
                cells.setdefault((si, name), st.Cell(si, name)).add(
                    look, length - truth[name], truth[name] - plan.entities[name].nominal_mm)
        repeat.clear()

    eta = Eta(args.repeats)

    def on_repeat(r):
        end_of_repeat()
        print(f"study: repeat {r + 1}/{args.repeats} done ({eta.step()})", file=sys.stderr, flush=True)

    print(f"study ({ctx.kind}) of {ctx.plan_path} on {cell_cfg.name}: {args.repeats} repeats x "
          f"{len(plan.settings)} settings x 3 looks"
          + (f" (no away look at setting {', '.join(map(str, sorted(ctx.no_away)))}: "
             f"refused by the collision model)" if ctx.no_away else ""), file=sys.stderr, flush=True)
    engine = RunEngine(cell, measure=measure)
    try:
        engine.to_execute()
        eta.start()
        engine.run(study(plan, cfg, args.repeats, new_part_each_repeat=ctx.virtual, on_look=on_look,
                         on_repeat=on_repeat, clock=engine.clock, no_away=frozenset(ctx.no_away)))
        engine.complete_execute("gauge study done")
    except StudyAborted as e:
        print(f"viper: study stopped: {e}; the plan was not changed", file=sys.stderr)
        return None, failed_looks[0]
    except Exception as e:           # a device fault: the engine stopped the cell
        reason = getattr(e, "reason", None) or str(e)
        print(f"viper: study stopped by a fault: {reason}; the plan was not changed", file=sys.stderr)
        return None, failed_looks[0]
    finally:
        cell.close()
    return cells, failed_looks[0]


def _corrected(repeat: dict, corner: dict) -> dict:
    """One repeat's lengths {(look, setting, entity): mm}, each entity with a shared-corner
    correction corrected (controller.decision.corner_correction) from its neighbours' ``tour``
    looks of the repeat, as the inspection's main pass reads them (NaN when one is missing)."""
    from controller.decision import corner_correction

    out = {}
    for (look, si, name), length in repeat.items():
        terms = corner.get((si, name))
        if terms:
            corr, _ = corner_correction(terms, lambda e, s: [repeat.get(("tour", s, e), math.nan)])
            length = length - corr if corr is not None else math.nan
        out[(look, si, name)] = length
    return out


def _certificate_notes(plan, fits, repeats: int) -> tuple[list[str], str | None]:
    """What the certificate must say (few repeats: controller/run_setup.py SMALL_STUDY_REPEATS;
    entities the study could not certify, with why), and a refusal when at least half of the
    plan's entities have no certified setting: a "certified" plan would then decide most of its
    entities with the planned distribution the study was to check. -> (notes, refusal or None)."""
    from controller.run_setup import small_study_warning

    why: dict[str, list[str]] = {}
    for (i, name), f in fits.items():
        if f["certified"] is None:
            why.setdefault(name, []).append(f"setting {i}: {f.get('reason') or 'not certified'}")
    none = [n for n in plan.entities if len(why.get(n, [])) == len(plan.candidates(n))]
    listed = "; ".join(f"{n} ({', '.join(why[n])})" for n in none)
    if none and 2 * len(none) >= len(plan.entities):
        return [], (f"{len(none)} of the plan's {len(plan.entities)} entities could not be certified: {listed}. "
                    f"Fix the cause (a plan for this cell, the lighting, the part) and study again")
    notes = []
    if (small := small_study_warning(repeats)) is not None:
        notes.append(small)
    if none:
        notes.append(f"not certified, decided with the planned distribution: {listed}")
    return notes, None


def _fits(plan, cells, no_away=None):
    """Each (setting, entity) fitted (controller.measure.study.fit_cell) -> (fits, the
    certification block's settings: the certified entities of every setting, and
    ``away_look: not made`` at the settings in ``no_away``)."""
    from controller.measure import study as st

    fits = {}
    block_settings = []
    for s in plan.settings:
        ents = {}
        for name, se in s.entities.items():
            c = cells.get((s.index, name), st.Cell(s.index, name))
            f = st.fit_cell(c, plan.entities[name].tolerance_mm, se.error.mean_mm, se.error.sd_mm, se.split)
            fits[(s.index, name)] = f
            if f["certified"] is not None:
                ents[name] = f["certified"]
        if ents:
            block = {"index": s.index, "entities": ents}
            if no_away and s.index in no_away:
                block["away_look"] = "not made: " + no_away[s.index]
            block_settings.append(block)
    return fits, block_settings


def _print_results(args, ctx, fits, failed_looks, out, digest) -> None:
    """Per entity at its best setting: planned vs observed sd, ratio, bias, Cg/Cgk, normality;
    as a table or (--json) the issue-13 keys."""
    plan, kind = ctx.plan, ctx.kind
    per_entity = {}
    for name in plan.entities:
        best = plan.candidates(name)[0]
        f = fits[(best.index, name)]
        per_entity[name] = {k: _clean(f.get(k)) for k in (
            "setting", "planned_sd_mm", "observed_sd_mm", "ratio", "bias_mm", "cg", "cgk", "n", "gof_p",
            "shared_sd_mm", "move_sd_mm", "independent_sd_mm", "linearity_slope")}
        per_entity[name]["certified_sd_mm"] = _clean((f["certified"] or {}).get("sd_mm"))
    uncertified = [f"{n}@{i}" for (i, n), f in fits.items() if f["certified"] is None]
    if args.json:
        print(json.dumps({"plan": str(out), "plan_digest": digest, "kind": kind, "cell": ctx.cell_cfg.name,
                          "repeats": args.repeats, "failed_looks": failed_looks, "uncertified": uncertified,
                          "entities": per_entity,
                          "settings": [{"index": i, "entity": n, **{k: _clean(v) for k, v in f.items()
                                                                     if k != "certified"}}
                                       for (i, n), f in fits.items()]}, indent=1))
        return
    print(f"{'entity':12} {'set':>3} {'n':>3} {'planned sd':>11} {'observed sd':>12} {'ratio':>6} "
          f"{'bias':>9} {'Cg':>6} {'Cgk':>6} {'SW p':>6} {'certified sd':>13}")
    for name, ent in per_entity.items():
        print(f"{name:12} {ent['setting']:>3} {ent['n']:>3} {_num(ent['planned_sd_mm'], 11, 5)} "
              f"{_num(ent['observed_sd_mm'], 12, 5)} {_num(ent['ratio'], 6, 2)} {_num(ent['bias_mm'], 9, 5)} "
              f"{_num(ent['cg'], 6, 2)} {_num(ent['cgk'], 6, 2)} {_num(ent['gof_p'], 6, 2)} "
              f"{_num(ent['certified_sd_mm'], 13, 5)}")
    if uncertified:
        print(f"not certified (too few usable looks): {', '.join(uncertified)}")
    print(f"certified ({kind}, n {args.repeats}) -> {out} ({digest})")


def _clean(v):
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def _num(v, w, d):
    return f"{v:>{w}.{d}f}" if isinstance(v, (int, float)) and v is not None else f"{'-':>{w}}"
