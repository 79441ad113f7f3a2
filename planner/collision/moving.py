"""The cell's moving obstacles (the cell config's ``obstacles:``, planner/obstacles.py) in the
collision model, as the volumes they sweep (docs/motion.md "Moving obstacles").

An obstacle moves along its timed poses and holds before the first and after the last, so
the space it ever occupies is its swept volume over [first, last keyframe]
(planner/obstacles.py ``swept_volume``: one convex piece per step, the hull of the obstacle's
vertices at both ends, exact for a convex obstacle in pure translation; a step with rotation
is within ``g``, the step's sagitta bound, of that hull). Each piece goes into the model as one
convex obstacle named after its obstacle: the hull of its points, each point widened by a cube
of half-side ``g`` (the hull of the points with a cube added contains the hull with a ball of
radius g added, and so the obstacle at every time of the step). A setting or a move is then
refused where any link or the camera comes within the clearance of where the obstacle may be,
whenever that is: the plan does not know at what time the arm is where (a setting is held from
its arrival until the next move), so the volume is the whole motion's, not a window's.
Millimetres, the robot base frame.
"""
from __future__ import annotations

import hashlib
from collections.abc import Iterable

import numpy as np
import trimesh

from planner.obstacles import Obstacle, swept_volume

_CUBE = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


def _piece_mesh(points: np.ndarray, grow: float) -> trimesh.Trimesh:
    P = np.asarray(points, float)
    if grow > 0:
        P = (P[:, None, :] + grow * _CUBE[None]).reshape(-1, 3)
    mesh: trimesh.Trimesh = trimesh.convex.convex_hull(P)
    return mesh


def _step_growth(o: Obstacle, t0: float, t1: float) -> float:
    """The sagitta bound g of the step [t0, t1] (planner/obstacles.py's module docstring)."""
    from scipy.spatial.transform import Rotation

    (Ra, Rb), (pa, _) = o.pose_at([t0, t1])
    rel = Rotation.from_matrix(Rb @ Ra.T)
    theta = rel.magnitude()
    if theta <= 1e-12:
        return 0.0
    axis = rel.as_rotvec() / theta
    rv = o.vertices_at([t0])[0] - pa
    perp = rv - np.outer(rv @ axis, axis)
    h = theta / 2
    return float(np.linalg.norm(perp, axis=1).max() * ((1 - np.cos(h)) + 2 * (h - np.sin(h))))


def swept_meshes(obstacle: Obstacle, base_T_part) -> list[trimesh.Trimesh]:
    """The convex pieces (robot base frame) holding everywhere ``obstacle`` ever is."""
    T = np.asarray(base_T_part, float)
    t0, t1 = float(obstacle.times[0]), float(obstacle.times[-1])
    if t1 <= t0:                                                  # one keyframe: it stands still
        pieces = [(obstacle.vertices_at([t0])[0], 0.0)]
    else:
        sv = swept_volume(obstacle, t0, t1)
        ts = sv.sample_times
        pieces = [(p.points, _step_growth(obstacle, a, b)) for p, a, b in zip(sv.pieces, ts[:-1], ts[1:])]
        if len(sv.pieces) != len(ts) - 1:                        # a static obstacle over an interval
            pieces = [(p.points, 0.0) for p in sv.pieces]
    out = []
    for pts, g in pieces:
        P = np.asarray(pts, float) @ T[:3, :3].T + T[:3, 3]
        out.append(_piece_mesh(P, g))
    return out


def moving_objects(obstacles: Iterable[Obstacle], base_T_part) -> list[tuple[str, trimesh.Trimesh]]:
    """(obstacle name, convex piece) of every moving obstacle's swept volume."""
    return [(o.name, m) for o in obstacles for m in swept_meshes(o, base_T_part)]


def obstacles_record(obstacles: Iterable[Obstacle]) -> list:
    """What shapes the obstacles' volumes, for the model's digest: name, vertices' hash, times,
    positions, rotations."""
    out = []
    for o in obstacles:
        h = hashlib.sha256(np.ascontiguousarray(np.round(o.vertices, 9), dtype="<f8").tobytes()).hexdigest()
        out.append([o.name, h, np.round(o.times, 9).tolist(), np.round(o.positions, 9).tolist(),
                    np.round(o.rotations, 9).tolist()])
    return out
