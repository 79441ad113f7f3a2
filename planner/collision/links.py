"""The UR arm's link geometry for collision checking: one convex envelope per link, built
from the Denavit-Hartenberg dimensions and the link radii below, rigid in its DH frame.

Source of the dimensions: Universal Robots, "DH parameters for calculations of kinematics
and dynamics" (the published a, d, alpha of the UR3e, UR5e, UR10e and UR16e; planner/
kinematics.py UR_DH_MM), and the e-Series data sheets for the footprints (UR3e 128 mm,
UR5e 149 mm, UR10e / UR16e 190 mm): the shoulder envelope's radius is half the footprint,
the arm tubes' and wrists' radii are envelopes (the forearm's at O_4 the wrist's) of the joint housings (conservative, not the
CAD; the cell's clearance covers what they miss).

Envelopes (each the convex hull of spheres of the link's radius at the listed points, so a
"swept capsule"; frames F_i = T_1 ... T_i of planner/kinematics.py, O_i their origins):

- ``shoulder`` (frame 1): the base column O_0 -> O_1 and the shoulder housing along the
  joint-2 axis, O_1 -> O_1 + d4 z_1;
- ``upper_arm`` (frame 2): the segment O_1 -> O_2 swept along the parallel joint axes from 0
  to d4, which holds the link's lateral offset (the DH table lumps the shoulder and elbow
  offsets into d4; the UR5e's upper arm runs about d4 off the DH plane, its forearm near it);
- ``forearm`` (frame 3): the hull of O_2, O_3 and O_4 = O_3 + d4 z_3 (on joint 4's axis, so
  fixed in frame 3): the tube and the wrist-1 housing, radius the wrist's at O_4;
- ``wrist_1`` (frame 4): O_4 -> O_5; ``wrist_2`` (frame 5): O_5 -> O_6 (the flange).

The camera body (the cell's ``camera_body`` box, planner/kinematics.py body_box_cam) rides on
frame 6 through ``tcp_T_cam``. Millimetres.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import trimesh

from common.errors import ConfigError
from planner.collision.kernels import dh_frames
from planner.kinematics import Arm

LINKS = ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2")
LINK_FRAME = {"shoulder": 1, "upper_arm": 2, "forearm": 3, "wrist_1": 4, "wrist_2": 5}

# Envelope radii (mm) per model: shoulder (half the footprint), upper arm, forearm, wrists.
LINK_RADII_MM = {
    "ur3e": {"shoulder": 64.0, "upper_arm": 50.0, "forearm": 45.0, "wrist_1": 40.0, "wrist_2": 40.0},
    "ur5e": {"shoulder": 74.5, "upper_arm": 62.0, "forearm": 52.0, "wrist_1": 47.0, "wrist_2": 47.0},
    "ur10e": {"shoulder": 95.0, "upper_arm": 78.0, "forearm": 62.0, "wrist_1": 55.0, "wrist_2": 55.0},
    "ur16e": {"shoulder": 95.0, "upper_arm": 78.0, "forearm": 62.0, "wrist_1": 55.0, "wrist_2": 55.0},
}

# Pairs of the arm checked against each other (contact only): links two or more joints apart
# whose envelopes do not touch by construction at the joints between them.
SELF_PAIRS = (("shoulder", "wrist_1"), ("shoulder", "wrist_2"), ("shoulder", "camera"),
              ("upper_arm", "wrist_2"), ("upper_arm", "camera"), ("forearm", "camera"))


@dataclass(frozen=True)
class LinkShape:
    """One link's envelope: the sphere centres (k, 3) in its DH frame, the radius and the mesh."""
    name: str
    frame: int
    centres: np.ndarray
    radius: np.ndarray            # (k,) one per centre
    mesh: trimesh.Trimesh


def link_radii(model: str, file: str = "<cell config>") -> dict[str, float]:
    """The envelope radii of a UR model; ConfigError naming the model when there are none."""
    key = str(model).lower()
    if key not in LINK_RADII_MM:
        raise ConfigError(file, "collision.robot_model",
                          f"no link geometry for robot model {model!r} (known: {', '.join(LINK_RADII_MM)})")
    return LINK_RADII_MM[key]


@lru_cache(maxsize=16)
def dh_arrays(arm: Arm) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The arm's d, a, cos(alpha), sin(alpha) as arrays (planner/collision/kernels.py's arguments)."""
    al = np.asarray(arm.alpha, float)
    return np.asarray(arm.d, float), np.asarray(arm.a, float), np.cos(al), np.sin(al)


def frames(q, arm: Arm) -> np.ndarray:
    """The DH frames F_0 .. F_6 of joint angles q (6,) -> (7, 4, 4) mm."""
    out: np.ndarray = dh_frames(np.asarray(q, float), *dh_arrays(arm))
    return out


def _in_frame(F: np.ndarray, points: np.ndarray) -> np.ndarray:
    R, t = F[:3, :3], F[:3, 3]
    out: np.ndarray = (np.asarray(points, float) - t) @ R
    return out


def link_centres(arm: Arm) -> dict[str, np.ndarray]:
    """Each link's envelope sphere centres in its own DH frame (see the module docstring).
    Points on a link's proximal joint axis are fixed in its frame, so they are found at q = 0."""
    F = frames(np.zeros(6), arm)
    O = F[:, :3, 3]
    z = F[:, :3, 2]
    d4 = arm.d[3]
    world = {
        "shoulder": [O[0], O[1], O[1] + d4 * z[1]],
        "upper_arm": [O[1], O[2], O[1] + d4 * z[1], O[2] + d4 * z[2]],
        "forearm": [O[2], O[3], O[4]],
        "wrist_1": [O[4], O[5]],
        "wrist_2": [O[5], O[6]],
    }
    return {n: _in_frame(F[LINK_FRAME[n]], np.array(p)) for n, p in world.items()}


def swept_sphere_mesh(centres: np.ndarray, radius) -> trimesh.Trimesh:
    """The convex hull of spheres of ``radius`` (one, or one per centre) at ``centres`` (k, 3):
    a capsule for two."""
    C = np.atleast_2d(centres)
    r = np.broadcast_to(np.asarray(radius, float), (len(C),))
    ball = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    pts = np.concatenate([ball.vertices * ri + c for c, ri in zip(C, r)])
    hull: trimesh.Trimesh = trimesh.convex.convex_hull(pts)
    return hull


def arm_links(arm: Arm, model: str, file: str = "<cell config>") -> list[LinkShape]:
    """The envelopes of every link of ``arm`` with the radii of ``model``."""
    radii = link_radii(model, file)
    cen = link_centres(arm)
    out = []
    for n in LINKS:
        r = np.full(len(cen[n]), radii[n])
        if n == "forearm":
            r[-1] = radii["wrist_1"]          # O_4: the wrist-1 housing, not the forearm tube
        out.append(LinkShape(n, LINK_FRAME[n], cen[n], r, swept_sphere_mesh(cen[n], r)))
    return out


def reach_bounds(arm: Arm, tool_reach_mm: float) -> np.ndarray:
    """rho_j (6,): an upper bound of the distance from joint j's axis of any point of the arm
    it moves (the DH lengths distal to it, the largest envelope radius and the tool's reach
    from the flange, by the triangle inequality). A joint step dq moves any point of the arm by
    at most sum_j rho_j |dq_j| (each joint turns the points it carries on circles of radius
    <= rho_j)."""
    lengths = np.array([abs(arm.a[1]), abs(arm.a[2]), abs(arm.d[3]), abs(arm.d[4]), abs(arm.d[5])])
    r = max(max(v.values()) for v in LINK_RADII_MM.values())
    rho = np.array([lengths[max(j - 1, 0):].sum() for j in range(6)]) + r + tool_reach_mm
    out: np.ndarray = rho
    return out
