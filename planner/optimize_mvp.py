"""The MVP optimizer (seed 002 sec. 5): viewpoint synthesis from the candidate volume,
returned as the same :class:`planner.optimize_result.OptimizeResult` as the other
optimizers, so ``viper plan --optimizer mvp`` and benchmarks/optimizers.py can compare it.

MVP does not minimise the problem's objective: it looks for positions far from the
boundary of V_c (planner.mvp). Of the verified local maxima (one per start) the one with
the best problem objective among those satisfying the problem's constraints is returned;
``extra`` holds the boundary distance, the cone, the optics and the lens diagnostics.
"""
from __future__ import annotations

import time

import numpy as np

from planner import mvp
from planner.geometry import seed_pose_from_cam_T_world
from planner.optimize_result import OptimizeResult
from planner.problem import Problem


def optimize_mvp(problem: Problem, rng: np.random.Generator | int = 0, *, n_starts: int = 6,
                 occluders=(), workspace=None, visibility_model=None, feasibility_tol: float = 0.0,
                 candidate_volume: mvp.CandidateVolume | None = None) -> OptimizeResult:
    """Run seed 002's 10 steps on a problem built by :func:`planner.problem.make_problem`.

    Reads A, B, camera, min_feature_mm, min_image_length and visibility_model from
    ``problem.info`` (``visibility_model=`` overrides; a problem without one plans without
    the part's occlusion). occluders: swept volumes (planner.obstacles); workspace:
    (lo (3,), hi (3,)) camera-position box. Never raises on failure: ``feasible`` False and
    the message says why (with the lens diagnostics of seed 002 sec. 4.3).
    """
    t0 = time.perf_counter()
    ev0 = problem.evaluations
    info = problem.info
    if "A" not in info or "camera" not in info:
        raise ValueError("optimize_mvp needs a problem built by planner.problem.make_problem")
    cam = info["camera"]
    vm = visibility_model if visibility_model is not None else info.get("visibility_model")
    cv = candidate_volume or mvp.CandidateVolume(info["A"], info["B"], cam, info.get("min_feature_mm") or 1.0,
                                                 info.get("min_image_length"), vm, occluders, workspace)
    sols, sinfo = mvp.synthesize(cv, n_starts=n_starts, rng=rng,
                                 fixed_image_distance=cam.image_distance_mm is not None)
    diag = mvp.lens_diagnostics(cv, sinfo["probes"])
    if not sols:
        x = 0.5 * (problem.lower + problem.upper)
        f, g = problem.evaluate(x[None])
        return OptimizeResult(x=x, objective=float(f[0]), margins=g[0], success=False, feasible=False,
                              message="no start point: " + " ".join(diag), evaluations=problem.evaluations - ev0,
                              iterations=0, time_s=time.perf_counter() - t0, method="mvp",
                              extra={"diagnostics": diag})
    X = np.stack([seed_pose_from_cam_T_world(s.cam_T_world, cam.d) for s in sols])
    f, g = problem.evaluate(X)
    inbox = np.all((X >= problem.lower) & (X <= problem.upper), axis=1)
    feas = (np.all(g <= feasibility_tol, axis=1) & np.array([s.satisfied for s in sols]) & np.isfinite(f)
            & inbox)
    key = np.where(feas, f, np.inf)
    i = int(np.argmin(key)) if feas.any() else int(np.argmax([s.distance for s in sols]))
    s = sols[i]
    n_ok = int(sum(v.satisfied for v in sols))
    msg = (f"{len(sols)} local maxima of the boundary distance, {n_ok} verified with the real d; "
           f"chosen at {s.distance:.1f} mm from the boundary of V_c")
    if not feas[i]:
        why = " ".join(diag) if diag else msg
        if any(v.satisfied for v in sols) and not inbox[[v.satisfied for v in sols]].any():
            why = "the verified viewpoints lie outside the problem's bounds"
        msg = "no verified viewpoint: " + why
    return OptimizeResult(
        x=X[i], objective=float(f[i]), margins=g[i], success=bool(feas[i]), feasible=bool(feas[i]), message=msg,
        evaluations=problem.evaluations - ev0 + int(sinfo["evaluations"]), iterations=len(sols),
        time_s=time.perf_counter() - t0, method="mvp",
        history=[{"position": v.position.tolist(), "distance_mm": v.distance, "satisfied": v.satisfied}
                 for v in sols],
        extra={"boundary_distance_mm": s.distance, "cone_half_angle_rad": s.cone_half_angle, "optics": s.optics,
               "cam_T_world": s.cam_T_world, "diagnostics": diag, "notes": s.notes})


def plan_schedule(A, B, camera, obstacles, t0: float, t1: float, min_interval_s: float, *,
                  min_feature_mm: float = 1.0, min_image_length=None, visibility_model=None, workspace=None,
                  n_starts: int = 6, rng=0, max_step_rad: float = np.radians(5.0)):
    """Seed 002 sec. 3.2 with MVP viewpoints: a :class:`planner.obstacles.Schedule` whose
    settings are :class:`planner.mvp.Viewpoint` (each valid over its whole interval against
    the obstacles' swept volumes). Raises ConfigError for a minimum interval <= 0."""
    from planner.obstacles import temporal_interval_search

    def plan_fn(occ, a, b):
        cv = mvp.CandidateVolume(A, B, camera, min_feature_mm, min_image_length, visibility_model, occ, workspace)
        sols, _ = mvp.synthesize(cv, n_starts=n_starts, rng=rng,
                                 fixed_image_distance=camera.image_distance_mm is not None)
        ok = [s for s in sols if s.satisfied]
        return ok[0] if ok else None

    return temporal_interval_search(plan_fn, obstacles, t0, t1, min_interval_s, max_step_rad=max_step_rad)


def viewpoint_to_dict(v: mvp.Viewpoint) -> dict:
    """JSON-ready form of a viewpoint for a plan's schedule."""
    return {"position_mm": np.asarray(v.position).tolist(), "cam_T_world": np.asarray(v.cam_T_world).tolist(),
            "boundary_distance_mm": v.distance, "optics": v.optics, "satisfied": v.satisfied, "notes": v.notes}


def schedule_for_recipe(recipe, obstacles, t0: float, t1: float, min_interval_s: float, *, entities=None,
                        part=None, workspace=None, rng=0) -> tuple:
    """The schedule of a recipe's entities (default: all; names or indices) over [t0, t1] s
    against ``obstacles`` (a list of planner.obstacles.Obstacle, e.g. ``obstacles_from_cell(cell)``).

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
    s = plan_schedule(A, B, recipe.camera, obstacles, t0, t1, min_interval_s,
                      min_feature_mm=recipe.requirements.min_feature_mm,
                      min_image_length=recipe.requirements.min_image_length_mm, visibility_model=vm,
                      workspace=workspace, rng=rng)
    d = s.as_dict(viewpoint_to_dict)
    d.update({"window_s": [float(t0), float(t1)], "min_interval_s": float(min_interval_s),
              "entities": [names_all[i] for i in idx]})
    return s, d
