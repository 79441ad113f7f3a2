"""Free-optimal and constrained-optimal setups (seed 003 sec. 4.4).

Free optimum: from the near-optimal setup, descend on the largest camera view
angle over the hull points by three exact one-dimensional moves -- slide X
(the rig turned about Y), slide Y (turned about X) and the rotation (twist,
Algorithm 4) -- each solved globally over the full turn with the upper
envelope of sinusoids (every squared chord is a sinusoid of each move, see
:func:`.twist.rotation_distance_coefficients`); at a local optimum, perturb
the rig by a random turn and descend again, keeping the best.

Constrained optimum: a grid over the five setup parameters (elevation,
azimuth, twist around the free optimum; standoff; baseline) keeping the setup
with the smallest largest camera view angle among those that satisfy the
optical constraints (depth of field, magnification, sensitivity,
triangulation angle, full coverage); ties go to the lower dynamic range.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import minimize

from .envelope import envelope_minimum
from .intensity import OpticalModel, setup_figures
from common.transforms import matrix_from_rotvec

from .rig import Setup, rig_from_angles
from .twist import max_chord2, min_max_twist, rotation_distance_coefficients, view_angle_from_chord


def best_turn(points: np.ndarray, setup: Setup, axis: np.ndarray) -> tuple[float, float]:
    """Exact global minimum over phi of the largest squared chord when the rig
    turns by phi about ``axis``: (phi in (-pi, pi], value)."""
    A, B, C = rotation_distance_coefficients(points, setup.cameras, axis)
    phi, v, _ = envelope_minimum(A, B, C)
    phi = float(np.mod(phi + np.pi, 2 * np.pi) - np.pi)
    return phi, float(v)


def _descend(points: np.ndarray, setup: Setup, max_sweeps: int, tol: float
             ) -> tuple[Setup, float, int, list, bool]:
    """Sweeps of slide X, slide Y, rotation until no move improves by > tol:
    (setup, largest squared chord, sweeps, history, converged)."""
    cur = max_chord2(points, setup.cameras)
    hist = [cur]
    for sweep in range(1, max_sweeps + 1):
        start = cur
        for which in (1, 0):            # slide X = turn about Y, then slide Y = turn about X
            axis = setup.slide_axes()[which]
            phi, v = best_turn(points, setup, axis)
            if v < cur - tol:
                setup, cur = setup.rotated(axis, phi), v
        tw = min_max_twist(points, setup.laser, setup.deltas, setup.offsets,   # rotation
                           prefer=setup.angles()[2])
        if tw.max_chord2 < cur - tol:
            setup, cur = setup.with_twist(tw.twist), tw.max_chord2
        hist.append(cur)
        if start - cur <= tol:
            return setup, cur, sweep, hist, True
    return setup, cur, max_sweeps, hist, False


def polish_minmax(points: np.ndarray, setup: Setup, maxiter: int = 200) -> tuple[Setup, float]:
    """Local min-max polish by SLSQP on the epigraph: min t subject to
    ||P_j R(r) C_k||^2 <= t for every hull point and camera, over the rotation
    vector r of the whole rig.  Coordinate moves stall on the ridges of a
    min-max objective (where two cameras are equally bad); this gradient step
    moves along them.  Returns (setup, largest squared chord); never worse."""
    P = np.asarray(points, dtype=float)
    C0 = setup.cameras
    cur = max_chord2(P, C0)

    def chords(x):
        return (2.0 - 2.0 * (C0 @ matrix_from_rotvec(x[:3]).T) @ P.T).reshape(-1)

    res = minimize(lambda x: x[3], np.array([0.0, 0.0, 0.0, cur]),
                   jac=lambda x: np.array([0.0, 0.0, 0.0, 1.0]), method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda x: x[3] - chords(x)}],
                   options={"maxiter": maxiter, "ftol": 1e-14})
    R = matrix_from_rotvec(res.x[:3])
    val = max_chord2(P, C0 @ R.T)
    if np.all(np.isfinite(res.x)) and val < cur:
        return replace(setup, part_R_rig=R @ setup.part_R_rig), val
    return setup, cur


def _descend_polish(points, setup, max_sweeps, tol):
    s, v, n, h, ok = _descend(points, setup, max_sweeps, tol)
    for _ in range(5):
        s2, v2 = polish_minmax(points, s)
        if v2 >= v - tol:
            break
        s, v, n2, h2, ok = _descend(points, s2, max_sweeps, tol)
        n += n2
        h += h2
    return s, v, n, h, ok


@dataclass(frozen=True)
class RefineResult:
    """setup: the free-optimal setup; max_view_angle (rad); success/message as
    scipy.optimize; sweeps: total descent sweeps; history: objective (largest
    squared chord) after each sweep; perturbations_accepted."""

    setup: Setup
    max_view_angle: float
    success: bool
    message: str
    sweeps: int
    history: list = field(default_factory=list)
    perturbations_accepted: int = 0


def refine_free_optimal(points: np.ndarray, start: Setup, rng: np.random.Generator | int = 0,
                        perturbations: int = 8, perturbation_deg: float = 10.0,
                        max_sweeps: int = 100, tol: float = 1e-12) -> RefineResult:
    """Seed 003 sec. 4.4 gradient method with perturbation.

    Sweeps of the three exact moves (slide X, slide Y, rotation) until none
    improves; then an SLSQP min-max polish (:func:`polish_minmax`) and more
    sweeps while it helps; then ``perturbations`` random turns of
    ``perturbation_deg`` about random axes, each descended the same way, the
    best kept.
    points : (n, 3) hull points; start : the near-optimal setup; rng : Generator
    or seed for the perturbations.
    Returns a :class:`RefineResult`; never worse than ``start``.
    """
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    best, val, sweeps, hist, ok = _descend_polish(points, start, max_sweeps, tol)
    accepted = 0
    for _ in range(perturbations):
        axis = gen.normal(size=3)
        trial = best.rotated(axis / np.linalg.norm(axis), np.radians(perturbation_deg))
        s2, v2, n2, h2, ok2 = _descend_polish(points, trial, max_sweeps, tol)
        sweeps += n2
        hist += h2
        if v2 < val - tol:
            best, val = s2, v2
            accepted += 1
            ok = ok2
    msg = "converged" if ok else f"last descent stopped after {max_sweeps} sweeps without converging"
    return RefineResult(best, float(view_angle_from_chord(val)), ok, msg, sweeps, hist, accepted)


@dataclass(frozen=True)
class GridSpec:
    """Grid of the constrained search: half_width_deg and step_deg for the
    elevation, azimuth and twist offsets around the free optimum; standoffs_mm
    (list); baseline_scales (list, multiplying every camera's baseline)."""

    half_width_deg: float = 6.0
    step_deg: float = 2.0
    standoffs_mm: tuple = ()
    baseline_scales: tuple = (1.0,)


@dataclass(frozen=True)
class GridResult:
    """setup (None if no grid point is feasible); figures of the chosen setup
    (a dict, see intensity.Figures.row) or None; n_evaluated; n_feasible;
    success; message (counts of each violated constraint when infeasible)."""

    setup: Setup | None
    figures: dict | None
    n_evaluated: int
    n_feasible: int
    success: bool
    message: str


def constrained_grid_search(faces: tuple[np.ndarray, np.ndarray, np.ndarray], geometry: np.ndarray,
                            free: Setup, model: OpticalModel, spec: GridSpec) -> GridResult:
    """Seed 003 sec. 4.4 constrained optimum by a grid over the 5 setup parameters.

    faces : (normals (n, 3), kd (n,), areas (n,)); geometry : (v, 3) inspected
    vertices about the part reference point; free : the free optimum (grid
    centre; its standoff is used when spec.standoffs_mm is empty).
    """
    el0, az0, tw0 = free.angles()
    k = int(np.floor(spec.half_width_deg / spec.step_deg + 1e-9))
    offs = np.radians(spec.step_deg * np.arange(-k, k + 1))
    sds = np.asarray(spec.standoffs_mm or (free.standoff,), dtype=float)
    scales = np.asarray(spec.baseline_scales or (1.0,), dtype=float)
    E, A, T, SD, SC = np.meshgrid(el0 + offs, az0 + offs, tw0 + offs, sds, scales, indexing="ij")
    E, A, T, SD, SC = (x.reshape(-1) for x in (E, A, T, SD, SC))
    E = np.clip(E, -np.pi / 2, np.pi / 2)
    S = E.size
    R = np.stack([rig_from_angles(e, a, t) for e, a, t in zip(E, A, T)])      # (S, 3, 3)
    BD = SC[:, None] * free.baselines[None, :]
    d = np.arctan2(BD, SD[:, None])
    o = free.offsets[None, :]
    rig = np.stack([np.sin(d) * np.cos(o), np.sin(d) * np.sin(o), np.cos(d)], axis=2)  # (S, m, 3)
    cams = np.einsum("sij,skj->ski", R, rig)
    lasers = R[:, :, 2]
    normals, kd, areas = faces
    fig = setup_figures(normals, kd, areas, geometry, lasers, cams, SD, BD, model)
    feas = fig.feasible
    nf = int(feas.sum())
    if nf == 0:
        reasons = {
            "depth of field": int(np.sum(np.any(fig.depth_extent > model.depth_of_field_mm, axis=1))),
            "magnification": int(np.sum(fig.magnification_error_pct > model.max_magnification_error_pct)),
            "sensitivity": int(np.sum(fig.sensitivity < model.min_sensitivity)),
            "coverage": int(np.sum(fig.coverage < 1.0 - 1e-12)),
            "triangulation": int(np.sum(np.any(np.degrees(d) < model.min_triangulation_deg - 1e-9, axis=1))),
        }
        txt = ", ".join(f"{k} violated by {v}" for k, v in reasons.items() if v)
        return GridResult(None, None, S, 0, False, f"no feasible setup among {S} grid points ({txt})")
    worst = fig.camera_angle.max(axis=1)
    dr = np.nan_to_num(fig.dynamic_range, nan=np.inf)
    order = np.lexsort((dr, np.round(worst, 12), ~feas))
    i = int(order[0])
    setup = Setup(R[i], float(SD[i]), BD[i].copy(), free.offsets.copy())
    return GridResult(setup, fig.row(i), S, nf, True, f"{nf} of {S} grid points feasible")
