"""Order of the chosen settings (planner.coverage, step 4): a closed tour from and back to the
home pose, nearest neighbour then 2-opt, on a travel-cost matrix; the joint-space cost and
the IK solutions the tour starts from."""
from __future__ import annotations

import numpy as np


def tour(cost, start: int = 0) -> np.ndarray:
    """Closed tour over all nodes of a symmetric cost matrix (n, n), from and back to ``start``:
    nearest neighbour, then 2-opt until no improving exchange. -> order (n,) starting at start."""
    D = np.asarray(cost, float)
    n = D.shape[0]
    if n <= 2:
        return np.r_[start, [i for i in range(n) if i != start]].astype(int)
    path = [start]
    left = set(range(n)) - {start}
    while left:
        last = path[-1]
        nxt = min(left, key=lambda j: (D[last, j], j))
        path.append(nxt)
        left.remove(nxt)
    order = np.array(path)
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            for j in range(i + 1, n):
                a, b = order[i - 1], order[i]
                c, d = order[j], order[(j + 1) % n]
                if D[a, c] + D[b, d] < D[a, b] + D[c, d] - 1e-12:
                    order[i:j + 1] = order[i:j + 1][::-1].copy()
                    improved = True
    return order


def tour_length(cost, order) -> float:
    D = np.asarray(cost, float)
    o = np.asarray(order)
    return float(sum(D[o[i], o[(i + 1) % len(o)]] for i in range(len(o))))


def joint_travel_cost(Q) -> np.ndarray:
    """Travel cost between joint configurations (n, 6): the largest joint move (rad), which
    sets a joint move's duration at equal joint speeds. -> (n, n)."""
    Q = np.asarray(Q, float)
    return np.max(np.abs(Q[:, None, :] - Q[None, :, :]), axis=-1)



def home_joints(cell):
    """The home pose's IK solution with the smallest total joint angle, or None."""
    from planner import kinematics
    hs = kinematics.solutions_within_limits(cell.home_base_T_tcp, cell.arm)
    return hs[np.argmin(np.abs(hs).sum(axis=1))] if len(hs) else None


def nearest_joints(sols, ref):
    """The IK solution (row of ``sols``) with the smallest largest joint move from ``ref``."""
    return sols[np.argmin(np.max(np.abs(sols - ref), axis=1))]
