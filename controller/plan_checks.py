"""What a plan must satisfy before a part is taken: the recipe is the authority.

``check_plan(plan, recipe, cell_cfg, source)`` is the one gate `viper run` passes a plan
through (loaded from a file, or planned now and handed on in memory), before the heartbeat
starts and before any device is built:

1. the plan states its ``plan_digest`` and it matches the content (checked when the plan is
   parsed, controller/plan_model.py, from a file or in memory; a plan without one is refused
   here);
2. the plan's ``recipe_digest`` is the recipe's (a plan of another recipe is refused,
   naming the recipe it was made for);
3. the entities, tolerances and threshold the sequencer decides with are the recipe's: a
   plan whose entity list or any nominal, tolerance or threshold differs from the recipe is
   refused naming the field, and the returned plan carries the recipe's values;
4. every set-point is within the cell's limits: the flange pose is reachable (an inverse
   kinematics solution within the joint limits), focus counts and aperture step (or
   f-number) inside the lens calibration.

``cell_kinematics(cell_cfg)`` builds the planner's view of the cell and refuses a home pose
the arm cannot reach. ``check_camera(recipe, cell_cfg)``: a real camera must be the sensor
the recipe was planned for.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from common.errors import ConfigError
from controller.plan_model import EntitySpec, Plan, check_plan_for_recipe


def cell_kinematics(cell_cfg):
    """planner.kinematics.Cell of a CellConfig; ConfigError naming the cell file and field
    for a bad DH table or an unreachable home pose."""
    from planner.kinematics import cell_kinematics_from_config, solutions_within_limits

    from planner.collision import spec_from_config

    c = cell_cfg
    spec = spec_from_config(c.raw.get("collision"), c.file, c.raw.get("obstacles"))   # moving: swept volumes
    try:
        cell = cell_kinematics_from_config(c.home_pose, c.tcp_T_cam, c.base_T_part, c.camera_body_mm, c.ur5e_dh,
                                           joint_limits_rad=c.joint_limits_rad, clearance_mm=c.clearance_mm,
                                           collision=spec)
    except ValueError as exc:
        raise ConfigError(c.file, "ur5e_dh", str(exc)) from None
    if not len(solutions_within_limits(cell.home_base_T_tcp, cell.arm)):
        where = "joint_limits_rad" if c.joint_limits_rad is not None else "the default +-2 pi"
        raise ConfigError(c.file, "home_pose", f"{list(c.home_pose)} is not reachable: no inverse-kinematics "
                                               f"solution of the arm within its joint limits ({where})")
    return cell


def check_calibration(recipe, cell_cfg) -> None:
    """The cell's camera calibration is of the recipe's sensor (the sim renders the recipe's)."""
    cal, rc = cell_cfg.camera.calibration, recipe.camera
    if cal is not None and (cal.width_px, cal.height_px) != (rc.width_px, rc.height_px):
        raise ConfigError(cell_cfg.file, "camera.calibration.intrinsics.width_px",
                          f"calibrated at {cal.width_px} x {cal.height_px} px, the recipe's camera is {rc.width_px} x "
                          f"{rc.height_px} px ({recipe.source}): calibrate the camera the recipe measures with")


def check_camera(recipe, cell_cfg) -> None:
    """A real camera (not the sim, which renders the recipe's sensor) must have the sensor
    and lens the recipe, and so the plan, was computed for; a camera calibration (any backend)
    must be of the recipe's sensor, which the measurement uses it with (:func:`check_calibration`)."""
    check_calibration(recipe, cell_cfg)
    rc = recipe.camera
    if cell_cfg.camera.backend == "sim":
        return
    intr = cell_cfg.camera.intrinsics
    pairs = [("width_px", intr.width_px, rc.width_px), ("height_px", intr.height_px, rc.height_px),
             ("focal_length_mm", intr.focal_length_mm, rc.focal_length_mm)]
    pairs += [(f"pixel_pitch_mm[{i}]", intr.pixel_pitch_mm[i], rc.pixel_pitch_mm[i]) for i in range(2)]
    for fld, have, want in pairs:
        if not math.isclose(float(have), float(want), rel_tol=1e-6):
            raise ConfigError(cell_cfg.file, f"camera.intrinsics.{fld}",
                              f"{have:g} differs from the recipe's camera.{fld} {want:g} ({recipe.source}): "
                              f"the plan was computed for another camera")


def bind_to_recipe(plan: Plan, recipe, source: str) -> Plan:
    """The plan with the recipe's entities, tolerances and threshold; a plan that states
    other values (or another entity list) is refused, naming the plan's field."""
    thr = float(recipe.requirements.probability_threshold)
    want = {e.name: EntitySpec(e.name, float(e.nominal_mm), float(e.tolerance_mm), thr) for e in recipe.entities}
    extra = [n for n in plan.entities if n not in want]
    if extra:
        raise ConfigError(source, f"entities.{extra[0]}", f"not an entity of the recipe {recipe.source} "
                                                          f"(its entities: {', '.join(want)})")
    missing = [n for n in want if n not in plan.entities]
    if missing:
        raise ConfigError(source, "entities", f"the plan does not measure {', '.join(missing)} of the recipe "
                                              f"{recipe.source}; re-plan with `viper plan`")
    for name, spec in plan.entities.items():
        ref = want[name]
        for fld, recipe_fld in (("nominal_mm", "nominal_mm"), ("tolerance_mm", "tolerance_mm"),
                                ("threshold", "requirements.probability_threshold")):
            have, need = getattr(spec, fld), getattr(ref, fld)
            if not math.isclose(have, need, rel_tol=1e-9, abs_tol=1e-12):
                raise ConfigError(source, f"entities.{name}.{fld}",
                                  f"{have:g} differs from the recipe's {recipe_fld} {need:g} ({recipe.source}): "
                                  f"the recipe decides what is accepted; re-plan with `viper plan`")
    return dataclasses.replace(plan, entities={n: want[n] for n in plan.entities})


def check_setpoints(plan: Plan, cell_cfg, source: str, kinematics=None) -> None:
    """Every setting's flange pose reachable and lens set-points inside the cell's lens
    calibration; ConfigError naming the plan file, ``settings[i].<field>`` and the limit."""
    from planner.kinematics import solutions_within_limits

    kin = kinematics if kinematics is not None else cell_kinematics(cell_cfg)
    cal = cell_cfg.lens.calibration
    flo, fhi = cal.focus_count_range
    alo, ahi = cal.aperture_step_range
    nlo, nhi = cal.f_number_range
    for i, s in enumerate(plan.settings):
        f = f"settings[{i}]"
        if not flo <= s.focus_counts <= fhi:
            raise ConfigError(source, f"{f}.focus_counts", f"{s.focus_counts} outside the lens's calibrated "
                                                           f"range [{flo}, {fhi}] ({cell_cfg.file} lens.calibration)")
        if s.aperture_step is not None and not alo <= s.aperture_step <= ahi:
            raise ConfigError(source, f"{f}.aperture_step", f"{s.aperture_step} outside the lens's range "
                                                            f"[{alo}, {ahi}] ({cell_cfg.file} lens.calibration)")
        if s.f_number is not None and not nlo * (1 - 1e-9) <= s.f_number <= nhi * (1 + 1e-9):
            raise ConfigError(source, f"{f}.f_number", f"f/{s.f_number:g} outside the lens's range "
                                                       f"[f/{nlo:g}, f/{nhi:g}] ({cell_cfg.file} lens.calibration)")
        if not len(solutions_within_limits(np.asarray(s.base_T_tcp, float), kin.arm)):
            p = np.asarray(s.base_T_tcp, float)[:3, 3]
            raise ConfigError(source, f"{f}.base_T_tcp",
                              f"flange position ({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) mm is not reachable: no "
                              f"inverse-kinematics solution within the joint limits of {cell_cfg.file}")


def check_plan(plan: Plan, recipe, cell_cfg, source: str) -> Plan:
    """The gate of `viper run` (see the module docstring); returns the plan bound to the recipe."""
    if not plan.stated_digest:
        raise ConfigError(source, "plan_digest", "missing: a plan file states the digest of its content "
                                                 "(`viper plan` writes it); re-plan with `viper plan`")
    name = (plan.model or {}).get("recipe_name")
    check_plan_for_recipe(plan, recipe.digest, source, recipe_name=name, recipe_source=recipe.source)
    plan = bind_to_recipe(plan, recipe, source)
    check_setpoints(plan, cell_cfg, source)
    return plan
