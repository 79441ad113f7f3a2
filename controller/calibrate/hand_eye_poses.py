"""The robot poses of a hand-eye calibration, planned for good conditioning.

Every view looks at the target's centre from ``standoff_mm`` along the camera's optical axis
(so the whole target, or most of it, is in view and in focus at one lens setting), with:

- the first view square to the target;
- the others tilted by ``tilt_deg`` (alternately the full and two thirds of it) about in-plane
  axes whose directions step by the golden angle (137.5 deg), so the tilts cover every
  direction: rotations about two independent axes;
- a roll about the optical axis alternating +-``roll_deg`` (the third axis), and the standoff
  alternating +-10 % (the depth).

Tsai and Lenz's conditioning rules (large inter-station rotations about non-parallel axes, a
small distance from camera to target) are what the tilt and roll serve. Poses are planned from
the config's nominal hand-eye and fixture: the unknowns are only a few mm and degrees off. Each
is checked against the cell's inverse kinematics before the arm moves (a view out of reach is
moved nearer the target, else replaced by the next of the sequence).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from common.transforms import invert, matrix_from_rotvec
from controller.calibrate import DEFAULT_VIEWS

GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


def view_pose(base_T_target: np.ndarray, centre: np.ndarray, standoff_mm: float, tilt_rad: float,
              azimuth_rad: float, roll_rad: float) -> np.ndarray:
    """base_T_cam looking at ``centre`` (target frame, mm) from ``standoff_mm``, tilted by
    ``tilt_rad`` about the in-plane axis at ``azimuth_rad`` and rolled by ``roll_rad``."""
    T = np.eye(4)
    T[:3, 3] = centre
    R = matrix_from_rotvec(tilt_rad * np.array([np.cos(azimuth_rad), np.sin(azimuth_rad), 0.0]))
    R = R @ matrix_from_rotvec([0.0, 0.0, roll_rad])
    V = np.eye(4)
    V[:3, :3] = R
    back = np.eye(4)
    back[2, 3] = -standoff_mm          # the camera sits on the target's front side (target z points away)
    out: np.ndarray = np.asarray(base_T_target, float) @ T @ V @ back
    return out


def _view(i: int, tilt_deg: float, roll_deg: float) -> tuple[float, float, float, float]:
    """(tilt rad, azimuth rad, roll rad, standoff factor) of the i-th view (module doc)."""
    if i == 0:
        return 0.0, 0.0, 0.0, 1.0
    tilt = np.radians(tilt_deg) * (1.0 if i % 2 else 2.0 / 3.0)
    roll = np.radians(roll_deg) * (1.0 if (i // 2) % 2 else -1.0)
    return tilt, i * GOLDEN_ANGLE, roll, (1.1 if i % 3 == 1 else 0.9 if i % 3 == 2 else 1.0)



def plan_hand_eye_poses(base_T_target: np.ndarray, tcp_T_cam: np.ndarray, centre: np.ndarray, standoff_mm: float,
                        n_views: int = DEFAULT_VIEWS, tilt_deg: float = 40.0, roll_deg: float = 30.0,
                        reachable: Callable[[np.ndarray], bool] | None = None) -> list[np.ndarray]:
    """``n_views`` flange poses base_T_tcp (module doc). With ``reachable`` (base_T_tcp -> bool, the
    cell's inverse kinematics), a view out of reach is first tried nearer the target (its standoff
    factor, then 1.0 and 0.9 of ``standoff_mm``: the same orientation, which is what conditions the
    solution), else skipped for the next one of the sequence; at most 4 x ``n_views`` are tried, so
    fewer may come back."""
    if n_views < 1 or standoff_mm <= 0 or not (0 < tilt_deg < 80) or not (0 <= roll_deg <= 180):
        raise ValueError("need n_views >= 1, standoff_mm > 0, tilt_deg in (0, 80), roll_deg in [0, 180]")
    cam_T_tcp = invert(np.asarray(tcp_T_cam, float))
    poses: list[np.ndarray] = []
    for i in range(4 * n_views):
        if len(poses) == n_views:
            break
        tilt, azimuth, roll, f = _view(i, tilt_deg, roll_deg)
        for factor in dict.fromkeys((f, 1.0, 0.9)):
            pose = view_pose(base_T_target, centre, standoff_mm * factor, tilt, azimuth, roll) @ cam_T_tcp
            if reachable is None or reachable(pose):
                poses.append(pose)
                break
    return poses


def standoff_for(fx_px: float, width_px: int, target_width_mm: float, fill: float = 0.75) -> float:
    """The distance (mm) at which the target spans ``fill`` of the image width."""
    return float(fx_px * target_width_mm / (fill * width_px))
