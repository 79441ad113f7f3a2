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
