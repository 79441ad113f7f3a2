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
    the axis lengths q (px) of that length and direction.

    Compiled, and the lattice test done once per lattice cell: along a direction node the eps
    points walk through a few pixel cells only (2 R is a few pixels), and the four corners'
    inside-the-tolerance flags stay the same within a cell, so they are computed where floor(q)
    changes, not at every point. And a corner's length is within h = hypot(r_x, r_y) of the
    displaced length whatever the direction (triangle inequality: each axis is off by less than
    a pixel), so where |R t_i| + h < dL all four corners are inside at every direction node (the
    table is the weights' sum, 1) and where |R t_i| - h > dL none is (0): only the points in
    the two bands ||R t_i| - dL| <= h walk the direction nodes. The same sums as the per-point
    form to rounding (tests/unit/test_shared_grid_kernel.py holds it)."""
    S, T, M = L.shape[0], t.shape[0], tb.shape[0]
    out = np.zeros((S, T))
    h = math.hypot(rx, ry)
    wsum = 0.0
    for m in range(M):
        wsum += wb[m]
    band = np.empty(T, np.int64)
    for s in range(S):
        Ls, dLs = L[s], dL[s]
        slack = h * (1.0 + 1e-9) + 1e-12 * (Ls + dLs + R[s])     # rounding of the lengths
        lo2, hi2 = max(Ls - dLs, 0.0) ** 2, (Ls + dLs) ** 2     # |length - L| <= dL, squared
        nb = 0
        for i in range(T):
            e = abs(R[s] * t[i])
            if e + slack < dLs:
                out[s, i] = wsum
            elif e - slack <= dLs:
                band[nb] = i
                nb += 1
        if nb == 0:
            continue
        for m in range(M):
            a = beta[s] + sb[s] * tb[m]
            kx, ky = abs(math.cos(a)) / rx, abs(math.sin(a)) / ry
            cx, cy = -(1 << 62), -(1 << 62)
            i00 = i01 = i10 = i11 = False
            wm = wb[m]
            for k in range(nb):
                i = band[k]
                ln = Ls + R[s] * t[i]
                qx, qy = ln * kx, ln * ky
                fx, fy = math.floor(qx), math.floor(qy)
                ax, ay = qx - fx, qy - fy
                nx, ny = int(fx), int(fy)
                if nx != cx or ny != cy:
                    cx, cy = nx, ny
                    x0, x1 = (fx * rx) ** 2, ((fx + 1.0) * rx) ** 2
                    y0, y1 = (fy * ry) ** 2, ((fy + 1.0) * ry) ** 2
                    i00 = lo2 <= x0 + y0 <= hi2
                    i01 = lo2 <= x0 + y1 <= hi2
                    i10 = lo2 <= x1 + y0 <= hi2
                    i11 = lo2 <= x1 + y1 <= hi2
                if not (i00 or i01 or i10 or i11):
                    continue
                acc = 0.0
                if i00:
                    acc += (1.0 - ax) * (1.0 - ay)
                if i01:
                    acc += (1.0 - ax) * ay
                if i10:
                    acc += ax * (1.0 - ay)
                if i11:
                    acc += ax * ay
                out[s, i] += wm * acc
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
