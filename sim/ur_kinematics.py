"""Kinematic model of a UR e-Series arm for the simulated robots (metres, radians).

Forward kinematics from the standard Denavit-Hartenberg parameters UR publishes
for its arms (T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)); inverse kinematics in
closed form (up to eight solutions, fixed work, no iteration), choosing the
solution within the joint limits (+-2 pi) nearest a seed configuration, as a
controller's IK with a qnear does.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.pose_error import matrix_from_rotvec, rotvec_from_matrix


@dataclass(frozen=True)
class DH:
    d: tuple[float, ...]
    a: tuple[float, ...]
    alpha: tuple[float, ...]
    reach_m: float


# Universal Robots' published DH parameters (UR website, "DH parameters for calculations
# of kinematics and dynamics"); reach from the data sheets.
UR_MODELS: dict[str, DH] = {
    "UR3e": DH((0.15185, 0, 0, 0.13105, 0.08535, 0.0921), (0, -0.24355, -0.2132, 0, 0, 0),
               (np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0), 0.500),
    "UR5e": DH((0.1625, 0, 0, 0.1333, 0.0997, 0.0996), (0, -0.425, -0.3922, 0, 0, 0),
               (np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0), 0.850),
    "UR10e": DH((0.1807, 0, 0, 0.17415, 0.11985, 0.11655), (0, -0.6127, -0.57155, 0, 0, 0),
                (np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0), 1.300),
}

# A comfortable "home" configuration (tool pointing down, elbow up).
HOME_Q = np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])


def forward(q: np.ndarray, model: str = "UR5e") -> np.ndarray:
    """Flange pose base_T_tool0 (4, 4, metres) for joint angles q (6,) rad."""
    p = UR_MODELS[model]
    t = np.eye(4)
    for qi, d, a, al in zip(np.asarray(q, float), p.d, p.a, p.alpha):
        ct, st, ca, sa = np.cos(qi), np.sin(qi), np.cos(al), np.sin(al)
        t = t @ np.array([[ct, -st * ca, st * sa, a * ct],
                          [st, ct * ca, -ct * sa, a * st],
                          [0.0, sa, ca, d],
                          [0.0, 0.0, 0.0, 1.0]])
    return t


def pose_vector(t: np.ndarray) -> np.ndarray:
    """(4, 4) metres -> UR pose (x, y, z, rx, ry, rz): metres and rotation vector."""
    return np.r_[t[:3, 3], rotvec_from_matrix(t[:3, :3])]


def matrix_from_pose_vector(p) -> np.ndarray:
    """UR pose (x, y, z, rx, ry, rz) -> 4x4; translation in the units given (m or mm)."""
    p = np.asarray(p, float)
    t = np.eye(4)
    t[:3, :3] = matrix_from_rotvec(p[3:])
    t[:3, 3] = p[:3]
    return t


JOINT_LIMIT_RAD = 2.0 * np.pi      # every joint of a UR e-Series arm: +-360 deg (data sheets)


def _link(q: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = np.cos(q), np.sin(q), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct],
                     [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def _rigid_inverse(t: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = t[:3, :3].T
    out[:3, 3] = -t[:3, :3].T @ t[:3, 3]
    return out


def _pose_residual(t_goal: np.ndarray, t: np.ndarray) -> np.ndarray:
    dp = t_goal[:3, 3] - t[:3, 3]
    dr = rotvec_from_matrix(t_goal[:3, :3] @ t[:3, :3].T)
    return np.r_[dp, dr]


def inverse_all(t_goal: np.ndarray, model: str = "UR5e", q6_singular: float = 0.0,
                tol: float = 1e-9) -> np.ndarray:
    """Every joint solution (n, 6), n <= 8, angles in (-pi, pi], of base_T_tool0 = t_goal (m).

    Closed form for the UR geometry (joints 2, 3, 4 parallel; DH alpha = [pi/2, 0, 0,
    pi/2, -pi/2, 0], derived from the DH product of ``forward``): the origin of frame 5,
    p5 = p - d6 z6, lies at height d4 along the joint-2 axis z1 = (sin q1, -cos q1, 0),
    which gives q1 (two branches); z6 . z1 = cos q5 gives q5 (two); the tool axes seen
    along z1, x6 . z1 = sin q5 cos q6 and y6 . z1 = -sin q5 sin q6, give q6; the planar
    2R problem of frame 4 in frame 1 gives q3 (two), q2, and q2 + q3 + q4. At the wrist
    singularity (sin q5 = 0) q4 and q6 turn about one axis: q6 is ``q6_singular``.
    Fixed work (no iteration); every solution returned reproduces t_goal through
    ``forward`` to ``tol`` (m and rad)."""
    p = UR_MODELS[model]
    d1, d4, d5, d6 = p.d[0], p.d[3], p.d[4], p.d[5]
    a2, a3 = p.a[1], p.a[2]
    t = np.asarray(t_goal, float)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        return np.empty((0, 6))
    z6 = t[:3, 2]
    p5 = t[:3, 3] - d6 * z6
    rho = float(np.hypot(p5[0], p5[1]))
    if rho < abs(d4) or rho == 0.0:
        return np.empty((0, 6))
    psi = float(np.arctan2(p5[1], p5[0]))
    b = float(np.arcsin(np.clip(d4 / rho, -1.0, 1.0)))
    sols = []
    for q1 in (psi + b, psi + np.pi - b):                 # rho sin(q1 - psi) = d4
        z1 = np.array([np.sin(q1), -np.cos(q1), 0.0])
        c5 = float(z6 @ z1)
        if abs(c5) > 1.0 + 1e-12:
            continue
        a5 = float(np.arccos(np.clip(c5, -1.0, 1.0)))
        for q5 in (a5, -a5):
            s5 = np.sin(q5)
            if abs(s5) < 1e-12:
                q6 = q6_singular
            else:
                q6 = float(np.arctan2(-(t[:3, 1] @ z1) / s5, (t[:3, 0] @ z1) / s5))
            t14 = (_rigid_inverse(_link(q1, d1, 0.0, p.alpha[0])) @ t
                   @ _rigid_inverse(_link(q5, d5, 0.0, p.alpha[4]) @ _link(q6, d6, 0.0, p.alpha[5])))
            x, y = t14[0, 3], t14[1, 3]
            c3 = (x * x + y * y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
            if abs(c3) > 1.0 + 1e-12:
                continue
            a3c = float(np.arccos(np.clip(c3, -1.0, 1.0)))
            for q3 in (a3c, -a3c):
                q2 = np.arctan2(y, x) - np.arctan2(a3 * np.sin(q3), a2 + a3 * np.cos(q3))
                q4 = np.arctan2(t14[1, 0], t14[0, 0]) - q2 - q3
                q = (np.array([q1, q2, q3, q4, q5, q6]) + np.pi) % (2 * np.pi) - np.pi
                q[q == -np.pi] = np.pi
                r = _pose_residual(t, forward(q, model))
                if np.max(np.abs(r)) <= tol:
                    sols.append(q)
    out: list[np.ndarray] = []
    for q in sols:                                         # singular branches coincide
        if all(np.max(np.abs((q - o + np.pi) % (2 * np.pi) - np.pi)) > 1e-9 for o in out):
            out.append(q)
    return np.array(out).reshape(-1, 6)


def nearest_in_limits(q: np.ndarray, q_ref: np.ndarray, limit: float = JOINT_LIMIT_RAD) -> np.ndarray | None:
    """q moved joint by joint by multiples of 2 pi to the value nearest q_ref inside
    [-limit, limit]; None when a joint has no such value."""
    out = np.empty(6)
    for j in range(6):
        k0 = np.round((q_ref[j] - q[j]) / (2 * np.pi))
        opts = [q[j] + 2 * np.pi * k for k in (k0 - 1, k0, k0 + 1)
                if -limit <= q[j] + 2 * np.pi * k <= limit]
        if not opts:
            return None
        out[j] = min(opts, key=lambda v: abs(v - q_ref[j]))
    return out


def inverse(t_goal: np.ndarray, q_seed: np.ndarray, model: str = "UR5e",
            limit: float = JOINT_LIMIT_RAD) -> np.ndarray | None:
    """Joint angles reaching base_T_tool0 = t_goal (metres), nearest q_seed; None if unreachable.

    The closed-form solutions (``inverse_all``), each joint within +-``limit`` and as
    near q_seed as a turn of 2 pi allows; of those the one with the smallest largest
    joint move from q_seed (a controller's IK with a qnear). Bounded time: no iteration,
    at most eight branches."""
    q_seed = np.asarray(q_seed, float)
    best: np.ndarray | None = None
    best_cost = (np.inf, np.inf)
    for q in inverse_all(t_goal, model, q6_singular=float(q_seed[5])):
        q = nearest_in_limits(q, q_seed, limit)
        if q is None:
            continue
        move = np.abs(q - q_seed)
        cost = (float(move.max()), float(move.sum()))
        if best is None or cost < best_cost:
            best, best_cost = q, cost
    return best
