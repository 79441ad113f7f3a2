"""Hand-eye and fixture calibration from robot poses and target views (``viper calibrate hand-eye``).

Input: per view the pose the arm reports, base_T_tcp, and the ChArUco target's pose in the
camera, cam_T_target (PnP of the detected corners with the calibrated camera). Unknown and
constant: the camera on the flange, tcp_T_cam (X), and the target in the base, base_T_target
(Y); per view base_T_tcp_i X cam_T_target_i = Y (the AX = XB / AX = ZB problems).

- X from ``cv2.calibrateHandEye`` by each of its methods (TSAI, PARK, HORAUD, ANDREFF,
  DANIILIDIS). They are judged by their **consistency** with the data: each X maps every view's
  target into the base (Y_i = base_T_tcp_i X cam_T_target_i); the method whose Y_i agree best
  (smallest RMS spread of the target's four outer corners over the views, mm: position and
  orientation in one figure at the target's own scale) is used.
- Y (and X again) from ``cv2.calibrateRobotWorldHandEye`` (SHAH, LI), judged the same way
  (corners of Y_i against its own Y); its Y is the fixture result, its X is reported beside the
  hand-eye one as a cross-check.
- Residuals per view: the corner distance of Y_i from Y (mm) and the rotation between them (deg).
- sd of each transform: a bootstrap over the views (views drawn with replacement, solved again
  with the chosen methods), per component of the local deviation pose6(T_hat^-1 T_b) (mm, rad).
  ``viper calibrate hand-eye``'s proof checks it against a Monte Carlo of the whole calibration.

Refused (:class:`HandEyeRefused`) before solving: fewer than ``min_views`` views, or a
degenerate pose set: the flange's orientations must spread about two or more axes (with all
rotations about one axis the translation of X along that axis is not observable). The spread is
the square root of the second eigenvalue of the scatter of the orientations' rotation vectors
about their mean (deg), against ``min_spread_deg``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import cv2
import numpy as np

from common.transforms import invert, matrix_from_pose6, pose6_from_matrix, rotvec_from_matrix

HAND_EYE_METHODS = {"TSAI": cv2.CALIB_HAND_EYE_TSAI, "PARK": cv2.CALIB_HAND_EYE_PARK,
                    "HORAUD": cv2.CALIB_HAND_EYE_HORAUD, "ANDREFF": cv2.CALIB_HAND_EYE_ANDREFF,
                    "DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS}
ROBOT_WORLD_METHODS = {"SHAH": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH, "LI": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI}
POSE6_NAMES = ("x_mm", "y_mm", "z_mm", "rx_rad", "ry_rad", "rz_rad")


@dataclass(frozen=True)
class HandEyeLimits:
    min_views: int = 8
    min_spread_deg: float = 5.0
    bootstrap: int = 200


class HandEyeRefused(ValueError):
    """The views do not give a hand-eye calibration; ``reason`` says why."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


@dataclass
class HandEyeResult:
    tcp_T_cam: np.ndarray                    # (4, 4) chosen hand-eye method
    base_T_target: np.ndarray                # (4, 4) chosen robot-world method
    hand_eye_method: str
    robot_world_method: str
    consistency_mm: dict[str, float]         # method -> RMS corner spread (mm), every method tried
    tcp_T_cam_sd: np.ndarray                 # (6,) bootstrap sd, POSE6_NAMES
    base_T_target_sd: np.ndarray             # (6,)
    residual_mm: np.ndarray                  # (n,) per view corner RMS of Y_i against Y
    residual_deg: np.ndarray                 # (n,) per view rotation of Y_i against Y
    spread_deg: tuple[float, float, float]   # the orientations' spread about their 3 principal axes
    robot_world_tcp_T_cam: np.ndarray        # X from calibrateRobotWorldHandEye (cross-check)
    base_T_fixture: np.ndarray               # Y fixture_T_target^-1: the cell's base_T_part
    base_T_fixture_sd: np.ndarray            # (6,) bootstrap sd
    extra: dict[str, Any] = field(default_factory=dict)


def orientation_spread_deg(base_T_tcp: Sequence[np.ndarray]) -> tuple[float, float, float]:
    """The flange orientations' spread about their three principal axes (deg, largest first):
    square roots of the eigenvalues of the rotation vectors' scatter about the mean orientation."""
    Rs = np.array([np.asarray(T, float)[:3, :3] for T in base_T_tcp])
    U, _, Vt = np.linalg.svd(Rs.sum(axis=0))
    R0 = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt          # chordal mean orientation
    w = np.array([rotvec_from_matrix(R0.T @ R) for R in Rs])
    ev = np.sort(np.linalg.eigvalsh(np.cov(w.T, bias=True)))[::-1]
    d = np.degrees(np.sqrt(np.clip(ev, 0.0, None)))
    return float(d[0]), float(d[1]), float(d[2])


def check_pose_set(base_T_tcp: Sequence[np.ndarray], limits: HandEyeLimits = HandEyeLimits()) -> None:
    """HandEyeRefused when the set is too small or degenerate (module doc)."""
    if len(base_T_tcp) < limits.min_views:
        raise HandEyeRefused(f"{len(base_T_tcp)} views with the target found (need >= {limits.min_views})")
    s = orientation_spread_deg(base_T_tcp)
    if s[1] < limits.min_spread_deg:
        raise HandEyeRefused(f"degenerate pose set: the flange's rotations spread {s[0]:.1f} deg about one axis but "
                             f"only {s[1]:.1f} deg about any other (need >= {limits.min_spread_deg:g} deg about two "
                             "axes: tilt the camera both ways, not only about one axis)")


def _split(Ts: Sequence[np.ndarray]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    return [np.asarray(T, float)[:3, :3] for T in Ts], [np.asarray(T, float)[:3, 3].reshape(3, 1) for T in Ts]


def _rigid(R: Any, t: Any) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.asarray(R, float), np.asarray(t, float).ravel()
    return T


def solve_hand_eye(base_T_tcp: Sequence[np.ndarray], cam_T_target: Sequence[np.ndarray], method: str) -> np.ndarray:
    """tcp_T_cam by cv2.calibrateHandEye with ``method`` (HAND_EYE_METHODS)."""
    Rg, tg = _split(base_T_tcp)
    Rc, tc = _split(cam_T_target)
    R, t = cv2.calibrateHandEye(Rg, tg, Rc, tc, method=HAND_EYE_METHODS[method])
    return _rigid(R, t)


def solve_robot_world(base_T_tcp: Sequence[np.ndarray], cam_T_target: Sequence[np.ndarray],
                      method: str) -> tuple[np.ndarray, np.ndarray]:
    """(base_T_target, tcp_T_cam) by cv2.calibrateRobotWorldHandEye with ``method``: it takes
    world->cam (cam_T_target) and base->gripper (tcp_T_base) and gives base->world (target_T_base)
    and gripper->cam (cam_T_tcp)."""
    Rw, tw = _split(cam_T_target)
    Rb, tb = _split([invert(T) for T in base_T_tcp])
    Rbw, tbw, Rgc, tgc = cv2.calibrateRobotWorldHandEye(Rw, tw, Rb, tb, method=ROBOT_WORLD_METHODS[method])
    return invert(_rigid(Rbw, tbw)), invert(_rigid(Rgc, tgc))


def target_in_base(base_T_tcp: Sequence[np.ndarray], cam_T_target: Sequence[np.ndarray],
                   tcp_T_cam: np.ndarray) -> np.ndarray:
    """(n, 4, 4) Y_i = base_T_tcp_i X cam_T_target_i."""
    return np.array([np.asarray(B, float) @ tcp_T_cam @ np.asarray(C, float) for B, C in zip(base_T_tcp, cam_T_target)])


def mean_pose(Ts: np.ndarray) -> np.ndarray:
    """Mean of rigid transforms: mean position, chordal mean rotation."""
    U, _, Vt = np.linalg.svd(Ts[:, :3, :3].sum(axis=0))
    return _rigid(U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt, Ts[:, :3, 3].mean(axis=0))


def corner_rms(Ys: np.ndarray, Y: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """(n,) per transform: RMS distance (mm) of the target's corners (k, 3) mapped by Y_i and by Y."""
    P = np.c_[corners, np.ones(len(corners))].T                         # (4, k)
    d = (Ys @ P)[:, :3, :] - (Y @ P)[None, :3, :]
    out: np.ndarray = np.sqrt((d ** 2).sum(axis=1).mean(axis=1))
    return out


def local_deviation(T_hat: np.ndarray, T: np.ndarray) -> np.ndarray:
    """pose6 of T_hat^-1 T (mm, rad): T's deviation from T_hat in T_hat's own frame."""
    return pose6_from_matrix(invert(T_hat) @ T)


def _choose(base_T_tcp, cam_T_target, corners) -> tuple[str, str, dict[str, float], dict[str, Any]]:
    score: dict[str, float] = {}
    sol: dict[str, Any] = {}
    for m in HAND_EYE_METHODS:
        X = solve_hand_eye(base_T_tcp, cam_T_target, m)
        Ys = target_in_base(base_T_tcp, cam_T_target, X)
        score[m] = float(np.sqrt(np.mean(corner_rms(Ys, mean_pose(Ys), corners) ** 2)))
        sol[m] = X
    for m in ROBOT_WORLD_METHODS:
        Y, X = solve_robot_world(base_T_tcp, cam_T_target, m)
        Ys = target_in_base(base_T_tcp, cam_T_target, X)
        score[m] = float(np.sqrt(np.mean(corner_rms(Ys, Y, corners) ** 2)))
        sol[m] = (Y, X)
    finite = {k: (v if np.isfinite(v) else np.inf) for k, v in score.items()}
    he = min(HAND_EYE_METHODS, key=lambda k: finite[k])
    rw = min(ROBOT_WORLD_METHODS, key=lambda k: finite[k])
    return he, rw, score, sol


def calibrate_hand_eye(base_T_tcp: Sequence[np.ndarray], cam_T_target: Sequence[np.ndarray], corners: np.ndarray,
                       *, fixture_T_target: np.ndarray | None = None, limits: HandEyeLimits = HandEyeLimits(),
                       seed: int = 0) -> HandEyeResult:
    """Solve X = tcp_T_cam and Y = base_T_target (module doc); ``corners``: (k, 3) target points
    (mm, target frame) the consistency is measured at (the target's outer corners);
    ``fixture_T_target``: where the target sits on the fixture (identity: the fixture is the target)."""
    F_inv = np.eye(4) if fixture_T_target is None else invert(np.asarray(fixture_T_target, float))
    B = [np.asarray(T, float) for T in base_T_tcp]
    C = [np.asarray(T, float) for T in cam_T_target]
    if len(B) != len(C):
        raise ValueError("one camera view per robot pose")
    check_pose_set(B, limits)
    he, rw, score, sol = _choose(B, C, corners)
    if not np.isfinite(score[he]) or not np.isfinite(score[rw]):
        raise HandEyeRefused("no hand-eye method gave a finite solution (views inconsistent?)")
    X = sol[he]
    Y, X_rw = sol[rw]
    Ys = target_in_base(B, C, X)
    res_mm = corner_rms(Ys, Y, corners)
    res_deg = np.array([np.degrees(np.linalg.norm(rotvec_from_matrix(Y[:3, :3].T @ Yi[:3, :3]))) for Yi in Ys])
    rng = np.random.default_rng(seed)
    n = len(B)
    dx, dy, df = [], [], []
    for _ in range(limits.bootstrap):
        idx = rng.integers(0, n, n)
        if len(set(idx.tolist())) < 3:
            continue
        Bb, Cb = [B[i] for i in idx], [C[i] for i in idx]
        Yb = solve_robot_world(Bb, Cb, rw)[0]
        dx.append(local_deviation(X, solve_hand_eye(Bb, Cb, he)))
        dy.append(local_deviation(Y, Yb))
        df.append(local_deviation(Y @ F_inv, Yb @ F_inv))
    sd_x, sd_y, sd_f = (robust_sd(np.array(d)) for d in (dx, dy, df))
    return HandEyeResult(X, Y, he, rw, score, sd_x, sd_y, res_mm, res_deg, orientation_spread_deg(B), X_rw,
                         Y @ F_inv, sd_f, {"views": n, "bootstrap": len(dx)})


def robust_sd(samples: np.ndarray) -> np.ndarray:
    """Per column: half the 15.9 to 84.1 percentile range (the sd of a normal sample), not the
    plain sd: a bootstrap resample that happens to miss the views giving one rotation axis is
    ill-conditioned, and those few resamples' outliers would inflate a plain sd (sim cell, 20
    seeds: plain bootstrap sd 1.1 to 2.2 times the Monte Carlo spread)."""
    lo, hi = np.percentile(samples, [15.865, 84.135], axis=0)
    out: np.ndarray = (hi - lo) / 2.0
    return out


def compose_offset(T: np.ndarray, offset6: Sequence[float]) -> np.ndarray:
    """T @ pose6(offset): a transform moved by ``offset`` in its own frame (mm, rad)."""
    return np.asarray(T, float) @ matrix_from_pose6(np.asarray(offset6, float))


__all__ = ["HAND_EYE_METHODS", "POSE6_NAMES", "ROBOT_WORLD_METHODS", "HandEyeLimits", "HandEyeRefused",
           "HandEyeResult", "calibrate_hand_eye", "check_pose_set", "compose_offset", "corner_rms",
           "local_deviation", "mean_pose", "orientation_spread_deg", "solve_hand_eye",
           "solve_robot_world", "target_in_base"]
