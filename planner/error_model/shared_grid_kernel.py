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
