"""Gaussian map of the inspected surfaces (seed 003 sec. 3, Fig. 3).

A Gaussian map is the set of unit surface normals placed on the unit sphere.
Here every inspected mesh face contributes its unit normal, its area (the
weight) and its diffuse coefficient ``kd`` (1 = fully diffuse, 0.05 = a shiny
spot in seed 003 sec. 3).  Faces with the same normal are merged into one map
point for the geometric algorithms (hull, circle, twist), because coincident
points carry no extra information there and make the angle-span test
ill-defined; the per-face data are kept for the intensity computation.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class GaussianMapError(ValueError):
    """The Gaussian map cannot support a setup (empty, antipodal, ...)."""


@dataclass(frozen=True)
class GaussianMap:
    """Per-face Gaussian map and its merged points.

    Attributes
    ----------
    normals : (n, 3) unit normals, one per inspected face
    areas : (n,) face areas in mm^2 (> 0)
    kd : (n,) diffuse coefficient per face (> 0)
    face_ids : (n,) index of the face in the source mesh
    points : (p, 3) distinct unit normals (merged within ``merge_tol``, see merge_normals)
    point_of_face : (n,) index into ``points`` for each face
    point_areas : (p,) summed area per distinct normal
    """

    normals: np.ndarray
    areas: np.ndarray
    kd: np.ndarray
    face_ids: np.ndarray
    points: np.ndarray
    point_of_face: np.ndarray
    point_areas: np.ndarray

    @property
    def n_faces(self) -> int:
        return int(self.normals.shape[0])

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])


def unit_rows(v: np.ndarray, name: str = "vectors") -> np.ndarray:
    """Normalise rows of an (n, 3) array; raise ValueError on a zero row."""
    v = np.asarray(v, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (n, 3), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: non-finite values")
    norm = np.linalg.norm(v, axis=1)
    if np.any(norm <= 1e-300):
        raise ValueError(f"{name}: row {int(np.argmin(norm))} has zero length")
    unit: np.ndarray = v / norm[:, None]
    return unit


def merge_normals(normals: np.ndarray, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Merge unit normals closer than ``tol`` (chord ~ rad) into one point.

    normals : (n, 3) unit vectors.  Returns ``points`` (p, 3) and ``inverse``
    (n,) mapping each normal to its point.  Normals linked by chains of
    neighbours within ``tol`` form one group (k-d tree + connected components);
    the group's first normal represents it, so any two points are more than
    ``tol`` apart.  The default 1e-6 rad absorbs the scatter of float32 STL
    normals over a flat face (about 1e-7) and is far below any angle that
    matters for a sensor setup.
    """
    n = np.asarray(normals, dtype=float)
    if n.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=int)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(n).query_pairs(tol, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n.shape[0],) * 2)
    _, label = connected_components(graph, directed=False)
    _, first, inverse = np.unique(label, return_index=True, return_inverse=True)
    return n[first], inverse.reshape(-1)


def gaussian_map(face_normals: np.ndarray, face_areas: np.ndarray, kd: np.ndarray | float = 1.0,
                 face_ids: np.ndarray | None = None, merge_tol: float = 1e-6) -> GaussianMap:
    """Build the Gaussian map of a set of faces.

    face_normals : (n, 3) normals (normalised here); face_areas : (n,) > 0;
    kd : scalar or (n,) diffuse coefficients > 0; face_ids : (n,) ints
    (default 0..n-1).  Raises GaussianMapError for an empty selection and
    ValueError for malformed input.
    """
    fn = np.asarray(face_normals, dtype=float).reshape(-1, 3)
    if fn.shape[0] == 0:
        raise GaussianMapError("empty selection: no faces to inspect")
    normals = unit_rows(fn, "face_normals")
    areas = np.asarray(face_areas, dtype=float).reshape(-1)
    if areas.shape[0] != normals.shape[0]:
        raise ValueError(f"face_areas: {areas.shape[0]} values for {normals.shape[0]} faces")
    if not np.all(np.isfinite(areas)) or np.any(areas <= 0):
        raise ValueError("face_areas: must be finite and > 0 (degenerate faces must be dropped)")
    kd_arr = np.broadcast_to(np.asarray(kd, dtype=float), areas.shape).copy()
    if not np.all(np.isfinite(kd_arr)) or np.any(kd_arr <= 0):
        raise ValueError("kd: diffuse coefficients must be finite and > 0")
    ids = np.arange(normals.shape[0]) if face_ids is None else np.asarray(face_ids, dtype=int).reshape(-1)
    if ids.shape != areas.shape:
        raise ValueError("face_ids: one id per face expected")
    points, inverse = merge_normals(normals, merge_tol)
    point_areas = np.bincount(inverse, weights=areas, minlength=points.shape[0])
    return GaussianMap(normals=normals, areas=areas, kd=kd_arr, face_ids=ids, points=points,
                       point_of_face=inverse, point_areas=point_areas)


def gaussian_map_from_mesh(vertices: np.ndarray, faces: np.ndarray, selected: np.ndarray | None = None,
                           kd: np.ndarray | float = 1.0, merge_tol: float = 1e-6) -> GaussianMap:
    """Gaussian map of selected triangles of a mesh (area-weighted face normals).

    vertices : (v, 3) mm; faces : (f, 3) vertex indices (counter-clockwise seen
    from outside, so the normal points out); selected : (f,) bool or index
    array (default all); kd : scalar or (f,) per face of the whole mesh.
    Zero-area faces are dropped.
    """
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=int)
    tri = v[f]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    kd_all = np.broadcast_to(np.asarray(kd, dtype=float), area.shape)
    idx = np.arange(f.shape[0])
    if selected is not None:
        sel = np.asarray(selected)
        idx = idx[sel] if sel.dtype == bool else sel.astype(int)
    idx = idx[area[idx] > 1e-12 * max(1.0, float(area.max(initial=0.0)))]
    if idx.size == 0:
        raise GaussianMapError("empty selection: no faces (with non-zero area) to inspect")
    return gaussian_map(cross[idx], area[idx], kd_all[idx], face_ids=idx, merge_tol=merge_tol)


def sample_cap(center: np.ndarray, radius: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """n points uniformly distributed (by area) in the spherical cap of angular
    ``radius`` (rad, < pi) about unit ``center`` (3,).  Returns (n, 3)."""
    c = np.asarray(center, dtype=float)
    c = c / np.linalg.norm(c)
    z = rng.uniform(np.cos(radius), 1.0, n)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    s = np.sqrt(1 - z * z)
    e1, e2 = tangent_frame(c)
    pts: np.ndarray = z[:, None] * c + s[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    return pts


def tangent_frame(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal e1, e2 (3,) with e1 x e2 = c for unit c (3,)."""
    c = np.asarray(c, dtype=float)
    a = np.array([1.0, 0.0, 0.0]) if abs(c[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = a - (a @ c) * c
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(c, e1)
    return e1, e2
