"""The candidate assessment on a cell with ``fiducials`` (planner/assessment.py calls
:func:`apply_fiducials`; planner/fiducial_view.py has the geometry): every candidate gets the
``fiducials`` constraint (enough usable marker corners) and, since its measurement takes the
camera pose from the markers and not from the arm, P and the error model's figures without the
robot's displacement, the PnP pose's length sd convolved in instead (an independent Gaussian, as
the ``part_form`` term is: planner/assessment.py form_probability)."""
from __future__ import annotations

import dataclasses

import numpy as np

from planner.fiducial_view import (FiducialLayout, corner_margin, hidden_by_markers, near_markers, pnp_covariance,
                                   pnp_length_sd, usable_markers)

NO_ROBOT = ((0.0,) * 3,) * 4


def without_robot_error(recipe):
    """The recipe with no robot displacement (the image-referenced measurement's error model)."""
    return dataclasses.replace(recipe, pose_error=type(recipe.pose_error)(*NO_ROBOT))


def entity_depths(T, A, B, ok) -> np.ndarray:
    """(N, 2) the nearest and farthest endpoint depth (mm) of the entities ``ok`` (N, k) at each
    pose; nan where none."""
    za = np.einsum("nj,kj->nk", T[:, 2, :3], A) + T[:, 2, 3][:, None]
    zb = np.einsum("nj,kj->nk", T[:, 2, :3], B) + T[:, 2, 3][:, None]
    lo = np.where(ok, np.minimum(za, zb), np.inf).min(axis=1)
    hi = np.where(ok, np.maximum(za, zb), -np.inf).max(axis=1)
    return np.where(np.isfinite(lo)[:, None], np.c_[lo, hi], np.nan)


def pnp_sd_table(T, recipe, layout: FiducialLayout, usable, wanted) -> np.ndarray:
    """(N, k) the PnP pose's length sd (object mm) where ``wanted`` (N, k) and 4 or more corners
    are usable; inf elsewhere."""
    A, B = recipe.endpoints
    K = recipe.camera.intrinsics()
    out = np.full(wanted.shape, np.inf)
    C = np.asarray(layout.corners, float)
    for i in np.flatnonzero(wanted.any(axis=1) & (usable.sum(axis=1) >= 1)):
        cov = pnp_covariance(T[i], C[usable[i]], K, layout.corner_sd_px)
        for j in np.flatnonzero(wanted[i]):
            out[i, j] = pnp_length_sd(T[i], A[j], B[j], K, cov)
    return np.nan_to_num(out, nan=np.inf)


def apply_fiducials(T, recipe, part, M, layout: FiducialLayout) -> tuple[np.ndarray, np.ndarray]:
    """-> (the ``fiducials`` constraint's margin (N,), the PnP pose's length sd (N, k), inf where
    not computed) for candidates T (N, 4, 4) whose measurement is image-referenced; ``M`` (N, k, >= 4)
    the per-entity margins (planner/assessment.py PER_ENTITY), whose visibility (column 3) is set
    failing where a marker plate hides the entity or a marker's print images next to it."""
    A, B = recipe.endpoints
    bad = hidden_by_markers(T, layout, A, B) | near_markers(T, layout, A, B, recipe.camera, layout.clear_px)
    M[:, :, 3] = np.where(bad, 1.0, M[:, :, 3])
    ok = np.all(M <= 0, axis=-1)
    usable = usable_markers(T, layout, recipe.camera, part=part, entity_depths=entity_depths(T, A, B, ok))
    margin = corner_margin(usable, layout)
    return margin, pnp_sd_table(T, recipe, layout, usable, ok & (margin[:, None] <= 0))


def pnp_terms(T, rows, covers, recipe, margins, layout: FiducialLayout) -> np.ndarray:
    """(n, k) the PnP pose's length sd (object mm) of each entity at the candidates ``rows`` (n,)
    of T (N, 4, 4), as the assessment computed it (:func:`apply_fiducials`, which works pose by
    pose, on the distinct candidates of the rows that cover something: ``covers`` (n, k));
    ``margins`` (N, k, >= 4) the assessment's per-entity margins (planner/assessment.py
    PER_ENTITY, the markers' hiding already applied); inf elsewhere."""
    from planner.mesh import mesh_from_recipe

    rows = np.asarray(rows, int)
    want, back = np.unique(rows, return_inverse=True)
    use = np.zeros(want.size, bool)
    use[back[np.asarray(covers, bool).any(axis=1)]] = True
    sd = np.full((want.size, np.asarray(margins).shape[1]), np.inf)
    if use.any():
        sd[use] = apply_fiducials(T[want[use]], recipe, mesh_from_recipe(recipe), np.array(margins[want[use]], float),
                                  layout)[1]
    out: np.ndarray = sd[back]
    return out


COST_CAP = 1e3


def pose_cost(pnp_sd, recipe) -> np.ndarray:
    """(N, k) the image-referenced cover's stage-3 cost of each candidate and entity
    (planner/set_cover.py: the least summed cost among the covers of the fewest settings whose
    worst P is at least :func:`pose_floor`): the PnP term's variance in units of the entity's
    tolerance, (fiducial_pose / tolerance)^2; none (inf) or an absurd one (COST_CAP tolerances)
    counts as 10 x the worst other. :func:`cover_record` says why."""
    tol = np.array([e.tolerance_mm for e in recipe.entities], float)
    with np.errstate(over="ignore"):
        s = np.asarray(pnp_sd, float) / tol[None, :]
    fin = np.isfinite(s) & (s < COST_CAP)
    c = np.where(fin, s, 0.0) ** 2
    return np.where(fin, c, 10.0 * (float(np.max(c[fin])) if fin.any() else 1.0))


POSE_FLOOR_SHARE = 0.5     # the image-referenced cover keeps this share of the worst P's margin over the threshold


def pose_floor(recipe):
    """The image-referenced cover's worst-probability floor (planner/set_cover.py ``floor``), a
    function of the best worst P t*: threshold + POSE_FLOOR_SHARE (t* - threshold). Not the
    threshold itself: an entity the cover assesses just above it can fall under it at its
    setting's own focus (one lens setting serves all the setting's entities); with the floor at
    the threshold the stepped block's e7 went that way (0.9472) and the plan was incomplete."""
    thr = recipe.requirements.probability_threshold
    return lambda t: thr + POSE_FLOOR_SHARE * (t - thr)


def cover_record(cover, classic, pnp_sd, P, recipe) -> dict:
    """The plan's ``model.fiducial_cover``: what the image-referenced cover chose, why, and what
    the recipe's own cost (``classic``: the worst P maximised, then for min_probability the
    summed P) would have taken. Both planner.set_cover.Cover over the rows of ``pnp_sd`` and
    ``P``; their P as the assessment has it (the plan's settings are re-evaluated at their lens
    commands afterwards).

    Why: on a cell with fiducials each image's pose comes from its markers; the robot terms are
    gone from the budget and the PnP term (``fiducial_pose``) takes their place. It is the one
    term that depends on which markers a setting frames and how they spread around its
    entities, and it is independent from setting to setting, so the shared-corner correction
    (planner/corner_plan.py), which removes what neighbouring entities share, leaves it whole.
    P hardly tells it apart once it meets the threshold (the budget's localisation term, 0.2 px
    a coordinate, is 2-4x what the parts show and dominates it), so the recipe's cost kept e4 and
    e5 of the stepped block at a setting with PnP terms of 20 and 11 um, the largest error of
    their lengths after the correction. The cover keeps the fewest settings and gives up some of
    the worst P, down to the floor, for the least summed PnP variance; this record says how much."""
    names = [e.name for e in recipe.entities]

    def side(cv) -> dict:
        a = np.asarray(cv.assignment)
        js = [j for j in range(len(names)) if a[j] >= 0]
        sd = [float(pnp_sd[a[j], j]) for j in js]
        return {"worst_probability_assessed": float(min(P[a[j], j] for j in js)) if js else None,
                "fiducial_pose_mm": dict(zip([names[j] for j in js], sd)),
                "fiducial_pose_rms_mm": float(np.sqrt(np.mean(np.square(sd)))) if js else None}

    t = classic.worst_probability
    return {"cost": "sum of (fiducial_pose / tolerance)^2, each entity at its cheapest chosen setting",
            "among": "the covers of the fewest settings whose every entity is at P >= floor",
            "floor": float(pose_floor(recipe)(t)) if np.isfinite(t) else None,
            "floor_rule": f"threshold + {POSE_FLOOR_SHARE} x (best worst P - threshold)",
            "why": "the PnP term is independent per setting (the shared-corner correction leaves it whole), "
                   "the markers a setting frames decide it, and P hardly tells it apart above the threshold",
            "chosen": side(cover), "recipe_objective": side(classic)}
