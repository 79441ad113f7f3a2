"""MVP-style viewpoint synthesis (seed 002 secs. 4-5): a candidate volume V_c of camera
positions, a search for points far from its boundary, orientation by the minimal
circumscribing cone, optics, and a final check of every constraint with the real d.

Conventions as planner/constraints.py: OpenCV camera frame, origin at the front nodal
point, mm. The candidate volume is a set of implicit functions of the position p
(``> 0`` inside) whose values are signed-distance ESTIMATES (mm):

- ``fr_torus[i]``, ``fr_fov[i]`` (seed 002 eqs. 7-10, sec. 4.2): V_FR of every length-l
  end segment of every entity (sec. 4.2.2: "we position a V_FR_i at each end of the
  feature and compute their intersections"). For a segment of length l seen from p under
  the angle lambda_p, some orientation puts both endpoints in the field-of-view cone and
  images the segment at least w long exactly when ``lambda_min <= lambda_p <= alpha``
  (:func:`resolution_angle`): the best orientation puts one endpoint on the cone and the
  other toward the axis in the same meridian plane, where an image of length w subtends
  lambda_min. ``lambda_p >= lambda_min`` is the inside of the spindle torus of eqs. (7)-(8)
  (the circle of radius R = l / (2 sin lambda) whose centre is H = R cos lambda off the
  segment, swept about it); ``lambda_p <= alpha`` is the outside of the spindle of the same
  construction with lambda = alpha. Seed 002 subtracts a SPHERE of radius l / (2 sin(alpha/2))
  about the midpoint instead: that is a sufficient condition (aiming at the midpoint), not
  the exact locus, which is this spindle. The signed distance to each surface is the 2-D
  distance to its generating circle in the meridian half-plane (exact away from the axis).
- ``near``: every entity endpoint farther than f / cos(alpha/2) (the constraint functions
  need depths > f; a sliver of positions within ~f of an endpoint is given up).
- ``fov_sphere`` (step 4): outside the sphere of radius R_f / sin(alpha/2) about the
  centre of the sphere circumscribing all feature points (sufficient for the set).
- ``front[i]`` (step 5): the front half-space(s) of the faces bounding entity i (exact,
  as planner.visibility's front-side test).
- ``visibility`` (step 6): the exact ray test of planner.visibility (membership) with the
  estimate ``-smooth_margin * range`` (angular clearance times the distance to the
  entity); ``obstacles``: segments to the entity samples must miss every swept volume
  (planner.obstacles), estimate: their clearance (a lower bound: moving the camera by x
  moves no point of a sight line by more than x).
- ``workspace``: inside an optional box of allowed camera positions.

Every equation of the seed lives in its own function, cited.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from planner.camera import CameraModel
from planner.constraints import all_margins, min_image_length_mm
from planner.geometry import cam_T_world_look_at, transform
from planner.optics import fov_angle, solve_optics

# ----------------------------------------------------------- seed equations


def resolution_angle(camera: CameraModel, w: float, d: float | None = None) -> tuple[float, float]:
    """(lambda_min, alpha): the angle an image segment of length w subtends at the back nodal
    point when it lies radially with its outer end on the field-of-view circle, and the full
    field-of-view angle (seed 002 eq. (5), circle inscribed in the shorter sensor side).

    lambda_min = atan(rho/d) - atan((rho - w)/d), rho = I_min / 2 (seed 002 sec. 4.2.1,
    Fig. 12). Raises ValueError when w >= 2 rho (nothing can be resolved)."""
    d = camera.d if d is None else float(d)
    rho = min(camera.sensor_mm) / 2.0
    if w >= 2 * rho:
        raise ValueError(f"min image length {w} mm exceeds the sensor's shorter side {2 * rho} mm")
    alpha = float(fov_angle(d, 2 * rho))
    lam = float(np.arctan(rho / d) - np.arctan((rho - w) / d))
    return lam, alpha


def torus_radii(l: float, lam: float) -> tuple[float, float]:
    """seed 002 eqs. (7)-(8): R = l / (2 sin lambda), H = R cos lambda."""
    R = l / (2.0 * np.sin(lam))
    return float(R), float(R * np.cos(lam))


def torus_radii_seed(l: float, w: float, camera: CameraModel, d: float | None = None) -> tuple[float, float]:
    """seed 002 eqs. (9)-(10) as printed: R = c l / (2 w sin((pi - alpha)/2)),
    H = R (-w^2 + b^2 + c^2) / (2 b c).

    The paper leaves b and c undefined (and calls l "the width of the sensor", a slip: l is
    the minimum feature length). By the law of sines in the triangle (back nodal point,
    outer image end on the field-of-view circle, inner image end), the printed forms hold
    with b = sqrt(d^2 + rho^2) (the ray to the OUTER end) and c = sqrt(d^2 + (rho - w)^2)
    (the ray to the INNER end, opposite the angle (pi - alpha)/2). They equal
    :func:`torus_radii` at :func:`resolution_angle` (tested)."""
    d = camera.d if d is None else float(d)
    rho = min(camera.sensor_mm) / 2.0
    alpha = float(fov_angle(d, 2 * rho))
    b = np.hypot(d, rho)
    c = np.hypot(d, rho - w)
    R = c * l / (2.0 * w * np.sin((np.pi - alpha) / 2.0))
    H = R * (-w * w + b * b + c * c) / (2.0 * b * c)
    return float(R), float(H)


def fov_sphere_radius(R_f: float, alpha: float) -> float:
    """seed 002 sec. 4.2.2 / footnote 8: the field-of-view limiting sphere R_f / sin(alpha/2)."""
    return float(R_f / np.sin(alpha / 2.0))


def subtended_angle(P, S0, S1) -> np.ndarray:
    """Angle (rad) under which segment S0-S1 is seen from points P (M, 3). -> (M,)."""
    a = S0 - P
    b = S1 - P
    c = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.arccos(np.clip(c, -1.0, 1.0))


def minimal_cone(apex, points) -> tuple[np.ndarray, float]:
    """Minimal circumscribing cone (seed 002 sec. 4.4 and sec. 5 step 8): the axis v and the
    half-angle gamma/2 of the narrowest cone with apex ``apex`` (3,) containing ``points``
    (n, 3). The directions u_j must lie in an open hemisphere. Solved exactly as the convex
    program min |x| s.t. u_j . x >= 1 (then v = x / |x|, cos(gamma/2) = 1 / |x|)."""
    U = np.asarray(points, float) - np.asarray(apex, float)
    U = U / np.linalg.norm(U, axis=1, keepdims=True)
    m = U.mean(axis=0)
    m /= np.linalg.norm(m)
    if np.min(U @ m) <= 1e-9:
        raise ValueError("minimal_cone: the points do not lie in an open hemisphere seen from the apex")
    x0 = m / np.min(U @ m)
    res = minimize(lambda x: x @ x, x0, jac=lambda x: 2 * x, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda x: U @ x - 1.0, "jac": lambda x: U}],
                   options={"ftol": 1e-14, "maxiter": 200})
    x = res.x if res.success and np.all(U @ res.x >= 1 - 1e-7) else x0
    v = x / np.linalg.norm(x)
    return v, float(np.arccos(np.clip(np.min(U @ v), -1, 1)))


# ------------------------------------------------------------ the volume


@dataclass
class _Segment:
    entity: int
    S0: np.ndarray
    S1: np.ndarray
    R: float
    H: float
    Ra: float
    Ha: float


def _meridian(P, S0, S1):
    m = 0.5 * (S0 + S1)
    e = (S1 - S0) / np.linalg.norm(S1 - S0)
    q = P - m
    z = q @ e
    rho = np.linalg.norm(q - np.outer(z, e), axis=1)
    return rho, z


class CandidateVolume:
    """V_c of seed 002 sec. 5 steps 1-6 for entities A->B (k, 3).

    camera, min_feature_mm (l), min_image_length (w, default the pixel diagonal);
    visibility_model: planner.visibility.VisibilityModel of the same entities (None: no
    part occlusion, no front half-spaces); occluders: swept volumes (planner.obstacles);
    workspace: (lo (3,), hi (3,)) box of allowed camera positions; n_samples: points per
    entity for the ray tests. d = the camera's d (seed 002's d ~ f); step 10 re-checks.
    """

    def __init__(self, A, B, camera: CameraModel, min_feature_mm: float = 1.0, min_image_length=None,
                 visibility_model=None, occluders=(), workspace=None, n_samples: int = 9):
        self.A = np.asarray(A, float).reshape(-1, 3)
        self.B = np.asarray(B, float).reshape(-1, 3)
        self.camera = camera
        self.l = float(min_feature_mm)
        self.w = min_image_length_mm(camera, min_image_length)
        self.lam, self.alpha = resolution_angle(camera, self.w)
        self.vm = visibility_model
        self.occluders = list(occluders)
        self.workspace = None if workspace is None else (np.asarray(workspace[0], float),
                                                         np.asarray(workspace[1], float))
        self.n_samples = int(n_samples)
        self.segments: list[_Segment] = []
        for i, (a, b) in enumerate(zip(self.A, self.B)):
            L = float(np.linalg.norm(b - a))
            u = (b - a) / L
            ends = [(a, b)] if L <= self.l * (1 + 1e-9) else [(a, a + self.l * u), (b - self.l * u, b)]
            for s0, s1 in ends:
                ls = float(np.linalg.norm(s1 - s0))
                R, H = torus_radii(ls, self.lam)
                Ra, Ha = torus_radii(ls, self.alpha)
                self.segments.append(_Segment(i, s0, s1, R, H, Ra, Ha))
        pts = np.concatenate([self.A, self.B])
        self.centre, self.R_f = _enclosing_sphere(pts)
        self.sphere_radius = fov_sphere_radius(self.R_f, self.alpha)
        self.near_radius = camera.focal_length_mm / np.cos(self.alpha / 2.0)
        self.samples = (self.A[:, None, :] + np.linspace(0, 1, self.n_samples)[None, :, None]
                        * (self.B - self.A)[:, None, :])

    # ------------------------------------------------------------ terms
    @property
    def reach(self) -> float:
        """Largest distance from the centre of any point of V_FR (footnote 8's H + R)."""
        return float(min(np.linalg.norm(0.5 * (s.S0 + s.S1) - self.centre) + s.H + s.R for s in self.segments))

    def fr_terms(self, P) -> np.ndarray:
        """(M, 2 n_seg + 1): torus (inside > 0), spindle (outside > 0) per segment, near."""
        P = np.asarray(P, float).reshape(-1, 3)
        cols = []
        for s in self.segments:
            rho, z = _meridian(P, s.S0, s.S1)
            cols.append(s.R - np.hypot(rho - s.H, z))
            cols.append(np.hypot(rho - s.Ha, z) - s.Ra)
        ends = np.concatenate([self.A, self.B])
        near = np.linalg.norm(P[:, None, :] - ends[None], axis=2).min(axis=1) - self.near_radius
        cols.append(near)
        return np.stack(cols, axis=1)

    def fr_exact(self, P) -> np.ndarray:
        """Exact V_FR membership by the subtended angles (no distance estimate). -> (M,) bool."""
        P = np.asarray(P, float).reshape(-1, 3)
        ok = np.ones(len(P), bool)
        for s in self.segments:
            lam = subtended_angle(P, s.S0, s.S1)
            ok &= (lam >= self.lam) & (lam <= self.alpha)
        return ok & (self.fr_terms(P)[:, -1] > 0)

    def sphere_term(self, P) -> np.ndarray:
        return np.linalg.norm(np.asarray(P, float).reshape(-1, 3) - self.centre, axis=1) - self.sphere_radius

    def front_terms(self, P) -> np.ndarray:
        """(M, k) signed distance to the front half-space(s) of each entity (> 0 in front)."""
        P = np.asarray(P, float).reshape(-1, 3)
        out = np.full((len(P), len(self.A)), np.inf)
        if self.vm is None:
            return out
        mid = 0.5 * (self.A + self.B)
        for i, ef in enumerate(self.vm.faces):
            if ef.kind not in ("face", "convex", "concave"):
                continue
            s = (P - mid[i]) @ ef.normals.T
            out[:, i] = s[:, 0] if ef.kind == "face" else (s.max(axis=1) if ef.kind == "convex" else s.min(axis=1))
        return out

    def _poses(self, P):
        P = np.asarray(P, float).reshape(-1, 3)
        return transform(np.broadcast_to(np.eye(3), (len(P), 3, 3)), -P)

    def visible(self, P) -> np.ndarray:
        """Exact: every entity visible (part mesh) and no sight line through an obstacle. (M,) bool."""
        P = np.asarray(P, float).reshape(-1, 3)
        ok = np.ones(len(P), bool)
        if self.vm is not None:
            ok &= np.all(self.vm.visible(self._poses(P), n_samples=self.n_samples), axis=1)
        for occ in self.occluders:
            S = self.samples.reshape(-1, 3)
            hit = occ.occludes(np.repeat(P, len(S), 0), np.tile(S, (len(P), 1))).reshape(len(P), -1)
            ok &= ~hit.any(axis=1)
        return ok

    def visibility_estimate(self, P) -> np.ndarray:
        """Signed distance estimate of the visibility part (mm, > 0 visible)."""
        P = np.asarray(P, float).reshape(-1, 3)
        est = np.full(len(P), np.inf)
        S = self.samples.reshape(-1, 3)
        rng_ = np.linalg.norm(P[:, None, :] - S[None], axis=2).min(axis=1)
        if self.vm is not None:
            sm = self.vm.smooth_margin(self._poses(P), n_samples=self.n_samples)   # rad, <= 0 visible
            est = np.minimum(est, (-sm.max(axis=1)) * rng_)
        for occ in self.occluders:
            cl = occ.clearance(np.repeat(P, len(S), 0), np.tile(S, (len(P), 1))).reshape(len(P), -1)
            est = np.minimum(est, cl.min(axis=1))
        return est

    def workspace_term(self, P) -> np.ndarray:
        P = np.asarray(P, float).reshape(-1, 3)
        if self.workspace is None:
            return np.full(len(P), np.inf)
        lo, hi = self.workspace
        return np.minimum((P - lo).min(axis=1), (hi - P).min(axis=1))

    def terms(self, P) -> dict:
        """All implicit functions at P (M, 3): name -> (M,) or (M, j) (> 0 inside)."""
        return {"fr": self.fr_terms(P), "fov_sphere": self.sphere_term(P), "front": self.front_terms(P),
                "visibility": self.visibility_estimate(P), "workspace": self.workspace_term(P)}

    def distance(self, P) -> np.ndarray:
        """Estimated distance from the boundary (> 0 inside V_c, < 0 outside). (M,)."""
        P = np.asarray(P, float).reshape(-1, 3)
        t = self.terms(P)
        d = np.minimum.reduce([t["fr"].min(axis=1), t["fov_sphere"], t["front"].min(axis=1),
                               t["visibility"], t["workspace"]])
        vis = self.visible(P)
        return np.where(vis, d, np.minimum(d, -1e-3))

    def contains(self, P) -> np.ndarray:
        """Exact membership in V_c. (M,) bool."""
        P = np.asarray(P, float).reshape(-1, 3)
        return (self.fr_exact(P) & (self.sphere_term(P) > 0) & np.all(self.front_terms(P) > 0, axis=1)
                & (self.workspace_term(P) > 0) & self.visible(P))


def _enclosing_sphere(X) -> tuple[np.ndarray, float]:
    """A small sphere containing the points (minimal enclosing sphere by a convex program)."""
    X = np.asarray(X, float)
    c0 = 0.5 * (X.min(axis=0) + X.max(axis=0))
    res = minimize(lambda c: np.max(np.sum((X - c) ** 2, axis=1)), c0, method="Nelder-Mead",
                   options={"xatol": 1e-6, "fatol": 1e-9, "maxiter": 2000})
    c = res.x if res.fun <= np.max(np.sum((X - c0) ** 2, axis=1)) else c0
    return c, float(np.sqrt(np.max(np.sum((X - c) ** 2, axis=1))))


# ---------------------------------------------------------------- search


def fibonacci_sphere(n: int, rotation=None) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    phi = np.pi * (1 + 5 ** 0.5) * i
    U = np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)
    return U if rotation is None else U @ np.asarray(rotation).T


def probe_points(cv: CandidateVolume, n_dir: int = 200, n_rad: int = 8, rng=None) -> np.ndarray:
    """Probe positions: directions x radii from inside the field-of-view sphere out to V_FR's reach."""
    from scipy.spatial.transform import Rotation
    rng = np.random.default_rng(rng)
    U = fibonacci_sphere(n_dir, Rotation.random(random_state=rng).as_matrix())
    r_hi = max(cv.reach, 1.01 * cv.sphere_radius)
    r_lo = min(0.5 * cv.sphere_radius, 1.5 * cv.R_f + cv.near_radius)
    radii = np.geomspace(r_lo, r_hi, n_rad)
    P = (cv.centre + radii[:, None, None] * U[None]).reshape(-1, 3)
    if cv.workspace is not None:          # and a grid over the allowed camera positions
        lo, hi = cv.workspace
        g = [np.linspace(lo[j], hi[j], 9) for j in range(3)]
        P = np.concatenate([P, np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 3)])
    return P


def farthest_points(cv: CandidateVolume, n_starts: int = 6, rng=None, iterations: int = 40,
                    probes=None) -> tuple[np.ndarray, np.ndarray, int]:
    """Seed 002 sec. 4.4 / step 7: several starts, each climbed to a local maximum of the
    distance from V_c's boundary (batched compass search on the distance estimate).
    -> (points (s, 3), distances (s,), evaluations)."""
    P0 = probe_points(cv, rng=rng) if probes is None else probes
    D0 = cv.distance(P0)
    evals = len(P0)
    order = np.argsort(-D0, kind="stable")
    chosen = []
    for i in order:
        u = P0[i] - cv.centre
        u /= np.linalg.norm(u)
        if all(u @ ((P0[j] - cv.centre) / np.linalg.norm(P0[j] - cv.centre)) < np.cos(np.radians(20))
               for j in chosen):
            chosen.append(int(i))
        if len(chosen) >= n_starts:
            break
    X = P0[chosen].copy()
    D = D0[chosen].copy()
    step = np.full(len(X), 0.1 * cv.sphere_radius)
    dirs = np.concatenate([np.eye(3), -np.eye(3)])
    for _ in range(iterations):
        C = X[:, None, :] + step[:, None, None] * dirs[None]
        DC = cv.distance(C.reshape(-1, 3)).reshape(len(X), 6)
        evals += len(X) * 6
        j = DC.argmax(axis=1)
        better = DC[np.arange(len(X)), j] > D + 1e-9
        X[better] = C[np.arange(len(X)), j][better]
        D[better] = DC[np.arange(len(X)), j][better]
        step[~better] *= 0.5
        if np.all(step < 1e-3 * cv.sphere_radius):
            break
    return X, D, evals


# ------------------------------------------------------- orientation etc.


@dataclass
class Viewpoint:
    """One MVP solution. cam_T_world (4, 4); distance: the position's estimated clearance from
    V_c's boundary (mm); cone_half_angle (rad); margins: planner.constraints.all_margins at
    the real d (step 10); satisfied: all of them hold (and no obstacle occludes)."""

    position: np.ndarray
    cam_T_world: np.ndarray
    distance: float
    cone_half_angle: float
    optics: dict
    margins: dict
    satisfied: bool
    notes: list = field(default_factory=list)


def _roll_pose(p, v, roll):
    up0 = np.array([0.0, 0.0, 1.0]) if abs(v[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    T = cam_T_world_look_at(p, p + v, up0)
    c, s = np.cos(roll), np.sin(roll)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    out = T.copy()
    out[:3, :3] = Rz @ T[:3, :3]
    out[:3, 3] = Rz @ T[:3, 3]
    return out


def orient(cv: CandidateVolume, p) -> tuple[np.ndarray, float, list]:
    """Step 8: the axis of the minimal circumscribing cone, the roll that fits the sensor
    rectangle best; if resolution or the field of view fail there, a small orientation
    search (Nelder-Mead on the worst scaled margin). -> (cam_T_world, cone half-angle, notes)."""
    from planner.constraints import fov_cone_margin, resolution_margin, sensor_margin
    A, B, cam = cv.A, cv.B, cv.camera
    v, half = minimal_cone(p, np.concatenate([A, B]))
    rolls = np.linspace(0, np.pi, 19)
    Ts = np.stack([_roll_pose(p, v, r) for r in rolls])
    sm = sensor_margin(Ts, A, B, cam, image_distance="camera").max(axis=1)
    T = Ts[int(np.argmin(sm))]
    notes = []

    def worst(T_):
        r = resolution_margin(T_, A, B, cam, cv.l, cv.w, image_distance="camera") / cv.w
        f = fov_cone_margin(T_, A, B, cam, image_distance="camera") / 10.0
        return float(max(r.max(), f.max()))

    if worst(T) > 0:
        notes.append("cone axis fails resolution/field of view: orientation search")

        e1, e2 = _perp(v)
        roll0 = rolls[int(np.argmin(sm))]

        def pose_of(q):
            vv = v + q[0] * e1 + q[1] * e2
            return _roll_pose(p, vv / np.linalg.norm(vv), roll0 + q[2])

        res = minimize(lambda q: worst(pose_of(q)), np.zeros(3), method="Nelder-Mead",
                       options={"xatol": 1e-6, "fatol": 1e-9, "maxiter": 600, "initial_simplex":
                                np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.2]])})
        T = pose_of(res.x)
    return T, half, notes


def _perp(v):
    a = np.array([1.0, 0, 0]) if abs(v[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(v, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(v, e1)


def verify(cv: CandidateVolume, T, fixed_image_distance: bool = False) -> tuple[dict, dict, bool]:
    """Steps 9-10: optics (seed 002 eqs. 11-12 via planner.optics.solve_optics) and every
    constraint with the actual d (d_optimal), exact visibility and the obstacles."""
    opt = solve_optics(T, cv.A, cv.B, cv.camera)
    optics = {k: float(getattr(opt, k)[0]) for k in ("d_optimal_mm", "a_max_mm", "f_number_min", "f_number",
                                                       "focus_distance_mm", "depth_near_mm", "depth_far_mm")}
    m = all_margins(T, cv.A, cv.B, cv.camera, cv.l, cv.w, image_distance="camera" if fixed_image_distance else None,
                    visibility_model=cv.vm, visibility="exact", n_samples=cv.n_samples)
    ok = bool(m["satisfied"][0])
    if cv.occluders:
        ok &= _obstacles_clear(cv, np.linalg.inv(T)[:3, 3])
    margins = {k: np.asarray(v)[0] for k, v in m.items()}
    return optics, margins, ok


def _obstacles_clear(cv, pos) -> bool:
    S = cv.samples.reshape(-1, 3)
    for occ in cv.occluders:
        if occ.occludes(np.repeat(pos[None], len(S), 0), S).any():
            return False
    return True


def synthesize(cv: CandidateVolume, n_starts: int = 6, rng=None, fixed_image_distance: bool = False,
               backup_steps: int = 8) -> tuple[list, dict]:
    """The 10 steps of seed 002 sec. 5 on a candidate volume. -> (viewpoints sorted with the
    satisfied ones first and then by distance, info {evaluations, probes}).
    fixed_image_distance: verify with the camera's d (a fixed-focus lens) instead of d_optimal."""
    probes = probe_points(cv, rng=rng)
    X, D, evals = farthest_points(cv, n_starts=n_starts, rng=rng, probes=probes)
    out = []
    for p, dist in zip(X, D):
        try:
            T, half, notes = orient(cv, p)
        except ValueError as exc:            # e.g. the position sits among the features
            out.append(Viewpoint(np.asarray(p), np.eye(4), float(dist), float("nan"), {}, {}, False,
                                 [f"no orientation: {exc}"]))
            continue
        optics, margins, ok = verify(cv, T, fixed_image_distance)
        if not ok and dist > 0:
            # seed 002 sec. 4.5, third option: back the camera up along v and re-check
            v = T[2, :3]
            for s in range(1, backup_steps + 1):
                p2 = p - v * (0.05 * s * np.linalg.norm(p - cv.centre))
                try:
                    T2, half2, n2 = orient(cv, p2)
                except ValueError:
                    continue
                o2, m2, ok2 = verify(cv, T2, fixed_image_distance)
                if ok2:
                    p, T, half, optics, margins, ok = p2, T2, half2, o2, m2, True
                    notes += n2 + [f"backed up {s * 5} % along the axis for the real d"]
                    break
        out.append(Viewpoint(np.asarray(p), T, float(dist), half, optics, margins, ok, notes))
    out.sort(key=lambda s: (not s.satisfied, -s.distance))
    return out, {"evaluations": evals, "probes": probes}


# ----------------------------------------------------------- diagnostics


def lens_diagnostics(cv: CandidateVolume, probes=None, rng=None) -> list[str]:
    """Seed 002 sec. 4.3: what an empty or tiny candidate volume says about the lens, in words
    an engineer can act on. Evaluated on 15 000 probe positions (1500 directions x 10 radii,
    plus ``probes``) and footnote 8's exact test; a region thinner than the probe spacing
    (about 5 degrees) can be missed, so the messages say "probed"."""
    P = probe_points(cv, n_dir=1500, n_rad=10, rng=rng)
    if probes is not None:
        P = np.concatenate([P, probes])
    f = cv.camera.focal_length_mm
    msgs = []
    fr_each = []
    for s in cv.segments:
        lam = subtended_angle(P, s.S0, s.S1)
        fr_each.append((lam >= cv.lam) & (lam <= cv.alpha))
    fr = np.all(fr_each, axis=0) & (cv.fr_terms(P)[:, -1] > 0)
    out_sphere = cv.sphere_term(P) > 0
    front = np.all(cv.front_terms(P) > 0, axis=1)
    vis = front & cv.visible(P) & (cv.workspace_term(P) > 0)
    too_short = cv.reach <= cv.sphere_radius
    if too_short or (fr.any() and not (fr & out_sphere).any()):
        msgs.append(f"focal length too short ({f:g} mm): to resolve {cv.l:g} mm features the camera must be "
                    f"within {cv.reach:.0f} mm of them, but to hold them all in the field of view it must be at "
                    f"least {cv.sphere_radius:.0f} mm away (seed 002 footnote 8). Use a longer lens (this helps while "
                    f"the focal length is short against the sensor), a sensor with more pixels, or split the "
                    f"entities into smaller groups.")
    elif not fr.any():
        msgs.append(f"the per-entity resolution/field-of-view regions do not overlap: a denser sensor (smaller "
                    f"pixels) or a longer lens than {f:g} mm is needed, or split the entities into groups.")
    if vis.any() and not (vis & out_sphere).any():
        msgs.append(f"focal length too long ({f:g} mm): the field of view forces the camera beyond "
                    f"{cv.sphere_radius:.0f} mm, where the features are occluded or outside the workspace. Use a "
                    f"shorter lens.")
    elif not vis.any():
        msgs.append("no probed position sees all entities at once (or they are blocked by obstacles over the "
                    "whole interval): split the entity set (see `viper aspect` for groups that share a view) "
                    "or plan a shorter time interval.")
    if not msgs and not (fr & out_sphere & vis).any():
        msgs.append("resolution, field of view and visibility can each be met but not at one position: the "
                    "feature set is too large for one viewpoint (or the time interval too long); partition it.")
    return msgs
