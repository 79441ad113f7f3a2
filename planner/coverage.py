"""Coverage: candidate sensor settings, the fewest settings measuring every entity, and
their order.

1. Candidates: camera poses on viewing spheres around aim points (the part, each
   entity, groups of entities), several radii and rolls, plus the optimizers'
   results (:func:`viewing_sphere_candidates`).
2. For each candidate the set of entities it measures at or above the threshold
   (computed by the caller's assessor: constraints hold and P >= threshold).
3. The fewest candidates covering all entities: a 0/1 set-cover program solved
   exactly with ``scipy.optimize.milp`` (HiGHS); among all covers of that size the
   one whose worst entity probability (each entity taken from its best chosen
   setting) is highest, by a second MILP with the size fixed
   (:func:`minimum_cover`).
4. Order: a closed tour from and back to the home pose, nearest neighbour then
   2-opt, on a travel-cost matrix (:func:`tour`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.optimize.threads import single_threaded
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix, csr_matrix, vstack

from planner.geometry import cam_T_world_look_at, fibonacci_sphere, invert, rz, transform
from planner.optimize.run import run_optimizer


# ------------------------------------------------------------------ candidates


def viewing_sphere_candidates(targets, radii, n_directions: int = 200, rolls=(0.0, np.pi / 2),
                              up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Look-at camera poses cam_T_world around aim points.

    targets (t, 3) aim points; radii (r,) distances (mm); directions from a Fibonacci
    sphere; each pose rolled about its optical axis by each of ``rolls`` (rad).
    -> (t * r * n_directions * len(rolls), 4, 4).
    """
    targets = np.atleast_2d(np.asarray(targets, float))
    radii = np.atleast_1d(np.asarray(radii, float))
    dirs = fibonacci_sphere(n_directions)
    eye = targets[:, None, None, :] + radii[None, :, None, None] * dirs[None, None, :, :]
    tgt = np.broadcast_to(targets[:, None, None, :], eye.shape)
    T = cam_T_world_look_at(eye.reshape(-1, 3), tgt.reshape(-1, 3), up)
    out = []
    for roll in rolls:
        out.append(transform(rz(roll), np.zeros(3)) @ T)
    return np.concatenate(out)


# ------------------------------------------------------------------ set cover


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


# ------------------------------------------------------------------ tour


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


# ================================================================ the whole plan

PER_ENTITY = ("resolution", "sensor", "focus", "visibility", "contrast", "lens")
NE = len(PER_ENTITY)
PER_POSE = ("reach", "clearance")
_FREE = 1e3      # margin of a pass/fail test that passes (never reported as binding)


@dataclass
class Assessment:
    """Candidates assessed: probability (N, k), margins (N, k, c) (<= 0 holds; scaled),
    names (c,), errors (planner.error_model.models.EntityErrors), joints (N,) list of IK solutions."""

    probability: np.ndarray
    margins: np.ndarray
    names: tuple
    errors: object
    joints: list

    @property
    def feasible(self) -> np.ndarray:
        return np.all(self.margins <= 0, axis=-1)


def assess(cam_T_part, recipe, *, visibility_model=None, cell=None, part_points=None, model=None,
           model_kw=None, chunk: int = 512, threshold: float | None = None,
           lens_tables: dict | None = None) -> Assessment:
    """Per candidate pose and entity: P (recipe's error model) and every constraint's margin.

    Margins (scaled like planner.optimize.problem, <= 0 holds): resolution, sensor (the entity's
    endpoints on the sensor), focus (the entity alone within the depth of field at the
    recipe's f-number), visibility (exact ray casting: -1000 visible, +1 hidden), contrast
    (planner.contrast: the predicted radiance difference across the edge under the camera's
    head-light against requirements.min_edge_contrast, scaled by it), reach (the
    camera and the flange stay above the fixture plane -- the part's lowest point -- by half
    the camera body's width, and the arm reaches the pose within its joint limits: -1000 / +1), clearance ((required -
    actual) / 10 mm between the camera body and the part's surface samples). Reach and
    clearance are only computed (with a ``threshold``) where some entity satisfies the
    other constraints with P >= threshold; elsewhere they are 0 (not checked).
    """
    from planner import constraints as cons
    from planner.error_model import models as error_models
    from planner.contrast import contrast_margin
    from planner.kinematics import ClearanceChecker, reachable
    from planner.mesh import mesh_from_recipe

    part = mesh_from_recipe(recipe)

    T = np.asarray(cam_T_part, float).reshape(-1, 4, 4)
    A, B = recipe.endpoints
    cam = recipe.camera
    req = recipe.requirements
    N, k = T.shape[0], A.shape[0]
    w = cons.min_image_length_mm(cam, req.min_image_length_mm)
    names = PER_ENTITY + PER_POSE
    M = np.full((N, k, len(names)), -_FREE)
    P = np.zeros((N, k))
    errs = []
    for s in range(0, N, chunk):
        Ts = T[s:s + chunk]
        sl = slice(s, s + Ts.shape[0])
        for j in range(k):
            a, b = A[j:j + 1], B[j:j + 1]
            dd = cons.image_distance_for(Ts, a, b, cam)
            M[sl, j, 0] = cons.resolution_margin(Ts, a, b, cam, req.min_feature_mm, req.min_image_length_mm,
                                                 dd)[:, 0] / w
            M[sl, j, 1] = cons.sensor_margin(Ts, a, b, cam, dd)[:, 0] / 50.0
            fn, ff = cons.focus_margins(Ts, a, b, cam)
            M[sl, j, 2] = np.maximum(fn, ff) / 100.0
        if visibility_model is not None:
            M[sl, :, 3] = np.where(visibility_model.visible(Ts), -_FREE, 1.0)
        if part is not None and req.min_edge_contrast > 0:
            M[sl, :, 4] = contrast_margin(Ts, A, B, part, req.min_edge_contrast)
        sig = edge_sigma(Ts, recipe, part) if recipe.planner.measurement_noise.model == "edge" else None
        if lens_tables is not None:
            M[sl, :, 5] = _lens_margin(Ts, A, B, cam, lens_tables)
        E = error_models.evaluate(Ts, A, B, cam, recipe.pose_error, recipe.planner.measurement_noise,
                                  recipe.accuracy_for(), model=model or recipe.planner.model,
                                  **({"rng": recipe.planner.seed, "samples": 20_000}
                                     if (model or recipe.planner.model) == "montecarlo" else {}),
                                  sigma_px=sig, **(model_kw or {}))
        if sig is not None:
            E.extra["sigma_px"] = sig
        P[sl] = np.nan_to_num(E.probability)
        errs.append(E)
    joints: list = [None] * N
    if cell is not None:
        useful = np.all(M[:, :, :NE] <= 0, axis=-1)
        if threshold is not None:
            useful &= P >= threshold
        live = np.flatnonzero(np.any(useful, axis=1))
        # the part stands on the fixture plane (its lowest point): camera and flange stay above it
        floor = (float(np.min((cell.base_T_part[:3, :3] @ np.asarray(part_points, float).T)[2]
                              + cell.base_T_part[2, 3])) if part_points is not None
                 else float(cell.base_T_part[2, 3]))
        for i in live:
            base_T_cam = cell.base_T_part @ invert(T[i])
            base_T_tcp = base_T_cam @ invert(cell.tcp_T_cam)
            above = min(base_T_cam[2, 3], base_T_tcp[2, 3]) >= floor + 0.5 * max(cell.camera_body_mm[:2])
            ok, sols = reachable(cell, T[i]) if above else (False, np.empty((0, 6)))
            M[i, :, NE] = -_FREE if ok else 1.0
            joints[i] = sols
        # poses where no entity is measurable anyway are not checked (margin 0: unknown)
        M[np.setdiff1d(np.arange(N), live), :, NE:] = 0.0
        if part_points is not None and live.size:
            need = cell.clearance_mm
            clr = ClearanceChecker(part_points, cell.camera_body_mm).clearance(T[live], need)
            M[live, :, NE + 1] = ((need - clr) / 10.0)[:, None]
    return Assessment(P, M, names, _concat_errors(errs), joints)


SIGMA_CAP_PX = 100.0    # an edge without contrast: the edge model's sd is capped here (P ~ 0)


def edge_sigma(cam_T_part, recipe, part=None, *, entities=None, image_distance_mm=None, f_number=None):
    """The ``edge`` noise model's sd (px per endpoint coordinate) for N poses and the
    recipe's entities (or ``entities``, indices): contrast from planner.contrast (the
    fallback ``contrast`` where no mesh or no two-face edge predicts it; an edge whose
    contrast vanishes or flips polarity gets SIGMA_CAP_PX), the entity's image length, and
    the blur: with the setting's optics (``image_distance_mm``, ``f_number``) the circle of
    confusion at the entity's endpoints (the larger), else the camera's allowed blur circle
    (the depth-of-field limit every candidate satisfies: conservative). -> (N, k)."""
    from planner.error_model.measurement_noise import blur_px_at, edge_sigma_px
    from planner.error_model.models import image_lengths_px
    from planner.geometry import apply

    T = np.asarray(cam_T_part, float).reshape(-1, 4, 4)
    A, B = recipe.endpoints
    if entities is not None:
        A, B = A[list(entities)], B[list(entities)]
    cam = recipe.camera
    noise = recipe.planner.measurement_noise
    Lpx = image_lengths_px(T, A, B, cam)
    if part is not None:
        from planner.contrast import edge_contrast
        c = edge_contrast(T, A, B, part)
        c = np.where(np.isinf(c), noise.contrast, c)
    else:
        c = np.full(Lpx.shape, noise.contrast)
    pitch = float(np.mean(cam.pixel_pitch_mm))
    N = cam.f_number if f_number is None else float(f_number)
    if image_distance_mm is None:
        blur = np.full(Lpx.shape, cam.c / 4.0 / pitch)
    else:
        za = apply(T[:, None], A[None])[..., 2]
        zb = apply(T[:, None], B[None])[..., 2]
        blur = np.maximum(blur_px_at(za, cam.focal_length_mm, image_distance_mm, N, pitch),
                          blur_px_at(zb, cam.focal_length_mm, image_distance_mm, N, pitch))
    sig = edge_sigma_px(Lpx, np.where(c > 0, c, 0.0), blur, N, noise)
    return np.minimum(sig, SIGMA_CAP_PX)


def _lens_margin(T, A, B, cam, lens_tables) -> np.ndarray:
    """(N, k) scaled margin (<= 0 holds) of each entity's own focus distance (seed 002 eq. 11)
    against the range the lens's focus table covers: (outside by mm) / 100."""
    from planner import optics
    D = np.asarray([row[1] for row in lens_tables["focus"]], float)
    lo, hi = float(D.min()), float(D.max())
    out = np.empty((T.shape[0], A.shape[0]))
    for j in range(A.shape[0]):
        fd = optics.solve_optics(T, A[j:j + 1], B[j:j + 1], cam).focus_distance_mm
        out[:, j] = np.where(np.isfinite(fd), np.maximum(lo - fd, fd - hi) / 100.0, 1.0)
    return out


def _concat_errors(errs):
    if len(errs) == 1:
        return errs[0]
    from planner.error_model.models import EntityErrors
    cat: dict[str, Any] = {f: np.concatenate([getattr(e, f) for e in errs]) for f in
           ("image_length_mm", "image_length_px", "dL_mm", "mean_mm", "mse_mm2", "probability", "p_lost",
            "total_mse_mm2", "measurable")}
    return EntityErrors(errs[0].model, **cat)


def _focus_ok(T, A, B, camera) -> bool:
    from planner import constraints as cons
    fn, ff = cons.focus_margins(T[None], A, B, camera)
    return bool(fn[0] <= 0 and ff[0] <= 0)


def covered_sets(asm: Assessment, T, recipe, threshold: float) -> np.ndarray:
    """covers (N, k): entity j measured at candidate i (constraints hold and P >= threshold),
    with the entities of one candidate jointly in focus (the depth of field must hold them
    all: entities are dropped, farthest from the set's median depth first, until it does)."""
    A, B = recipe.endpoints
    C = asm.feasible & (asm.probability >= threshold)
    multi = np.flatnonzero(C.sum(axis=1) >= 2)
    for i in multi:
        S = list(np.flatnonzero(C[i]))
        Xa = (T[i, :3, :3] @ A[S].T).T + T[i, :3, 3]
        Xb = (T[i, :3, :3] @ B[S].T).T + T[i, :3, 3]
        zc = 0.5 * (Xa[:, 2] + Xb[:, 2])
        while len(S) >= 2 and not _focus_ok(T[i], A[S], B[S], recipe.camera):
            med = np.median(zc)
            drop = int(np.argmax(np.abs(zc - med)))
            C[i, S[drop]] = False
            del S[drop]
            zc = np.delete(zc, drop)
    return C


def binding_constraint(asm: Assessment, j: int, threshold: float) -> tuple[str, float, str]:
    """Why entity j cannot be measured: (binding constraint, best P, reason)."""
    feas = asm.feasible[:, j]
    P = asm.probability[:, j]
    if feas.any():
        best = float(P[feas].max())
        return "probability", best, (f"best P = {best:.4f} below the threshold {threshold} at every setting "
                                     "that satisfies the constraints")
    bad = asm.margins[:, j, :] > 0
    alone = bad & (bad.sum(axis=1, keepdims=True) == 1) & (P >= threshold)[:, None]
    if alone.any():
        # the constraint that by itself rules out the most settings where P would be enough
        counts = alone.sum(axis=0)
        c = int(np.argmax(counts))
        best = float(P[alone[:, c]].max())
        return asm.names[c], best, (f"{asm.names[c]} alone rules out {int(counts[c])} candidate settings "
                                    f"that meet the threshold otherwise (best P there {best:.4f})")
    viol = np.maximum(asm.margins[:, j, :], 0.0)
    i = int(np.argmin(viol.sum(axis=1)))
    c = int(np.argmax(viol[i]))
    return asm.names[c], float(P.max()), (f"no setting satisfies the constraints; the closest violates "
                                          f"{asm.names[c]} (scaled margin {asm.margins[i, j, c]:+.3g})")


SAMPLE_SPACING_MM = 10.0     # part surface samples for the camera-body clearance


def clearance_cell(cell):
    """``cell`` (planner.kinematics.Cell) with its required clearance raised by half the
    surface-sample spacing: the samples can miss the true nearest point by up to that."""
    from planner import kinematics
    return kinematics.Cell(cell.arm, cell.tcp_T_cam, cell.base_T_part, cell.home_base_T_tcp,
                           cell.camera_body_mm, cell.clearance_mm + 0.5 * SAMPLE_SPACING_MM)


def planned_entities(asm, i: int, ents, A, B, names) -> list:
    """The plan's per-entity record (planner.plan.PlannedEntity) of candidate ``i`` of an
    assessment for the entities ``ents``: P, the error's mean and sd (sensor mm), MSE, dL,
    image length, the binding constraint and its margin, and the object mm per image mm."""
    from planner.plan import PlannedEntity
    E = asm.errors
    out = []
    for j in ents:
        mean, mse = float(E.mean_mm[i, j]), float(E.mse_mm2[i, j])
        c = int(np.argmax(asm.margins[i, j, :NE]))
        L_img = float(E.image_length_mm[i, j])
        obj = float(np.linalg.norm(B[j] - A[j])) / L_img if L_img > 0 else float("nan")
        out.append(PlannedEntity(names[j], float(asm.probability[i, j]), mean,
                                 float(np.sqrt(max(mse - mean * mean, 0.0))), mse, float(E.dL_mm[i, j]),
                                 float(E.image_length_px[i, j]), asm.names[c], float(asm.margins[i, j, c]),
                                 object_per_image=obj))
    return out


def home_joints(cell):
    """The home pose's IK solution with the smallest total joint angle, or None."""
    from planner import kinematics
    hs = kinematics.solutions_within_limits(cell.home_base_T_tcp, cell.arm)
    return hs[np.argmin(np.abs(hs).sum(axis=1))] if len(hs) else None


def nearest_joints(sols, ref):
    """The IK solution (row of ``sols``) with the smallest largest joint move from ``ref``."""
    return sols[np.argmin(np.max(np.abs(sols - ref), axis=1))]


def set_lens_command(st, op, lens_tables, cam) -> None:
    """Give a planned setting its lens commands from the cell's tables for the optics ``op``
    (planner.optics.solve_optics); raises planner.lens_calibration.LensRangeError when the
    lens cannot be set so."""
    from planner.lens_calibration import lens_command
    cmd = lens_command(lens_tables["focus"], lens_tables["aperture"], float(op.d_optimal_mm[0]),
                       float(op.a_max_mm[0]), cam.focal_length_mm, cam.c, f_number=cam.f_number)
    st.focus_counts, st.aperture_step = int(cmd.focus_counts), int(cmd.aperture_setting)
    st.focus_distance_mm, st.image_distance_mm, st.f_number = (cmd.focus_distance_mm,
                                                               cmd.image_distance_mm, cmd.f_number)


@single_threaded
def plan_recipe(recipe, *, cell=None, optimizer: str = "default", seed: int | None = None,
                progress=None, n_directions: int = 48, groups: str = "auto", ga_options=None,
                lens_tables: dict | None = None):
    """Plan a recipe: candidates, minimal cover, tour -> :class:`planner.plan.Plan`.

    cell: planner.kinematics.Cell (reachability, clearance, flange poses, tour from home)
    or None. optimizer: default | nlp | ga | de, run for the whole set, each entity and
    (groups "auto", k <= 5) each pair; its results join the viewing-sphere candidates.
    groups "aspect": instead of the pairs, the candidate groups of the part's entity-based
    aspect graph (seed 001 sec. 3.4; the maximal sets of entities visible together from
    one viewing domain), each optimized and sampled on its own viewing sphere; "none": the
    set and the single entities only.
    progress: callable(fraction, text). Deterministic for a seed (default: the recipe's).
    lens_tables: {"focus": [[counts, mm], ...], "aperture": [[step, f_number], ...]} (the cell's
    lens calibration): each setting gets its lens commands (planner.lens_calibration); a
    setting the lens cannot focus or stop down for makes its entities unmeasured (binding
    "lens").
    """
    import platform

    import scipy

    from planner import kinematics, optics
    from planner import mesh as meshmod
    from planner.geometry import invert as _inv
    from planner.optimize.default import aimed_starts
    from planner.plan import EntityRequirement, PlanBuilder as Plan, PlannedSetting, UnmeasuredEntity
    from planner.optimize.problem import problem_from_recipe

    say = progress or (lambda frac, text: None)
    seed = recipe.planner.seed if seed is None else int(seed)
    rng = np.random.default_rng(seed)
    A, B = recipe.endpoints
    names = [e.name for e in recipe.entities]
    k = len(names)
    thr = recipe.requirements.probability_threshold
    cam = recipe.camera
    say(0.0, "loading the part")
    pm = meshmod.mesh_from_recipe(recipe)
    vm = None
    if pm is not None:
        from planner.visibility import VisibilityModel
        vm = VisibilityModel(pm, A, B, names)
    pts = None
    if cell is not None and pm is not None:
        V, F = pm.mesh.vertices, pm.mesh.faces
        pts = kinematics.surface_samples(V, F, spacing_mm=SAMPLE_SPACING_MM, seed=seed)
        cell = clearance_cell(cell)

    # ---- optimizer candidates: the set, each entity, pairs
    if groups not in ("auto", "aspect", "none"):
        raise ValueError(f"groups must be auto, aspect or none, got {groups!r}")
    subsets = [list(range(k))] + ([[j] for j in range(k)] if k > 1 else [])
    extra_groups: list[list[int]] = []
    if groups == "auto" and 2 < k <= 5:
        subsets += [[i, j] for i in range(k) for j in range(i + 1, k)]
    elif groups == "aspect":
        if pm is None:
            raise ValueError("groups 'aspect' needs the part mesh (the recipe's part.mesh)")
        from planner.aspect_graph import aspect_graph_from_recipe, candidate_groups
        say(0.02, "building the aspect graph")
        graph = aspect_graph_from_recipe(recipe, part=pm)
        for grp in candidate_groups(graph):
            idx = sorted(names.index(n) for n in grp)
            if 1 < len(idx) < k and idx not in extra_groups:
                extra_groups.append(idx)
        subsets += extra_groups
    opt_T, opt_src = [], []
    for n, sub in enumerate(subsets):
        say(0.05 + 0.55 * n / len(subsets), f"optimizing {'+'.join(names[j] for j in sub)}")
        prob = problem_from_recipe(recipe, entities=sub)
        res = run_optimizer(prob, optimizer, rng, ga_options=ga_options)
        assert prob.cam_T_world_fn is not None          # problem_from_recipe sets it
        opt_T.append(prob.cam_T_world_fn(res.x[None])[0])
        opt_src.append(f"{res.method}:{'+'.join(names[j] for j in sub)}")
    # ---- viewing-sphere candidates around the set and each entity, at distances from the one
    #      where the entities fill 90 % of the sensor to the resolution limit (geometric ladder)
    say(0.6, "sampling the viewing sphere")
    from planner.constraints import min_image_length_mm
    dmax = cam.d * recipe.requirements.min_feature_mm / min_image_length_mm(cam, recipe.requirements.min_image_length_mm)
    sph = []
    for sub in [list(range(k))] + [[j] for j in range(k)] + extra_groups:
        P_ = np.concatenate([A[sub], B[sub]])
        rho = float(np.max(np.linalg.norm(P_ - P_.mean(axis=0), axis=1)))
        d_lo = max(rho * cam.d / (0.9 * float(min(cam.half_extent_mm))), 2 * cam.focal_length_mm + rho)
        T, _, _ = aimed_starts(A[sub], B[sub], cam, n_directions=n_directions, rolls=(0.0, np.pi / 2),
                               distances=np.geomspace(d_lo, max(dmax, 1.01 * d_lo), 7))
        sph.append(T)
    T_all = np.concatenate([np.array(opt_T).reshape(-1, 4, 4)] + sph)
    src = opt_src + ["sphere"] * (T_all.shape[0] - len(opt_src))
    say(0.7, f"assessing {T_all.shape[0]} candidate settings")
    asm = assess(T_all, recipe, visibility_model=vm, cell=cell, part_points=pts, threshold=thr,
                 lens_tables=lens_tables)
    covers = covered_sets(asm, T_all, recipe, thr)
    say(0.85, "choosing the fewest settings (MILP)")
    cover = minimum_cover(covers, asm.probability)
    unmeasured = []
    for j in cover.uncovered:
        b, p, why = binding_constraint(asm, int(j), thr)
        unmeasured.append(UnmeasuredEntity(names[j], p, b, why, **_best_u95(asm, T_all, recipe, int(j), b)))
    # ---- order
    chosen = list(cover.chosen)
    home_q = home_joints(cell) if cell is not None else None
    qs = []
    for i in chosen:
        sols = asm.joints[i]
        if sols is not None and len(sols):
            qs.append(nearest_joints(sols, home_q if home_q is not None else np.zeros(6)))
        else:
            qs.append(None)
    if chosen and all(q is not None for q in qs) and home_q is not None:
        Q = np.array([home_q] + qs)
        D = joint_travel_cost(Q)
        order = [chosen[i - 1] for i in tour(D, 0)[1:]]
        qmap = dict(zip(chosen, qs))
        tour_cost: float | None = tour_length(D, tour(D, 0))
    else:
        pos = np.array([_inv(T_all[i])[:3, 3] for i in chosen]).reshape(-1, 3)
        D = np.linalg.norm(pos[:, None] - pos[None], axis=-1) if chosen else np.zeros((0, 0))
        o: np.ndarray | list[int] = tour(D, 0) if chosen else []
        order = [chosen[i] for i in o]
        qmap = dict(zip(chosen, qs))
        tour_cost = tour_length(D, o) if chosen else None
    # ---- settings
    settings: list[PlannedSetting] = []
    for n, i in enumerate(order):
        ents = [j for j in range(k) if cover.assignment[j] == i]
        S = np.array(ents)
        op = optics.solve_optics(T_all[i], A[S], B[S], cam)
        pe = planned_entities(asm, i, ents, A, B, names)
        if recipe.planner.measurement_noise.model == "edge":
            pe, short = _edge_at_setting(T_all[i], ents, pe, op, recipe, pm, thr)
            for e in short:
                unmeasured.append(UnmeasuredEntity(
                    e.name, e.probability, "localisation",
                    f"at the setting's focus and f/{float(op.f_number[0]):.3g} the edge localisation "
                    f"({e.sigma_px:.3f} px) leaves P = {e.probability:.4f} below the threshold {thr}"))
            if not pe:
                continue
        st = PlannedSetting(
            index=n, cam_T_part=T_all[i], entities=pe, focus_distance_mm=float(op.focus_distance_mm[0]),
            image_distance_mm=float(op.d_optimal_mm[0]), f_number=float(op.f_number[0]),
            base_T_tcp=None if cell is None else cell.base_T_tcp_from_cam_T_part(T_all[i]),
            joints_rad=qmap.get(i), source=src[i])
        if lens_tables is not None:
            from planner.lens_calibration import LensRangeError
            try:
                set_lens_command(st, op, lens_tables, cam)
            except LensRangeError as exc:
                for e in pe:
                    unmeasured.append(UnmeasuredEntity(e.name, e.probability, "lens",
                                                       f"the lens cannot be set for its best setting: {exc}"))
                continue
        st.index = len(settings)
        settings.append(st)
    say(0.95, "error budgets and coverage intervals")
    capability = capability_of(settings, recipe)
    model = {
        "error_model": recipe.planner.model, "objective": recipe.planner.objective, "optimizer": optimizer,
        "seed": seed, "groups": groups,
        "parameters": {
            "basis": recipe.requirements.basis, "capability": recipe.requirements.capability,
            "accuracy": recipe.requirements.accuracy, "probability_threshold": thr,
            "min_feature_mm": recipe.requirements.min_feature_mm,
            "translation_var_mm2": list(recipe.pose_error.translation_var_mm2),
            "rotation_var_rad2": list(recipe.pose_error.rotation_var_rad2),
            "measurement_noise": _noise_record(recipe.planner.measurement_noise),
            "camera": {"pixel_pitch_mm": list(cam.pixel_pitch_mm), "width_px": cam.width_px,
                       "height_px": cam.height_px, "focal_length_mm": cam.focal_length_mm,
                       "f_number": cam.f_number},
        },
        "capability": capability,
        "candidates": int(T_all.shape[0]), "cover_optimal": bool(cover.optimal),
        "versions": {"viper": _viper_version(), "numpy": np.__version__, "scipy": scipy.__version__,
                     "python": platform.python_version()},
    }
    plan = Plan(recipe_name=recipe.name, recipe_digest=recipe.digest, settings=settings,
                entities=[EntityRequirement(e.name, e.nominal_mm, e.tolerance_mm, thr) for e in recipe.entities],
                unmeasured=unmeasured, model=model,
                tcp_T_cam=None if cell is None else cell.tcp_T_cam,
                base_T_part=None if cell is None else cell.base_T_part,
                home_base_T_tcp=None if cell is None else cell.home_base_T_tcp, tour_cost=tour_cost)
    say(1.0, "done")
    return plan


def _best_u95(asm, T_all, recipe, j: int, binding: str) -> dict:
    """For an entity no setting measures at the threshold because of its probability: the
    coverage half-width U95 (object mm) at the constraint-satisfying candidate with the best P,
    and the requirement it misses (the exit-3 report names both)."""
    from planner.capability import coverage_halfwidth
    feas = asm.feasible[:, j]
    if binding != "probability" or not feas.any():
        return {}
    i = int(np.flatnonzero(feas)[np.argmax(asm.probability[feas, j])])
    u = coverage_halfwidth(T_all[i], recipe, j, 0.95)
    E = asm.errors
    L_img = float(E.image_length_mm[i, j])
    opi = recipe.entities[j].length_mm / L_img if L_img > 0 else float("nan")
    return {"best_u95_mm": u if np.isfinite(u) else None,
            "requirement_mm": float(E.dL_mm[i, j] * opi)}


def _edge_at_setting(T, ents, pe, op, recipe, part, thr):
    """The edge model at the chosen setting's optics (its focus and f-number, not the
    candidate's conservative blur): each entity's sd, P, mean and sd re-evaluated. -> (kept,
    entities whose P fell below the threshold)."""
    from planner.error_model import models as error_models
    A, B = recipe.endpoints
    sig = edge_sigma(T[None], recipe, part, entities=ents, image_distance_mm=float(op.d_optimal_mm[0]),
                     f_number=float(op.f_number[0]))
    E = error_models.evaluate(T[None], A[ents], B[ents], recipe.camera, recipe.pose_error,
                              recipe.planner.measurement_noise, recipe.accuracy_for(ents), model=recipe.planner.model,
                              sigma_px=sig, **({"rng": recipe.planner.seed, "samples": 20_000}
                                               if recipe.planner.model == "montecarlo" else {}))
    kept: list = []
    short: list = []
    for n, e in enumerate(pe):
        mean, mse = float(E.mean_mm[0, n]), float(E.mse_mm2[0, n])
        e.probability = float(np.nan_to_num(E.probability[0, n]))
        e.mean_mm, e.mse_mm2 = mean, mse
        e.sd_mm = float(np.sqrt(max(mse - mean * mean, 0.0)))
        e.sigma_px = float(sig[0, n])
        (kept if e.probability >= thr else short).append(e)
    return kept, short


def _noise_record(noise) -> dict:
    """The noise model's parameters for the plan file (the edge model's image formation too)."""
    from dataclasses import asdict
    d = asdict(noise)
    return d if noise.model == "edge" else {"model": d["model"], "sigma_px": d["sigma_px"]}


def capability_of(settings, recipe) -> dict:
    """The plan's capability record (model.capability, docs/planning.md) for its settings."""
    from planner.capability import entity_record
    from planner.risk import MAX_REMEASURE, entity_risks, part_risks
    names = [e.name for e in recipe.entities]
    req = recipe.requirements
    ents = {}
    for st in settings:
        for pe in st.entities:
            j = names.index(pe.name)
            rec = entity_record(st.cam_T_part, recipe, j, pe.probability, pe.mean_mm * pe.object_per_image,
                                setting=st.index, sigma_px=pe.sigma_px)
            rec["requirement_mm"] = float(pe.dL_mm * pe.object_per_image)   # dL on the object
            psd = recipe.process_sd(j)
            rec["process_sd_mm"] = psd
            if psd is not None:
                r = entity_risks(recipe.entities[j].tolerance_mm, req.probability_threshold, psd,
                                 rec["shared_sd_mm"], rec["independent_sd_mm"])
                rec["false_reject_rate"], rec["false_accept_rate"] = r["false_reject_rate"], r["false_accept_rate"]
                rec["p_conforming"], rec["p_accept"] = r["p_conforming"], r["p_accept"]
            ents[pe.name] = rec
    out = {"basis": req.basis, "k": req.capability if req.basis == "tolerance" else None,
           "threshold": req.probability_threshold, "certified": False, "max_remeasure": MAX_REMEASURE,
           "entities": {n: ents[n] for n in names if n in ents}}
    recs = list(out["entities"].values())
    if recs and all("false_reject_rate" in r for r in recs):
        out.update(part_risks(recs))
    return out


def _viper_version() -> str:
    try:
        from importlib.metadata import version
        return version("viper")
    except Exception:   # not installed as a distribution
        return "unknown"



