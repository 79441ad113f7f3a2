"""The arrangement of the aspect graph's partition planes (planner.aspect_graph): probes that
meet every cell and every shared boundary on the viewing sphere (or in a box, in space), and
points deep inside the cells, where the exact ray test is reliable."""
from __future__ import annotations

import numpy as np


def tangent_frame(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (e1, e2) completing the unit vector r to a right-handed frame."""
    a = np.array([1.0, 0, 0]) if abs(r[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(r, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(r, e1)


def onto_sphere(X: np.ndarray, c: np.ndarray, R: float) -> np.ndarray:
    """Points X (..., 3) projected radially onto the sphere of centre c and radius R."""
    D = X - c
    P: np.ndarray = c + R * D / np.linalg.norm(D, axis=-1, keepdims=True)
    return P


def arrangement_probes(N: np.ndarray, b: np.ndarray, c: np.ndarray, R: float,
                        eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Probe points and adjacent probe pairs of the arrangement of planes (N, b) on the sphere."""
    n = len(N)
    probes: list[np.ndarray] = []
    pairs: list[tuple[int, int]] = []
    dist_c = N @ c + b
    live = np.abs(dist_c) < R
    # vertices: pairwise circle intersections
    I, J = np.triu_indices(n, 1)
    keep = live[I] & live[J]
    I, J = I[keep], J[keep]
    D = np.cross(N[I], N[J])
    dn = np.linalg.norm(D, axis=1)
    ok = dn > 1e-10
    I, J, D, dn = I[ok], J[ok], D[ok], dn[ok]
    D = D / dn[:, None]
    M = np.stack([N[I], N[J], D], axis=1)                     # (p, 3, 3)
    rhs = np.stack([-b[I], -b[J], np.einsum("pj,j->p", D, c)], axis=1)
    x0 = np.linalg.solve(M, rhs[..., None])[..., 0]
    h2 = R * R - np.sum((x0 - c) ** 2, axis=1)
    has = h2 > 0
    h = np.sqrt(np.where(has, h2, 0.0))
    Vx = np.concatenate([x0[has] + h[has, None] * D[has], x0[has] - h[has, None] * D[has]])
    if len(Vx):
        Vx = np.unique(np.round(Vx / (eps * 1e-3), 0), axis=0) * (eps * 1e-3)
    tol = 20 * eps
    base = 0
    for x in Vx:
        s = N @ x + b
        through = np.flatnonzero(np.abs(s) < tol)
        if len(through) < 2:
            continue
        r = (x - c) / R
        e1, e2 = tangent_frame(r)
        T = np.cross(r, N[through])
        th = np.arctan2(T @ e2, T @ e1)
        th = np.sort(np.mod(np.concatenate([th, th + np.pi]), 2 * np.pi))
        th = th[np.r_[True, np.diff(th) > 1e-9]]
        if len(th) > 1 and th[-1] - th[0] > 2 * np.pi - 1e-9:
            th = th[:-1]
        gaps = np.diff(np.r_[th, th[0] + 2 * np.pi])
        mids = th + gaps / 2
        P = x + eps * (np.outer(np.cos(mids), e1) + np.outer(np.sin(mids), e2))
        P = onto_sphere(P, c, R)
        probes.append(P)
        k = len(P)
        pairs += [(base + q, base + (q + 1) % k) for q in range(k)] if k > 1 else []
        base += k
    # circles (with or without vertices): a probe on each side at three points
    for i in np.flatnonzero(live):
        foot = c - dist_c[i] * N[i]
        rr = np.sqrt(max(R * R - dist_c[i] ** 2, 0.0))
        e1, e2 = tangent_frame(N[i])
        for ang in (0.3, 2.4, 4.4):
            x = foot + rr * (np.cos(ang) * e1 + np.sin(ang) * e2)
            P = onto_sphere(np.stack([x + eps * N[i], x - eps * N[i]]), c, R)
            probes.append(P)
            pairs.append((base, base + 1))
            base += 2
    # one point far from everything in case there are no planes at all
    probes.append((c + R * np.array([0.0, 0.0, 1.0]))[None])
    base += 1
    return np.concatenate(probes), np.array(pairs, int).reshape(-1, 2)


def deepen(X: np.ndarray, signs: np.ndarray, N: np.ndarray, b: np.ndarray, c: np.ndarray, R: float,
            min_depth: float) -> np.ndarray:
    """Move each cell's representative viewpoint to (near) the centre of its cell: for cells
    whose point is closer than ``min_depth`` to a plane, the LP max t s.t.
    s_i (n_i . (x + a e1 + b e2) + b_i) >= t over the tangent plane at x (then projected back
    on the sphere, kept only if it stays in the cell and is deeper). The ray test is unreliable
    for sight lines grazing a face, which is what a point next to a partition plane sees."""
    from scipy.optimize import linprog
    if N.shape[0] == 0:
        return X
    X = X.copy()
    depth = np.abs(X @ N.T + b).min(axis=1)
    for q in np.flatnonzero(depth < min_depth):
        sg = np.where(signs[q], 1.0, -1.0)
        e1, e2 = tangent_frame((X[q] - c) / R)
        A_ub = -np.stack([sg * (N @ e1), sg * (N @ e2), -np.ones(len(N))], 1)
        b_ub = sg * (N @ X[q] + b)
        res = linprog([0, 0, -1], A_ub=A_ub, b_ub=b_ub, method="highs",
                      bounds=[(-0.3 * R, 0.3 * R), (-0.3 * R, 0.3 * R), (None, 0.05 * R)])
        if not res.success:
            continue
        x = onto_sphere(X[q] + res.x[0] * e1 + res.x[1] * e2, c, R)
        sx = x @ N.T + b
        if np.array_equal(sx > 0, signs[q]) and np.abs(sx).min() > depth[q]:
            X[q] = x
    return X


def space_probes(N: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Probes of the arrangement of planes (N, b) in the box [lo, hi]: around every vertex
    (three planes, box faces included) the planes through it cut a small sphere in great
    circles, whose own arrangement is probed as on the viewing sphere. Every bounded cell
    has a vertex, so every cell inside the box is met. -> (probes inside the box, pairs)."""
    from itertools import combinations
    NB = np.concatenate([N, np.eye(3), -np.eye(3)])
    bB = np.concatenate([b, -hi, lo])
    idx = np.array(list(combinations(range(len(NB)), 3)), int).reshape(-1, 3)
    M = NB[idx]
    ok = np.abs(np.linalg.det(M)) > 1e-10
    V = np.linalg.solve(M[ok], -bB[idx[ok]][..., None])[..., 0]
    tol = 1e-9 * float(np.max(hi - lo))
    V = V[np.all((V >= lo - tol) & (V <= hi + tol), axis=1)]
    V = np.unique(np.round(V / tol), axis=0) * tol if len(V) else V
    probes: list[np.ndarray] = []
    pairs: list[np.ndarray] = []
    base = 0
    for v in V:
        through = np.flatnonzero(np.abs(NB @ v + bB) < 10 * tol)
        Nt = NB[through]
        Pl, pl = arrangement_probes(Nt, -(Nt @ v), v, eps, eps * 1e-3)
        probes.append(Pl)
        pairs.append(pl + base)
        base += len(Pl)
    P = np.concatenate(probes) if probes else np.zeros((0, 3))
    pr = np.concatenate(pairs) if pairs else np.zeros((0, 2), int)
    keep = np.all((P > lo) & (P < hi), axis=1)
    new = np.cumsum(keep) - 1
    pr = pr[keep[pr[:, 0]] & keep[pr[:, 1]]]
    return P[keep], new[pr]


def chebyshev_centres(signs: np.ndarray, N: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Centre of each convex cell (sign vector) of the arrangement inside the box: the LP
    max t s.t. s_i (n_i . x + b_i) >= t, lo <= x <= hi. -> (cells, 3)."""
    from scipy.optimize import linprog
    out = np.zeros((len(signs), 3))
    span = float(np.max(hi - lo))
    for q, sgb in enumerate(signs):
        sg = np.where(sgb, 1.0, -1.0)
        A_ub = np.concatenate([-(sg[:, None] * N), np.ones((len(N), 1))], axis=1)
        res = linprog([0, 0, 0, -1], A_ub=A_ub, b_ub=sg * b, method="highs",
                      bounds=[(lo[0], hi[0]), (lo[1], hi[1]), (lo[2], hi[2]), (None, span)])
        out[q] = res.x[:3] if res.success else 0.5 * (lo + hi)
    return out
