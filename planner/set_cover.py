"""The minimum set cover of coverage planning (planner.coverage, step 3): the fewest
candidate settings measuring every coverable entity, exactly by ``scipy.optimize.milp``
(HiGHS); among all covers of that size the one whose worst entity probability (each entity
taken from its best chosen setting) is highest, by a second MILP with the size fixed."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix, csr_matrix, vstack


@dataclass
class Cover:
    """Result of :func:`minimum_cover`.

    chosen: indices of the chosen candidates (ascending).
    assignment: (k,) for each entity the chosen candidate measuring it best (-1: none).
    worst_probability: min over covered entities of their assigned probability.
    uncovered: entities no candidate measures.
    optimal: the MILP solver proved optimality.
    """

    chosen: np.ndarray
    assignment: np.ndarray
    worst_probability: float
    uncovered: np.ndarray
    optimal: bool
    message: str = ""


def minimum_cover(covers, probability, time_limit_s: float = 30.0) -> Cover:
    """Fewest candidates covering every coverable entity; ties broken by the worst probability.

    covers (n, k) bool: candidate i measures entity j (constraints hold, P >= threshold).
    probability (n, k): P of entity j at candidate i (used for the tie-break).
    Entities no candidate covers are left out of the program and reported in
    ``uncovered``. Stage 1: min sum x_i s.t. sum_{i covers j} x_i >= 1, x binary.
    Stage 2: with sum x_i = n*, maximise t s.t. y_ij <= x_i, sum_i y_ij = 1 (y only
    where i covers j), t <= sum_i P_ij y_ij. (y may be fractional: the best
    fractional assignment puts all weight on the best chosen candidate.)
    """
    C = np.asarray(covers, bool)
    P = np.where(C, np.asarray(probability, float), 0.0)
    n, k = C.shape
    coverable = C.any(axis=0)
    uncovered = np.flatnonzero(~coverable)
    cols = np.flatnonzero(coverable)
    if cols.size == 0:
        return Cover(np.empty(0, int), np.full(k, -1), float("nan"), uncovered, True, "nothing to cover")
    A = csr_matrix(C[:, cols].T.astype(float))                     # (kc, n)
    opts = {"time_limit": time_limit_s}
    r1 = milp(np.ones(n), constraints=LinearConstraint(A, lb=1, ub=np.inf),
              integrality=np.ones(n), bounds=Bounds(0, 1), options=opts)
    if r1.x is None:
        raise RuntimeError(f"set-cover MILP failed: {r1.message}")
    n_star = int(round(r1.fun))
    optimal = r1.status == 0
    x1 = np.rint(r1.x).astype(bool)
    # stage 2: tie-break by the worst probability
    ii, jj = np.nonzero(C[:, cols])                               # candidate, entity (cols index)
    m = ii.size
    # variables: x (n), y (m), t (1)
    cost = np.zeros(n + m + 1)
    cost[-1] = -1.0
    rows: list[tuple[Any, float, float]] = []
    # sum x = n*
    rows.append((coo_matrix(np.r_[np.ones(n), np.zeros(m + 1)][None, :]), n_star, n_star))
    # y_e - x_i <= 0
    ye = coo_matrix((np.ones(m), (np.arange(m), n + np.arange(m))), shape=(m, n + m + 1))
    xe = coo_matrix((-np.ones(m), (np.arange(m), ii)), shape=(m, n + m + 1))
    rows.append(((ye + xe), -np.inf, 0.0))
    # sum_i y_ij = 1 per entity
    sy = coo_matrix((np.ones(m), (jj, n + np.arange(m))), shape=(cols.size, n + m + 1))
    rows.append((sy, 1.0, 1.0))
    # t - sum_i P_ij y_ij <= 0
    pe = coo_matrix((-P[ii, cols[jj]], (jj, n + np.arange(m))), shape=(cols.size, n + m + 1))
    te = coo_matrix((np.ones(cols.size), (np.arange(cols.size), np.full(cols.size, n + m))),
                    shape=(cols.size, n + m + 1))
    rows.append(((pe + te), -np.inf, 0.0))
    Amat = vstack([r[0] for r in rows]).tocsr()
    lb = np.concatenate([np.broadcast_to(r[1], r[0].shape[0]) for r in rows])
    ub = np.concatenate([np.broadcast_to(r[2], r[0].shape[0]) for r in rows])
    integ = np.r_[np.ones(n), np.zeros(m + 1)]
    r2 = milp(cost, constraints=LinearConstraint(Amat, lb, ub), integrality=integ,
              bounds=Bounds(np.r_[np.zeros(n + m), 0.0], np.r_[np.ones(n + m), 1.0]), options=opts)
    if r2.x is not None:
        x = np.rint(r2.x[:n]).astype(bool)
        optimal = optimal and r2.status == 0
        msg = f"{n_star} settings; tie-break {'optimal' if r2.status == 0 else r2.message}"
    else:
        x = x1
        msg = f"{n_star} settings; tie-break MILP failed ({r2.message}), first cover kept"
    chosen = np.flatnonzero(x)
    assignment = np.full(k, -1)
    Pc = np.where(C[chosen], P[chosen], -np.inf)
    for j in cols:
        assignment[j] = chosen[int(np.argmax(Pc[:, j]))]
    worst = float(min(P[assignment[j], j] for j in cols))
    return Cover(chosen, assignment, worst, uncovered, optimal, msg)


def brute_force_cover(covers, probability):
    """Reference for tests: the same answer as :func:`minimum_cover` by enumeration
    (small n only). -> (size, best worst-probability)."""
    from itertools import combinations
    C = np.asarray(covers, bool)
    P = np.where(C, np.asarray(probability, float), 0.0)
    cols = np.flatnonzero(C.any(axis=0))
    n = C.shape[0]
    if cols.size == 0:
        return 0, float("nan")
    for size in range(1, n + 1):
        best = None
        for comb in combinations(range(n), size):
            sub = C[list(comb)][:, cols]
            if sub.any(axis=0).all():
                worst = float(np.min(np.max(np.where(sub, P[list(comb)][:, cols], -np.inf), axis=0)))
                best = worst if best is None else max(best, worst)
        if best is not None:
            return size, best
    return 0, float("nan")
