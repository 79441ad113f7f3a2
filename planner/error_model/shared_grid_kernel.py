"""Compiled core of the one-grid table (planner.error_model.shared_grid.shared_grid_table),
apart so that importing the error models does not import numba."""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def table_core(L, dL, R, beta, sb, t, tb, wb, rx, ry):
    """The one-grid tables before the translations' blur: for each pair s and displaced length
    L + R t_i, the sum over the direction nodes beta + sb tb_m (weights wb) of P(|hypot(n_x r_x,
    n_y r_y) - L| <= dL) with n = floor(q) + 1 with probability q - floor(q), else floor(q), for
    the axis lengths q (px) of that length and direction (compiled: 6x numpy's temporaries)."""
    S, T, M = L.shape[0], t.shape[0], tb.shape[0]
    out = np.zeros((S, T))
    for s in range(S):
        for m in range(M):
            a = beta[s] + sb[s] * tb[m]
            c, sn = abs(math.cos(a)), abs(math.sin(a))
            for i in range(T):
                ln = L[s] + R[s] * t[i]
                qx, qy = ln * c / rx, ln * sn / ry
                nx, ny = math.floor(qx), math.floor(qy)
                ax, ay = qx - nx, qy - ny
                acc = 0.0
                for ex in range(2):
                    wx = ax if ex else 1.0 - ax
                    for ey in range(2):
                        wy = ay if ey else 1.0 - ay
                        if abs(math.hypot((nx + ex) * rx, (ny + ey) * ry) - L[s]) <= dL[s]:
                            acc += wx * wy
                out[s, i] += wb[m] * acc
    return out


_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_INV_SQRT2PI = 1.0 / math.sqrt(2.0 * math.pi)


RAMP_BARE_Z = 8.5   # beyond this |y / sigma| the ramp is max(y, 0) to sigma x 2e-18


@njit(cache=True, inline="always")
def _ramp(y, sigma):
    """E[(y - X)_+] for X ~ N(0, sigma^2) (quantization.py _iterated_normal_cdf with n = 1); where
    |y| > RAMP_BARE_Z sigma, max(y, 0) (the rest, sigma (phi(z) - |z| Phi(-|z|)), is below
    sigma phi(z) / z^2 < 2e-18 sigma)."""
    if sigma <= 0.0 or abs(y) > RAMP_BARE_Z * sigma:
        return y if y > 0.0 else 0.0
    z = y / sigma
    return sigma * (z * 0.5 * math.erfc(-z * _INV_SQRT2) + _INV_SQRT2PI * math.exp(-0.5 * z * z))


@njit(cache=True)
def lattice_law_core(q, sf, L, dL, wmm, rx, ry, K):
    """shared_grid._lattice_law's sums for S pairs, compiled: at each node (i, j) (weight
    wmm[i, j]) and axis, the lattice points floor(q) - K .. floor(q) + K + 1 with the tent
    convolved with the translations' Gaussian (sd sf[s, axis], px):
    J(q - n + 1) - 2 J(q - n) + J(q - n - 1), J the ramp; the two axes independent given the
    node. The length error of every lattice point a pair's nodes reach is computed once per pair
    (the nodes share most of their lattice). q (S, n, m, 2) px, sf (S, 2) px, L and dL (S,) mm,
    pitch rx, ry mm -> (P, mean, mean square) of the length error (mm), each (S,)."""
    S, n, m = q.shape[0], q.shape[1], q.shape[2]
    O = 2 * K + 2
    P = np.zeros(S)
    M1 = np.zeros(S)
    M2 = np.zeros(S)
    tent = np.empty((2, O))
    J = np.empty(O + 2)
    first = np.empty(2, np.int64)
    for s in range(S):
        lo = np.full(2, 1 << 62, np.int64)
        hi = np.full(2, -(1 << 62), np.int64)
        for i in range(n):
            for j in range(m):
                for a in range(2):
                    b = int(math.floor(q[s, i, j, a]))
                    lo[a] = min(lo[a], b)
                    hi[a] = max(hi[a], b)
        nx, ny = hi[0] - lo[0] + O, hi[1] - lo[1] + O
        err = np.empty((nx, ny))              # lattice (lo - K + u, lo - K + v): length error, mm
        ins = np.empty((nx, ny))
        for u in range(nx):
            vx = (lo[0] - K + u) * rx
            for v in range(ny):
                vy = (lo[1] - K + v) * ry
                e = math.sqrt(vx * vx + vy * vy) - L[s]
                err[u, v] = e
                ins[u, v] = 1.0 if abs(e) <= dL[s] else 0.0
        p_s, m1_s, m2_s = 0.0, 0.0, 0.0
        for i in range(n):
            for j in range(m):
                w = wmm[i, j]
                if w == 0.0:
                    continue
                for a in range(2):
                    qa = q[s, i, j, a]
                    base = math.floor(qa)
                    first[a] = int(base) - lo[a]
                    sg = sf[s, a]
                    for t in range(O + 2):
                        J[t] = _ramp(qa - (base - K - 1 + t), sg)
                    for t in range(O):
                        tent[a, t] = J[t] - 2.0 * J[t + 1] + J[t + 2]
                for u in range(O):
                    tu = tent[0, u] * w
                    if tu == 0.0:
                        continue
                    ru = first[0] + u
                    for v in range(O):
                        jt = tu * tent[1, v]
                        rv = first[1] + v
                        e = err[ru, rv]
                        p_s += jt * ins[ru, rv]
                        m1_s += jt * e
                        m2_s += jt * e * e
        P[s], M1[s], M2[s] = p_s, m1_s, m2_s
    return P, M1, M2
