"""Visibility of line entities from the camera's front nodal point, against the part mesh.

An entity is visible from a pose when

1. the front nodal point r_v (the OpenCV camera origin) is on the free side of the
   faces bounding the edge (seed 002 sec. 5 step 5, "the front of each target face"):
   for an edge inside one face, in its front half-space; on a convex edge between two
   faces, in the front half-space of at least one (silhouette edges count); on a
   concave edge, in front of both; and
2. no triangle cuts a sight line from r_v to any of ``n_samples`` points spread along
   the edge (endpoints included), a hit within the mesh tolerance of the sample not
   counting, so the faces an edge lies on do not hide it.

:meth:`VisibilityModel.visible` is that exact boolean test (ray casting with Embree or
trimesh). :meth:`VisibilityModel.smooth_margin` is a continuous signed margin for
gradient optimizers, in radians (<= 0 visible): per sample point p, the angular
depth of the sight direction w = (r_v - p)/|r_v - p| inside the occluding silhouette,
i.e. minus its angular clearance, max'ed with the half-space margins -asin(n . w) of
the bounding faces; the entity's margin is the max over samples. The occluding
silhouette seen from p is the union of the non-incident triangles projected on the
unit sphere around p; the signed angular distance to that union is taken as the min
of the signed distances to each spherical triangle (exact outside, a lower bound on
the depth inside; the sign is always right). Triangles lying wholly beyond the camera
along w are ignored. The two tests agree in sign except within the tolerances at the
boundary.
"""
from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
import numpy.typing as npt
import trimesh

from planner.geometry import invert
from planner.mesh import PartMesh, check_entities_on_mesh, edge_faces

_EPS_SIN = 1e-6   # a face seen at less than this sine of elevation counts as edge-on (hidden)


class VisibilityModel:
    """Visibility of k entities A->B against a part mesh.

    part: :class:`planner.mesh.PartMesh`; A, B (k, 3) world mm; names (k,) for error
    messages. Raises MeshError naming an entity whose endpoints are not on the mesh
    (``check=False`` skips that, e.g. for entities on other parts of a scene).
    """

    def __init__(self, part: PartMesh, A: npt.ArrayLike, B: npt.ArrayLike, names: Iterable[str] | None = None,
                 check: bool = True) -> None:
        self.part = part
        self.A = np.asarray(A, float).reshape(-1, 3)
        self.B = np.asarray(B, float).reshape(-1, 3)
        k = len(self.A)
        self.names = list(names) if names is not None else [f"entity {i}" for i in range(k)]
        if check:
            check_entities_on_mesh(part, self.A, self.B, self.names)
        self.faces = [edge_faces(part, a, b) for a, b in zip(self.A, self.B)]
        # n_samples -> incident mask; ("q", n_samples) -> (raw, unit) rays to the triangles
        self._incident: dict[int | tuple[str, int], Any] = {}

    # ------------------------------------------------------------ helpers
    def samples(self, n_samples: int) -> np.ndarray:
        """(k, n, 3) sample points along each entity, endpoints included (n >= 2)."""
        if int(n_samples) != n_samples or n_samples < 2:
            raise ValueError(f"n_samples: must be an integer >= 2, got {n_samples!r}")
        t = np.linspace(0.0, 1.0, n_samples)
        pts: np.ndarray = self.A[:, None, :] + t[None, :, None] * (self.B - self.A)[:, None, :]
        return pts

    def _origins(self, cam_T_world: npt.ArrayLike) -> np.ndarray:
        T = np.asarray(cam_T_world, float).reshape(-1, 4, 4)
        O: np.ndarray = invert(T)[:, :3, 3]
        return O

    def _halfspace_sines(self, O: np.ndarray) -> list[np.ndarray]:
        """Per entity, (N, m) sines of elevation of r_v above each bounding plane."""
        mid = 0.5 * (self.A + self.B)
        out = []
        for i, ef in enumerate(self.faces):
            w = O - mid[i]
            w = w / np.linalg.norm(w, axis=1, keepdims=True)
            out.append(w @ ef.normals.T)
        return out

    def front_side(self, cam_T_world: npt.ArrayLike) -> np.ndarray:
        """The half-space test alone (condition 1). -> (N, k) bool."""
        O = self._origins(cam_T_world)
        res = np.ones((len(O), len(self.A)), bool)
        for i, (ef, s) in enumerate(zip(self.faces, self._halfspace_sines(O))):
            if ef.kind == "face":
                res[:, i] = s[:, 0] > _EPS_SIN
            elif ef.kind == "convex":
                res[:, i] = s.max(axis=1) > _EPS_SIN
            elif ef.kind == "concave":
                res[:, i] = s.min(axis=1) > _EPS_SIN
        return res

    # -------------------------------------------------------------- exact
    def sample_visibility(self, cam_T_world: npt.ArrayLike, n_samples: int = 9) -> np.ndarray:
        """Per sample point: front side and unoccluded. -> (N, k, n) bool."""
        O = self._origins(cam_T_world)
        N, k = len(O), len(self.A)
        P = self.samples(n_samples)
        front = self.front_side(cam_T_world)
        out = np.zeros((N, k, n_samples), bool)
        ii, jj = np.nonzero(front)
        if ii.size:
            orig = np.repeat(O[ii], n_samples, axis=0)
            targ = P[jj].reshape(-1, 3)
            occ = self.part.occluded(orig, targ).reshape(-1, n_samples)
            out[ii, jj] = ~occ
        return out

    def visible(self, cam_T_world: npt.ArrayLike, n_samples: int = 9) -> np.ndarray:
        """Exact boolean visibility of each whole entity. -> (N, k) bool."""
        vis: np.ndarray = np.all(self.sample_visibility(cam_T_world, n_samples), axis=2)
        return vis

    # ------------------------------------------------------------- smooth
    def _incident_mask(self, n_samples: int) -> np.ndarray:
        """(k, n, T) True where a triangle cannot occlude a sample point p in the smooth test:
        it touches p, or its plane passes through p (it projects to a great-circle arc of zero
        solid angle: it could only block grazing sight lines, which the half-space test and the
        neighbouring faces handle). Pose independent, so the margin stays continuous."""
        if n_samples not in self._incident:
            P = self.samples(n_samples).reshape(-1, 3)
            tri = self.part.triangles
            T = len(tri)
            tol = max(0.01, 1e-4 * self.part.scale)
            cp = trimesh.triangles.closest_point(np.tile(tri, (len(P), 1, 1)), np.repeat(P, T, axis=0))
            dist = np.linalg.norm(cp - np.repeat(P, T, axis=0), axis=1).reshape(len(P), T)
            plane = np.abs(np.einsum("tj,ptj->pt", self.part.face_normals, P[:, None, :] - tri[None, :, 0]))
            mask = (dist < tol) | (plane < tol)
            self._incident[n_samples] = mask.reshape(len(self.A), n_samples, T)
        incident: np.ndarray = self._incident[n_samples]
        return incident

    def smooth_margin(self, cam_T_world: npt.ArrayLike, n_samples: int = 9, chunk: int = 64) -> np.ndarray:
        """Continuous visibility margin in radians (<= 0 visible). -> (N, k).

        Cost and memory grow with poses x entities x samples x triangles; poses are
        processed in chunks of at most ``chunk`` (fewer for large meshes)."""
        O = self._origins(cam_T_world)
        out = np.empty((len(O), len(self.A)))
        per_pose = len(self.A) * n_samples * len(self.part.triangles) * 9
        step = int(max(1, min(chunk, 4_000_000 // max(1, per_pose))))
        for s in range(0, len(O), step):
            out[s:s + step] = self._smooth_chunk(O[s:s + step], n_samples)
        return out

    def _rays_to_triangles(self, n_samples: int) -> tuple[np.ndarray, np.ndarray]:
        """Pose-independent (k, n, T, 3, 3) vectors from each sample to each triangle vertex,
        raw and unit. Cached."""
        key = ("q", n_samples)
        if key not in self._incident:
            P = self.samples(n_samples)
            Q = self.part.triangles[None, None, :, :, :] - P[:, :, None, None, :]
            qn = np.linalg.norm(Q, axis=-1, keepdims=True)
            self._incident[key] = (Q, Q / np.where(qn > 0, qn, 1.0))
        rays: tuple[np.ndarray, np.ndarray] = self._incident[key]
        return rays

    def _smooth_chunk(self, O: np.ndarray, n_samples: int) -> np.ndarray:
        P = self.samples(n_samples)                                  # (k, n, 3)
        inc = self._incident_mask(n_samples)                         # (k, n, T)
        Qraw, Q = self._rays_to_triangles(n_samples)                 # (k, n, T, 3, 3)
        W = O[:, None, None, :] - P[None]                            # (N, k, n, 3)
        R = np.linalg.norm(W, axis=-1)
        w = W / R[..., None]
        with np.errstate(invalid="ignore", divide="ignore"):
            sd = _signed_angle_to_spherical_triangles(w, Q)          # (N, k, n, T)
        # ignore incident triangles and those wholly beyond the camera along w
        depth = np.einsum("nkpj,kptvj->nkptv", w, Qraw).min(axis=-1)
        ignore = inc[None] | (depth >= R[..., None])
        sd = np.where(ignore, np.inf, sd)
        occ = -sd.min(axis=-1)                                       # (N, k, n)
        occ = np.where(np.isfinite(occ), occ, -np.pi)
        local = np.full(occ.shape, -np.pi / 2)
        for i, ef in enumerate(self.faces):
            if ef.kind not in ("face", "convex", "concave"):
                continue
            s = np.arcsin(np.clip(np.einsum("npj,mj->npm", w[:, i], ef.normals), -1, 1))
            if ef.kind == "face":
                local[:, i] = -s[..., 0]
            elif ef.kind == "convex":
                local[:, i] = -s.max(axis=-1)
            else:
                local[:, i] = -s.min(axis=-1)
        margin: np.ndarray = np.maximum(occ, local).max(axis=-1)
        return margin


def _signed_angle_to_spherical_triangles(x: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Signed angle (rad) from unit vectors x to spherical triangles: > 0 outside, < 0 inside.

    x (N, k, n, 3); V (k, n, T, 3, 3) unit vertices. -> (N, k, n, T).
    Inside: minus the angle to the nearest edge great circle; outside: the angle to the
    nearest point of the three edge arcs.
    """
    a, b, c = V[..., 0, :], V[..., 1, :], V[..., 2, :]
    xs = x[:, :, :, None, :]                                         # (N, k, n, 1, 3)
    inside: np.ndarray | None = None
    dist_in: np.ndarray | None = None
    dist_out: np.ndarray | None = None
    for p, q, r in ((a, b, c), (b, c, a), (c, a, b)):
        m = np.cross(p, q)
        mn = np.linalg.norm(m, axis=-1, keepdims=True)
        m = m / np.where(mn > 0, mn, 1.0)
        m = m * np.where(np.einsum("...j,...j->...", m, r) < 0, -1.0, 1.0)[..., None]   # r on + side
        s = np.einsum("...j,...j->...", xs, m[None])                 # sin of angle to the great circle
        ang_gc = np.arcsin(np.clip(s, -1, 1))
        xp = xs - s[..., None] * m[None]                             # projection on the circle plane
        within = (np.einsum("...j,...j->...", np.cross(p[None], xp), m[None]) >= 0) & \
                 (np.einsum("...j,...j->...", np.cross(xp, q[None]), m[None]) >= 0)
        ang_p = np.arccos(np.clip(np.einsum("...j,...j->...", xs, p[None]), -1, 1))
        ang_q = np.arccos(np.clip(np.einsum("...j,...j->...", xs, q[None]), -1, 1))
        arc = np.where(within, np.abs(ang_gc), np.minimum(ang_p, ang_q))
        ins = s >= 0
        inside = ins if inside is None else inside & ins
        dist_in = ang_gc if dist_in is None else np.minimum(dist_in, ang_gc)
        dist_out = arc if dist_out is None else np.minimum(dist_out, arc)
    assert inside is not None and dist_in is not None and dist_out is not None   # three edges ran
    signed: np.ndarray = np.where(inside, -dist_in, dist_out)
    return signed
