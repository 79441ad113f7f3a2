"""Is each entity endpoint's corner measurable from a candidate pose? (planner.assessment)

The measurement (controller/measure/edges.py) makes an entity endpoint the intersection of
the entity's fitted line with an adjacent edge's (a corner). Its candidates are the mesh's
feature edges leaving the endpoint (controller/measure/corners.py ``adjacent_candidates``):
dihedral above FEATURE_MIN_DIHEDRAL_DEG, not within COLLINEAR_DEG of the entity, a face of
it facing the camera and its part next to the corner unoccluded, with a visible, in-image
prefix from the corner (MARGIN_PX inside the image) of at least MIN_LEN_PX. Without a usable
corner it falls back to the extent of the edge response, trusted only when no adjacent edge
is visible at all or every visible one is within EXTENT_RIGHT_DEG of square in the image.
A view that gives neither fails that entity on every part (the fiducial cell's e6, seen
low from -x: its upper corner's edges hidden or nearly collinear in the image).

This module is the planner's model of that search, cheaper than the measurement's: the
adjacent edges of each endpoint are found once per recipe (:func:`endpoint_edges`), and at
a pose each is sampled at a few fractions along it (one batched ray cast per pose). An
endpoint is measurable when some adjacent edge is visible at the corner, has an in-image
prefix of at least MIN_LEN_PX, meets the entity at an image angle whose sine is at least
MIN_CORNER_SIN and has a leverage (prefix length x sin of the angle) of at least
CORNER_LEVERAGE_PX (the measurement's own acceptance of a predicted adjacent line), or when
the extent fall-back's condition holds. A 20 deg margin on the angle refused views the
measurement handles (the pocket block's top_left on config/cells/sim.yaml at 11 deg, measured),
so there is none: e6's failing view is at 7 deg.
"""
from __future__ import annotations

import numpy as np

FEATURE_MIN_DIHEDRAL_DEG = 20.0
"""Mesh edges between faces meeting at more than this (deg) are feature (image) edges."""
COLLINEAR_DEG = 5.0
"""An adjacent edge within this (deg, 3-D) of the entity's line is the entity's continuation."""
MIN_LEN_PX = 10.0
"""Shortest visible, in-image prefix of an adjacent edge the measurement fits a line to."""
MARGIN_PX = 5.0
"""How far inside the image the adjacent edge's prefix must stay."""
EXTENT_RIGHT_DEG = 12.0
"""The extent fall-back is trusted only within this (deg, image) of a right corner."""
CORNER_LEVERAGE_PX = 12.0
"""Predicted length x sin(angle) of an adjacent edge the measurement needs for a corner."""
MIN_CORNER_SIN = 0.14
"""Adjacent edges closer than ~8 deg (sin 0.14) to the entity in the image give no corner."""

_S = np.array([1e-3, 0.02, 0.06, 0.15, 0.3, 0.55, 1.0])    # sample fractions along an adjacent edge


def endpoint_edges(part, A, B) -> list:
    """Per entity j, per endpoint (A[j], B[j]): (far ends (m, 3), n1 (m, 3), n2 (m, 3)) of the
    mesh's feature edges leaving it, the entity's own continuation left out. Static per recipe."""
    mesh = part.mesh
    V = np.asarray(mesh.vertices, float)
    ang = np.asarray(mesh.face_adjacency_angles)
    keep = ang > np.radians(FEATURE_MIN_DIHEDRAL_DEG)
    E = np.asarray(mesh.face_adjacency_edges)[keep]
    F = np.asarray(mesh.face_adjacency)[keep]
    fn = np.asarray(mesh.face_normals)
    N1, N2 = fn[F[:, 0]], fn[F[:, 1]]
    tol = max(1e-3, 1e-5 * part.scale)
    out = []
    for a, b in zip(np.asarray(A, float), np.asarray(B, float)):
        u = (b - a) / np.linalg.norm(b - a)
        ends = []
        for P in (a, b):
            at0 = np.linalg.norm(V[E[:, 0]] - P, axis=1) < tol
            at1 = np.linalg.norm(V[E[:, 1]] - P, axis=1) < tol
            sel = at0 | at1
            far = np.where(at0[sel, None], V[E[sel, 1]], V[E[sel, 0]])
            v = far - P
            v /= np.linalg.norm(v, axis=1)[:, None]
            own = np.linalg.norm(np.cross(v, u), axis=1) < np.sin(np.radians(COLLINEAR_DEG))
            ends.append((far[~own], N1[sel][~own], N2[sel][~own]))
        out.append(ends)
    return out


def _project(K, T, X):
    Xc = X @ T[:3, :3].T + T[:3, 3]
    z = Xc[:, 2]
    uv = Xc[:, :2] / np.where(z > 0, z, np.nan)[:, None] * [K[0, 0], K[1, 1]] + K[:2, 2]
    return uv, z


def corners_measurable(T, K, shape, part, A, B, edges, ents) -> np.ndarray:
    """(len(ents), 2) bool: endpoint k of entity ents[i] measurable (a corner or a trusted
    extent) at the pose T (4, 4) with intrinsics K (3, 3), image shape (H, W); ``edges`` from
    :func:`endpoint_edges`. One batched ray cast for all the samples."""
    T, K = np.asarray(T, float), np.asarray(K, float)
    o = -T[:3, :3].T @ T[:3, 3]
    groups, pts, start = [], [], 0
    for i, j in enumerate(ents):
        for k, (P, Q) in enumerate(((A[j], B[j]), (B[j], A[j]))):
            far, n1, n2 = edges[j][k]
            if len(far):
                X = P + _S[None, :, None] * (far - P)[:, None, :]      # (m, s, 3)
                groups.append((i, k, P, Q, X, n1, n2, start))
                pts.append(X.reshape(-1, 3))
                start += X.shape[0] * X.shape[1]
    ok = np.ones((len(ents), 2), bool)
    if not pts:
        return ok
    allX = np.concatenate(pts)
    occl = part.occluded(np.repeat(o[None], len(allX), 0), allX, tol_mm=max(1e-3, 1e-5 * part.scale))
    H, W = shape
    for i, k, P, Q, X, n1, n2, start in groups:
        m, s = X.shape[:2]
        oc = occl[start:start + m * s].reshape(m, s)
        ok[i, k] = _endpoint_ok(K, T, o, P, Q, X, n1, n2, oc, W, H)
    return ok


def _endpoint_ok(K, T, o, P, Q, X, n1, n2, oc, W, H) -> bool:
    """One endpoint P (entity towards Q): a usable adjacent edge, or the extent trusted."""
    m, s = X.shape[:2]
    uv, z = _project(K, T, X.reshape(-1, 3))
    uv, z = uv.reshape(m, s, 2), z.reshape(m, s)
    (p0,), _ = _project(K, T, P[None])
    (q0,), _ = _project(K, T, Q[None])
    ue = (q0 - p0) / max(float(np.hypot(*(q0 - p0))), 1e-12)
    d = o[None, None, :] - X
    front = (np.einsum("msc,mc->ms", d, n1) > 0) | (np.einsum("msc,mc->ms", d, n2) > 0)
    inside = (z > 0) & np.all(np.isfinite(uv), axis=2) & \
        (uv[..., 0] >= MARGIN_PX) & (uv[..., 0] <= W - 1 - MARGIN_PX) & \
        (uv[..., 1] >= MARGIN_PX) & (uv[..., 1] <= H - 1 - MARGIN_PX)
    vis = front & ~oc
    off = None
    seen = []                                           # (edge, image direction from the corner, its length)
    for e in range(m):
        if not (vis[e, 0] and z[e, 0] > 0):
            continue                                    # hidden at the corner
        w = uv[e, -1] - p0 if np.all(np.isfinite(uv[e, -1])) else uv[e, 1] - p0
        nw = float(np.hypot(*w))
        if nw >= 1e-9:
            seen.append((e, w, nw))
    if _merged([w / nw for _, w, nw in seen if nw >= MIN_LEN_PX]):
        return False                                    # a face at the corner seen edge-on: its edges merge
    for e, w, nw in seen:
        cos = float(np.clip(ue @ w / nw, -1.0, 1.0))
        off = max(off or 0.0, abs(float(np.degrees(np.arccos(cos))) - 90.0))
        good = vis[e] & inside[e]
        if not good[0]:
            continue
        n = s if good.all() else int(np.argmin(good))  # visible, in-image prefix (samples)
        length = float(np.hypot(*(uv[e, n - 1] - p0)))
        sin = float(np.sqrt(max(1.0 - cos * cos, 0.0)))
        if length >= MIN_LEN_PX and sin >= MIN_CORNER_SIN and \
                length * sin >= CORNER_LEVERAGE_PX:
            return True
    return off is None or off <= EXTENT_RIGHT_DEG


def _merged(dirs) -> bool:
    """Two visible adjacent edges (imaged MIN_LEN_PX or longer) leaving the corner within ~8 deg (sin MIN_CORNER_SIN) of each
    other in the image: the face between them is seen nearly edge-on, a wedge a few pixels wide at
    the corner, and the measurement's line fits there take either edge or neither, so neither
    its corner nor its extent end is reliable (the fiducial cell's e6 seen from +x just above the
    step, its lower end: e3 and e4 4 deg apart; the measurement failed it at 5 of 6 arm poses
    0.3 mm / 0.6 mrad off)."""
    for a in range(len(dirs)):
        for b in range(a + 1, len(dirs)):
            cross = float(dirs[a][0] * dirs[b][1] - dirs[a][1] * dirs[b][0])     # 2-D cross (sin of the angle)
            if float(dirs[a] @ dirs[b]) > 0 and abs(cross) < MIN_CORNER_SIN:
                return True
    return False


def corner_mask(T, recipe, part, pairs) -> np.ndarray:
    """(N, k) bool: False where entity j's corner at some endpoint is not measurable at pose i,
    for the (i, j) in ``pairs`` (N, k) bool; True elsewhere (not checked)."""
    from planner import constraints as cons
    A, B = recipe.endpoints
    cam = recipe.camera
    out = np.ones(pairs.shape, bool)
    if part is None:
        return out
    edges = endpoint_edges(part, A, B)
    shape = (cam.height_px, cam.width_px)
    for i in np.flatnonzero(pairs.any(axis=1)):
        ents = [int(j) for j in np.flatnonzero(pairs[i])]
        dd = cons.image_distance_for(T[i:i + 1], A[ents], B[ents], cam)[0]
        out[i, ents] = corners_measurable(T[i], cam.intrinsics(float(dd)), shape, part, A, B, edges,
                                          ents).all(axis=1)
    return out
