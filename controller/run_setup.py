"""What every front end of a run builds the same way: ``viper run`` (controller/cli/run.py) and
the operator's station ``viper hmi`` (controller/hmi/).

- :func:`check_run_sensor`: before planning, the recipe's sensor is the cell's;
- :func:`plan_gates` (:func:`gate_plan`: printing its warnings): the one set of checks before
  motion of ``viper run``, ``viper check --plan``, ``viper study`` and the HMI (another cell
  geometry, controller/plan_checks.py:check_plan: the recipe's authority, every set-point in the
  cell; the collision model, the fiducials, the gauge study's certificate);
- :func:`build_run_cell`: the cell's devices (drivers/factory.py), on a sim camera the simulated
  parts and the rendering camera (entry point ``viper.sim_cell``), the measurement and the cycle's
  numbers (:class:`RunCell`);
- :func:`new_run_id`, :func:`latch_text`. (The default cell: controller/cli/defaults.py.)
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from controller.reading_guard import sd_upper_factor  # noqa: F401  (the small-study warning's; re-exported)


def check_run_sensor(recipe, cell_cfg) -> None:
    """Before planning: a recipe whose plan cannot run on the cell's sensor is refused with the
    reason. The cell gauges with one camera (the camera planner's plans); a recipe with a
    ``structured_light:`` section is a laser-line setup (``viper setup --sensor structured-light``,
    seed 003), not a run recipe; a real camera must be the recipe's sensor
    (controller/plan_checks.py:check_camera; the sim camera renders the recipe's)."""
    from controller.plan_checks import check_camera
    from drivers.errors import ConfigError

    if "structured_light" in (recipe.extra or {}):
        raise ConfigError(recipe.source, "structured_light",
                          f"a structured-light recipe (a laser-line sensor: `viper setup {recipe.source} "
                          f"--sensor structured-light`); cell {cell_cfg.name} ({cell_cfg.file}) measures with a "
                          f"{cell_cfg.camera.backend} camera, and a run needs a camera recipe (no "
                          f"structured_light section). Nothing was planned or moved")
    check_camera(recipe, cell_cfg)


def check_plan_cell(plan, cell_cfg, plan_src: str) -> None:
    """A plan's flange poses hold only for the hand-eye and fixture it was planned with:
    refuse a plan from another cell geometry before anything moves."""
    from common.transforms import pose_distance
    from drivers.errors import ConfigError
    from planner.geometry import matrix_from_pose6

    checks = [("tcp_T_cam", "tcp_T_cam", plan.tcp_T_cam, cell_cfg.tcp_T_cam),
              ("model.base_T_part", "base_T_part", (plan.model or {}).get("base_T_part"), cell_cfg.base_T_part)]
    for fld, name, planned, cell_pose in checks:
        if planned is None:
            continue
        dt, dr = pose_distance(np.asarray(planned, float), matrix_from_pose6(np.asarray(cell_pose, float)))
        if dt > 1e-3 or dr > 1e-6:
            raise ConfigError(plan_src, fld, f"planned for another cell: differs from {cell_cfg.file}'s {name} "
                                             f"by {dt:.3f} mm / {dr:.2e} rad; re-plan with this cell")


def plan_gates(plan, plan_src: str, recipe, cell_cfg, *, certificate: bool = True,
               accept_certificate: bool = False):
    """The one set of checks a plan passes before motion, for ``viper run --plan`` (and a plan
    planned now), ``viper check --plan --cell``, ``viper study`` and the HMI's selection:
    another cell geometry (:func:`check_plan_cell`), controller/plan_checks.py:check_plan (the
    recipe's authority, every set-point in the cell), the cell's collision model
    (:func:`check_plan_motion`), its fiducials (:func:`check_plan_fiducials`) and, with
    ``certificate`` (not for a study, which replaces it), the gauge study's certificate against
    this cell (:func:`check_plan_certificate`). ConfigError on the first refusal; else
    (the plan bound to the recipe, the warnings to print)."""
    from controller.plan_checks import check_plan

    check_plan_cell(plan, cell_cfg, plan_src)
    bound = check_plan(plan, recipe, cell_cfg, plan_src)
    check_plan_motion(bound, recipe, cell_cfg, plan_src)
    check_plan_fiducials(bound, cell_cfg, plan_src)
    warnings = check_plan_certificate(bound, cell_cfg, plan_src, accept=accept_certificate) if certificate else []
    return bound, warnings


def gate_plan(plan, plan_src: str, recipe, cell_cfg, *, accept_certificate: bool = False):
    """:func:`plan_gates`, its warnings printed on stderr -> (the plan bound to the recipe, its source)."""
    import sys

    bound, warnings = plan_gates(plan, plan_src, recipe, cell_cfg, accept_certificate=accept_certificate)
    for w in warnings:
        print(f"viper: {w}", file=sys.stderr, flush=True)
    return bound, plan_src


# A gauge study of fewer repeats is said to be small (viper study, viper run): the study's default.
# The certified sd's 95 % upper confidence bound (chi-square, n - 1 degrees of freedom) is 1.83 x
# the sd at n 10, 2.87 x at 5, 6.28 x at 3 and 31.9 x at 2.
SMALL_STUDY_REPEATS = 10


def small_study_warning(n: int) -> str | None:
    if n >= SMALL_STUDY_REPEATS:
        return None
    return (f"the gauge study has only {n} repeats (< {SMALL_STUDY_REPEATS}): the cell's sd may be up to "
            f"{sd_upper_factor(n):.1f} x the certified sd (95 % upper confidence bound); study again with "
            f"--repeats >= {SMALL_STUDY_REPEATS}")


# The cell config's sections a gauge study's error distributions depend on: the camera (its
# intrinsics and calibration, exposure, gain, its simulated noise), the lens's calibration, the
# hand-eye and fixture with their calibration, the arm's positioning error, the fixture's markers.
# Timeouts, ports and the PLC do not change a measurement and are left out.
MEASUREMENT_SECTIONS = ("camera", "lens.calibration", "tcp_T_cam", "base_T_part", "hand_eye_calibration",
                        "robot_error", "fiducials")


def cell_measurement_digest(cell_cfg) -> dict[str, str]:
    """Per :data:`MEASUREMENT_SECTIONS` present in the cell config, a digest of its content (a
    camera's ``*_timeout_s`` left out): what a gauge study's certificate records of the cell
    it was measured on (``certification.cell_digest``), so that a run after recalibrating,
    re-lensing or changing the camera sees the certificate is of the cell before."""
    import hashlib
    import json

    raw = getattr(cell_cfg, "raw", None) or {}
    out = {}
    for name in MEASUREMENT_SECTIONS:
        value: Any = raw
        for part in name.split("."):
            value = value.get(part) if isinstance(value, dict) else None
        if value is None:
            continue
        if name == "camera" and isinstance(value, dict):
            value = {k: v for k, v in value.items() if not str(k).endswith("_timeout_s")}
        text = json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)
        out[name] = "sha256:" + hashlib.sha256(text.encode()).hexdigest()[:16]
    return out


def _changed_sections(block: dict, cell_cfg) -> list[str]:
    """The measurement sections that differ from the study's (none if it recorded none)."""
    then = block.get("cell_digest")
    if not isinstance(then, dict):
        return []
    now = cell_measurement_digest(cell_cfg)
    return [k for k in MEASUREMENT_SECTIONS if then.get(k) != now.get(k)]


def check_plan_certificate(plan, cell_cfg, plan_src: str, *, accept: bool = False) -> list[str]:
    """A gauge study's certificate (the plan's ``certification``) describes the cell it was
    measured on: the decision decides with its distributions in place of the planned ones.
    On a cell that is not simulated (a real camera driver: hil.yaml's genicam, replay, ...) a
    ``virtual`` certificate (the simulation's errors) or one made on another cell (by name) is
    refused before motion, unless ``accept`` (``--accept-certificate``), and then warned of;
    on a simulated cell a certificate of another cell is warned of. A study of few repeats
    (< SMALL_STUDY_REPEATS) is warned of. Returns the warnings (no certificate: none)."""
    from pathlib import Path

    from common.errors import ConfigError

    block = getattr(plan, "certification", None)
    if not block:
        return []
    kind, n = block.get("kind"), int(block.get("n") or 0)
    made_on = block.get("cell_name") or Path(str(block.get("cell") or "")).stem
    what = (f"{plan_src}: certification: a {kind} gauge study of {block.get('date')} (n {n}) on cell "
            f"{made_on!r} ({block.get('cell')})")
    simulated = cell_cfg.camera.backend == "sim"
    other = made_on != cell_cfg.name
    out = []
    if not simulated and (kind == "virtual" or other):
        why = ("a virtual study certifies the simulation's errors, not this cell's devices" if kind == "virtual"
               else "a type-1 study certifies the cell it was measured on")
        if not accept:
            raise ConfigError(plan_src, "certification.kind" if kind == "virtual" else "certification.cell_name",
                              f"a {kind} gauge study on cell {made_on!r} ({block.get('cell')}); {cell_cfg.name} "
                              f"({cell_cfg.file}) is a real cell ({cell_cfg.camera.backend} camera) and {why}: the "
                              f"decision would use another cell's error distribution. Study the plan on this cell "
                              f"(`viper study ... --cell {cell_cfg.file} --master ENTITY=MM ...`), or give "
                              f"--accept-certificate to decide with it all the same. Nothing was moved")
        out.append(f"WARNING: {what}, used on the real cell {cell_cfg.name} ({cell_cfg.file}) as "
                   f"--accept-certificate asks: {why}; the decision uses it")
    elif other:
        out.append(f"WARNING: {what}, not on {cell_cfg.name} ({cell_cfg.file}): the decision uses that cell's "
                   f"certified error distribution; study the plan on this cell (`viper study`)")
    changed = [] if other else _changed_sections(block, cell_cfg)
    if changed:
        why = (f"{cell_cfg.file}'s {', '.join(changed)} changed since the study (certification.cell_digest): "
               f"the certified error distribution is of the cell as it was")
        if not simulated and not accept:
            raise ConfigError(plan_src, "certification.cell_digest",
                              f"{why}. Study the plan again on this cell (`viper study ... --cell {cell_cfg.file} "
                              f"--master ENTITY=MM ...`), or give --accept-certificate to decide with it all the "
                              f"same. Nothing was moved")
        out.append(f"WARNING: {what}: {why}; the decision uses it" + ("" if simulated else
                                                                      " as --accept-certificate asks"))
    if (small := small_study_warning(n)) is not None:
        out.append(f"warning: {plan_src}: certification: {small}")
    return out


def check_plan_fiducials(plan, cell_cfg, plan_src: str) -> None:
    """A plan whose error budget takes the camera pose from the fixture's markers (a setting's
    ``fiducial_pose`` term in place of the robot's, planner/fiducial_assess.py) runs only on a
    cell that has them: elsewhere the lengths would be back-projected with the arm's pose, whose
    error the plan's distributions leave out (false accepts). And only on the markers it was
    planned with (``model.fiducials_digest``, controller/measure/fiducial_pose.py
    Fiducials.digest): other markers give other poses, corner counts and PnP terms than the
    plan's budget. ConfigError before any motion."""
    from common.errors import ConfigError
    from controller.measure.fiducial_pose import Fiducials

    section = cell_cfg.raw.get("fiducials")
    planned = (plan.model or {}).get("fiducials_digest")
    uses = next(((s.index, name) for s in plan.settings for name, e in s.entities.items()
                 if float((e.capability.get("budget") or {}).get("fiducial_pose") or 0.0) > 0.0), None)
    if section is None:
        if uses is not None or planned:
            where = f"model.capability (setting {uses[0]}, {uses[1]})" if uses else "model.fiducials_digest"
            raise ConfigError(plan_src, where,
                              f"the plan was made for a cell with fiducials (its budget has the marker pose "
                              f"in place of the robot's error), and {cell_cfg.file} has no fiducials: "
                              "section; plan for this cell. Nothing was moved")
        return
    if uses is None and not planned:
        raise ConfigError(plan_src, "model.fiducials_digest",
                          f"the plan was made for a cell without fiducials (it neither uses nor records "
                          f"markers), and {cell_cfg.file} has a fiducials: section (its measurement takes the "
                          f"camera pose from the markers, not the arm's the plan's budget has): re-plan it for "
                          f"this cell (`viper plan RECIPE --cell {cell_cfg.file}`). Nothing was moved")
    here = Fiducials.from_section(section).digest()
    if not planned:
        raise ConfigError(plan_src, "model.fiducials_digest",
                          f"the plan's budget takes the camera pose from markers, but it does not record which "
                          f"(a plan from before the marker layout was recorded): re-plan it for {cell_cfg.file} "
                          f"(markers {here}). Nothing was moved")
    if planned != here:
        raise ConfigError(plan_src, "model.fiducials_digest",
                          f"the plan was made for markers {planned}, {cell_cfg.file}'s fiducials: section is "
                          f"{here} (other markers, ids, sizes, poses or limits): re-plan it for this cell. "
                          "Nothing was moved")


def check_plan_motion(plan, recipe, cell_cfg, plan_src: str) -> None:
    """A cell with a ``collision:`` section runs only a plan whose moves were checked against
    its collision model (planner/collision/: the digest in the plan's ``model.motion``);
    ConfigError before any motion otherwise."""
    from common.errors import ConfigError
    from planner.collision.plan_motion import unchecked_motion

    if cell_cfg.raw.get("collision") is None:
        return
    model = cell_collision_model(cell_cfg, recipe)
    why = model is not None and unchecked_motion(plan.model.get("motion"), model)
    if why:
        raise ConfigError(plan_src, "model.motion", f"{why}; nothing was moved")


_MODELS: dict[tuple, Any] = {}      # (cell section, part mesh) -> collision model, for the process


def cell_collision_model(cell_cfg, recipe):
    """The collision model of the cell (planner/collision/) with the recipe's part, or None (no
    ``collision:`` section); built once per (the cell's sections, the part's mesh) in the process:
    the gate (check_plan_motion) and the cycle's re-measure check (build_run_cell) share it."""
    import hashlib

    from controller.plan_checks import cell_kinematics
    from planner.collision.plan_motion import model_for_cell
    from planner.mesh import mesh_from_recipe

    if cell_cfg.raw.get("collision") is None:
        return None
    pm = mesh_from_recipe(recipe)
    h = hashlib.sha256(repr(cell_cfg.raw).encode())
    if pm is not None:
        h.update(np.ascontiguousarray(pm.mesh.vertices, float).tobytes())
        h.update(np.ascontiguousarray(pm.mesh.faces, np.int64).tobytes())
    key = (str(cell_cfg.file), h.hexdigest())
    if key not in _MODELS:
        _MODELS[key] = model_for_cell(cell_kinematics(cell_cfg), None if pm is None else pm.mesh)
    return _MODELS[key]


def new_run_id() -> str:
    import uuid

    return time.strftime("%Y%m%dT%H%M%S") + "-" + uuid.uuid4().hex[:6]


def latch_text(f: dict) -> str:
    when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(f["latched_at"]))
    return f"{f['reason']} (run {f['run_id']}, {when})"


@dataclass
class RunCell:
    """A built cell ready for the engine: its devices, the measurement, the simulated parts'
    truth (a sim camera; else None) and the cycle's numbers."""
    cell: Any
    measure: Callable
    supply: Any
    config: Any


def build_run_cell(cell_cfg, recipe, *, seed: int, parts: int, scale_sd: float | None = None,
                   plan=None) -> RunCell:
    """The cell of ``cell_cfg`` for ``recipe``; on a sim camera the simulated PLC presents
    ``parts`` parts. The devices are built, not connected (the engine's Reset/Clear connects).
    ``plan``: the plan to run; its checked home joints are where the in-process sim arm starts
    (it checks its moves on a ``collision:`` cell: sim/sim_robot_check.py)."""
    from controller.measure.engine import make_measure
    from controller.sequencer.cycle import CycleConfig
    from drivers.factory import build_cell
    from planner.geometry import matrix_from_pose6
    from planner.mesh import mesh_from_recipe

    cell = build_cell(cell_cfg)
    try:
        calibration = cell_cfg.lens.calibration
        supply = None
        fiducials = cell_fiducials(cell_cfg)
        if cell_cfg.camera.backend == "sim":
            supply = wire_sim_cell(cell, cell_cfg, recipe, calibration, seed, parts, scale_sd, fiducials=fiducials,
                                   start_joints=plan_home_joints(plan))
        elif cell_cfg.camera.backend == "genicam" and cell_cfg.camera.sim.get("scene_port"):
            # the GigE emulator of `viper sim up` renders the parts: it is handed the scene
            supply = wire_sim_cell(cell, cell_cfg, recipe, calibration, seed, parts, scale_sd, entry="wire_gige")
        measure = make_measure({e.name: (e.a, e.b) for e in recipe.entities}, recipe.camera,
                               matrix_from_pose6(np.asarray(cell_cfg.tcp_T_cam, float)),
                               matrix_from_pose6(np.asarray(cell_cfg.base_T_part, float)),
                               focus_distance_mm=lambda s: calibration.distance_from_counts(s.focus_counts),
                               part=mesh_from_recipe(recipe),   # CAD corners for the endpoints
                               calibration=cell_cfg.camera.calibration,   # None: the nominal pinhole
                               fiducials=fiducials)     # None: back-projection with the arm's pose
        config = CycleConfig.from_cell_config(cell_cfg)
        model = cell_collision_model(cell_cfg, recipe)
        if model is not None:     # every re-measure move checked before it is made (docs/motion.md)
            from controller.sequencer.remeasure import MoveCheck

            config.moves = MoveCheck(model, config.remeasure_away_mm)
    except BaseException:
        cell.close()
        raise
    return RunCell(cell, measure, supply, config)


def cell_fiducials(cell_cfg):
    """The cell's ``fiducials`` (controller/measure/fiducial_pose.py Fiducials) or None."""
    from controller.measure.fiducial_pose import Fiducials

    section = cell_cfg.raw.get("fiducials")
    return None if section is None else Fiducials.from_section(section)


def plan_home_joints(plan) -> list[float] | None:
    """The home joints a plan's moves were checked from (``model.motion.home_joints_rad``), or None."""
    motion = (getattr(plan, "model", None) or {}).get("motion") if plan is not None else None
    q = motion.get("home_joints_rad") if isinstance(motion, dict) else None
    return [float(v) for v in q] if q else None


def wire_sim_cell(cell, cell_cfg, recipe, calibration, seed, parts: int, scale_sd: float | None,
                  entry: str = "wire_run", fiducials=None, start_joints=None):
    """Sim camera: parts of known true size (a function of the part id the PLC presents),
    rendered with the recipe's camera from the arm's true pose. The wiring belongs to sim
    (``viper.sim_cell`` entry point: sim.sim_cell.wire_run; ``entry="wire_gige"``: the GigE
    emulator's, sim.gige_scene.wire_gige, which hands the scene to it); this passes it what only the
    controller knows (the recipe's mesh, entities and camera, the cell's frames)."""
    from importlib.metadata import entry_points

    from planner.geometry import matrix_from_pose6
    from planner.mesh import mesh_from_recipe

    mesh = mesh_from_recipe(recipe)
    if mesh is None:
        raise ValueError(f"{recipe.source}: part.mesh: the simulated cell needs the part's mesh to render it")
    wiring = [ep for ep in entry_points(group="viper.sim_cell") if ep.name == entry]
    if not wiring:
        raise ValueError("camera.backend: a sim camera needs the simulated cell (package sim), "
                         "which is not installed")
    ents = {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in recipe.entities}
    return wiring[0].load()(cell, cell_cfg, vertices=np.asarray(mesh.mesh.vertices),
                            faces=np.asarray(mesh.mesh.faces), entities=ents, camera_model=recipe.camera,
                            calibration=calibration,
                            tcp_T_cam=matrix_from_pose6(np.asarray(cell_cfg.tcp_T_cam, float)),
                            base_T_part=matrix_from_pose6(np.asarray(cell_cfg.base_T_part, float)),
                            seed=seed, parts=parts, **part_spread(recipe, scale_sd),
                            **({} if fiducials is None else {"fiducials": fiducials}),
                            **({} if start_joints is None else {"start_joints": start_joints}))


def part_spread(recipe, scale_sd):
    """The simulated parts' spread: --scale-sd given, a common scale only; else per entity the
    recipe's process sd (requirements.process_sd_mm / process_relative_sd), else the scale 0.0015."""
    if scale_sd is not None:
        return {"entity_sd": None, "scale_sd": float(scale_sd)}
    sds = {e.name: recipe.process_sd(j) for j, e in enumerate(recipe.entities)}
    entity_sd = {n: v for n, v in sds.items() if v is not None} or None
    return {"entity_sd": entity_sd, "scale_sd": 0.0 if entity_sd else 0.0015}
