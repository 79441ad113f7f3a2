"""The inverse kinematics of planner/kinematics.py for many flange poses at once.

:func:`reachable_batch` gives, for N flange poses, what :func:`planner.kinematics.reachable`
gives for one: the IK solutions within the joint limits. It is the same closed form with the
same floating-point operations in the same order, evaluated as arrays over the poses and the
8 branches instead of one pose and one branch at a time in Python: the solutions are
bit-identical to the per-pose functions (tests/unit/test_kinematics_batch.py checks it on
random, wrist-singular and out-of-reach poses), only the interpreter's per-pose overhead
(about 0.3 ms a pose, thousands of candidate poses a plan) is gone.

Why the same bits: every step is either elementwise (numpy's ufuncs give an element the
same result in an array as alone), a 4 x 4 product (np.matmul calls the same BLAS routine for
each matrix of a stack as for one matrix: gemm, and gemv for the matrix-vector products), a
rigid inverse (common.transforms.invert, on a stack), or a vector norm (a dot product, as
np.linalg.norm takes it for one vector).
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

from planner.geometry import invert
from planner.kinematics import Arm, _dh, _wrap, distinct_solutions

_TWO_PI_K = 2 * np.pi * np.array([-1.0, 0.0, 1.0])     # the 2 pi k moves of solutions_within_limits


def _branches(T: np.ndarray, arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    """The 8 closed-form branches of :func:`planner.kinematics.inverse` for flange poses T
    (n, 4, 4): -> (q (n, 8, 6) wrapped, exists (n, 8) bool), branch order (q1, q5, q3) as there."""
    d1, d4, d5, d6 = arm.d[0], arm.d[3], arm.d[4], arm.d[5]
    a2, a3 = arm.a[1], arm.a[2]
    n = T.shape[0]
    p06 = T[:, :3, 3]
    p05 = p06 - d6 * T[:, :3, 2]
    r = np.hypot(p05[:, 0], p05[:, 1])
    live = ~(r < abs(d4) - 1e-12)
    psi = np.arctan2(p05[:, 1], p05[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(r > 0, np.arccos(np.clip(d4 / r, -1.0, 1.0)), 0.0)
    q1 = np.stack([psi + phi + np.pi / 2, psi - phi + np.pi / 2], axis=1)           # (n, 2)
    s1, c1 = np.sin(q1), np.cos(q1)
    c5 = (p06[:, None, 0] * s1 - p06[:, None, 1] * c1 - d4) / d6
    ok1 = live[:, None] & ~(np.abs(c5) > 1 + 1e-9)
    a5 = np.arccos(np.clip(c5, -1.0, 1.0))
    z1 = np.stack([s1, -c1, np.zeros_like(s1)], axis=-1)                               # (n, 2, 3)
    Rt = np.swapaxes(T[:, None, :3, :3], -1, -2)
    z1_6 = np.matmul(Rt, z1[..., None])[..., 0]                                        # gemv, as R.T @ v
    T10_T = np.matmul(invert(_dh(q1, d1, 0.0, arm.alpha[0])), T[:, None])            # (n, 2, 4, 4)
    q5 = np.stack([a5, -a5], axis=2)                                                   # (n, 2, 2)
    s5 = np.sin(q5)
    with np.errstate(divide="ignore", invalid="ignore"):
        q6 = np.where(np.abs(s5) < 1e-9, 0.0,
                      np.arctan2(-z1_6[:, :, None, 1] / s5, z1_6[:, :, None, 0] / s5))
    T46 = np.matmul(_dh(q5, d5, 0.0, arm.alpha[4]), _dh(q6, d6, 0.0, arm.alpha[5]))
    T14 = np.matmul(T10_T[:, :, None], invert(T46))                                    # (n, 2, 2, 4, 4)
    x, y = T14[..., 0, 3], T14[..., 1, 3]
    c3 = (x * x + y * y - a2 * a2 - a3 * a3) / (2 * a2 * a3)
    ok3 = ok1[:, :, None] & ~(np.abs(c3) > 1 + 1e-9)
    a3c = np.arccos(np.clip(c3, -1.0, 1.0))
    q3 = np.stack([a3c, -a3c], axis=3)                                                 # (n, 2, 2, 2)
    q2 = np.arctan2(y, x)[..., None] - np.arctan2(a3 * np.sin(q3), a2 + a3 * np.cos(q3))
    q234 = np.arctan2(T14[..., 1, 0], T14[..., 0, 0])[..., None]
    q4 = q234 - q2 - q3
    shape = (n, 2, 2, 2)
    q = np.stack([np.broadcast_to(q1[:, :, None, None], shape), q2, q3, q4,
                  np.broadcast_to(q5[..., None], shape), np.broadcast_to(q6[..., None], shape)], axis=-1)
    exists = np.broadcast_to(ok3[..., None], shape)
    return _wrap(q).reshape(n, 8, 6), exists.reshape(n, 8)


def _forward_ok(q: np.ndarray, T: np.ndarray, arm: Arm, tol_mm: float) -> np.ndarray:
    """inverse()'s check FK(q) = T for q (m, 6) against T (m, 4, 4): -> (m,) bool."""
    Tq = np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4)).copy()
    for i in range(6):
        Tq = Tq @ _dh(q[:, i], arm.d[i], arm.a[i], arm.alpha[i])
    dp = np.ascontiguousarray(Tq[:, :3, 3] - T[:, :3, 3])
    dist = np.sqrt(np.matmul(dp[:, None, :], dp[:, :, None])[:, 0, 0])              # x.dot(x), as norm
    rot = np.max(np.abs(Tq[:, :3, :3] - T[:, :3, :3]), axis=(1, 2))
    ok: np.ndarray = (dist < tol_mm) & (rot < 1e-6)
    return ok


def inverse_batch(base_T_tool0: npt.ArrayLike, arm: Arm = Arm(), tol_mm: float = 1e-6) -> list[np.ndarray]:
    """:func:`planner.kinematics.inverse` of each of N flange poses (N, 4, 4): -> N arrays (n_i, 6)."""
    T = np.ascontiguousarray(np.asarray(base_T_tool0, float).reshape(-1, 4, 4))
    q, exists = _branches(T, arm)
    ok = np.zeros(exists.shape, bool)
    idx = np.flatnonzero(exists.ravel())
    if idx.size:
        ok.ravel()[idx] = _forward_ok(q.reshape(-1, 6)[idx], T[idx // 8], arm, tol_mm)
    return [distinct_solutions(q[i][ok[i]]) if ok[i].any() else np.empty((0, 6)) for i in range(T.shape[0])]


def solutions_within_limits_batch(base_T_tool0: npt.ArrayLike, arm: Arm = Arm()) -> list[np.ndarray]:
    """:func:`planner.kinematics.solutions_within_limits` of each of N flange poses: the IK
    solutions moved by multiples of 2 pi into the limits (the copy nearest zero, the first of
    k = -1, 0, 1 on a tie), those that cannot be brought inside dropped. -> N arrays (n_i, 6)."""
    sols = inverse_batch(base_T_tool0, arm)
    counts = [len(s) for s in sols]
    if not sum(counts):
        return [np.empty((0, 6)) for _ in sols]
    S = np.concatenate(sols)
    lo, hi = np.asarray(arm.q_min), np.asarray(arm.q_max)
    cand = S[:, :, None] + _TWO_PI_K                                                   # (m, 6, 3)
    inside = (lo[None, :, None] <= cand) & (cand <= hi[None, :, None])
    pick = np.argmin(np.where(inside, np.abs(cand), np.inf), axis=-1)
    moved = np.take_along_axis(cand, pick[..., None], axis=-1)[..., 0]
    keep = np.all(np.any(inside, axis=-1), axis=-1)
    out, start = [], 0
    for c in counts:
        k = keep[start:start + c]
        out.append(np.array(moved[start:start + c][k], float).reshape(-1, 6))
        start += c
    return out
