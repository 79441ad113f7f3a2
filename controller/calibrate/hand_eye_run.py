"""``viper calibrate hand-eye`` end to end: plan the poses, refuse a degenerate set before anything
moves, visit them on the cell, solve (controller/calibrate/hand_eye.py), and the result's record
with its provenance (the calibration file and the cell's ``hand_eye_calibration``)."""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from common.charuco import Target
from common.transforms import matrix_from_pose6, pose6_from_matrix
from controller.calibrate.acquire import Acquisition, acquire, focus_lens
from controller.calibrate.hand_eye import HandEyeLimits, HandEyeRefused, HandEyeResult, calibrate_hand_eye, \
    check_pose_set
from controller.calibrate import DEFAULT_VIEWS
from controller.calibrate.hand_eye_poses import plan_hand_eye_poses, standoff_for
from controller.calibrate.session import calibration_cell

# the target's pose on the fixture by default: its origin corner at the fixture's origin, printed side up
# (the board frame's z points into the board, so it is the fixture's z turned over about x)
DEFAULT_FIXTURE_T_TARGET = (0.0, 0.0, 0.0, float(np.pi), 0.0, 0.0)


@dataclass(frozen=True)
class PoseSpec:
    views: int = DEFAULT_VIEWS
    standoff_mm: float | None = None          # None: the target spans 0.75 of the image width
    tilt_deg: float = 40.0
    roll_deg: float = 30.0


def target_corners(target: Target) -> np.ndarray:
    w, h = target.size_mm
    return np.array([[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, h, 0.0], [0.0, h, 0.0]])


def planned_poses(cell_cfg, target: Target, fixture_T_target: np.ndarray, spec: PoseSpec) -> tuple[list, float]:
    """(base_T_tcp poses, standoff mm) from the cell's nominal hand-eye and fixture, each within the
    arm's reach (:func:`arm_reaches`)."""
    i = cell_cfg.camera.intrinsics
    d = spec.standoff_mm or standoff_for(i.focal_length_mm / i.pixel_pitch_mm[0], i.width_px, target.size_mm[0])
    base_T_target = matrix_from_pose6(cell_cfg.base_T_part) @ fixture_T_target
    centre = np.r_[np.asarray(target.size_mm) / 2.0, 0.0]
    poses = plan_hand_eye_poses(base_T_target, matrix_from_pose6(cell_cfg.tcp_T_cam), centre, d, spec.views,
                                spec.tilt_deg, spec.roll_deg, reachable=arm_reaches(cell_cfg))
    return poses, d


def arm_reaches(cell_cfg) -> Callable[[np.ndarray], bool]:
    """base_T_tcp -> can the cell's arm (its DH table and joint limits, as the planner checks a plan's
    settings: planner/kinematics.py) reach it."""
    from controller.plan_checks import cell_kinematics
    from planner.kinematics import solutions_within_limits

    arm = cell_kinematics(cell_cfg).arm
    return lambda base_T_tcp: bool(len(solutions_within_limits(base_T_tcp, arm)))


def run_hand_eye(cell_cfg, target: Target, *, fixture_T_target: np.ndarray, spec: PoseSpec = PoseSpec(),
                 poses: Sequence[np.ndarray] | None = None, standoff_mm: float | None = None,
                 limits: HandEyeLimits = HandEyeLimits(), seed: int = 0) -> tuple[HandEyeResult, Acquisition]:
    """Plan (or take ``poses``, then ``standoff_mm`` is the lens focus), check, visit, solve."""
    if poses is None:
        poses, standoff = planned_poses(cell_cfg, target, fixture_T_target, spec)
    else:
        standoff = standoff_mm or float(np.median([np.linalg.norm(
            (np.asarray(p) @ matrix_from_pose6(cell_cfg.tcp_T_cam))[:3, 3]
            - (matrix_from_pose6(cell_cfg.base_T_part) @ fixture_T_target)[:3, 3]) for p in poses]))
    check_pose_set(poses, limits)                 # degenerate / too few: refused before anything moves
    with calibration_cell(cell_cfg, target, fixture_T_target) as cell:
        focus = focus_lens(cell, standoff)
        acq = acquire(cell, poses, target, focus_distance_mm=focus, min_corners=8)
    if not acq.views:
        raise HandEyeRefused("the target was not detected in any view (" + "; ".join(
            f"{n}: {w}" for n, w in acq.dropped[:3]) + ("; ..." if len(acq.dropped) > 3 else "") + ")")
    res = calibrate_hand_eye([v.reported for v in acq.views], [v.cam_T_target for v in acq.views],
                             target_corners(target), fixture_T_target=fixture_T_target, limits=limits, seed=seed)
    return res, acq


def hand_eye_record(res: HandEyeResult, acq: Acquisition, target: Target, fixture_T_target: np.ndarray,
                    when: str | None = None) -> dict[str, Any]:
    """The calibration as a YAML-ready record: the cell's pose6 values, their sd, the provenance."""
    def six(v) -> list[float]:
        return [float(x) for x in np.asarray(v, float).ravel()]

    views = [{"name": v.name, "corners": v.corners, "pnp_rms_px": round(v.rms_px, 4),
              "residual_mm": round(float(r), 4), "reported_base_T_tcp": [round(x, 5) for x in six(
                  pose6_from_matrix(v.reported))]} for v, r in zip(acq.views, res.residual_mm)]
    return {
        "tcp_T_cam": six(pose6_from_matrix(res.tcp_T_cam)),
        "base_T_part": six(pose6_from_matrix(res.base_T_fixture)),
        "tcp_T_cam_sd": six(res.tcp_T_cam_sd),
        "base_T_part_sd": six(res.base_T_fixture_sd),
        "provenance": {
            "date": when or _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "method": f"ChArUco PnP; tcp_T_cam: cv2.calibrateHandEye {res.hand_eye_method}, base_T_part: "
                      f"cv2.calibrateRobotWorldHandEye {res.robot_world_method} (each the most consistent of its "
                      f"methods); sd: bootstrap over the views ({res.extra.get('bootstrap')} resamples)",
            "views": views,
            "residual_rms_mm": float(np.sqrt(np.mean(res.residual_mm ** 2))),
            "target": target.record(),
            "fixture_T_target": six(pose6_from_matrix(fixture_T_target)),
            "consistency_mm": {k: (round(v, 5) if np.isfinite(v) else None) for k, v in res.consistency_mm.items()},
            "focus_distance_mm": float(acq.focus_distance_mm),
            "dropped": [{"name": n, "why": w} for n, w in acq.dropped],
        },
    }
