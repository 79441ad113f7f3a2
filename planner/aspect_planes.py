"""Partition planes of the entity-based aspect graph (seed 001 sec. 3.4, step 1; the types
A, B, C of planner.aspect_graph's docstring): the planes across which the visible set of
the entities of interest can change."""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import trimesh

from planner.mesh import PartMesh


@dataclass(frozen=True)
class PartitionPlane:
    """n . x + b = 0 (|n| = 1). kind: 'face' (type A), 'endpoint-edge' (B), 'entity-vertex' (C)."""

    normal: np.ndarray
    offset: float
    kind: str
    source: str



def _sharp_edges(mesh: trimesh.Trimesh) -> np.ndarray:
    ang = mesh.face_adjacency_angles
    E = [mesh.face_adjacency_edges[ang > 1e-6]]
    es = np.sort(mesh.edges, axis=1)
    u, cnt = np.unique(es, axis=0, return_counts=True)
    E.append(u[cnt == 1])                    # open boundary edges
    return np.concatenate(E).reshape(-1, 2)


def _plane(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, scale: float) -> tuple[np.ndarray, float] | None:
    n = np.cross(p1 - p0, p2 - p0)
    nn = np.linalg.norm(n)
    if nn < 1e-9 * scale * scale:
        return None
    n = n / nn
    return n, -float(n @ p0)


def partition_planes(part: PartMesh, A: npt.ArrayLike, B: npt.ArrayLike,
                     names: Iterable[str] | None = None) -> list[PartitionPlane]:
    """Types A, B, C of the module docstring for entities A->B (k, 3), deduplicated."""
    Aa = np.asarray(A, float).reshape(-1, 3)
    Ba = np.asarray(B, float).reshape(-1, 3)
    nm_list = list(names) if names is not None else [f"e{i + 1}" for i in range(len(Aa))]
    m = part.mesh
    scale = part.scale
    V = np.asarray(m.vertices, float)
    raw: list[tuple[np.ndarray, float, str, str]] = []
    for n, t in zip(m.face_normals, m.triangles):
        raw.append((n, -float(n @ t[0]), "face", "face plane"))
    E = _sharp_edges(m)
    verts = np.unique(E.reshape(-1))
    ends: dict[tuple[float, ...], tuple[np.ndarray, str]] = {}
    for i, (a, b) in enumerate(zip(Aa, Ba)):
        ends.setdefault(tuple(np.round(a, 9)), (a, nm_list[i]))
        ends.setdefault(tuple(np.round(b, 9)), (b, nm_list[i]))
    for X, nm in ends.values():
        for e0, e1 in E:
            pl = _plane(X, V[e0], V[e1], scale)
            if pl is not None:
                raw.append((pl[0], pl[1], "endpoint-edge", f"endpoint of {nm} + edge"))
    for i, (a, b) in enumerate(zip(Aa, Ba)):
        for v in verts:
            pl = _plane(a, b, V[v], scale)
            if pl is not None:
                raw.append((pl[0], pl[1], "entity-vertex", f"{nm_list[i]} + vertex"))
    out: list[PartitionPlane] = []
    seen: set[tuple[float, ...]] = set()
    for n, off, kind, src in raw:
        k = np.flatnonzero(np.abs(n) > 1e-9)[0]
        if n[k] < 0:
            n, off = -n, -off
        key = tuple(np.round(n, 7)) + (round(off / max(scale, 1.0), 7),)
        if key in seen:
            continue
        seen.add(key)
        out.append(PartitionPlane(np.asarray(n, float), float(off), kind, src))
    return out
