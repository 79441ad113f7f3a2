"""Candidate settings that frame an entity together with the markers it can be image-referenced
from (planner.coverage.plan_recipe adds them on a cell with ``fiducials``; the constraint and
budget are planner/fiducial_view.py's).

The viewing-sphere candidates aim at the entities and stand off from them by the distance that
frames the entities alone: at the near distances, where the edge model gives the best P, the
fixture's markers (off the part's footprint) fall outside the image, and a candidate that does
see enough of them is one whose distance happens to be large. So on a fiducial cell an entity
whose image-referenced views need markers on one side of it (the stepped block's e6, its
measurable corners seen from +x or from the front) had no near view that passes the
``fiducials`` constraint, and its best P stayed under the threshold.

These candidates are built the other way round, keyed on the directions the markers can be seen
from. For each aim set (the whole set, and each entity alone) and each direction u of a
Fibonacci sphere (from the entities' centre towards the camera):

1. the markers usable from that side (:func:`side_markers`): the printed face toward the camera
   within ``max_tilt_deg - TILT_MARGIN_DEG`` of square on, in front of it, and no point of
   the quiet zone's outline hidden by the part (one batched ray cast from a trial eye at the
   resolution-limited distance), ordered by their angle from the entities as seen from there;
2. the nearest ``need + e`` of them for each e in ``extra`` (``need`` = min_corners / 4 markers),
   with the entities' endpoints, framed (:func:`framing_pose`): the camera looks along -u, rolled
   by each of ``rolls``, at the centre of the points' extent square to u, and stands at the
   nearest distance that puts every point within ``fill`` of the sensor's half sides (the exact
   perspective bound per point, 1 / depth).

The poses are ordinary candidates: the assessment decides them (all constraints, the markers'
own included, and P with the PnP term), so a poor one costs only its assessment.
"""
from __future__ import annotations

import math

import numpy as np

from planner.fiducial_view import FiducialLayout, _outline_points
from planner.geometry import cam_T_world_look_at, fibonacci_sphere, rz, transform

TILT_MARGIN_DEG = 5.0     # markers chosen this far inside the constraint's tilt limit (the eye moves)
FILL = 0.85               # the framed points within this fraction of the sensor's half sides


def side_markers(layout: FiducialLayout, part, eye, target, max_tilt_deg: float) -> np.ndarray:
    """Indices of the markers usable from ``eye`` (3,) roughly (facing within ``max_tilt_deg``,
    in front of the camera looking at ``target``, outline unhidden by ``part``), nearest first
    by their angle from ``target`` as seen from ``eye``."""
    C = np.asarray(layout.corners, float)
    centre = C.mean(axis=1)
    view = np.asarray(eye, float) - centre
    dist = np.linalg.norm(view, axis=1)
    facing = np.einsum("mi,mi->m", view, layout.normals) / dist >= math.cos(math.radians(max_tilt_deg))
    axis = np.asarray(target, float) - eye
    axis /= np.linalg.norm(axis)
    cosang = np.einsum("mi,i->m", -view, axis) / dist
    ok = facing & (cosang > 0.5)
    if part is not None and ok.any():
        G = _outline_points(layout)[ok]                              # (m', 8, 3)
        hid = part.occluded(np.broadcast_to(eye, (G.size // 3, 3)), G.reshape(-1, 3)).reshape(G.shape[:2])
        ok[np.flatnonzero(ok)] = ~hid.any(axis=1)
    idx = np.flatnonzero(ok)
    return idx[np.argsort(-cosang[idx], kind="stable")]


def framing_pose(points, u, camera, roll: float, fill: float = FILL, min_distance: float = 0.0) -> tuple[np.ndarray, float]:
    """(cam_T_part (4, 4), distance) of the camera looking along -u (u unit, towards the camera),
    rolled by ``roll``, at the centre of ``points``' (n, 3) extent square to u, at the nearest
    distance (at least ``min_distance``) where every point images within ``fill`` of the sensor's
    half sides: for a point at offset o from the aim, x = o . x_cam, depth = D - o . u, the bound
    D >= o . u + |x| d / (fill h) on each image axis."""
    P = np.asarray(points, float).reshape(-1, 3)
    c = P.mean(axis=0)
    R = (transform(rz(roll), np.zeros(3)) @ cam_T_world_look_at(c + u, c))[:3, :3]
    local = (P - c) @ R.T                                            # camera axes (x, y, z = -u)
    mid = 0.5 * (local.max(axis=0) + local.min(axis=0))
    aim = c + mid[0] * R[0] + mid[1] * R[1]
    o = P - aim
    h = np.asarray(camera.half_extent_mm, float) * fill
    along = o @ u
    need = along[:, None] + np.abs(o @ R[:2].T) * camera.d / h[None, :]
    D = max(float(need.max()), min_distance)
    T = transform(R, -R @ (aim + D * u))
    return T, D


def fiducial_candidates(recipe, layout: FiducialLayout, part=None, *, n_directions: int = 48,
                        rolls=(0.0, np.pi / 2), extra=(0, 1, 2), fill: float = FILL, aims=None) -> np.ndarray:
    """(n, 4, 4) cam_T_part candidates framing the whole set, and each entity alone (or the entity
    index lists ``aims``), with the nearest ``need + e`` usable markers of each side (module doc);
    (0, 4, 4) when no side shows enough markers."""
    from planner.constraints import min_image_length_mm

    A, B = recipe.endpoints
    cam = recipe.camera
    k = A.shape[0]
    need = max(1, math.ceil(layout.min_corners / 4))
    dmax = cam.d * recipe.requirements.min_feature_mm / min_image_length_mm(cam, recipe.requirements.min_image_length_mm)
    G = _outline_points(layout)
    dirs = fibonacci_sphere(n_directions)
    tilt = layout.max_tilt_deg - TILT_MARGIN_DEG
    out = []
    if aims is None:
        aims = [list(range(k))] + ([[j] for j in range(k)] if k > 1 else [])
    for sub in aims:
        E = np.concatenate([A[sub], B[sub]])
        c = E.mean(axis=0)
        rho = float(np.max(np.linalg.norm(E - c, axis=1)))
        d_min = 2.0 * cam.focal_length_mm + rho
        for u in dirs:
            order = side_markers(layout, part, c + dmax * u, c, tilt)
            for e in extra:
                if len(order) < need + e:
                    break
                pts = np.concatenate([E, G[order[:need + e]].reshape(-1, 3)])
                for roll in rolls:
                    T, D = framing_pose(pts, u, cam, roll, fill, d_min)
                    if D <= dmax:
                        out.append(T)
    return np.array(out).reshape(-1, 4, 4)
