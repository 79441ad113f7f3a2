"""The MVP optimizer (seed 002 sec. 5): viewpoint synthesis from the candidate volume,
returned as the same :class:`planner.optimize.result.OptimizeResult` as the other
optimizers, so ``viper plan --optimizer mvp`` and benchmarks/optimizers.py can compare it.

MVP does not minimise the problem's objective: it looks for positions far from the
boundary of V_c (planner.mvp). Of the verified local maxima (one per start) the one with
the best problem objective among those satisfying the problem's constraints is returned;
``extra`` holds the boundary distance, the cone, the optics and the lens diagnostics.
"""
from __future__ import annotations

import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from planner.optimize.threads import single_threaded

from planner import mvp
from planner.geometry import seed_pose_from_cam_T_world
from planner.optimize.result import OptimizeResult
from planner.optimize.problem import Problem

if TYPE_CHECKING:
    from planner.obstacles import SweptVolume
    from planner.visibility import VisibilityModel


@single_threaded
def optimize_mvp(problem: Problem, rng: np.random.Generator | int = 0, *, n_starts: int = 6,
                 occluders: Sequence[SweptVolume] = (),
                 workspace: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
                 visibility_model: VisibilityModel | None = None, feasibility_tol: float = 0.0,
                 candidate_volume: mvp.CandidateVolume | None = None) -> OptimizeResult:
    """Run seed 002's 10 steps on a problem built by :func:`planner.optimize.problem.make_problem`.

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
        raise ValueError("optimize_mvp needs a problem built by planner.optimize.problem.make_problem")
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

