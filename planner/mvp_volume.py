"""The candidate volume V_c of MVP viewpoint synthesis (seed 002 secs. 4.1-4.2, eqs. 7-10).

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

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from planner.camera import CameraModel
from planner.constraints import min_image_length_mm
from planner.geometry import transform
from planner.optics import fov_angle

if TYPE_CHECKING:
    from planner.obstacles import SweptVolume
    from planner.visibility import VisibilityModel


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


def subtended_angle(P: np.ndarray, S0: np.ndarray, S1: np.ndarray) -> np.ndarray:
    """Angle (rad) under which segment S0-S1 is seen from points P (M, 3). -> (M,)."""
    a = S0 - P
    b = S1 - P
    c = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    ang: np.ndarray = np.arccos(np.clip(c, -1.0, 1.0))
    return ang


def minimal_cone(apex: npt.ArrayLike, points: npt.ArrayLike) -> tuple[np.ndarray, float]:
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


def _meridian(P: np.ndarray, S0: np.ndarray, S1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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

    def __init__(self, A: npt.ArrayLike, B: npt.ArrayLike, camera: CameraModel, min_feature_mm: float = 1.0,
                 min_image_length: float | None = None, visibility_model: VisibilityModel | None = None,
                 occluders: Iterable[SweptVolume] = (), workspace: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
                 n_samples: int = 9) -> None:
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

    def fr_terms(self, P: npt.ArrayLike) -> np.ndarray:
        """(M, 2 n_seg + 1): torus (inside > 0), spindle (outside > 0) per segment, near."""
        P = np.asarray(P, float).reshape(-1, 3)
        cols: list[np.ndarray] = []
        for s in self.segments:
            rho, z = _meridian(P, s.S0, s.S1)
            cols.append(s.R - np.hypot(rho - s.H, z))
            cols.append(np.hypot(rho - s.Ha, z) - s.Ra)
        ends = np.concatenate([self.A, self.B])
        near = np.linalg.norm(P[:, None, :] - ends[None], axis=2).min(axis=1) - self.near_radius
        cols.append(near)
        return np.stack(cols, axis=1)

    def fr_exact(self, P: npt.ArrayLike) -> np.ndarray:
        """Exact V_FR membership by the subtended angles (no distance estimate). -> (M,) bool."""
        P = np.asarray(P, float).reshape(-1, 3)
        ok = np.ones(len(P), bool)
        for s in self.segments:
            lam = subtended_angle(P, s.S0, s.S1)
            ok &= (lam >= self.lam) & (lam <= self.alpha)
        inside: np.ndarray = ok & (self.fr_terms(P)[:, -1] > 0)
        return inside

    def sphere_term(self, P: npt.ArrayLike) -> np.ndarray:
        g: np.ndarray = np.linalg.norm(np.asarray(P, float).reshape(-1, 3) - self.centre, axis=1) - self.sphere_radius
        return g

    def front_terms(self, P: npt.ArrayLike) -> np.ndarray:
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

    def _poses(self, P: npt.ArrayLike) -> np.ndarray:
        P = np.asarray(P, float).reshape(-1, 3)
        T: np.ndarray = transform(np.broadcast_to(np.eye(3), (len(P), 3, 3)), -P)
        return T

    def visible(self, P: npt.ArrayLike) -> np.ndarray:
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

    def visibility_estimate(self, P: npt.ArrayLike) -> np.ndarray:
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

    def workspace_term(self, P: npt.ArrayLike) -> np.ndarray:
        P = np.asarray(P, float).reshape(-1, 3)
        if self.workspace is None:
            return np.full(len(P), np.inf)
        lo, hi = self.workspace
        g: np.ndarray = np.minimum((P - lo).min(axis=1), (hi - P).min(axis=1))
        return g

    def terms(self, P: npt.ArrayLike) -> dict[str, np.ndarray]:
        """All implicit functions at P (M, 3): name -> (M,) or (M, j) (> 0 inside)."""
        return {"fr": self.fr_terms(P), "fov_sphere": self.sphere_term(P), "front": self.front_terms(P),
                "visibility": self.visibility_estimate(P), "workspace": self.workspace_term(P)}

    def distance(self, P: npt.ArrayLike) -> np.ndarray:
        """Estimated distance from the boundary (> 0 inside V_c, < 0 outside). (M,)."""
        P = np.asarray(P, float).reshape(-1, 3)
        t = self.terms(P)
        d: np.ndarray = np.minimum.reduce([t["fr"].min(axis=1), t["fov_sphere"], t["front"].min(axis=1),
                                           t["visibility"], t["workspace"]])
        vis = self.visible(P)
        dist: np.ndarray = np.where(vis, d, np.minimum(d, -1e-3))
        return dist

    def contains(self, P: npt.ArrayLike) -> np.ndarray:
        """Exact membership in V_c. (M,) bool."""
        P = np.asarray(P, float).reshape(-1, 3)
        inside: np.ndarray = (self.fr_exact(P) & (self.sphere_term(P) > 0)
                              & np.all(self.front_terms(P) > 0, axis=1)
                              & (self.workspace_term(P) > 0) & self.visible(P))
        return inside


def _enclosing_sphere(X: npt.ArrayLike) -> tuple[np.ndarray, float]:
    """A small sphere containing the points (minimal enclosing sphere by a convex program)."""
    X = np.asarray(X, float)
    c0 = 0.5 * (X.min(axis=0) + X.max(axis=0))
    res = minimize(lambda c: np.max(np.sum((X - c) ** 2, axis=1)), c0, method="Nelder-Mead",
                   options={"xatol": 1e-6, "fatol": 1e-9, "maxiter": 2000})
    c = res.x if res.fun <= np.max(np.sum((X - c0) ** 2, axis=1)) else c0
    return c, float(np.sqrt(np.max(np.sum((X - c) ** 2, axis=1))))
