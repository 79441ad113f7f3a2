"""Predicted edge contrast: a view where the two faces meeting at an edge shade alike leaves
the edge without contrast, and the edge measurement fails there (a legitimate failure, but
the planner should not choose such a view).

Lighting: a head-light at the camera centre, Lambertian faces. This is the rendering
camera's default (sim/render.py) and the common ring light on a robot-mounted camera.
Radiance of a face seen from camera centre C at edge point X:

    s = albedo (ambient + diffuse max(n . l, 0)),   l = (C - X) / |C - X|

An edge between two seen faces has contrast |s1 - s2|. With one seen face, the other
side is whatever a sight line just past the edge hits (another part surface, or the
background).
"""
from __future__ import annotations

import numpy as np

from planner.geometry import invert

DEFAULT_SHADING = dict(ambient=0.15, diffuse=0.85, albedo=0.8, background=0.08)


def edge_contrast(cam_T_part, A, B, part, *, ambient=0.15, diffuse=0.85, albedo=0.8,
                  background=0.08, beyond_mm: float = 0.5, probes=(0.05, 0.25, 0.5, 0.75, 0.95)) -> np.ndarray:
    """Predicted radiance difference across each entity under the head-light.

    cam_T_part (N, 4, 4); A, B (k, 3); part: planner.mesh.PartMesh. -> (N, k). Entities not
    on an edge between two faces (a span across air, a line inside one face) get +inf
    (not constrained). When only one of the two faces is seen, the other side of the edge
    is what a sight line just past the edge (in the seen face's plane) hits first: a part
    surface, shaded the same way, or the background. The contrast is the smallest over
    ``probes`` (fractions along the edge: the ends matter, the measurement locates them) in
    the edge's dominant polarity, so it is negative where the polarity flips along the edge.
    """
    from planner.mesh import edge_faces

    T = np.asarray(cam_T_part, float).reshape(-1, 4, 4)
    A = np.asarray(A, float).reshape(-1, 3)
    B = np.asarray(B, float).reshape(-1, 3)
    C = invert(T)[:, :3, 3]                                    # camera centres (N, 3)
    N, k = T.shape[0], A.shape[0]
    out = np.full((N, k), np.inf)

    def shade(n, l):
        return albedo * (ambient + diffuse * np.maximum(np.einsum("...i,...i->...", n, l), 0.0))

    tri_normals = part.face_normals
    for j in range(k):
        ef = edge_faces(part, A[j], B[j])
        if ef.kind not in ("convex", "concave"):
            continue
        n1, n2 = ef.normals
        e = (B[j] - A[j]) / np.linalg.norm(B[j] - A[j])
        S = np.array([_contrast_at(A[j] + t * (B[j] - A[j]), e, n1, n2, ef.kind, C, part, tri_normals,
                                   shade, background, beyond_mm) for t in probes])     # (probes, N)
        # one polarity along the edge (the edge measurement fits one step): the contrast that
        # counts is the smallest signed value in the dominant polarity (negative: it flips)
        sgn = np.where(S.sum(axis=0) >= 0, 1.0, -1.0)
        out[:, j] = np.min(S * sgn, axis=0)
    return out


def _contrast_at(M, e, n1, n2, kind, C, part, tri_normals, shade, background, beyond_mm):
    """Signed contrast (N,) at the edge point M for every camera centre C (N, 3): the radiance
    on face 1's side of the edge minus that on face 2's side (a hidden face's side shows what
    the sight line past the edge hits)."""
    L = C - M
    L = L / np.linalg.norm(L, axis=1, keepdims=True)        # edge -> camera (N, 3)
    c1, c2 = L @ n1, L @ n2
    s1, s2 = shade(n1, L), shade(n2, L)
    res = np.where((c1 > 0) & (c2 > 0), s1 - s2, 0.0)
    one = (c1 > 0) ^ (c2 > 0)
    if np.any(one):
        idx = np.flatnonzero(one)
        ns = np.where((c1[idx] > 0)[:, None], n1, n2)       # the seen face's normal
        nh = np.where((c1[idx] > 0)[:, None], n2, n1)
        into = np.cross(ns, e)                              # in the seen plane, normal to the edge
        sign = np.sign(np.einsum("ij,ij->i", into, nh))
        want = -1.0 if kind == "convex" else 1.0            # pointing into the seen face
        into = into * np.where(sign == want, 1.0, -1.0)[:, None]
        P = M - beyond_mm * into                            # just past the edge, in air
        D = P - C[idx]
        D = D / np.linalg.norm(D, axis=1, keepdims=True)
        hit = part.mesh.ray.intersects_first(P + 0.5 * beyond_mm * D, D)
        behind = np.full(idx.size, background, float)
        got = hit >= 0
        if np.any(got):
            behind[got] = shade(tri_normals[hit[got]], -D[got])
        seen1 = c1[idx] > 0
        res[idx] = np.where(seen1, shade(ns, L[idx]) - behind, behind - shade(ns, L[idx]))
    return res


def contrast_margin(cam_T_part, A, B, part, min_contrast: float, **shading) -> np.ndarray:
    """(min_contrast - contrast) / min_contrast: <= 0 when the edge has enough contrast. (N, k)."""
    c = edge_contrast(cam_T_part, A, B, part, **shading)
    return np.where(np.isfinite(c), (min_contrast - c) / min_contrast, -1000.0)
