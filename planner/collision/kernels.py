"""Compiled inner loops of the collision checks (numba, cached on disk like the error model's
kernel): the DH frames of a configuration and the Newton step of the path follower's
inverse kinematics. The NumPy forms they replace cost tens of microseconds per call in array
set-up; a move's check calls them thousands of times (benchmarks/motion_check.py).
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def dh_frames(q, d, a, ca, sa):  # pragma: no cover - compiled
    """F_0 .. F_6 (7, 4, 4) of joints q (6,): T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i), with
    ca, sa the cosines and sines of alpha."""
    out = np.zeros((7, 4, 4))
    for r in range(4):
        out[0, r, r] = 1.0
    A = np.zeros((4, 4))
    A[3, 3] = 1.0
    for i in range(6):
        ct, st = np.cos(q[i]), np.sin(q[i])
        A[0, 0], A[0, 1], A[0, 2], A[0, 3] = ct, -st * ca[i], st * sa[i], a[i] * ct
        A[1, 0], A[1, 1], A[1, 2], A[1, 3] = st, ct * ca[i], -ct * sa[i], a[i] * st
        A[2, 0], A[2, 1], A[2, 2], A[2, 3] = 0.0, sa[i], ca[i], d[i]
        for r in range(4):
            for c in range(4):
                s = 0.0
                for k in range(4):
                    s += out[i, r, k] * A[k, c]
                out[i + 1, r, c] = s
    return out


@njit(cache=True)
def newton_ik(T, q0, d, a, ca, sa, iters):  # pragma: no cover - compiled
    """Newton steps on the flange pose error from q0 (the geometric Jacobian of the DH frames)
    -> (q, converged): converged to 1e-5 mm and 1e-8 rad within ``iters`` steps."""
    q = q0.copy()
    J = np.zeros((6, 6))
    err = np.zeros(6)
    for _ in range(iters + 1):
        F = dh_frames(q, d, a, ca, sa)
        p = F[6, :3, 3]
        E = np.zeros((3, 3))              # T's rotation times F_6's transposed
        for r in range(3):
            for c in range(3):
                E[r, c] = T[r, 0] * F[6, c, 0] + T[r, 1] * F[6, c, 1] + T[r, 2] * F[6, c, 2]
        err[0], err[1], err[2] = T[0, 3] - p[0], T[1, 3] - p[1], T[2, 3] - p[2]
        err[3] = 0.5 * (E[2, 1] - E[1, 2])
        err[4] = 0.5 * (E[0, 2] - E[2, 0])
        err[5] = 0.5 * (E[1, 0] - E[0, 1])
        if (max(abs(err[0]), abs(err[1]), abs(err[2])) < 1e-5 and max(abs(err[3]), abs(err[4]), abs(err[5])) < 1e-8
                and E[0, 0] + E[1, 1] + E[2, 2] > 0):
            return q, True
        for j in range(6):
            z = F[j, :3, 2]
            r = p - F[j, :3, 3]
            J[0, j] = z[1] * r[2] - z[2] * r[1]
            J[1, j] = z[2] * r[0] - z[0] * r[2]
            J[2, j] = z[0] * r[1] - z[1] * r[0]
            J[3, j], J[4, j], J[5, j] = z[0], z[1], z[2]
        dq = _solve6(J, err)
        if not np.isfinite(dq[0]):
            return q, False
        q = q + dq
    return q, False


@njit(cache=True)
def _solve6(J, b):  # pragma: no cover - compiled
    """J x = b by Gaussian elimination with partial pivoting (J and b copied); NaNs when J is
    singular to working precision."""
    n = b.shape[0]
    M = np.empty((n, n + 1))
    M[:, :n] = J
    M[:, n] = b
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        if abs(M[p, c]) < 1e-12:
            return np.full(n, np.nan)
        if p != c:
            for k in range(n + 1):
                M[c, k], M[p, k] = M[p, k], M[c, k]
        for r in range(c + 1, n):
            f = M[r, c] / M[c, c]
            for k in range(c, n + 1):
                M[r, k] -= f * M[c, k]
    x = np.zeros(n)
    for c in range(n - 1, -1, -1):
        s = M[c, n]
        for k in range(c + 1, n):
            s -= M[c, k] * x[k]
        x[c] = s / M[c, c]
    return x
