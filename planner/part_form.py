"""The error budget's ``part_form`` term: what the part's *other* entities' process spread does
to an entity's measured length.

The measurement reads each endpoint's image position and back-projects its viewing ray onto
the entity's CAD line (closest point, controller/measure/edges.py, "Lengths"). An endpoint
that the part's deviations move *off* that line (a corner shared with another entity, which
moves when that entity is longer or shorter) is read as a point on the line: its sideways
move becomes a length change in proportion to how foreshortened the line is (a line at right
angles to the viewing ray reads none of it; one seen obliquely, such as a pocket's vertical
corner edge seen from above, most). The camera cannot tell; the budget can predict it.

Deviation model (the recipe's process spread, ``requirements.process_sd_mm`` /
``process_relative_sd``, as the simulated part supply draws it, sim/sim_cell.py): each entity
k's true length deviates independently by e_k ~ N(0, sd_k^2), and the entities' distinct
endpoints move by the smallest displacement that gives exactly these length changes (first
order): X = pinv(J) e with J (k, 3P) the length map (row k: +u_k at b_k, -u_k at a_k). An
entity's own deviation moves its endpoints along its line and is read exactly; a neighbour's
moves the shared corner along the neighbour's line.

Sensitivity at a setting: t(X) is the parameter along the CAD line a + t u of the point
nearest the ray from the camera centre through X (the measurement's back-projection), the
measured length t(X_b) - t(X_a); g_jk = d(measured - true length of j) / d e_k =
grad t . pinv(J)[:, k] - delta_jk (central differences of the closed form t(X)). The term is
sqrt(sum_k (g_jk sd_k)^2), shared by every look at the part from that setting.
"""
from __future__ import annotations

import math

import numpy as np

_STEP_MM = 1e-3


def _line_parameter(X: np.ndarray, C: np.ndarray, a: np.ndarray, u: np.ndarray) -> float:
    """t of the point of the line a + t u (|u| = 1) nearest the ray C + s (X - C)."""
    w = X - C
    w0 = a - C
    b, c, d, e = float(u @ w), float(w @ w), float(u @ w0), float(w @ w0)
    den = c - b * b
    if not den > 1e-12 * c:
        return float("nan")              # the ray runs along the line: no back-projection
    return (b * e - c * d) / den


def deviation_basis(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points (P, 3), index of each entity's a and b in them (k, 2), basis (3P, k)): the
    entities' distinct endpoints and their minimum-norm displacement per unit length change
    of each entity (module doc)."""
    pts: list[np.ndarray] = []
    idx = np.empty((len(A), 2), int)

    def index(p):
        for i, q in enumerate(pts):
            if np.linalg.norm(q - p) <= 1e-6:
                return i
        pts.append(np.asarray(p, float))
        return len(pts) - 1

    for k, (a, b) in enumerate(zip(np.asarray(A, float), np.asarray(B, float))):
        idx[k] = index(a), index(b)
    P = np.array(pts)
    J = np.zeros((len(A), P.size))
    for k, (ia, ib) in enumerate(idx):
        u = (P[ib] - P[ia]) / np.linalg.norm(P[ib] - P[ia])
        J[k, 3 * ib:3 * ib + 3] += u
        J[k, 3 * ia:3 * ia + 3] -= u
    return P, idx, np.linalg.pinv(J)


def form_sensitivity(cam_T_part, A, B, j: int) -> np.ndarray:
    """(k,) g_jk: the change of entity j's measured-minus-true length per mm of entity k's
    length deviation, seen from ``cam_T_part`` (part -> camera, mm). NaN when a ray runs
    along the line."""
    T = np.asarray(cam_T_part, float)
    C = -T[:3, :3].T @ T[:3, 3]                     # the camera centre in the part frame
    P, idx, basis = deviation_basis(A, B)
    ia, ib = idx[j]
    a, b = P[ia], P[ib]
    u = (b - a) / np.linalg.norm(b - a)
    grad = np.zeros(P.size)
    for sign, i in ((-1.0, ia), (1.0, ib)):
        for ax in range(3):
            dx = np.zeros(3)
            dx[ax] = _STEP_MM
            tp = _line_parameter(P[i] + dx, C, a, u)
            tm = _line_parameter(P[i] - dx, C, a, u)
            grad[3 * i + ax] += sign * (tp - tm) / (2 * _STEP_MM)
    g = grad @ basis
    g[j] -= 1.0
    return g


def part_form_sd(cam_T_part, A, B, j: int, process_sd) -> float:
    """The ``part_form`` budget term (object mm) of entity j at ``cam_T_part``:
    sqrt(sum_k (g_jk sd_k)^2) with ``process_sd`` (k,) the entities' process sd (mm; None
    or NaN entries count as 0). 0 when no entity has a spread."""
    sd = np.array([0.0 if v is None or not math.isfinite(v) else float(v) for v in process_sd])
    if not np.any(sd > 0):
        return 0.0
    g = form_sensitivity(cam_T_part, A, B, j)
    if not np.all(np.isfinite(g)):
        return float("inf")
    return float(np.sqrt(np.sum((g * sd) ** 2)))


def _line_parameters(X: np.ndarray, C: np.ndarray, a: np.ndarray, u: np.ndarray) -> np.ndarray:
    """:func:`_line_parameter` for N camera centres C (N, 3) and one point X (3,)."""
    w = X[None, :] - C
    w0 = a[None, :] - C
    b, c = w @ u, np.einsum("ij,ij->i", w, w)
    d, e = w0 @ u, np.einsum("ij,ij->i", w, w0)
    den = c - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 1e-12 * c, (b * e - c * d) / den, np.nan)


def part_form_sd_batch(cam_T_part, A, B, process_sd) -> np.ndarray:
    """(N, k): :func:`part_form_sd` of every entity at N poses ``cam_T_part`` (N, 4, 4) at
    once (the deviation basis is the part's, computed once; the gradient by the same
    central differences). inf where a ray runs along an entity's line."""
    T = np.asarray(cam_T_part, float).reshape(-1, 4, 4)
    A, B = np.asarray(A, float), np.asarray(B, float)
    k = A.shape[0]
    sd = np.array([0.0 if v is None or not math.isfinite(v) else float(v) for v in process_sd])
    if not np.any(sd > 0):
        return np.zeros((T.shape[0], k))
    C = -np.einsum("nji,nj->ni", T[:, :3, :3], T[:, :3, 3])     # camera centres, part frame
    P, idx, basis = deviation_basis(A, B)
    out = np.empty((T.shape[0], k))
    for j in range(k):
        ia, ib = idx[j]
        a, b = P[ia], P[ib]
        u = (b - a) / np.linalg.norm(b - a)
        g = np.zeros((T.shape[0], k))
        for sign, i in ((-1.0, ia), (1.0, ib)):
            for ax in range(3):
                dx = np.zeros(3)
                dx[ax] = _STEP_MM
                dt = (_line_parameters(P[i] + dx, C, a, u) - _line_parameters(P[i] - dx, C, a, u)) / (2 * _STEP_MM)
                g += sign * dt[:, None] * basis[3 * i + ax][None, :]
        g[:, j] -= 1.0
        s = np.sqrt(np.sum((g * sd) ** 2, axis=1))
        out[:, j] = np.where(np.all(np.isfinite(g), axis=1), s, np.inf)
    return out


# --------------------------------------------------------------------------- the shared-corner correction

G_MIN = 1e-3        # |g_jk| below this: neighbour k is not used (its process spread stays in the residual)


def correction_residual(g: np.ndarray, j: int, used, measured_sd, process_sd) -> float:
    """The ``part_form`` term left after the shared-corner correction (object mm) of entity j
    with sensitivities ``g`` (k,): the corrected length m_j - sum_{k used} g_jk (m_k - L_k)
    carries -g_jk x (k's measurement error) for every neighbour used and g_jk e_k for every
    other entity: sqrt(sum_used (g_jk measured_sd_k)^2 + sum_other (g_jk process_sd_k)^2).
    ``measured_sd`` / ``process_sd``: (k,) sd of k's measured length's error (mm, its whole
    budget: the neighbour's own part_form included, which makes the figure cautious) and its
    process sd (None / NaN: 0)."""
    psd = np.array([0.0 if v is None or not math.isfinite(v) else float(v) for v in process_sd])
    var = 0.0
    for k in range(len(g)):
        s = float(measured_sd[k]) if k in used else psd[k]
        var += (float(g[k]) * s) ** 2
    return math.sqrt(var)


def corner_correction(cam_T_part, A, B, j: int, measured_sd, process_sd, neighbour_setting,
                      lengths_mm) -> dict | None:
    """The shared-corner correction of entity j at ``cam_T_part`` (docs/planning.md, "The shared-corner correction"):
    the neighbours k (|g_jk| >= G_MIN, k != j) whose measured length corrects j's, each
    {entity index, g, cad_mm (k's CAD length, the deviation's origin), setting (where k is
    read: ``neighbour_setting[k]``)}, the term before (``part_form_mm``) and after
    (``residual_mm``). None when no neighbour qualifies, the sensitivity is not finite, or
    the correction would not lower the term."""
    g = form_sensitivity(cam_T_part, A, B, j)
    if not np.all(np.isfinite(g)):
        return None
    used = [k for k in range(len(g)) if k != j and abs(g[k]) >= G_MIN and neighbour_setting[k] is not None]
    if not used:
        return None
    raw = correction_residual(g, j, (), measured_sd, process_sd)
    res = correction_residual(g, j, used, measured_sd, process_sd)
    if not res < raw:
        return None
    return {"neighbours": [{"k": int(k), "g": float(g[k]), "cad_mm": float(lengths_mm[k]),
                            "setting": int(neighbour_setting[k])} for k in used],
            "part_form_mm": raw, "residual_mm": res}

