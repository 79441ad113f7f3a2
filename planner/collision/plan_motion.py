"""The plan's motion record: the collision model's digest, the home joints, each setting's
branches and clearance, and each move's via-points and minimum clearance, written under the
plan's ``model.motion`` (planner/plan.py, schema planner/plan_schema.py MotionRecord); and the
via-points read back for the sequencer (:func:`via_points`).

    model:
      motion:
        model_digest: sha256:...      # the cell's collision model the moves were checked against
        robot_model: ur5e
        clearance_mm: 5.0
        home_joints_rad: [...]
        moves:                        # one per setting, in the plan's order: the move into it
        - {to: 0, from: [home, 2], strategy: direct, via: [], min_clearance_mm: 62.4,
           nearest: [wrist_2, table], samples: 64}
        settings:
        - {index: 0, branches: 8, free_branches: 2, clearance_mm: 90.9, nearest: [wrist_2, table],
           limit_margin_rad: 3.34}
"""
from __future__ import annotations

from typing import Any

import numpy as np

from planner.collision.model import CollisionModel, build_model
from planner.collision.motion import MotionRefused, check_motion, home_branches


def model_for_cell(cell, part_mesh) -> CollisionModel | None:
    """The collision model of a planner.kinematics.Cell (None without a ``collision:`` section)
    and the part's mesh (a trimesh in the part frame, or None)."""
    if getattr(cell, "collision", None) is None:
        return None
    return build_model(cell.collision, cell.arm, cell.tcp_T_cam, cell.camera_body_mm, cell.base_T_part, part_mesh)


def _f(v: float) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def _m(T) -> list:
    return [[float(v) for v in row] for row in np.asarray(T, float)]


def _first_home_branch(model: CollisionModel, poses: list, home_T, seed: int):
    """check_motion from each free home branch in turn (home_branches' order; the moves keep the
    branch the arm starts in, so a setting reachable only across a wrist flip from one branch may be
    reached from another) -> (the home joints, check_motion's result) of the first that passes;
    MotionRefused of the best branch otherwise, naming how many were tried."""
    branches = home_branches(model, home_T)
    first: MotionRefused | None = None
    for q in branches:
        try:
            return q, check_motion(model, poses, home_T, q, seed)
        except MotionRefused as exc:
            first = first or exc
    assert first is not None
    if len(branches) > 1:
        raise MotionRefused(f"{first} (from the home pose's best IK branch; the other {len(branches) - 1} "
                            "free branches fail too)", first.setting, first.move)
    raise first


def motion_record(model: CollisionModel, poses: list, home_T, seed: int = 0) -> tuple[dict[str, Any], list]:
    """Check every setting and move (planner/collision/motion.py check_motion) -> (the plan's
    ``model.motion`` record, the joints each setting is reached in). MotionRefused."""
    home_q, (checks, moves, joints) = _first_home_branch(model, poses, home_T, seed)
    rec = {
        "model_digest": model.digest, "robot_model": model.spec.robot_model.lower(),
        "clearance_mm": float(model.clearance_mm), "home_joints_rad": [float(v) for v in home_q],
        "moves": [{"to": int(mv.to), "from": list(mv.starts), "strategy": mv.strategy,
                   "via": [_m(V) for V in mv.via], "min_clearance_mm": _f(mv.min_clearance_mm),
                   "nearest": list(mv.pair), "samples": int(mv.samples)} for mv in moves],
        "settings": [{"index": int(c.index), "branches": int(c.branches), "free_branches": int(c.free),
                      "clearance_mm": _f(c.best_clearance_mm), "nearest": list(c.best_pair),
                      "limit_margin_rad": _f(c.limit_margin_rad)} for c in checks],
    }
    return rec, joints


def apply_motion(settings: list, cell, part_mesh, seed: int = 0, model: CollisionModel | None = None
                 ) -> dict[str, Any] | None:
    """Check the planned settings (planner.plan.PlannedSetting, in order, with flange poses) of a
    cell with a collision model (``model``, else built from the cell and ``part_mesh``): their
    joints become the ones the arm arrives in; -> the motion record (None without a collision
    model). MotionRefused naming the pair."""
    model = model_for_cell(cell, part_mesh) if model is None else model
    if model is None or not settings or any(s.base_T_tcp is None for s in settings):
        return None
    rec, joints = motion_record(model, [s.base_T_tcp for s in settings], cell.home_base_T_tcp, seed)
    for s, q in zip(settings, joints):
        s.joints_rad = np.asarray(q, float)
    return rec


def via_points(motion: Any, index: int) -> tuple[np.ndarray, ...]:
    """The via-points (flange poses, 4 x 4 mm) of the move into setting ``index`` of a plan's
    ``model.motion`` record (empty without one)."""
    if not isinstance(motion, dict):
        return ()
    for mv in motion.get("moves") or ():
        if mv.get("to") == index:
            return tuple(np.asarray(V, float) for V in mv.get("via") or ())
    return ()


def unchecked_motion(motion: Any, model: CollisionModel) -> str | None:
    """Why a plan's moves were not checked against ``model`` (a plan's ``model.motion`` record),
    or None when they were (its digest is the model's)."""
    if not isinstance(motion, dict) or not motion.get("model_digest"):
        return ("the plan's moves were not checked against this cell's collision model (the plan has no "
                "model.motion record): re-plan it with `viper plan` for this cell")
    if motion["model_digest"] != model.digest:
        return (f"the plan's moves were checked against collision model {motion['model_digest']}, this cell's "
                f"is {model.digest} (another cell, fixture, clearance or part): re-plan it with `viper plan`")
    return None


START_TOL_RAD = 0.05       # the robot's joints this close to a checked start (each joint)


def setting_at(plan_model: Any, q) -> int | None:
    """The index of the plan setting whose recorded joints (``model.settings[i].joints_rad``) the
    robot's joints ``q`` are at (within START_TOL_RAD per joint), or None. A part can end parked
    at a setting other than the last (its move on to the next part's first setting was checked
    and allowed: controller/sequencer/remeasure.py ``park``); the next run may start there."""
    rec = (plan_model.get("settings") if isinstance(plan_model, dict) else None) or []
    q = np.asarray(q, float)
    for i, r in enumerate(rec):
        s = r.get("joints_rad")
        if s is not None and q.shape == np.shape(s) and float(np.max(np.abs(q - np.asarray(s, float)))) <= START_TOL_RAD:
            return int(r.get("index", i))
    return None


def start_mismatch(plan_model: Any, q) -> str | None:
    """Why the robot's joints ``q`` (rad, before the run's first move) are not a start the plan's
    first move was checked from (its ``model.motion`` home joints, or the joints it records at
    the last setting, where every later part starts), or None when they are (or the plan has no
    motion record). A robot at the home pose in another IK branch moves another way than was
    checked."""
    motion = plan_model.get("motion") if isinstance(plan_model, dict) else None
    if not isinstance(motion, dict) or not motion.get("home_joints_rad"):
        return None
    starts = [("home", motion["home_joints_rad"])]
    settings = plan_model.get("settings") or []
    if settings and settings[-1].get("joints_rad"):
        starts.append((f"setting {len(settings) - 1}", settings[-1]["joints_rad"]))
    q = np.asarray(q, float)
    for _, s in starts:
        if q.shape == np.shape(s) and float(np.max(np.abs(q - np.asarray(s, float)))) <= START_TOL_RAD:
            return None
    fmt = lambda v: "[" + ", ".join(f"{x:+.3f}" for x in v) + "]"  # noqa: E731
    return (f"the robot's joints {fmt(q)} rad are not a start the plan's moves were checked from ("
            + "; ".join(f"{n}: {fmt(s)}" for n, s in starts)
            + f", within {START_TOL_RAD:g} rad per joint): move the robot to the home pose in that IK branch")
