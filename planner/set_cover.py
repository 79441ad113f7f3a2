"""The minimum set cover of coverage planning (planner.coverage, step 3), exactly by
``scipy.optimize.milp`` (HiGHS), lexicographically: (1) the fewest candidate settings measuring
every coverable entity; (2) among all covers of that size the one whose worst entity
probability (each entity taken from its best chosen setting) is highest; (3) with an
objective cost per candidate and entity (``cost``, lower is better: the planner passes the
entity's MSE for ``objective: total_mse`` and -P otherwise), among the covers of that size
and worst probability the one whose entities' summed cost is lowest, each entity taken from
the chosen setting that is cheapest for it at or above that worst probability.

Dominated candidates are dropped before the programs (:func:`undominated`): one that measures
a subset of another's entities, at no higher probability and no lower cost for any of them,
can be swapped for it in any cover without making a stage worse, so the optima are the same;
the programs shrink from thousands of candidates (most measure nothing) to a few dozen."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix, csr_matrix, vstack

P_TIE = 1e-12        # probabilities this close to the stage-2 worst count as equal to it (stage 3)


@dataclass
class Cover:
    """Result of :func:`minimum_cover`.

    chosen: indices of the chosen candidates (ascending).
    assignment: (k,) for each entity the chosen candidate measuring it (-1: none): the best
    probability; with a cost, the cheapest at or above the worst probability.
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
    record: dict | None = None     # how it was chosen, for the plan (planner/fiducial_assess.py cover_record)


def minimum_cover(covers, probability, cost=None, time_limit_s: float = 30.0, exclude=(),
                  floor=None) -> Cover:
    """Fewest candidates covering every coverable entity; ties broken by the worst probability,
    then (with ``cost``) by the summed cost.

    floor: None, or a function of the stage-2 worst probability t* giving the P at or above
    which stage 3 may assign an entity (default t* itself): stage 3 then takes the least summed
    cost among the covers of the fewest settings whose worst probability is at least
    floor(t*), giving up some of the worst P for the cost (the image-referenced cover:
    planner/fiducial_assess.py pose_cost, pose_floor).

    exclude: covers (sequences of candidate indices) not to be chosen again, each cut off
    exactly in every stage (:func:`_cuts`; planner/collision/choice.py: covers whose moves the
    arm cannot make). Their members may not dominate another candidate (:func:`undominated`
    ``protect``), so the optima are those over all covers but the excluded ones.

    covers (n, k) bool: candidate i measures entity j (constraints hold, P >= threshold).
    probability (n, k): P of entity j at candidate i (stage 2). cost (n, k) or None: the
    objective's cost of entity j at candidate i, lower better (stage 3).
    Entities no candidate covers are left out of the program and reported in
    ``uncovered``. Stage 1: min sum x_i s.t. sum_{i covers j} x_i >= 1, x binary.
    Stage 2: with sum x_i = n*, maximise t s.t. y_ij <= x_i, sum_i y_ij = 1 (y only
    where i covers j), t <= sum_i P_ij y_ij. (y may be fractional: the best
    fractional assignment puts all weight on the best chosen candidate.) Stage 3: with
    sum x_i = n*, minimise sum c_ij y_ij s.t. y_ij <= x_i, sum_i y_ij = 1, y only where i
    covers j with P_ij >= t* (the stage-2 worst probability).
    """
    C = np.asarray(covers, bool)
    P = np.where(C, np.asarray(probability, float), 0.0)
    c = None if cost is None else np.where(C, np.asarray(cost, float), 0.0)
    n, k = C.shape
    coverable = C.any(axis=0)
    uncovered = np.flatnonzero(~coverable)
    cols = np.flatnonzero(coverable)
    if cols.size == 0:
        return Cover(np.empty(0, int), np.full(k, -1), float("nan"), uncovered, True, "nothing to cover")
    exclude = [np.unique(np.asarray(S, int)) for S in exclude]
    protect = np.zeros(n, bool)
    for S in exclude:
        protect[S] = True
    keep = undominated(C, P, c, protect if exclude else None)
    cuts = _cuts(exclude, keep)
    Ck, Pk = C[keep][:, cols], P[keep][:, cols]
    opts = {"time_limit": time_limit_s}
    rows1 = [LinearConstraint(csr_matrix(Ck.T.astype(float)), lb=1, ub=np.inf)]
    if cuts is not None:
        rows1.append(LinearConstraint(cuts[0], lb=-np.inf, ub=cuts[1]))
    r1 = milp(np.ones(keep.size), constraints=rows1, integrality=np.ones(keep.size), bounds=Bounds(0, 1), options=opts)
    if r1.x is None:
        if exclude and r1.status == 2:
            return Cover(np.empty(0, int), np.full(k, -1), float("nan"), uncovered, True,
                         f"no cover left once {len(exclude)} were excluded")
        raise RuntimeError(f"set-cover MILP failed: {r1.message}")
    n_star = int(round(r1.fun))
    optimal = r1.status == 0
    x = np.rint(r1.x).astype(bool)
    x2, ok2, msg2 = _worst_probability_stage(Ck, Pk, n_star, opts, cuts)
    x = x if x2 is None else x2
    optimal = optimal and ok2
    msg = f"{n_star} settings; {len(keep)} of {n} candidates undominated; tie-break {msg2}"
    t_star = _worst(Ck, Pk, x)
    if floor is not None and c is not None:
        t_star = min(t_star, float(floor(t_star)))
        msg += f"; worst probability floor {t_star:.6g}"
    if c is not None:
        x3, ok3, msg3 = _cost_stage(Ck, Pk, c[keep][:, cols], n_star, t_star, opts, cuts)
        x = x if x3 is None else x3
        optimal = optimal and ok3
        msg += f"; cost {msg3}"
    chosen = keep[np.flatnonzero(x)]
    assignment = _assign(C, P, c, chosen, cols, k, t_star)
    worst = float(min(P[assignment[j], j] for j in cols))
    return Cover(chosen, assignment, worst, uncovered, optimal, msg)


def undominated(C, P, cost=None, protect=None) -> np.ndarray:
    """Indices (ascending) of the candidates that measure something and that no other
    candidate dominates: b dominates a when b measures every entity a measures, each at a
    probability >= a's and (with ``cost``) a cost <= a's, and b differs from a there or comes
    first. Every dropped candidate has a kept one dominating it (the relation is a strict
    order), so swapping it in keeps a cover's size, worst probability and cost.

    protect (n,) bool or None: candidates that dominate no other (members of excluded covers,
    :func:`minimum_cover`): a dropped candidate then has a kept dominator outside every
    excluded cover, so the cover it is swapped into is not an excluded one either."""
    C = np.asarray(C, bool)
    idx = np.flatnonzero(C.any(axis=1))
    shield = None if protect is None else np.asarray(protect, bool)[idx]
    Cs, Ps = C[idx], np.where(C[idx], P[idx], 0.0)
    cs = None if cost is None else np.where(C[idx], cost[idx], 0.0)
    dominated = np.zeros(idx.size, bool)
    for a0 in range(0, idx.size, 256):
        a = slice(a0, a0 + 256)
        # [a, b, j]: b covers j wherever a does, with P_b >= P_a (and cost_b <= cost_a) there
        geq = ~Cs[a, None, :] | (Cs[None, :, :] & (Ps[None, :, :] >= Ps[a, None, :]))
        same = ~Cs[a, None, :] | (Cs[None, :, :] & (Ps[None, :, :] == Ps[a, None, :]))
        if cs is not None:
            geq &= ~Cs[a, None, :] | (cs[None, :, :] <= cs[a, None, :])
            same &= ~Cs[a, None, :] | (cs[None, :, :] == cs[a, None, :])
        same &= Cs[None, :, :] == Cs[a, None, :]
        dom = geq.all(-1) & ~(same.all(-1) & (np.arange(idx.size)[None, :] >= np.arange(idx.size)[a, None]))
        if shield is not None:
            dom &= ~shield[None, :]
        dominated[a] = dom.any(axis=1)
    return idx[~dominated]


def _cuts(exclude, keep):
    """The excluded covers' cuts over the reduced variables (``keep``): exactly the set S, no
    other, by sum_{i in S} x_i - sum_{i not in S} x_i <= |S| - 1 -> (A (c, n) csr, ub (c,)) or
    None. A cover with a member outside ``keep`` (it measures nothing now, or a candidate in no
    excluded cover dominates it) cannot be chosen and needs no cut."""
    pos = {int(i): n for n, i in enumerate(keep)}
    rows = [[pos[int(i)] for i in S] for S in exclude if all(int(i) in pos for i in S)]
    if not rows:
        return None
    A = -np.ones((len(rows), keep.size))
    for n, r in enumerate(rows):
        A[n, r] = 1.0
    return csr_matrix(A), np.array([len(r) - 1.0 for r in rows])


def _with_cuts(rows, cuts, width):
    """Stage 2/3 rows plus the cuts (over the first columns, x) widened to ``width``."""
    if cuts is not None:
        A = cuts[0].tocoo()
        rows.append((coo_matrix((A.data, (A.row, A.col)), shape=(A.shape[0], width)), -np.inf, cuts[1]))
    return rows


def _assignment_rows(C, ii, jj, n_star, n_extra):
    """The rows shared by stages 2 and 3 over variables x (n), y (m, one per pair (ii, jj)) and
    ``n_extra`` more: sum x = n*, y_e <= x_i, sum_i y_ij = 1 per entity. -> [(A, lb, ub)]."""
    n, kc = C.shape
    m = ii.size
    width = n + m + n_extra
    rows: list[tuple[Any, Any, Any]] = [(coo_matrix(np.r_[np.ones(n), np.zeros(m + n_extra)][None, :]), n_star, n_star)]
    ye = coo_matrix((np.ones(m), (np.arange(m), n + np.arange(m))), shape=(m, width))
    xe = coo_matrix((-np.ones(m), (np.arange(m), ii)), shape=(m, width))
    rows.append(((ye + xe), -np.inf, 0.0))
    rows.append((coo_matrix((np.ones(m), (jj, n + np.arange(m))), shape=(kc, width)), 1.0, 1.0))
    return rows


def _solve(cost, rows, n, ub, opts):
    """milp over x (n, binary) and continuous rest in [0, ub] -> result."""
    Amat = vstack([r[0] for r in rows]).tocsr()
    lb = np.concatenate([np.broadcast_to(r[1], r[0].shape[0]) for r in rows])
    ubr = np.concatenate([np.broadcast_to(r[2], r[0].shape[0]) for r in rows])
    integ = np.r_[np.ones(n), np.zeros(cost.size - n)]
    return milp(cost, constraints=LinearConstraint(Amat, lb, ubr), integrality=integ,
                bounds=Bounds(np.zeros(cost.size), np.r_[np.ones(n), np.full(cost.size - n, ub)]), options=opts)


def _worst_probability_stage(C, P, n_star, opts, cuts=None):
    """Stage 2 on the (reduced, coverable-columns) program -> (x or None, optimal, message)."""
    n, kc = C.shape
    ii, jj = np.nonzero(C)
    m = ii.size
    cost = np.zeros(n + m + 1)
    cost[-1] = -1.0
    rows = _assignment_rows(C, ii, jj, n_star, 1)
    pe = coo_matrix((-P[ii, jj], (jj, n + np.arange(m))), shape=(kc, n + m + 1))
    te = coo_matrix((np.ones(kc), (np.arange(kc), np.full(kc, n + m))), shape=(kc, n + m + 1))
    rows.append(((pe + te), -np.inf, 0.0))
    r = _solve(cost, _with_cuts(rows, cuts, n + m + 1), n, 1.0, opts)
    if r.x is None:
        return None, False, f"MILP failed ({r.message}), first cover kept"
    return np.rint(r.x[:n]).astype(bool), r.status == 0, "optimal" if r.status == 0 else r.message


def _cost_stage(C, P, c, n_star, t_star, opts, cuts=None):
    """Stage 3: covers of size n* whose entities each have a chosen candidate with P >= t*,
    the summed cost of the cheapest such one minimal -> (x or None, optimal, message). The
    costs are scaled to at most 1 in magnitude (MSEs of 1e-6 mm^2 are below HiGHS' gaps)."""
    n, kc = C.shape
    ii, jj = np.nonzero(C & (P >= t_star - P_TIE))
    scale = max(float(np.max(np.abs(c[ii, jj]))), 1e-300)
    cost = np.r_[np.zeros(n), c[ii, jj] / scale]
    rows = _with_cuts(_assignment_rows(C, ii, jj, n_star, 0), cuts, n + ii.size)
    r = _solve(cost, rows, n, 1.0, dict(opts, mip_rel_gap=1e-9))
    if r.x is None:
        return None, False, f"MILP failed ({r.message}), worst-probability cover kept"
    return np.rint(r.x[:n]).astype(bool), r.status == 0, "optimal" if r.status == 0 else r.message


def _worst(C, P, x) -> float:
    """The worst entity probability of the cover x, each entity at its best chosen candidate."""
    return float(np.min(np.max(np.where(C[x], P[x], -np.inf), axis=0)))


def _assign(C, P, c, chosen, cols, k, t_star):
    """Each coverable entity's chosen candidate: the best probability; with costs, the cheapest
    at or above t* (ties: the better probability, then the first)."""
    assignment = np.full(k, -1)
    for j in cols:
        ok = chosen[C[chosen, j]]
        if c is not None:
            good = ok[P[ok, j] >= t_star - P_TIE]
            ok = good if good.size else ok
            assignment[j] = ok[np.lexsort((-P[ok, j], c[ok, j]))[0]]
        else:
            assignment[j] = ok[int(np.argmax(P[ok, j]))]
    return assignment


def brute_force_cover(covers, probability, cost=None, exclude=()):
    """Reference for tests: the same answer as :func:`minimum_cover` by enumeration
    (small n only), over the candidates that measure something, the covers in ``exclude`` skipped. -> (size, best worst-probability), with
    ``cost`` also the least summed cost among the covers of that size and worst probability."""
    from itertools import combinations
    C = np.asarray(covers, bool)
    P = np.where(C, np.asarray(probability, float), 0.0)
    cols = np.flatnonzero(C.any(axis=0))
    n = C.shape[0]
    if cols.size == 0:
        return (0, float("nan")) if cost is None else (0, float("nan"), float("nan"))
    skip = {tuple(sorted(int(i) for i in S)) for S in exclude}
    useful = [int(i) for i in np.flatnonzero(C.any(axis=1))]        # a cover is of candidates measuring something
    for size in range(1, n + 1):
        found = []
        for comb in combinations(useful, size):
            if comb in skip:
                continue
            sub = C[list(comb)][:, cols]
            if sub.any(axis=0).all():
                Ps = np.where(sub, P[list(comb)][:, cols], -np.inf)
                found.append((comb, float(np.min(np.max(Ps, axis=0)))))
        if found:
            best = max(w for _, w in found)
            if cost is None:
                return size, best
            cs = np.asarray(cost, float)
            least = min(sum(min(cs[i, j] for i in comb if C[i, j] and P[i, j] >= best - P_TIE) for j in cols)
                        for comb, w in found if w >= best - P_TIE)
            return size, best, float(least)
    return 0, float("nan")


def objective_cost(objective: str, assessment) -> np.ndarray:
    """Stage 3's cost of each candidate and entity for the recipe's objective (lower better):
    the entity's MSE for ``total_mse`` (the plan's summed MSE, cross terms between settings
    left out), -P for ``min_probability`` and ``sum_probability`` (the summed probability);
    assessment: planner.assessment.Assessment. Non-finite costs count as the worst."""
    if objective == "total_mse":
        c = np.asarray(assessment.errors.mse_mm2, float)
        finite = np.isfinite(c)
        return np.where(finite, c, np.max(c[finite], initial=1.0) * 10.0)
    return -np.nan_to_num(np.asarray(assessment.probability, float))
