"""UR5e kinematics for planning: forward kinematics, analytic inverse kinematics
(up to 8 solutions), joint limits, the cell's frames, reachability and the
camera-body clearance to the part.

Millimetres and radians. Standard Denavit-Hartenberg convention as Universal
Robots publishes it: T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i); base_T_tool0 =
T_1 ... T_6 (tool0 = the flange; the cell's TCP is taken to be the flange, so
``tcp_T_cam`` is the hand-eye transform from the flange).

The inverse is the closed form for arms with three parallel middle joints (UR):
q1 from the wrist centre, q5 from the flange position, q6 from the joint-2 axis
seen in the flange frame, then a planar 2R problem for q2, q3 and q4 from the
sum. Each branch (shoulder left/right, wrist up/down, elbow up/down) gives one
solution when it exists.

The planner never imports drivers: the cell config's numbers come in as plain
arguments (see :func:`cell_kinematics_from_config`, which takes the raw dict).
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from planner.geometry import apply, invert, matrix_from_pose6

# Universal Robots' published DH parameters for the UR5e (mm, rad).
UR5E_D_MM = (162.5, 0.0, 0.0, 133.3, 99.7, 99.6)
UR5E_A_MM = (0.0, -425.0, -392.2, 0.0, 0.0, 0.0)
UR5E_ALPHA_RAD = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)
# UR5e data sheet: every joint +-360 deg.
UR5E_JOINT_LIMITS = (tuple([-2 * np.pi] * 6), tuple([2 * np.pi] * 6))


@dataclass(frozen=True)
class Arm:
    """A 6-axis UR-type arm: DH parameters (mm, rad) and joint limits (rad)."""

    d: tuple[float, ...] = UR5E_D_MM
    a: tuple[float, ...] = UR5E_A_MM
    alpha: tuple[float, ...] = UR5E_ALPHA_RAD
    q_min: tuple[float, ...] = UR5E_JOINT_LIMITS[0]
    q_max: tuple[float, ...] = UR5E_JOINT_LIMITS[1]

    def __post_init__(self) -> None:
        for name in ("d", "a", "alpha", "q_min", "q_max"):
            v = np.asarray(getattr(self, name), float)
            if v.shape != (6,) or not np.all(np.isfinite(v)):
                raise ValueError(f"arm.{name}: expected 6 finite numbers, got {getattr(self, name)}")
        if not np.all(np.asarray(self.q_max) > np.asarray(self.q_min)):
            raise ValueError("arm joint limits: q_max must exceed q_min for every joint")
        ok = (np.allclose(self.alpha, UR5E_ALPHA_RAD) and self.a[0] == 0 and self.a[3:] == (0.0, 0.0, 0.0)
              and self.d[1] == 0 and self.d[2] == 0)
        if not ok:
            raise ValueError("arm: the analytic inverse needs UR-type DH parameters "
                             "(alpha = [pi/2, 0, 0, pi/2, -pi/2, 0], a1 = a4 = a5 = a6 = 0, d2 = d3 = 0)")


def _dh(q: npt.ArrayLike, d: float, a: float, alpha: float) -> np.ndarray:
    """One DH link transform, q (...) -> (..., 4, 4)."""
    qa = np.asarray(q, float)
    ct, st = np.cos(qa), np.sin(qa)
    ca, sa = np.cos(alpha), np.sin(alpha)
    if qa.ndim == 0:                       # one joint angle (the inverse's loop): no fancy stores
        return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                         [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]], float)
    T = np.zeros(qa.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, d
    T[..., 3, 3] = 1.0
    return T


def forward(q: npt.ArrayLike, arm: Arm = Arm()) -> np.ndarray:
    """base_T_tool0 for joint angles q (..., 6) -> (..., 4, 4) mm."""
    qa = np.asarray(q, float)
    T = np.broadcast_to(np.eye(4), qa.shape[:-1] + (4, 4)).copy()
    for i in range(6):
        T = T @ _dh(qa[..., i], arm.d[i], arm.a[i], arm.alpha[i])
    return T


def _wrap(q: npt.ArrayLike) -> np.ndarray:
    w: np.ndarray = (np.asarray(q) + np.pi) % (2 * np.pi) - np.pi
    return w


def inverse(base_T_tool0: npt.ArrayLike, arm: Arm = Arm(), tol_mm: float = 1e-6) -> np.ndarray:
    """All analytic IK solutions of one flange pose: (4, 4) -> (n, 6), n <= 8, angles in (-pi, pi].

    Near-singular branches (wrist q5 = 0, boundary of the workspace) are solved
    where possible; every returned solution satisfies FK(q) = pose to ``tol_mm``.
    """
    T = np.asarray(base_T_tool0, float)
    d1, d4, d5, d6 = arm.d[0], arm.d[3], arm.d[4], arm.d[5]
    a2, a3 = arm.a[1], arm.a[2]
    p06 = T[:3, 3]
    p05 = p06 - d6 * T[:3, 2]
    r = np.hypot(p05[0], p05[1])
    sols: list[np.ndarray] = []
    if r < abs(d4) - 1e-12:
        return np.empty((0, 6))
    psi = np.arctan2(p05[1], p05[0])
    phi = np.arccos(np.clip(d4 / r, -1.0, 1.0)) if r > 0 else 0.0
    for q1 in (psi + phi + np.pi / 2, psi - phi + np.pi / 2):
        s1, c1 = np.sin(q1), np.cos(q1)
        c5 = (p06[0] * s1 - p06[1] * c1 - d4) / d6
        if abs(c5) > 1 + 1e-9:
            continue
        a5 = np.arccos(np.clip(c5, -1.0, 1.0))
        # joint-2 axis z1 = (s1, -c1, 0) expressed in the flange frame is (s5 c6, -s5 s6, c5)
        z1_6 = T[:3, :3].T @ np.array([s1, -c1, 0.0])
        T10_T = invert(_dh(q1, d1, 0.0, arm.alpha[0])) @ T          # q1's part, once for both q5
        for q5 in (a5, -a5):
            s5 = np.sin(q5)
            if abs(s5) < 1e-9:
                q6 = 0.0                           # wrist singular: q4 and q6 share one axis
            else:
                q6 = np.arctan2(-z1_6[1] / s5, z1_6[0] / s5)
            T45 = _dh(q5, d5, 0.0, arm.alpha[4])
            T56 = _dh(q6, d6, 0.0, arm.alpha[5])
            T14 = T10_T @ invert(T45 @ T56)
            x, y = T14[0, 3], T14[1, 3]
            c3 = (x * x + y * y - a2 * a2 - a3 * a3) / (2 * a2 * a3)
            if abs(c3) > 1 + 1e-9:
                continue
            a3c = np.arccos(np.clip(c3, -1.0, 1.0))
            for q3 in (a3c, -a3c):
                q2 = np.arctan2(y, x) - np.arctan2(a3 * np.sin(q3), a2 + a3 * np.cos(q3))
                q234 = np.arctan2(T14[1, 0], T14[0, 0])
                q4 = q234 - q2 - q3
                q = _wrap(np.array([q1, q2, q3, q4, q5, q6]))
                Tq = forward(q, arm)
                if (np.linalg.norm(Tq[:3, 3] - T[:3, 3]) < tol_mm
                        and np.max(np.abs(Tq[:3, :3] - T[:3, :3])) < 1e-6):
                    sols.append(q)
    if not sols:
        return np.empty((0, 6))
    return distinct_solutions(np.array(sols))


def distinct_solutions(S: np.ndarray) -> np.ndarray:
    """IK solutions S (m, 6) without duplicates (the branches a singular pose makes alike): a row
    is kept when it differs by more than 1e-9 rad in some joint (wrapped) from every row kept
    before it."""
    if len(S) < 2:
        return S
    D = np.max(np.abs(_wrap(S[:, None, :] - S[None, :, :])), axis=-1) > 1e-9
    if D[np.tril_indices(len(S), -1)].all():    # no pair alike (row i against an earlier j): all kept
        return S
    keep = [0]
    for i in range(1, len(S)):
        if np.all(np.max(np.abs(_wrap(S[i] - S[keep])), axis=1) > 1e-9):
            keep.append(i)
    out: np.ndarray = S[keep]
    return out


def within_limits(q: npt.ArrayLike, arm: Arm = Arm()) -> np.ndarray:
    """q (..., 6) -> (...) bool: every joint inside [q_min, q_max]."""
    qa = np.asarray(q, float)
    ok: np.ndarray = np.all((qa >= np.asarray(arm.q_min)) & (qa <= np.asarray(arm.q_max)), axis=-1)
    return ok


def solutions_within_limits(base_T_tool0: npt.ArrayLike, arm: Arm = Arm()) -> np.ndarray:
    """IK solutions (n, 6), each moved by multiples of 2 pi into the joint limits where possible
    (the copy nearest zero); solutions that cannot be brought inside are dropped."""
    out: list[list[float]] = []
    lo, hi = np.asarray(arm.q_min), np.asarray(arm.q_max)
    for q in inverse(base_T_tool0, arm):
        cand: list[float] = []
        for j in range(6):
            opts = [q[j] + 2 * np.pi * k for k in (-1, 0, 1) if lo[j] <= q[j] + 2 * np.pi * k <= hi[j]]
            if not opts:
                break
            cand.append(min(opts, key=abs))
        if len(cand) == 6:
            out.append(cand)
    return np.array(out, float).reshape(-1, 6)


# ------------------------------------------------------------------ the cell


@dataclass(frozen=True)
class Cell:
    """What planning needs from the cell config: arm, frames, home pose, camera body."""

    arm: Arm = field(default_factory=Arm)
    tcp_T_cam: np.ndarray = field(default_factory=lambda: np.eye(4))
    base_T_part: np.ndarray = field(default_factory=lambda: np.eye(4))
    home_base_T_tcp: np.ndarray = field(default_factory=lambda: np.eye(4))
    camera_body_mm: tuple[float, ...] = (60.0, 60.0, 120.0)
    clearance_mm: float = 10.0
    collision: Any = None       # planner.collision.CollisionSpec (the cell's collision: section) or None
    fiducials: Any = None       # planner.fiducial_view.FiducialLayout (the cell's fiducials: section) or None

    def base_T_tcp_from_cam_T_part(self, cam_T_part: npt.ArrayLike) -> np.ndarray:
        """The flange pose putting the camera at cam_T_part: (..., 4, 4) -> (..., 4, 4).
        base_T_tcp = base_T_part part_T_cam cam_T_tcp."""
        T: np.ndarray = self.base_T_part @ invert(cam_T_part) @ invert(self.tcp_T_cam)
        return T

    def cam_T_part_from_base_T_tcp(self, base_T_tcp: npt.ArrayLike) -> np.ndarray:
        """Inverse of :meth:`base_T_tcp_from_cam_T_part`."""
        T: np.ndarray = invert(invert(self.base_T_part) @ np.asarray(base_T_tcp, float) @ self.tcp_T_cam)
        return T


def cell_kinematics_from_config(home_pose: npt.ArrayLike, tcp_T_cam: npt.ArrayLike, base_T_part: npt.ArrayLike,
                                camera_body_mm: Iterable[float], ur5e_dh: dict[str, Any] | None = None,
                                joint_limits_rad: tuple[Iterable[float], Iterable[float]] | None = None,
                                clearance_mm: float = 10.0, collision: Any = None) -> Cell:
    """Build a :class:`Cell` from the cell config's plain values (drivers.cell_config.CellConfig
    fields): poses as (x, y, z mm, rx, ry, rz rotation vector); ``ur5e_dh`` the optional
    mapping {a_mm, d_mm, alpha_rad} of six numbers each (UR5e defaults otherwise, or the
    published table of ``collision.robot_model``); ``collision`` the cell's
    planner.collision.CollisionSpec or None."""
    model = getattr(collision, "robot_model", "ur5e").lower()
    if not ur5e_dh and model in UR_DH_MM and model != "ur5e":
        ur5e_dh = {**UR_DH_MM[model], "alpha_rad": UR5E_ALPHA_RAD}
    if ur5e_dh:
        arm = Arm(d=tuple(map(float, ur5e_dh["d_mm"])), a=tuple(map(float, ur5e_dh["a_mm"])),
                  alpha=tuple(map(float, ur5e_dh["alpha_rad"])))
    else:
        arm = Arm()
    if joint_limits_rad is not None:
        lo, hi = joint_limits_rad
        arm = Arm(arm.d, arm.a, arm.alpha, tuple(map(float, lo)), tuple(map(float, hi)))
    return Cell(arm=arm, tcp_T_cam=matrix_from_pose6(tcp_T_cam), base_T_part=matrix_from_pose6(base_T_part),
                home_base_T_tcp=matrix_from_pose6(home_pose), camera_body_mm=tuple(map(float, camera_body_mm)),
                clearance_mm=float(clearance_mm), collision=collision)


def reachable(cell: Cell, cam_T_part: npt.ArrayLike) -> tuple[bool, np.ndarray]:
    """Can the arm put the camera at cam_T_part (4, 4)? -> (ok, joint solutions (n, 6) within limits)."""
    sols = solutions_within_limits(cell.base_T_tcp_from_cam_T_part(np.asarray(cam_T_part, float)), cell.arm)
    return bool(len(sols)), sols


# ---------------------------------------------------------- camera-body clearance


def body_box_cam(camera_body_mm: Iterable[float]) -> tuple[np.ndarray, np.ndarray]:
    """The camera body as an axis-aligned box in the OpenCV camera frame: width x height x
    length (mm), centred on the optical axis, from the pinhole (z = 0) back to z = -length.
    Returns (lo (3,), hi (3,))."""
    w, h, length = map(float, camera_body_mm)
    return np.array([-w / 2, -h / 2, -length]), np.array([w / 2, h / 2, 0.0])


def box_distance(points: npt.ArrayLike, lo: npt.ArrayLike, hi: npt.ArrayLike) -> np.ndarray:
    """Signed distance of points (..., 3) to the box [lo, hi] (negative inside)."""
    p = np.asarray(points, float)
    c = (np.asarray(lo) + np.asarray(hi)) / 2
    e = (np.asarray(hi) - np.asarray(lo)) / 2
    q = np.abs(p - c) - e
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(np.max(q, axis=-1), 0.0)
    d: np.ndarray = outside + inside
    return d


def surface_samples(vertices: npt.ArrayLike, faces: npt.ArrayLike, spacing_mm: float = 5.0,
                    seed: int = 0) -> np.ndarray:
    """Points covering a triangle mesh (vertices, edge midpoints and area-weighted samples
    about ``spacing_mm`` apart); deterministic for a seed. -> (n, 3)."""
    V = np.asarray(vertices, float)
    F = np.asarray(faces, np.int64)
    tri = V[F]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    n = np.maximum(1, np.ceil(area / (spacing_mm ** 2 / 2)).astype(int))
    rng = np.random.default_rng(seed)
    idx = np.repeat(np.arange(len(F)), n)
    r1 = np.sqrt(rng.random(idx.size))
    r2 = rng.random(idx.size)
    t = tri[idx]
    pts = (1 - r1)[:, None] * t[:, 0] + (r1 * (1 - r2))[:, None] * t[:, 1] + (r1 * r2)[:, None] * t[:, 2]
    mids = (tri + np.roll(tri, -1, axis=1)) / 2
    return np.concatenate([V, mids.reshape(-1, 3), pts])


def body_clearance(cam_T_part: npt.ArrayLike, part_points: npt.ArrayLike,
                   camera_body_mm: Iterable[float]) -> np.ndarray:
    """Smallest distance (mm) from the camera body box to the part's surface points, for
    camera poses cam_T_part (N, 4, 4); part_points (n, 3) from :func:`surface_samples`.
    -> (N,). Points are a sampling, so the true clearance can be smaller by up to about
    half the sample spacing: keep the required clearance above that."""
    lo, hi = body_box_cam(camera_body_mm)
    P = apply(np.asarray(cam_T_part)[:, None, :, :], np.asarray(part_points)[None, :, :])
    d: np.ndarray = box_distance(P, lo, hi).min(axis=1)
    return d


class ClearanceChecker:
    """Fast camera-body clearance: part surface points in a KD-tree; per pose only the points
    within the body's bounding sphere plus the required clearance are measured exactly.

    clearance(cam_T_part (N, 4, 4), need_mm) -> (N,): the exact smallest distance from the
    body box to the points when it is below ``need_mm`` + the body's half diagonal, otherwise
    a lower bound that is >= ``need_mm`` (the nearest point's distance minus the half diagonal).
    """

    def __init__(self, part_points: npt.ArrayLike, camera_body_mm: Iterable[float]) -> None:
        from scipy.spatial import cKDTree
        self.points = np.asarray(part_points, float)
        self.tree = cKDTree(self.points)
        self.lo, self.hi = body_box_cam(camera_body_mm)
        self.centre_cam = (self.lo + self.hi) / 2
        self.radius = float(np.linalg.norm(self.hi - self.lo) / 2)

    def clearance(self, cam_T_part: npt.ArrayLike, need_mm: float) -> np.ndarray:
        T = np.asarray(cam_T_part, float).reshape(-1, 4, 4)
        part_T_cam = invert(T)
        centres = apply(part_T_cam, self.centre_cam)
        nearest, _ = self.tree.query(centres)
        out = nearest - self.radius
        close = np.flatnonzero(out < need_mm)
        r = self.radius + need_mm
        for i in close:
            idx = self.tree.query_ball_point(centres[i], r)
            if idx:
                P = apply(T[i], self.points[idx])
                out[i] = box_distance(P, self.lo, self.hi).min()
        clear: np.ndarray = out
        return clear


# ------------------------------------------------------- the other UR e-Series arms
# Universal Robots, "DH parameters for calculations of kinematics and dynamics" (the
# published table, mm and rad; alpha and the zero entries are those of UR5E_* above).
UR_DH_MM = {
    "ur3e": {"d_mm": (151.9, 0.0, 0.0, 131.05, 85.35, 92.1), "a_mm": (0.0, -243.65, -213.0, 0.0, 0.0, 0.0)},
    "ur5e": {"d_mm": UR5E_D_MM, "a_mm": UR5E_A_MM},
    "ur10e": {"d_mm": (180.7, 0.0, 0.0, 174.15, 119.85, 116.55), "a_mm": (0.0, -612.7, -571.55, 0.0, 0.0, 0.0)},
    "ur16e": {"d_mm": (180.7, 0.0, 0.0, 174.15, 119.85, 116.55), "a_mm": (0.0, -478.4, -360.0, 0.0, 0.0, 0.0)},
}


def ur_arm(model: str, joint_limits_rad: tuple[Iterable[float], Iterable[float]] | None = None) -> Arm:
    """The :class:`Arm` of a UR e-Series model by name (``UR_DH_MM``); KeyError for another."""
    dh = UR_DH_MM[model]
    lo, hi = joint_limits_rad if joint_limits_rad is not None else UR5E_JOINT_LIMITS
    return Arm(d=tuple(dh["d_mm"]), a=tuple(dh["a_mm"]), alpha=UR5E_ALPHA_RAD,
               q_min=tuple(map(float, lo)), q_max=tuple(map(float, hi)))
