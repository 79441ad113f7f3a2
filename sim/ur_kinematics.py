"""Kinematic model of a UR e-Series arm for the simulated robots (metres, radians).

Forward kinematics from the standard Denavit-Hartenberg parameters UR publishes
for its arms (T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)); inverse kinematics by
damped least squares from a seed configuration (the arm moves to the solution
nearest where it is, as a controller's IK with a qnear does).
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


def _pose_residual(t_goal: np.ndarray, t: np.ndarray) -> np.ndarray:
    dp = t_goal[:3, 3] - t[:3, 3]
    dr = rotvec_from_matrix(t_goal[:3, :3] @ t[:3, :3].T)
    return np.r_[dp, dr]


def inverse(t_goal: np.ndarray, q_seed: np.ndarray, model: str = "UR5e",
            tol: float = 1e-10, max_iter: int = 200) -> np.ndarray | None:
    """Joint angles reaching base_T_tool0 = t_goal (metres), nearest q_seed; None if unreachable.

    Damped least squares from ``q_seed``; when that does not converge (it is local), from
    each of the standard arm configurations (shoulder left/right, elbow up/down, wrist
    flipped or not) in turn, keeping the solution nearest the seed."""
    q = _inverse_from(t_goal, q_seed, model, tol, max_iter)
    if q is not None:
        return q
    best = None
    for seed in _CONFIG_SEEDS:
        q = _inverse_from(t_goal, seed, model, tol, max_iter)
        if q is not None:
            q = np.asarray(q_seed, float) + (q - np.asarray(q_seed, float) + np.pi) % (2 * np.pi) - np.pi
            if best is None or np.abs(q - q_seed).sum() < np.abs(best - q_seed).sum():
                best = q
    return best


_CONFIG_SEEDS = [np.array([s, sh, el, w1, w2, 0.0])
                 for s in (0.0, np.pi / 2, -np.pi / 2, np.pi)
                 for sh, el in ((-1.5708, 1.5708), (-0.5, -1.5708))
                 for w1, w2 in ((-1.5708, -1.5708), (-1.5708, 1.5708))]


def _inverse_from(t_goal, q_seed, model, tol, max_iter):
    q = np.array(q_seed, dtype=float)
    lam = 1e-3
    eps = 1e-7
    err = _pose_residual(t_goal, forward(q, model))
    for _ in range(max_iter):
        if float(err @ err) < tol ** 2:
            return q
        jac = np.empty((6, 6))
        for i in range(6):
            dq = q.copy()
            dq[i] += eps
            jac[:, i] = (_pose_residual(forward(dq, model), forward(q, model))) / eps
        step = np.linalg.solve(jac.T @ jac + lam * np.eye(6), jac.T @ err)
        q_new = q + step
        err_new = _pose_residual(t_goal, forward(q_new, model))
        if err_new @ err_new < err @ err:
            q, err, lam = q_new, err_new, max(lam / 3.0, 1e-9)
        else:
            lam *= 10.0
            if lam > 1e6:
                break
    return q if float(err @ err) < 1e-12 else None
