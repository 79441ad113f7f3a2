"""Settings scheduled around moving obstacles (seed 002 sec. 3): MVP viewpoints for an
entity set within a time window, turned into plan settings (``viper plan --window``)."""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from planner import mvp

if TYPE_CHECKING:
    from planner.camera import CameraModel
    from planner.kinematics import Cell
    from planner.mesh import PartMesh
    from planner.obstacles import Obstacle, Schedule, SweptVolume
    from planner.plan import PlannedSetting
    from planner.visibility import VisibilityModel

    # convert(viewpoint, t0, t1, occluders) -> (setting | None, reason)
    Converter = Callable[[mvp.Viewpoint, float, float, Sequence[SweptVolume]], tuple[Any, str]]


def plan_schedule(A: npt.ArrayLike, B: npt.ArrayLike, camera: CameraModel, obstacles: Sequence[Obstacle],
                  t0: float, t1: float, min_interval_s: float, *, min_feature_mm: float = 1.0,
                  min_image_length: float | None = None, visibility_model: VisibilityModel | None = None,
                  workspace: tuple[npt.ArrayLike, npt.ArrayLike] | None = None, n_starts: int = 6,
                  rng: np.random.Generator | int | None = 0, max_step_rad: float = np.radians(5.0),
                  convert: Converter | None = None) -> Schedule:
    """Seed 002 sec. 3.2 with MVP viewpoints: a :class:`planner.obstacles.Schedule` whose
    settings are :class:`planner.mvp.Viewpoint` (each valid over its whole interval against
    the obstacles' swept volumes). Raises ConfigError for a minimum interval <= 0.

    convert: optional ``convert(viewpoint, t0, t1, occluders) -> (setting | None, reason)``; an
    interval's setting is then the first verified viewpoint it converts (e.g. to a full
    sequencer setting, :func:`setting_for_viewpoint`), and a viewpoint it refuses does not
    count as valid. The reasons of the last interval tried are in ``Schedule.message``
    when the search fails."""
    from planner.obstacles import temporal_interval_search

    refused: list[str] = []

    def plan_fn(occ: Sequence[SweptVolume], a: float, b: float) -> Any:
        cv = mvp.CandidateVolume(A, B, camera, min_feature_mm, min_image_length, visibility_model, occ, workspace)
        sols, _ = mvp.synthesize(cv, n_starts=n_starts, rng=rng,
                                 fixed_image_distance=camera.image_distance_mm is not None)
        ok = [s for s in sols if s.satisfied]
        refused.clear()
        if convert is None:
            return ok[0] if ok else None
        for v in ok:
            got, why = convert(v, a, b, occ)
            if got is not None:
                return got
            refused.append(f"viewpoint at {np.round(np.asarray(v.position), 1).tolist()} mm: {why}")
        return None

    sched = temporal_interval_search(plan_fn, obstacles, t0, t1, min_interval_s, max_step_rad=max_step_rad)
    if not sched.complete and refused:
        sched.message += "; the verified viewpoints of that interval were refused: " + "; ".join(refused)
    return sched


def viewpoint_to_dict(v: mvp.Viewpoint | ScheduledView) -> dict[str, Any]:
    """JSON-ready form of a viewpoint (or of a :class:`ScheduledView`'s) for a plan's schedule."""
    if isinstance(v, ScheduledView):
        v = v.viewpoint
    return {"position_mm": np.asarray(v.position).tolist(), "cam_T_world": np.asarray(v.cam_T_world).tolist(),
            "boundary_distance_mm": v.distance, "optics": v.optics, "satisfied": v.satisfied, "notes": v.notes}


@dataclass
class ScheduledView:
    """A scheduled MVP viewpoint and the full sequencer setting made of it (its window set)."""

    viewpoint: mvp.Viewpoint
    setting: PlannedSetting


def reach_box(cell: Cell) -> tuple[np.ndarray, np.ndarray]:
    """A box (lo (3,), hi (3,)) in the part frame holding every camera position the arm of
    ``cell`` (planner.kinematics.Cell) can reach: a cube around the shoulder (base frame
    (0, 0, d1)) of half-side = the sum of the arm's link lengths and offsets plus the
    hand-eye offset, cut at the fixture plane (z >= 0 in the part frame). Only steers the
    MVP search; reachability itself is checked by IK (:func:`setting_for_viewpoint`)."""
    arm = cell.arm
    reach = float(np.sum(np.abs(arm.a)) + np.sum(np.abs(arm.d[1:])) + np.linalg.norm(cell.tcp_T_cam[:3, 3]))
    shoulder = np.linalg.inv(cell.base_T_part) @ np.array([0.0, 0.0, float(arm.d[0]), 1.0])
    lo, hi = shoulder[:3] - reach, shoulder[:3] + reach
    lo[2] = max(lo[2], 0.0)
    return lo, hi


def body_clear_of(cam_T_part: npt.ArrayLike, camera_body_mm: Sequence[float], occluders: Iterable[SweptVolume],
                  clearance_mm: float) -> tuple[bool, str]:
    """Is the camera body (planner.kinematics.body_box_cam, at cam_T_part (4, 4)) at least
    ``clearance_mm`` clear of every swept volume in ``occluders``? Conservative: a piece
    counts as clear only if one of its (grown) face planes has all eight body corners at
    least the clearance outside it. -> (ok, name of the first obstacle too close or "")."""
    from planner.geometry import invert
    from planner.kinematics import body_box_cam

    lo, hi = body_box_cam(camera_body_mm)
    C = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    W = invert(np.asarray(cam_T_part, float))
    X = C @ W[:3, :3].T + W[:3, 3]                                   # (8, 3) part frame
    for occ in occluders:
        for piece in occ.pieces:
            d = X @ piece.planes[:, :3].T + piece.planes[:, 3]      # (8, P)
            if not np.any(np.all(d >= clearance_mm, axis=0)):
                return False, occ.name
    return True, ""


def setting_for_viewpoint(recipe: Any, cam_T_part: npt.ArrayLike, entities: Sequence[int], *, cell: Cell,
                          lens_tables: Any = None, visibility_model: VisibilityModel | None = None,
                          part_points: np.ndarray | None = None, source: str = "schedule",
                          window_s: tuple[float, float] | None = None,
                          occluders: Iterable[SweptVolume] = ()) -> tuple[PlannedSetting | None, str]:
    """A camera pose (4, 4; part frame, OpenCV) as a full sequencer setting for ``entities``
    (indices into recipe.entities), checked exactly like the planner's ordinary settings
    (planner.coverage.assess and covered_sets): every constraint of the recipe (resolution,
    sensor, focus, part visibility, contrast, the arm's reach by IK within joint limits
    above the fixture plane, camera-body clearance) and P >= the recipe's threshold under
    its error model, the entities jointly in focus; then the optics (seed 002 eqs.
    (11)-(12), planner.optics.solve_optics), the flange pose base_T_tcp (hand-eye), the IK
    solution nearest the home pose and, with ``lens_tables``, the lens commands.

    occluders: swept volumes of the moving obstacles over the setting's window: the camera
    body must stay ``cell.clearance_mm`` clear of them (:func:`body_clear_of`; the arm's
    links are not checked). visibility_model / part_points: for ALL recipe entities / the
    part's surface samples (None: built here). -> (planner.plan.PlannedSetting with index 0
    and ``window_s``, "") or (None, why it was refused)."""
    from planner import optics
    from planner.coverage import (assess, clearance_cell, covered_sets, home_joints, nearest_joints,
                                  planned_entities, set_lens_command)
    from planner.plan import PlannedSetting

    A, B = recipe.endpoints
    names = [e.name for e in recipe.entities]
    thr = recipe.requirements.probability_threshold
    cam = recipe.camera
    T = np.asarray(cam_T_part, float).reshape(1, 4, 4)
    clear, hit = body_clear_of(T[0], cell.camera_body_mm, occluders, cell.clearance_mm)
    if not clear:
        return None, (f"the camera body comes within {cell.clearance_mm:g} mm of obstacle {hit!r} "
                      "(its swept volume over the interval)")
    if visibility_model is None or part_points is None:
        vm, pts = recipe_geometry(recipe)
        visibility_model = visibility_model if visibility_model is not None else vm
        part_points = part_points if part_points is not None else pts
    asm = assess(T, recipe, visibility_model=visibility_model, cell=clearance_cell(cell), part_points=part_points, threshold=thr)
    C = covered_sets(asm, T, recipe, thr)[0]
    bad: list[str] = []
    for j in entities:
        if C[j]:
            continue
        viol = [asm.names[c] for c in np.flatnonzero(asm.margins[0, j] > 0)]
        p = float(asm.probability[0, j])
        if viol:
            bad.append(f"{names[j]}: {', '.join(viol)} violated" + (" (arm cannot reach the pose)"
                                                                    if "reach" in viol else ""))
        elif p < thr:
            bad.append(f"{names[j]}: P = {p:.4f} below the threshold {thr} (recipe's {recipe.planner.model} "
                       f"error model)")
        else:
            bad.append(f"{names[j]}: not in focus together with the other entities")
    if bad:
        return None, "; ".join(bad)
    S = np.asarray(entities)
    op = optics.solve_optics(T[0], A[S], B[S], cam)
    pe = planned_entities(asm, 0, entities, A, B, names)
    home_q = home_joints(cell)
    q = nearest_joints(asm.joints[0], home_q if home_q is not None else np.zeros(6))
    st = PlannedSetting(index=0, cam_T_part=T[0], entities=pe, focus_distance_mm=float(op.focus_distance_mm[0]),
                        image_distance_mm=float(op.d_optimal_mm[0]), f_number=float(op.f_number[0]),
                        base_T_tcp=cell.base_T_tcp_from_cam_T_part(T[0]), joints_rad=q, source=source,
                        window_s=None if window_s is None else (float(window_s[0]), float(window_s[1])))
    if lens_tables is not None:
        from planner.lens_calibration import LensRangeError
        try:
            set_lens_command(st, op, lens_tables, cam)
        except LensRangeError as exc:
            return None, f"lens: the lens cannot be set for this setting: {exc}"
    return st, ""


def recipe_geometry(recipe: Any, seed: int | None = None) -> tuple[VisibilityModel | None, np.ndarray | None]:
    """(VisibilityModel of all the recipe's entities, part surface samples (n, 3) at 10 mm) --
    what planner.coverage.plan_recipe assesses settings with; (None, None) without a mesh."""
    from planner import kinematics
    from planner.coverage import SAMPLE_SPACING_MM
    from planner.mesh import mesh_from_recipe
    from planner.visibility import VisibilityModel

    pm = mesh_from_recipe(recipe)
    if pm is None:
        return None, None
    A, B = recipe.endpoints
    vm = VisibilityModel(pm, A, B, [e.name for e in recipe.entities])
    seed = recipe.planner.seed if seed is None else int(seed)
    pts = kinematics.surface_samples(pm.mesh.vertices, pm.mesh.faces, spacing_mm=SAMPLE_SPACING_MM, seed=seed)
    return vm, pts


def schedule_for_recipe(recipe: Any, obstacles: Sequence[Obstacle], t0: float, t1: float, min_interval_s: float, *,
                        entities: Iterable[int | str] | None = None, part: PartMesh | None = None,
                        workspace: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
                        rng: np.random.Generator | int | None = 0, cell: Cell | None = None, lens_tables: Any = None,
                        seed: int | None = None) -> tuple[Schedule, dict[str, Any]]:
    """The schedule of a recipe's entities (default: all; names or indices) over [t0, t1] s
    against ``obstacles`` (a list of planner.obstacles.Obstacle, e.g. ``obstacles_from_cell(cell)``).

    cell (planner.kinematics.Cell) and lens_tables (the cell's lens calibration): a
    viewpoint is accepted only if :func:`setting_for_viewpoint` makes a full sequencer
    setting of it (reach, clearance, P >= threshold, lens); the search is steered into
    :func:`reach_box` unless ``workspace`` is given; each entry's setting is then a
    :class:`ScheduledView` whose PlannedSetting carries ``window_s`` = its interval.

    -> (Schedule, plan-ready dict ``{"window_s": [t0, t1], "min_interval_s", "entities",
    "complete", "message", "settings": [{"t0_s", "t1_s", "setting": viewpoint_to_dict(...)}]}``).
    Raises ConfigError for a minimum interval <= 0 and ValueError for an empty window."""
    from planner.mesh import mesh_from_recipe
    from planner.obstacles import check_min_interval
    from planner.visibility import VisibilityModel

    check_min_interval(min_interval_s)
    names_all = [e.name for e in recipe.entities]
    idx = list(range(len(names_all))) if entities is None else [
        names_all.index(e) if isinstance(e, str) else int(e) for e in entities]
    A, B = recipe.endpoints
    A, B = A[idx], B[idx]
    part = part if part is not None else mesh_from_recipe(recipe)
    vm = VisibilityModel(part, A, B, [names_all[i] for i in idx]) if part is not None else None
    convert: Converter | None = None
    if cell is not None:
        if workspace is None:
            workspace = reach_box(cell)
        vm_all, pts = recipe_geometry(recipe, seed)

        def convert_fn(v: mvp.Viewpoint, a: float, b: float,
                       occ: Sequence[SweptVolume]) -> tuple[ScheduledView | None, str]:
            st, why = setting_for_viewpoint(recipe, v.cam_T_world, idx, cell=cell, lens_tables=lens_tables,
                                            visibility_model=vm_all, part_points=pts,
                                            source=f"schedule:[{a:g},{b:g}]s", window_s=(a, b), occluders=occ)
            return (None, why) if st is None else (ScheduledView(v, st), "")
        convert = convert_fn
    s = plan_schedule(A, B, recipe.camera, obstacles, t0, t1, min_interval_s,
                      min_feature_mm=recipe.requirements.min_feature_mm,
                      min_image_length=recipe.requirements.min_image_length_mm, visibility_model=vm,
                      workspace=workspace, rng=rng, convert=convert)
    d = s.as_dict(viewpoint_to_dict)
    d.update({"window_s": [float(t0), float(t1)], "min_interval_s": float(min_interval_s),
              "entities": [names_all[i] for i in idx]})
    return s, d
