"""The shipped pose optimizer: aimed starts, then CMA-ES in the camera's own frame.

Why this design (measured in benchmarks/optimizers.py, docs/planning.md):

- The good poses are few and structured: the entities centred in the image, at the
  distance that trades quantization (a short image) against endpoints pushed off the
  sensor by the rotation error (a long image), rolled to suit the sensor. A random
  pose satisfies the constraints once in ~10^3 (seed 001's GA spends most of its time
  finding feasible chromosomes). So the starts are *aimed*: look-at poses at the
  entities' centre from a Fibonacci sphere of directions, at distances where the set
  spans a given fraction of the sensor (capped by the resolution constraint), at
  several rolls; the constraints (cheap) filter them and the objective ranks them in
  one vectorised call.
- The seed angles are singular at theta = +-pi/2 and periodic, so the local search
  runs in the camera's own frame: u = (dp / D, dr) with dp a translation, dr a
  rotation vector applied to the start pose (D its distance to the target), which
  has no singularity near the start.
- The objective (smallest probability, by quadrature) is smooth but costs ~3 ms per
  vectorised call whatever the batch size up to ~50 rows, so a population method
  that evaluates a whole generation per call beats finite-difference gradients
  (7 rows per gradient, one call each) at equal calls. CMA-ES (Hansen's
  (mu/mu_w, lambda) rules) from the best few distinct starts, all run in the same
  calls; infeasible points are ranked after every feasible one by their violation.
- The search uses the default model with a coarser quadrature (P within ~1e-5 of the
  full rule near good poses, a few 1e-3 at poor ones; same ranking, see tests); the result is re-evaluated with the problem's own model, and the
  returned point is the best under that model.

Objective-agnostic: it minimises ``problem.evaluate``'s objective (total MSE, -sum P
or -min P), so the same code serves every recipe objective.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from planner.optimize.threads import single_threaded

from planner.geometry import fibonacci_sphere
from planner.geometry import (cam_T_world_look_at, invert, matrix_from_rotvec, seed_pose_from_cam_T_world,
                              transform)
from planner.optimize.result import OptimizeResult
from planner.optimize.problem import Problem, make_problem

if TYPE_CHECKING:
    from planner.camera import CameraModel

# (x, objective, margins, feasible) of the best point so far
Best = tuple[np.ndarray, float, np.ndarray, bool]

# the search rule: dphi (which only moves endpoints across the sensor sides) with one node,
# 6 x 4 nodes, a 3-node outer scan; the best points are re-scored with the full rule
COARSE_QUADRATURE = {"n_z": 1, "n_x": 6, "n_y": 4, "n_moments": 3, "n_xs": 3, "n_xp": 2, "n_bisect": 3}
# the first screen of the aimed starts: no dphi, 3 x 3 nodes, no outer splitting (ranks the
# starts; about 4x cheaper than the coarse rule)
SCREEN_QUADRATURE = {"n_z": 1, "n_x": 3, "n_y": 3, "n_moments": 3, "n_scan": 5, "n_xs": 1, "n_xp": 1}
# ... and the screen's quantization kernel: the independent-phase one (seed 000 eq. 19), not the
# one-grid table, which is 80 % of the shipped optimizer's time at 0.003 rad^2 with the pixel
# model when every start needs a table (H12: 0.71 -> 0.2 s CPU). Only the ranking of the starts
# sees it: the best 64 are re-ranked with the search rule on one grid, the best 32 scored with
# the problem's own model. No effect with the subpixel and edge noise models (no grid).
SCREEN_GRID = "independent"


def coarse_problem(problem: Problem, quadrature: dict[str, int] | None = None, grid: str | None = None) -> Problem:
    """The same problem with the default model's coarse quadrature (search only; default
    COARSE_QUADRATURE) and, if given and the problem's model options do not set one, its
    ``grid``; the problem itself when it was not built by
    :func:`planner.optimize.problem.make_problem` or uses another model."""
    i = problem.info
    if i.get("model") != "default" or "A" not in i:
        return problem
    kw = dict(i.get("model_kw") or {})
    for k, v in (quadrature or COARSE_QUADRATURE).items():
        kw[k] = min(v, kw.get(k, v))
    if grid is not None:
        kw.setdefault("grid", grid)
    return make_problem(i["A"], i["B"], i["camera"], i["pose_error"], i["noise"], i["accuracy"],
                        objective=i["objective"], model="default", constraints=i["constraints"],
                        min_feature_mm=i["min_feature_mm"], min_image_length=i["min_image_length"],
                        visibility_model=i["visibility_model"], bounds=(problem.lower, problem.upper),
                        model_kw=kw, entity_names=problem.entity_names)


def aimed_starts(A: npt.ArrayLike, B: npt.ArrayLike, camera: CameraModel, *, n_directions: int = 96,
                 fractions: Sequence[float] = (0.25, 0.45, 0.7),
                 rolls: Sequence[float] = (0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4), max_distance: float | None = None,
                 target: npt.ArrayLike | None = None, distances: npt.ArrayLike | None = None,
                 broadside: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Look-at poses at the entities: (cam_T_world (n, 4, 4), distances (n,), target (3,)).

    Directions: a Fibonacci sphere of ``n_directions``, plus :func:`broadside_directions`
    when ``broadside``.

    Distances put the set's radius at ``fractions`` of the sensor's smaller half side
    (D = rho d / (fraction h_min)); those beyond ``max_distance`` (the resolution limit)
    are replaced by 0.97, 0.85 and 0.7 of it (or exactly ``distances``); the target is the centre
    of the endpoints' bounding sphere (approximately: the mean of the endpoints)."""
    P = np.concatenate([np.asarray(A, float).reshape(-1, 3), np.asarray(B, float).reshape(-1, 3)])
    c = P.mean(axis=0) if target is None else np.asarray(target, float)
    rho = max(float(np.max(np.linalg.norm(P - c, axis=1))), 1e-3)
    h = float(min(camera.half_extent_mm))
    D = np.array([rho * camera.d / (fr * h) for fr in fractions])
    if max_distance is not None:
        D = D[D < max_distance]
        D = np.concatenate([D, max_distance * np.array([0.97, 0.85, 0.7])])
    if distances is not None:
        D = np.asarray(distances, float).reshape(-1)
    D = np.unique(np.round(np.maximum(D, 2.0 * camera.focal_length_mm + rho), 6))
    dirs = fibonacci_sphere(n_directions)
    if broadside:
        dirs = np.concatenate([dirs, broadside_directions(A, B)])
    n_directions = dirs.shape[0]
    eye = c + D[:, None, None] * dirs[None, :, :]
    T = cam_T_world_look_at(eye.reshape(-1, 3), np.broadcast_to(c, (eye.size // 3, 3)))
    dist = np.repeat(D, n_directions)
    out, outd = [], []
    for roll in rolls:
        out.append(transform(matrix_from_rotvec([0.0, 0.0, roll]), np.zeros(3)) @ T)
        outd.append(dist)
    return np.concatenate(out), np.concatenate(outd), c


def broadside_directions(A: npt.ArrayLike, B: npt.ArrayLike, n_circle: int = 12) -> np.ndarray:
    """Viewing directions square to the entities: for each entity, ``n_circle`` directions on
    the great circle perpendicular to it (the image is longest there); for each pair, the two
    normals of the plane both span. -> (m, 3) unit vectors."""
    U = np.asarray(B, float).reshape(-1, 3) - np.asarray(A, float).reshape(-1, 3)
    U = U / np.maximum(np.linalg.norm(U, axis=1, keepdims=True), 1e-12)
    out: list[np.ndarray] = []
    ang = 2 * np.pi * np.arange(n_circle) / n_circle
    for u in U:
        a = np.eye(3)[int(np.argmin(np.abs(u)))]
        e1 = np.cross(u, a)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        out.append(np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
    for i in range(len(U)):
        for j in range(i + 1, len(U)):
            nrm = np.cross(U[i], U[j])
            if np.linalg.norm(nrm) > 1e-6:
                nrm /= np.linalg.norm(nrm)
                out.append(np.stack([nrm, -nrm]))
    return np.concatenate(out) if out else np.empty((0, 3))


class _CMA:
    """Minimal (mu/mu_w, lambda)-CMA-ES (Hansen 2016, "The CMA Evolution Strategy: A Tutorial")."""

    def __init__(self, mean: np.ndarray, sigma: float, lam: int, rng: np.random.Generator) -> None:
        n = mean.size
        self.n, self.lam, self.rng = n, lam, rng
        self.mu = lam // 2
        w = np.log(self.mu + 0.5) - np.log(np.arange(1, self.mu + 1))
        self.w = w / w.sum()
        self.mueff = 1.0 / np.sum(self.w ** 2)
        self.cc = (4 + self.mueff / n) / (n + 4 + 2 * self.mueff / n)
        self.cs = (self.mueff + 2) / (n + self.mueff + 5)
        self.c1 = 2 / ((n + 1.3) ** 2 + self.mueff)
        self.cmu = min(1 - self.c1, 2 * (self.mueff - 2 + 1 / self.mueff) / ((n + 2) ** 2 + self.mueff))
        self.damps = 1 + 2 * max(0.0, np.sqrt((self.mueff - 1) / (n + 1)) - 1) + self.cs
        self.chin = np.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))
        self.m, self.sigma = mean.astype(float).copy(), float(sigma)
        self.C = np.eye(n)
        self.pc, self.ps = np.zeros(n), np.zeros(n)
        self.B, self.Dg = np.eye(n), np.ones(n)
        self.gen = 0

    def ask(self) -> np.ndarray:
        self.z = self.rng.standard_normal((self.lam, self.n))
        self.y = self.z * self.Dg @ self.B.T
        X: np.ndarray = self.m + self.sigma * self.y
        return X

    def tell(self, order: np.ndarray) -> None:
        n = self.n
        ysel = self.y[order[: self.mu]]
        zsel = self.z[order[: self.mu]]
        yw = self.w @ ysel
        self.m = self.m + self.sigma * yw
        zw = self.w @ zsel
        self.ps = (1 - self.cs) * self.ps + np.sqrt(self.cs * (2 - self.cs) * self.mueff) * (self.B @ zw)
        self.gen += 1
        hs = np.linalg.norm(self.ps) / np.sqrt(1 - (1 - self.cs) ** (2 * self.gen)) < (1.4 + 2 / (n + 1)) * self.chin
        self.pc = (1 - self.cc) * self.pc + hs * np.sqrt(self.cc * (2 - self.cc) * self.mueff) * yw
        rank_mu = (ysel.T * self.w) @ ysel
        self.C = ((1 - self.c1 - self.cmu) * self.C + self.c1 * (np.outer(self.pc, self.pc)
                  + (1 - hs) * self.cc * (2 - self.cc) * self.C) + self.cmu * rank_mu)
        self.sigma *= np.exp((self.cs / self.damps) * (np.linalg.norm(self.ps) / self.chin - 1))
        self.C = (self.C + self.C.T) / 2
        ev, B = np.linalg.eigh(self.C)
        self.Dg, self.B = np.sqrt(np.maximum(ev, 1e-20)), B


def _penalised(f: np.ndarray, g: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    viol = np.sum(np.maximum(g, 0.0), axis=1)
    feas = viol <= tol
    return np.where(feas, f, 1e6 + viol), feas


def start_set(info: dict[str, Any], n_directions: int = 96) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The shipped optimizer's aimed starts for a problem built by make_problem: viewing-sphere
    starts within the resolution-limited distance, plus broadside views (where the total MSE
    is smallest: the longest image at the resolution limit). -> (cam_T_world (n,4,4),
    distances (n,), kind (n,) 0 sphere / 1 broadside, target (3,))."""
    d = info["camera"].d
    cons_max = d * info["min_feature_mm"] / _w(info) if info.get("min_feature_mm") else None
    Ts, Ds, target = aimed_starts(info["A"], info["B"], info["camera"], n_directions=n_directions,
                                  max_distance=cons_max, broadside=False)
    Tb, Db, _ = aimed_starts(info["A"], info["B"], info["camera"], n_directions=0,
                             max_distance=cons_max, broadside=True)
    kind = np.r_[np.zeros(len(Ts), int), np.ones(len(Tb), int)]
    return np.concatenate([Ts, Tb]), np.concatenate([Ds, Db]), kind, target


@dataclass(frozen=True)
class _Starts:
    """Aimed starts kept for the search: cam_T_world (n, 4, 4), distance to the target (n,),
    seed pose (n, 6), kind (n,) 0 sphere / 1 broadside / 2 given."""
    T: np.ndarray
    D: np.ndarray
    X: np.ndarray
    kind: np.ndarray


@single_threaded
def optimize_default(problem: Problem, rng: np.random.Generator | int = 0, *, starts: npt.ArrayLike | None = None,
                     n_directions: int = 96, n_runs: int = 2, population: int = 10, generations: int = 15,
                     sigma0: float = 0.005, stall: int = 6, polish: bool | None = None, polish_starts: int = 12,
                     polish_iter: int = 25, refine: int = 0,
                     coarse: bool = True,
                     feasibility_tol: float = 0.0, max_model_starts: int = 1024, screen_keep: int = 64,
                     full_starts: int = 32) -> OptimizeResult:
    """Minimise ``problem``'s objective (see the module docstring).

    polish: finish with SLSQP (planner.optimize.nlp): ``polish_iter`` iterations from the
    best point and from each of the ``polish_starts`` best distinct aimed starts, then up to
    300 (to convergence) from the 2 best of those ends; default: when the objective is the total MSE (smooth and
    cheap with the paper model; the probabilities are left to CMA-ES). From most starts
    SLSQP makes no progress (H12: 12 of 13), so many short runs find the basin that a few
    long ones miss.

    starts: optional extra camera poses cam_T_world (n, 4, 4) to consider as starts (e.g.
    from a viewing-sphere sampling). rng: Generator or seed (the only randomness is
    CMA-ES's). Returns an OptimizeResult (never raises on failure: ``feasible`` False
    when no start satisfies the constraints).
    """
    t0 = time.perf_counter()
    rng = np.random.default_rng(rng)
    ev0 = problem.evaluations
    search = coarse_problem(problem) if coarse else problem
    ev_s0 = search.evaluations
    info = problem.info
    d = info["camera"].d if "camera" in info else 25.0

    st = _feasible_starts(problem, d, starts, n_directions, feasibility_tol, max_model_starts)
    # objective: a cheap screen of every start, the search model on the best screen_keep
    screen = coarse_problem(problem, SCREEN_QUADRATURE, SCREEN_GRID) if (coarse and screen_keep) else search
    pen0, feas0, order = _rank_starts(problem, screen, search, st.X, feasibility_tol, screen_keep)
    if polish is None:
        polish = info.get("objective") == "total_mse"
    picked = _distinct_starts(st, order, max(n_runs, polish_starts if polish else 0))
    chosen = picked[:n_runs]
    if not chosen:
        return _finish(problem, None, "no start inside the bounds", 0, t0, ev0, search, ev_s0, screen)
    base, scale = st.T[chosen], st.D[chosen]
    runs, best_u, gen = _cma_search(problem, search, base, scale, [pen0[i] for i in chosen], rng, d,
                                    sigma0=sigma0, population=population, generations=generations, stall=stall,
                                    feasibility_tol=feasibility_tol)
    best, best_pen = _best_of_runs(problem, base, scale, runs, best_u, d, feasibility_tol)
    msg = (f"{len(st.X)} aimed starts ({int(feas0.sum())} feasible), {len(chosen)} CMA-ES runs, "
           f"{gen} generations")
    # The search model ranks the aimed starts only approximately: score the best of them
    # (up to full_starts, by the search model) with the problem's own model too, so the
    # result is never worse than those starts.
    top = order[:full_starts]
    fs, gs = problem.evaluate(st.X[top])
    pens, feass = _penalised(fs, gs, feasibility_tol)
    j = int(np.argmin(pens))
    if pens[j] < best_pen:
        best = (st.X[top][j], fs[j], gs[j], bool(feass[j]))
        msg += "; an aimed start scored best under the full model"
    if refine and best[3] and not polish:
        best, msg = _refine(problem, search, best, msg, refine, feasibility_tol)
    if polish:
        best, msg = _polish(problem, best, msg, [st.X[j] for j in picked[:polish_starts]], polish_iter)
    return _finish(problem, best, msg, gen, t0, ev0, search, ev_s0, screen)


def _seed_of(T: np.ndarray, d: float) -> np.ndarray:
    X: np.ndarray = seed_pose_from_cam_T_world(T, d)
    return X


def _feasible_starts(problem: Problem, d: float, starts: npt.ArrayLike | None, n_directions: int,
                     feasibility_tol: float, max_model_starts: int) -> _Starts:
    """The aimed starts (and the given ones) inside the bounds; the constraints first (cheap):
    the error model only sees the starts that satisfy them (at most ``max_model_starts``,
    evenly spread), or, when none does, the least violating ones."""
    info = problem.info
    if "A" in info:
        T0, D0, kind, target = start_set(info, n_directions)
    else:
        T0, D0, target = np.empty((0, 4, 4)), np.empty(0), np.zeros(3)
        kind = np.empty(0, int)
    if starts is not None:
        S = np.asarray(starts, float).reshape(-1, 4, 4)
        T0 = np.concatenate([T0, S])
        D0 = np.concatenate([D0, np.linalg.norm(invert(S)[:, :3, 3] - target, axis=1)])
        kind = np.r_[kind, np.full(len(S), 2)]
    if T0.shape[0] == 0:
        raise ValueError("optimize_default needs a problem built by make_problem or explicit starts")
    X0 = _seed_of(T0, d)
    inbox = np.all((X0 >= problem.lower) & (X0 <= problem.upper), axis=1)
    T0, D0, X0, kind = T0[inbox], D0[inbox], X0[inbox], kind[inbox]
    margins_fn = info.get("margins")
    if margins_fn is not None and len(X0):
        g_only = margins_fn(X0)
        viol = np.maximum(g_only, 0).sum(axis=1)
        keep = np.flatnonzero(viol <= feasibility_tol)
        if keep.size == 0:
            keep = np.argsort(viol, kind="stable")[:max_model_starts]
        elif keep.size > max_model_starts:
            keep = keep[np.linspace(0, keep.size - 1, max_model_starts).round().astype(int)]
        T0, D0, X0, kind = T0[keep], D0[keep], X0[keep], kind[keep]
    return _Starts(T0, D0, X0, kind)


def _rank_starts(problem: Problem, screen: Problem, search: Problem, X0: np.ndarray, feasibility_tol: float,
                 screen_keep: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Penalised objective of every start by the screen, the best ``screen_keep`` re-scored by
    the search model. -> (penalised objective (n,), feasible by the screen (n,), order best first)."""
    f0, g0 = screen.evaluate(X0) if len(X0) else (np.empty(0), np.empty((0, problem.n_constraints)))
    pen0, feas0 = _penalised(f0, g0, feasibility_tol)
    order = np.argsort(pen0, kind="stable")
    if screen is not search and len(order) > 0:
        head = order[:screen_keep]
        f1, g1 = search.evaluate(X0[head])
        pen1, _ = _penalised(f1, g1, feasibility_tol)
        pen0[head] = pen1
        order = np.r_[head[np.argsort(pen1, kind="stable")], order[screen_keep:]]
    return pen0, feas0, order


def _distinct_starts(st: _Starts, order: np.ndarray, n_pick: int) -> list[int]:
    """Up to ``n_pick`` starts in ``order`` with different viewing directions (or distances):
    the best start of each kind (sphere, broadside, given) first, their basins differ."""
    picked: list[int] = []
    for kd in np.unique(st.kind):
        of_kind = order[st.kind[order] == kd]
        if of_kind.size and len(picked) < n_pick:
            picked.append(int(of_kind[0]))
    for i in order:
        if int(i) in picked:
            continue
        zi = st.T[i, 2, :3]
        if all(np.dot(zi, st.T[j, 2, :3]) < np.cos(0.3) or abs(st.D[i] - st.D[j]) > 0.2 * st.D[j] for j in picked):
            picked.append(int(i))
        if len(picked) >= n_pick:
            break
    return picked


def _cma_search(problem: Problem, search: Problem, base: np.ndarray, scale: np.ndarray, start_pen: list[float],
                rng: np.random.Generator, d: float, *, sigma0: float, population: int, generations: int,
                stall: int, feasibility_tol: float) -> tuple[list[_CMA], list[np.ndarray], int]:
    """CMA-ES in the starts' local frames, all runs batched in one call per generation; a run
    stops after ``stall`` generations without progress. -> (runs, each run's best u, the
    last generation)."""
    runs = [_CMA(np.zeros(6), sigma0, population, rng) for _ in range(len(base))]
    best_u = [np.zeros(6) for _ in runs]
    best_pen = list(start_pen)
    since = [0] * len(runs)
    active = [True] * len(runs)
    gen = 0
    for gen in range(1, generations + 1):
        live = [r for r in range(len(runs)) if active[r]]
        if not live:
            break
        U = np.stack([runs[r].ask() for r in live])                     # (R, lam, 6)
        T = _local_pose(base[live][:, None], scale[live][:, None], U)
        X = _seed_of(T.reshape(-1, 4, 4), d)
        f, g = search.evaluate(X)
        out = ~np.all((X >= problem.lower) & (X <= problem.upper), axis=1)
        pen, _ = _penalised(f, g, feasibility_tol)
        pen = np.where(out, 2e6, pen).reshape(len(live), population)
        for q, r in enumerate(live):
            o = np.argsort(pen[q], kind="stable")
            runs[r].tell(o)
            if pen[q, o[0]] < best_pen[r] - 1e-12 * max(1.0, abs(best_pen[r])):
                best_pen[r], best_u[r], since[r] = pen[q, o[0]], U[q, o[0]].copy(), 0
            else:
                since[r] += 1
            if since[r] >= stall or runs[r].sigma < 1e-5:
                active[r] = False
    return runs, best_u, gen


def _best_of_runs(problem: Problem, base: np.ndarray, scale: np.ndarray, runs: list[_CMA],
                  best_u: list[np.ndarray], d: float, feasibility_tol: float) -> tuple[Best, float]:
    """Each run's best, its mean and its start re-evaluated with the problem's own model.
    -> (the best of them, its penalised objective)."""
    cand = np.concatenate([np.stack(best_u), np.stack([r.m for r in runs]), np.zeros((len(runs), 6))])
    Tc = _local_pose(np.concatenate([base] * 3)[:, None], np.concatenate([scale] * 3)[:, None],
                     cand[:, None])[:, 0]
    Xc = _seed_of(Tc, d)
    Xc = np.clip(Xc, problem.lower, problem.upper)
    f, g = problem.evaluate(Xc)
    pen, feas = _penalised(f, g, feasibility_tol)
    i = int(np.argmin(pen))
    return (Xc[i], f[i], g[i], bool(feas[i])), pen[i]


def _refine(problem: Problem, search: Problem, best: Best, msg: str, refine: int,
            feasibility_tol: float) -> tuple[Best, str]:
    """A short SLSQP on the search model from the best point; kept if the full model agrees."""
    from planner.optimize.nlp import minimize_nlp
    res = minimize_nlp(search, best[0], maxiter=refine)
    if res.feasible:
        fr, gr = problem.evaluate(res.x[None])
        if np.all(gr[0] <= feasibility_tol) and fr[0] < best[1]:
            best = (res.x, fr[0], gr[0], True)
            msg += f", SLSQP refinement ({res.iterations} iterations)"
    return best, msg


def _polish(problem: Problem, best: Best, msg: str, starts: list[np.ndarray], polish_iter: int,
            polish_long: int = 2) -> tuple[Best, str]:
    """Smooth objective: SLSQP from the CMA-ES best and from the best distinct aimed starts
    (short runs from many points, then the best one to convergence: from most aimed starts
    SLSQP makes no progress and only burns its iterations)."""
    from planner.optimize.nlp import minimize_nlp
    ends: list[tuple[float, np.ndarray]] = []
    for x in [best[0]] + starts:
        res = minimize_nlp(problem, x, maxiter=polish_iter)
        if res.feasible:
            ends.append((res.objective, res.x))
            if not best[3] or res.objective < best[1]:
                best = (res.x, res.objective, res.margins, True)
    # then to convergence from the best few ends: after 25 iterations the best end is not always
    # converged (H12 total MSE: the best end 4.162e-5 after 25 + 100 iterations, 4.0946e-5 after
    # 25 + 218; the second end reaches it too)
    ends.sort(key=lambda e: e[0])
    for _, x in ends[:polish_long]:
        res = minimize_nlp(problem, x, maxiter=300)
        if res.feasible and res.objective < best[1]:
            best = (res.x, res.objective, res.margins, True)
    msg += f", SLSQP polish from {1 + len(starts)} points, {min(polish_long, len(ends))} to convergence"
    return best, msg


def _w(info: dict[str, Any]) -> float:
    from planner.constraints import min_image_length_mm
    return min_image_length_mm(info["camera"], info.get("min_image_length"))


def _local_pose(base_T: np.ndarray, scale: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Camera poses perturbed in their own frame: u = (dp / D, dr). base (R, 1, 4, 4),
    scale (R, 1), U (R, n, 6) -> (R, n, 4, 4); the new camera is base_T_new = exp(u) applied
    on the camera side: cam_new_T_world = dT^-1 cam_T_world with dT = (rot(dr), D dp)."""
    dT = transform(matrix_from_rotvec(U[..., 3:]), U[..., :3] * scale[..., None])
    T: np.ndarray = invert(dT) @ base_T
    return T


def _finish(problem: Problem, best: Best | None, msg: str, iters: int, t0: float, ev0: int, search: Problem,
            ev_s0: int, screen: Problem) -> OptimizeResult:
    if best is None:
        x0 = 0.5 * (problem.lower + problem.upper)
        f0, g0 = problem.evaluate(x0[None])
        best = (x0, f0[0], g0[0], False)
    x, f, g, feas = best
    evals = (problem.evaluations - ev0) + (search.evaluations - ev_s0 if search is not problem else 0)
    if screen is not search:                 # the screen is built afresh in each call
        evals += screen.evaluations
    return OptimizeResult(x=np.asarray(x), objective=float(f), margins=np.asarray(g), success=bool(feas),
                          feasible=bool(feas), message=msg, evaluations=int(evals), iterations=int(iters),
                          time_s=time.perf_counter() - t0, method="default")
