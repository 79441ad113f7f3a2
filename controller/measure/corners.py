"""The CAD's sharp edges that meet an entity's endpoints, as seen from the planned pose.

An entity endpoint measured as the intersection of two fitted lines (a corner) is unbiased
whatever the corner's angle; the extent of the edge response (the fall-back endpoint
model) is biased at any corner that is not a right angle in the image. So each endpoint
gets, as candidate adjacent edges, the mesh's feature edges leaving it (dihedral angle above
``min_angle_deg``), kept only where they are visible from the planned pose: at least one
of the edge's two faces faces the camera, and the part of the edge next to the corner is not
occluded (ray cast from the camera centre). Each candidate is cut to its visible, in-image
prefix from the corner, and that to where the surfaces seen beside it stay those seen near
the corner (its contrast, and so the line fitted to it, would change beyond).

``feature_edges(mesh, min_angle_deg=20)`` -> (E (m, 2) vertex indices, N1 (m, 3), N2 (m, 3)).
``adjacent_candidates(part, entities, cam_T_part, K, shape)`` -> {name: ((cands1, cands2),
(off1, off2))}: per endpoint a tuple of predicted image points (px), the far end of the visible
in-image prefix of one adjacent edge (its near end is the endpoint itself), and the largest
deviation from a right angle (deg, image) of any visible adjacent edge there, however short
its in-image part (None: no visible adjacent edge): the extent fall-back's trust test.
"""
from __future__ import annotations

import numpy as np

from planner.corner_view import COLLINEAR_DEG, FEATURE_MIN_DIHEDRAL_DEG, MARGIN_PX, MIN_LEN_PX


def feature_edges(mesh, min_angle_deg: float = FEATURE_MIN_DIHEDRAL_DEG):
    """Sharp edges of a trimesh.Trimesh: (E (m, 2) vertex index pairs, N1, N2 (m, 3) the
    normals of the two faces). Edges between (nearly) coplanar triangles are left out."""
    ang = np.asarray(mesh.face_adjacency_angles)
    keep = ang > np.radians(min_angle_deg)
    E = np.asarray(mesh.face_adjacency_edges)[keep]
    F = np.asarray(mesh.face_adjacency)[keep]
    fn = np.asarray(mesh.face_normals)
    return E, fn[F[:, 0]], fn[F[:, 1]]


def _project(K, T, X):
    """(M, 3) part mm -> (M, 2) px and (M,) depth."""
    Xc = X @ T[:3, :3].T + T[:3, 3]
    z = Xc[:, 2]
    uv = (Xc[:, :2] / np.where(z[:, None] > 0, z[:, None], np.nan)) * [K[0, 0], K[1, 1]] + K[:2, 2]
    return uv, z


def adjacent_candidates(part, entities, cam_T_part, K, shape, *, min_angle_deg: float = FEATURE_MIN_DIHEDRAL_DEG,
                        collinear_deg: float = COLLINEAR_DEG, n_samples: int = 12, min_len_px: float = MIN_LEN_PX,
                        margin_px: float = MARGIN_PX, beside_px: float = 4.0) -> dict:
    """Visible adjacent feature edges at every entity endpoint.

    part: planner.mesh.PartMesh (occlusion by ray casting) in the part frame.
    entities: [(name, A (3,), B (3,))]; cam_T_part (4, 4) the planned pose; K (3, 3);
    shape (H, W) of the image. Returns {name: ((far points (x, y) at A, at B), (off_A, off_B))}.
    A candidate whose visible, in-image prefix from the corner is shorter than
    ``min_len_px`` is dropped (too short to fit a line to). The prefix also ends where the
    surface seen beside the edge (``beside_px`` either side of it in the image) changes
    (_same_surroundings).
    """
    mesh = part.mesh
    V = np.asarray(mesh.vertices, float)
    labels = _surface_labels(mesh)
    E, N1, N2 = feature_edges(mesh, min_angle_deg)
    T = np.asarray(cam_T_part, float)
    K = np.asarray(K, float)
    H, W = shape
    o = -T[:3, :3].T @ T[:3, 3]                         # camera centre, part frame
    tol = max(1e-3, 1e-5 * part.scale)
    # fractions along the adjacent edge: geometric, so a short in-image prefix is resolved
    s = np.geomspace(1e-3, 1.0, 2 * n_samples)
    out = {}
    for name, A, B in entities:
        A, B = np.asarray(A, float), np.asarray(B, float)
        u = (B - A) / np.linalg.norm(B - A)
        res, offs = [], []
        for P, Q in ((A, B), (B, A)):
            cands, off = [], None
            uv0, _ = _project(K, T, P[None])
            uq, _ = _project(K, T, Q[None])
            ue = uq[0] - uv0[0]
            ue = ue / max(np.hypot(*ue), 1e-12)
            for (i, j), n1, n2 in zip(E, N1, N2):
                a, b = V[i], V[j]
                if np.linalg.norm(a - P) < tol:
                    far = b
                elif np.linalg.norm(b - P) < tol:
                    far = a
                else:
                    continue
                v = far - P
                if np.linalg.norm(np.cross(v / np.linalg.norm(v), u)) < np.sin(np.radians(collinear_deg)):
                    continue                            # the entity's own line
                X = P + s[:, None] * v                  # samples from the corner outwards
                front = ((o - X) @ n1 > 0) | ((o - X) @ n2 > 0)
                occl = part.occluded(np.repeat(o[None], len(X), 0), X, tol_mm=tol)
                uv, z = _project(K, T, X)
                if not (front[0] and not occl[0] and z[0] > 0):
                    continue                            # hidden at the corner
                w = uv[0] - uv0[0]
                if np.hypot(*w) > 1e-9:
                    ang = np.degrees(np.arccos(np.clip(ue @ w / np.hypot(*w), -1.0, 1.0)))
                    off = max(off or 0.0, abs(float(ang) - 90.0))
                inside = (z > 0) & np.all(np.isfinite(uv), axis=1) & \
                    (uv[:, 0] >= margin_px) & (uv[:, 0] <= W - 1 - margin_px) & \
                    (uv[:, 1] >= margin_px) & (uv[:, 1] <= H - 1 - margin_px)
                ok = front & ~occl & inside
                if not ok[0]:
                    continue
                m = len(ok) if ok.all() else int(np.argmin(ok))   # visible prefix
                m = _same_surroundings(part, o, T, K, uv[:m], uv0[0], labels, beside_px, 2.0 * min_len_px, m)
                if m == 0:
                    continue
                if np.hypot(*(uv[m - 1] - uv0[0])) < min_len_px:
                    continue
                cands.append((float(uv[m - 1, 0]), float(uv[m - 1, 1])))
            res.append(tuple(cands))
            offs.append(off)
        out[name] = ((res[0], res[1]), (offs[0], offs[1]))
    return out


def _surface_labels(mesh) -> np.ndarray:
    """(F,) a label per triangle: its facet (coplanar neighbours share one), else its own."""
    lab = np.arange(len(mesh.faces)) + len(mesh.facets)
    for i, fc in enumerate(mesh.facets):
        lab[fc] = i
    return lab


def _same_surroundings(part, o, T, K, uv, uv0, labels, beside_px: float, near_px: float, m: int) -> int:
    """How many of the prefix samples ``uv`` (m, 2) along an adjacent edge, from its corner
    ``uv0``, see the same surfaces beside the edge as near the corner: the first triangle (or
    nothing) hit by the rays through the image points ``beside_px`` either side of the edge.
    Where they change, the edge's contrast changes (its step model no longer fits), so the
    line fit that makes the corner stops there. The stepped block from directly above its
    riser: beside the top face's edge is the floor (a silhouette, 118 DN) for the first 84 px
    from e1's far corner, then the lower top face (one shade, the riser a 1-px dark sliver);
    fitted over both, the adjacent line tilted and the corner came out 0.8-1.8 px off.
    Samples nearer the corner than ``near_px`` (twice the shortest line fitted) are kept
    and do not set the reference: there the rays beside the edge fall on the surfaces around
    the corner (the pocket block's top_front: another face for the first 8 px of the block's
    vertical edge, which the corner needs)."""
    if m < 2:
        return m
    w = uv[m - 1] - uv0
    if np.hypot(*w) < 1e-9:
        return m
    nrm = np.array([-w[1], w[0]]) / np.hypot(*w)
    dist = np.hypot(*(uv - uv0).T)
    r0 = max(2.0 * beside_px, near_px)
    ref = int(np.argmax(dist >= r0)) if np.any(dist >= r0) else m
    if ref >= m - 1:
        return m
    pts = np.concatenate([uv[ref:] + beside_px * nrm, uv[ref:] - beside_px * nrm])
    ray_c = np.column_stack([(pts - K[:2, 2]) / [K[0, 0], K[1, 1]], np.ones(len(pts))])
    dirs = ray_c @ T[:3, :3]                             # camera -> part frame (R^T d)
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    tri = np.asarray(part.mesh.ray.intersects_first(np.repeat(o[None], len(pts), 0), dirs))
    lab = np.where(tri >= 0, labels[np.clip(tri, 0, None)], -1)
    n = len(uv) - ref
    side = np.stack([lab[:n], lab[n:]], 1)
    diff = np.any(side != side[0], axis=1)
    if not diff.any():
        return m
    cut = ref + int(np.argmax(diff))
    # a cut that leaves less than KEEP_MIN_PX of line keeps the whole prefix (as before the
    # check): the samples are geometric, so the cut lands far inside the change, and a line
    # that short makes no corner at all (the moving-bar plan's rim_back: 331 px cut to 25 px
    # where the far side passes from the pocket wall to its floor, and the corner, right
    # before, was lost: tests/unit/test_plan_window.py)
    if np.hypot(*(uv[cut - 1] - uv0)) < KEEP_MIN_PX:
        return m
    return cut


KEEP_MIN_PX = 40.0
