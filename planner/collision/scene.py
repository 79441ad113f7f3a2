"""The collision model's FCL scene, queried pair by pair (python-fcl directly).

Each arm object (the five link envelopes and the camera body, all convex) is one
``fcl.CollisionObject`` built once; a query moves them (their DH frames at q) and asks FCL
for the distances it needs, cheapest bound first:

- **table** (a plane): the object's lowest vertex, exact for a convex object; not for the
  shoulder, which stands on it;
- **convex obstacles** (the fixture boxes, the moving obstacles' swept pieces): GJK between
  convex shapes, exact; an obstacle swept in several pieces first to the hull of them all (a
  lower bound), its pieces only where that bound is below the object's distance so far;
- **the part** (not convex): GJK to the part's convex hull first, a lower bound (the hull
  contains the part); the mesh itself (a BVH, some hundred times dearer) only where the bound
  matters: below the sample's smallest distance so far (so that the smallest is exact) or
  below ``refine_below`` (so that a path's step is not cramped by a loose bound);
- **self pairs** (links two joints apart or more): GJK between the envelopes.

Each object's distance is the smallest of its pairs: exact, or a lower bound that is at least
the sample's smallest exact distance and at least ``refine_below``. The reach table
:meth:`Scene.reach` (the largest distance of an object's points from each joint axis that moves
it) is what planner/collision/path.py's certified step is made of. Millimetres.
"""
from __future__ import annotations

from dataclasses import dataclass

import fcl  # type: ignore[import-untyped]
import numpy as np
import trimesh

from planner.collision.links import frames
from planner.kinematics import Arm

SELF_MIN_MM = 1.0       # self pairs must keep this at a sample (the step then certifies > 0 between)
_REQ = fcl.DistanceRequest(enable_signed_distance=True)


def _convex(mesh: trimesh.Trimesh) -> fcl.Convex:
    fs = np.concatenate((np.full((len(mesh.faces), 1), 3, dtype=np.int64), mesh.faces), axis=1)
    return fcl.Convex(np.asarray(mesh.vertices, float), len(fs), fs.flatten())


def _bvh(mesh: trimesh.Trimesh) -> fcl.BVHModel:
    m = fcl.BVHModel()
    m.beginModel(len(mesh.vertices), len(mesh.faces))
    m.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64))
    m.endModel()
    return m


def _tf(T: np.ndarray) -> fcl.Transform:
    return fcl.Transform(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _dist(a: fcl.CollisionObject, b: fcl.CollisionObject) -> float:
    return float(fcl.distance(a, b, _REQ, fcl.DistanceResult()))


@dataclass(frozen=True)
class ArmObject:
    """One moving object: name, DH frame, convex mesh in that frame, bounding sphere centres and
    radii in that frame (the reach table's points)."""
    name: str
    frame: int
    mesh: trimesh.Trimesh
    centres: np.ndarray
    radii: np.ndarray


@dataclass
class Sample:
    """One configuration's distances: ``env`` (n,) per arm object (see the module docstring),
    ``env_to`` the obstacle of each, ``self_d`` per self pair, the frames, and the smallest
    environment distance (exact) with its pair."""
    F: np.ndarray
    env: np.ndarray
    env_to: list
    self_d: np.ndarray
    best: float
    pair: tuple[str, str]


class Scene:
    """The arm objects, the obstacles (name -> (mesh, base_T_obj)), the table height (None: no
    table) and the moving obstacles' swept pieces ((name, convex mesh in the base frame), each
    checked as a convex obstacle under its obstacle's name)."""

    def __init__(self, arm: Arm, objects: list[ArmObject], obstacles: dict, table_z: float | None,
                 self_pairs, moving=()) -> None:
        self.arm, self.objects, self.table_z = arm, objects, table_z
        self.names = [o.name for o in objects]
        self.frame = np.array([o.frame for o in objects])
        self._fcl = [fcl.CollisionObject(_convex(o.mesh), fcl.Transform()) for o in objects]
        self._verts = [np.asarray(o.mesh.vertices, float) for o in objects]
        self._table = [table_z is not None and o.name != "shoulder" for o in objects]
        self.exact: list[tuple[str, fcl.CollisionObject]] = []          # convex obstacles
        self.hulled: list[tuple[str, fcl.CollisionObject, fcl.CollisionObject]] = []   # (hull, mesh)
        for name, (mesh, T) in obstacles.items():
            if mesh.is_convex:
                self.exact.append((name, fcl.CollisionObject(_convex(mesh), _tf(T))))
            else:
                hull = trimesh.convex.convex_hull(mesh.vertices)
                self.hulled.append((name, fcl.CollisionObject(_convex(hull), _tf(T)),
                                    fcl.CollisionObject(_bvh(mesh), _tf(T))))
        # moving obstacles' swept pieces (convex, base frame), by obstacle: the hull of all its
        # pieces first (a lower bound), the pieces only where it could lower the object's distance
        self.groups: list[tuple[str, fcl.CollisionObject, list]] = []
        by: dict[str, list] = {}
        for name, mesh in moving:
            by.setdefault(name, []).append(mesh)
        for name, meshes in by.items():
            objs = [fcl.CollisionObject(_convex(m), fcl.Transform()) for m in meshes]
            if len(objs) == 1:
                self.exact.append((name, objs[0]))
                continue
            hull = trimesh.convex.convex_hull(np.concatenate([m.vertices for m in meshes]))
            self.groups.append((name, fcl.CollisionObject(_convex(hull), fcl.Transform()), objs))
        idx = {n: i for i, n in enumerate(self.names)}
        self.self_pairs = [tuple(sorted((idx[a], idx[b]), key=lambda i: objects[i].frame)) for a, b in self_pairs]
        self.self_names = [(self.names[i], self.names[k]) for i, k in self.self_pairs]
        self._pts = [(o.frame, np.asarray(o.centres, float), np.asarray(o.radii, float)) for o in objects]

    def place(self, q) -> np.ndarray:
        F = frames(q, self.arm)
        for o, k in zip(self._fcl, self.frame):
            o.setTransform(_tf(F[k]))
        return F

    def sample(self, q, refine_below: float = -np.inf) -> Sample:
        """The distances at joints q (module docstring)."""
        F = self.place(q)
        n = len(self.objects)
        env, to = np.full(n, np.inf), [""] * n
        for i, k in enumerate(self.frame):
            if self._table[i]:
                z = float((self._verts[i] @ F[k, 2, :3]).min() + F[k, 2, 3]) - float(self.table_z)  # type: ignore[arg-type]
                env[i], to[i] = z, "table"
            for name, ob in self.exact:
                d = _dist(self._fcl[i], ob)
                if d < env[i]:
                    env[i], to[i] = d, name
            for name, hull, pieces in self.groups:        # exact where it matters (the hull bounds it)
                if _dist(self._fcl[i], hull) < env[i]:
                    d = min(_dist(self._fcl[i], ob) for ob in pieces)
                    if d < env[i]:
                        env[i], to[i] = d, name
        lbs = []
        for j, (_, hull, _) in enumerate(self.hulled):
            for i in range(n):
                lbs.append((_dist(self._fcl[i], hull), i, j))
        best_i = int(np.argmin(env)) if n else 0
        best = float(env[best_i])
        for lb, i, j in sorted(lbs):
            name, _, mesh = self.hulled[j]
            d = lb
            if lb < best or lb < refine_below:
                d = _dist(self._fcl[i], mesh)
            if d < env[i]:
                env[i], to[i] = d, name
            if d < best:
                best, best_i = d, i
        self_d = np.array([_dist(self._fcl[i], self._fcl[k]) for i, k in self.self_pairs])
        return Sample(F, env, to, self_d, best, (self.names[best_i], to[best_i]))

    def reach(self, F: np.ndarray) -> np.ndarray:
        """R (n, 6): R[a, j] the largest distance of object a's points (bounding spheres) from
        joint j's axis (bounded by the distance from O_j, a point on it) at frames F, for the
        joints that move it (j < its frame), 0 for the others."""
        O = F[:6, :3, 3]
        R = np.zeros((len(self._pts), 6))
        for a, (k, C, r) in enumerate(self._pts):
            P = C @ F[k, :3, :3].T + F[k, :3, 3]
            D = np.linalg.norm(P[:, None, :] - O[None, :k, :], axis=2) + r[:, None]
            R[a, :k] = D.max(axis=0)
        return R
