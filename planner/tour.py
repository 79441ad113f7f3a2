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


EXHAUSTIVE_NODES = 7      # order_avoiding enumerates every order up to this many settings


def cycle_edges(order) -> list:
    """The moves (directed node pairs) a tour from node ``order[0]`` (home) makes for the
    sequencer: home -> first, each setting to the next, and the last to the first (every later
    part's first move)."""
    o = [int(v) for v in order]
    out = list(zip(o[:-1], o[1:]))
    if len(o) > 2:
        out.append((o[-1], o[1]))
    return out


def order_avoiding(cost, forbidden, tried=()) -> np.ndarray | None:
    """The cheapest closed tour from node 0 (home) whose :func:`cycle_edges` avoid every
    directed pair in ``forbidden`` and that is not in ``tried`` (tuples of the nodes after 0)
    -> order (n,) starting at 0, or None. Every order is enumerated up to EXHAUSTIVE_NODES
    settings (ties: the first in lexicographic order); beyond, :func:`tour` on the cost with
    the forbidden pairs (both ways) made 1e6 dearer, None if that tour still makes one."""
    from itertools import permutations

    D = np.asarray(cost, float)
    n = D.shape[0]
    bad, seen = set(forbidden), {tuple(t) for t in tried}
    if n - 1 <= EXHAUSTIVE_NODES:
        best: tuple | None = None
        for perm in permutations(range(1, n)):
            o = (0, *perm)
            if perm in seen or any(e in bad for e in cycle_edges(o)):
                continue
            c = tour_length(D, o)
            if best is None or c < best[0] - 1e-12:
                best = (c, o)
        return None if best is None else np.array(best[1])
    Dp = D.copy()
    for a, b in bad:
        Dp[a, b] = Dp[b, a] = D[a, b] + 1e6
    o2 = tour(Dp, 0)
    if tuple(int(v) for v in o2[1:]) in seen or any(e in bad for e in cycle_edges(o2)):
        return None
    return o2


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
