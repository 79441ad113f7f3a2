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

What the edge measurement (controller/measure/edges.py) needs, and so what the margin asks:

- enough contrast everywhere along the edge (``min_contrast``: the smallest contrast over
  the probes, in the edge's dominant polarity; negative where the polarity flips), and
- one step along the whole edge: the measurement fits one step (one pair of levels) to the
  edge and takes an edge response weaker than 40 % of the fitted step for occlusion. Where
  the far side of a one-face edge changes along it (a sight line past the rim that hits
  the pocket's front wall at one end and its side wall at the other), the contrast changes
  with it; the rendered pocket block's rim_back was predicted 0.49 over three quarters of
  its length and 0.11-0.14 over the last quarter, measured 82 DN overall and ~22 DN there,
  and failed as occluded. So the margin also asks ``min_ratio`` (default 0.5) of the
  smallest to the largest contrast along the edge.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from planner.geometry import invert

if TYPE_CHECKING:
    from planner.mesh import PartMesh

DEFAULT_SHADING = dict(ambient=0.15, diffuse=0.85, albedo=0.8, background=0.08)


def edge_contrast(cam_T_part: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike, part: PartMesh, *,
                  ambient: float = 0.15, diffuse: float = 0.85, albedo: float = 0.8, background: float = 0.08,
                  beyond_mm: float = 0.5, probes: Sequence[float] = (0.05, 0.25, 0.5, 0.75, 0.95)) -> np.ndarray:
    """Predicted radiance difference across each entity under the head-light.

    cam_T_part (N, 4, 4); A, B (k, 3); part: planner.mesh.PartMesh. -> (N, k). Entities not
    on an edge between two faces (a span across air, a line inside one face) get +inf
    (not constrained). When only one of the two faces is seen, the other side of the edge
    is what a sight line just past the edge (in the seen face's plane) hits first: a part
    surface, shaded the same way, or the background. The contrast is the smallest over
    ``probes`` (fractions along the edge: the ends matter, the measurement locates them) in
    the edge's dominant polarity, so it is negative where the polarity flips along the edge.
    """
    return edge_contrast_range(cam_T_part, A, B, part, ambient=ambient, diffuse=diffuse, albedo=albedo,
                               background=background, beyond_mm=beyond_mm, probes=probes)[0]


def edge_contrast_range(cam_T_part: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike, part: PartMesh, *,
                        ambient: float = 0.15, diffuse: float = 0.85, albedo: float = 0.8,
                        background: float = 0.08, beyond_mm: float = 0.5,
                        probes: Sequence[float] = (0.05, 0.25, 0.5, 0.75, 0.95)) -> tuple[np.ndarray, np.ndarray]:
    """(smallest, largest) predicted contrast along each entity, in its dominant polarity.

    Same inputs as :func:`edge_contrast`; -> two (N, k) arrays (+inf, +inf: not constrained).
    The smallest is :func:`edge_contrast`'s value (negative where the polarity flips)."""
    from planner.mesh import edge_faces

    T = np.asarray(cam_T_part, float).reshape(-1, 4, 4)
    Aa = np.asarray(A, float).reshape(-1, 3)
    Ba = np.asarray(B, float).reshape(-1, 3)
    C = invert(T)[:, :3, 3]                                    # camera centres (N, 3)
    N, k = T.shape[0], Aa.shape[0]
    lo = np.full((N, k), np.inf)
    hi = np.full((N, k), np.inf)

    def shade(n: np.ndarray, l: np.ndarray) -> np.ndarray:
        radiance: np.ndarray = albedo * (ambient + diffuse * np.maximum(np.einsum("...i,...i->...", n, l), 0.0))
        return radiance

    tri_normals = part.face_normals
    for j in range(k):
        ef = edge_faces(part, Aa[j], Ba[j])       # kept on the part (planner.mesh)
        if ef.kind not in ("convex", "concave"):
            continue
        n1, n2 = ef.normals
        e = (Ba[j] - Aa[j]) / np.linalg.norm(Ba[j] - Aa[j])
        into = (_into_seen(n1, n2, e, ef.kind), _into_seen(n2, n1, e, ef.kind))
        S = np.array([_contrast_at(Aa[j] + t * (Ba[j] - Aa[j]), n1, n2, into, C, part, tri_normals,
                                   shade, background, beyond_mm) for t in probes])     # (probes, N)
        # one polarity along the edge (the edge measurement fits one step): the contrast that
        # counts is the smallest signed value in the dominant polarity (negative: it flips)
        sgn = np.where(S.sum(axis=0) >= 0, 1.0, -1.0)
        lo[:, j] = np.min(S * sgn, axis=0)
        hi[:, j] = np.max(S * sgn, axis=0)
    return lo, hi


def _into_seen(ns: np.ndarray, nh: np.ndarray, e: np.ndarray, kind: str) -> np.ndarray:
    """The unit vector in the seen face's plane (normal ns), normal to the edge (direction e),
    pointing into that face: the other face (normal nh) hidden, a sight line just past the
    edge starts at M - beyond_mm * this. The same per edge for every camera and probe."""
    into = np.cross(ns[None, :], e)                           # in the seen plane, normal to the edge
    sign = np.sign(np.einsum("ij,ij->i", into, nh[None, :]))
    want = -1.0 if kind == "convex" else 1.0                  # pointing into the seen face
    out: np.ndarray = (into * np.where(sign == want, 1.0, -1.0)[:, None])[0]
    return out


def _contrast_at(M: np.ndarray, n1: np.ndarray, n2: np.ndarray, into: tuple[np.ndarray, np.ndarray],
                 C: np.ndarray, part: PartMesh, tri_normals: np.ndarray,
                 shade: Callable[[np.ndarray, np.ndarray], np.ndarray], background: float,
                 beyond_mm: float) -> np.ndarray:
    """Signed contrast (N,) at the edge point M for every camera centre C (N, 3): the radiance
    on face 1's side of the edge minus that on face 2's side (a hidden face's side shows what
    the sight line past the edge hits). ``into``: :func:`_into_seen` with face 1 seen, with
    face 2 seen."""
    L = C - M
    L = L / np.linalg.norm(L, axis=1, keepdims=True)        # edge -> camera (N, 3)
    c1, c2 = L @ n1, L @ n2
    s1, s2 = shade(n1, L), shade(n2, L)
    res: np.ndarray = np.where((c1 > 0) & (c2 > 0), s1 - s2, 0.0)
    one = (c1 > 0) ^ (c2 > 0)
    if np.any(one):
        idx = np.flatnonzero(one)
        seen1 = c1[idx] > 0
        ns = np.where(seen1[:, None], n1, n2)               # the seen face's normal
        P = M - beyond_mm * np.where(seen1[:, None], into[0], into[1])    # just past the edge, in air
        D = P - C[idx]
        D = D / np.linalg.norm(D, axis=1, keepdims=True)
        hit = part.mesh.ray.intersects_first(P + 0.5 * beyond_mm * D, D)
        behind = np.full(idx.size, background, float)
        got = hit >= 0
        if np.any(got):
            behind[got] = shade(tri_normals[hit[got]], -D[got])
        seen = shade(ns, L[idx])
        res[idx] = np.where(seen1, seen - behind, behind - seen)
    return res


def contrast_margin(cam_T_part: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike, part: PartMesh,
                    min_contrast: float, *, min_ratio: float = 0.5, **shading: Any) -> np.ndarray:
    """Scaled margin (<= 0 holds) of the edge's contrast for the edge measurement. (N, k).

    max((min_contrast - c_min) / min_contrast, (min_ratio - c_min / c_max) / min_ratio), with
    c_min, c_max the smallest and largest contrast along the edge (:func:`edge_contrast_range`):
    enough contrast everywhere, and one step along the whole edge (module docstring).
    min_ratio 0 drops the second test. Entities not on an edge between two faces: -1000."""
    if not 0.0 <= min_ratio < 1.0:
        raise ValueError(f"min_ratio: must be in [0, 1), got {min_ratio}")
    lo, hi = edge_contrast_range(cam_T_part, A, B, part, **shading)
    return margin_from_range(lo, hi, min_contrast, min_ratio=min_ratio)


def margin_from_range(lo: np.ndarray, hi: np.ndarray, min_contrast: float, *, min_ratio: float = 0.5) -> np.ndarray:
    """:func:`contrast_margin` from :func:`edge_contrast_range`'s (lo, hi), for a caller that
    also needs the contrast itself (planner/assessment.py: the edge noise model's sd)."""
    if not 0.0 <= min_ratio < 1.0:
        raise ValueError(f"min_ratio: must be in [0, 1), got {min_ratio}")
    m = (min_contrast - lo) / min_contrast
    if min_ratio > 0:
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(hi > 0, lo / np.where(hi > 0, hi, 1.0), -1.0)
        m = np.maximum(m, (min_ratio - ratio) / min_ratio)
    margin: np.ndarray = np.where(np.isfinite(lo), m, -1000.0)
    return margin
