"""Hemispherical test and spherical convex hull of a Gaussian map.

Two independent methods:

- :func:`spherical_convex_hull` -- seed 003 Algorithms 1 and 2 (angle span at
  a point, hemispherical test, rotating cutting plane).
- :func:`spherical_convex_hull_gnomonic` -- a cross-check that shares no code
  with the first: a linear program finds a direction c with the largest
  min_i c.p_i (the set lies in an open hemisphere iff that margin is > 0), the
  points are centrally (gnomonically) projected onto the tangent plane at c,
  where great circles become straight lines, and qhull takes the 2-D hull.

Conventions: points are unit vectors (n, 3); hull vertices are returned as
indices into the input, counter-clockwise seen from outside the sphere; for
every directed hull edge (p, q) all points r satisfy (p x q).r >= 0 (the set is
on the left of the cutting plane, seed 003 sec. 4.1.2).  A set that does not
lie in an open hemisphere has the whole sphere as its hull (seed 003 sec.
4.1.1 after Chen & Woo): ``hemispherical`` is False and ``vertices`` empty.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from .gaussian_map import tangent_frame, unit_rows

ANGLE_TOL = 1e-9  # rad: spans within this of pi count as pi (not hemispherical at that point)


@dataclass(frozen=True)
class SphericalHull:
    """hemispherical: the points lie in an open hemisphere; vertices: (F,) int
    indices, CCW seen from outside (empty when not hemispherical); method: name."""

    hemispherical: bool
    vertices: np.ndarray
    method: str

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.size)


@dataclass(frozen=True)
class AngleSpan:
    """Angle span of a set at one of its points (seed 003 sec. 4.1.1).

    span: rad in [0, 2 pi]; ``inf`` when another point is antipodal (its
    projection has no direction, and no open hemisphere holds both);
    low, high: indices of the two bounding points (-1 when undefined); low is
    the first point counter-clockwise, i.e. the next hull vertex."""

    span: float
    low: int
    high: int


def angle_span(points: np.ndarray, j: int, tol: float = ANGLE_TOL) -> AngleSpan:
    """Angle span of unit ``points`` (n, 3) at point ``j`` (seed 003 sec. 4.1.1, steps 1-3).

    1. project all points onto the principal plane of p_j (normal p_j);
    2. angles theta_i of the projected vectors p_j->p_i', span = max - min;
    3. if that is >= 180 deg, amend the angles below 180 deg by +360 deg and
       take max' - min'; AS = min of the two.

    Correction to the paper: it writes theta = acos(p_j p_i . x), which only
    covers [0, 180] deg and cannot tell the two sides of the x axis apart; the
    angle used here is the full-circle atan2 in a right-handed frame (e1, e2)
    of the plane with e1 x e2 = p_j.  The two-pass amendment is exact: a gap
    wider than 180 deg in the circular order always contains 0 or 180 deg.

    Points equal to p_j (within ``tol``) are ignored.  Ties for the low bound
    (points on one great circle through p_j) go to the farthest point, so
    points inside a hull edge are never returned as vertices.
    """
    p = points[j]
    dots = points @ p
    e1, e2 = tangent_frame(p)
    x = points @ e1
    y = points @ e2
    rho = np.hypot(x, y)
    others = np.ones(points.shape[0], dtype=bool)
    others[j] = False
    same = others & (rho <= tol) & (dots > 0)
    anti = others & (rho <= tol) & (dots < 0)
    if np.any(anti):
        return AngleSpan(np.inf, -1, -1)
    use = others & ~same
    idx = np.nonzero(use)[0]
    if idx.size == 0:
        return AngleSpan(0.0, -1, -1)
    theta = np.mod(np.arctan2(y[idx], x[idx]), 2 * np.pi)
    span = float(theta.max() - theta.min())
    if span >= np.pi - tol:
        theta = np.where(theta < np.pi, theta + 2 * np.pi, theta)
        span = min(span, float(theta.max() - theta.min()))
    lo_t, hi_t = theta.min(), theta.max()
    lo_c = np.nonzero(theta <= lo_t + tol)[0]
    hi_c = np.nonzero(theta >= hi_t - tol)[0]
    low = int(idx[lo_c[np.argmin(dots[idx[lo_c]])]])
    high = int(idx[hi_c[np.argmin(dots[idx[hi_c]])]])
    return AngleSpan(span, low, high)


def _trial_order(points: np.ndarray) -> np.ndarray:
    """Order in which Algorithm 1 tries the points: farthest from the mean
    direction first (those are likely hull vertices, so a hemispherical set is
    usually recognised at the first trial).  Only changes the running time."""
    m = points.sum(axis=0)
    if np.linalg.norm(m) < 1e-12:
        return np.arange(points.shape[0])
    return np.argsort(points @ m, kind="stable")


def hemispherical_test(points: np.ndarray, tol: float = ANGLE_TOL) -> tuple[bool, int]:
    """Seed 003 Algorithm 1 (angle-span hemispherical test, Lemma 1).

    points : (n, 3) unit vectors, n >= 1, no duplicates needed.  Returns
    (True, j) with j a point whose angle span is < 180 deg (a hull vertex), or
    (False, -1).  A single point is hemispherical.  O(n^2) worst case.
    """
    pts = unit_rows(points, "points")
    if pts.shape[0] == 1:
        return True, 0
    for j in _trial_order(pts):
        if angle_span(pts, int(j), tol).span < np.pi - tol:
            return True, int(j)
    return False, -1


def spherical_convex_hull(points: np.ndarray, tol: float = ANGLE_TOL) -> SphericalHull:
    """Seed 003 Algorithm 2: spherical convex hull by the rotating cutting plane.

    points : (n, 3) unit vectors.  Finds a first convex point with Algorithm 1,
    then repeatedly takes the low-bound point of the angle span at the current
    vertex (Lemma 2) until the first vertex comes back.  O(n F) after the first
    vertex, F = number of hull vertices.  Returns a :class:`SphericalHull`.
    """
    pts = unit_rows(points, "points")
    ok, first = hemispherical_test(pts, tol)
    if not ok:
        return SphericalHull(False, np.zeros(0, dtype=int), "rotating-plane")
    verts = [first]
    p = first
    for _ in range(pts.shape[0] + 1):
        q = angle_span(pts, p, tol).low
        if q < 0 or q == first:
            return SphericalHull(True, np.asarray(verts, dtype=int), "rotating-plane")
        if q in verts:  # numerical trouble: the walk closed on a later vertex
            raise RuntimeError("rotating cutting plane did not close on its first vertex "
                               f"(points nearly coincident within {tol} rad?)")
        verts.append(q)
        p = q
    raise RuntimeError("rotating cutting plane did not terminate")


def hemisphere_center(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Direction c (3,) maximising min_i c.p_i over unit c, by linear programming.

    points : (n, 3) unit vectors.  Solves max t s.t. p_i.c >= t, -1 <= c_k <= 1;
    returns (c / |c|, margin) with margin = min_i p_i.c/|c| (the cosine of the
    angle from c to the farthest point); margin > 0 iff the points lie in an
    open hemisphere.  (The LP optimum is not the minimal enclosing cap centre;
    it only certifies hemisphericity and gives a projection centre.)
    """
    pts = unit_rows(points, "points")
    n = pts.shape[0]
    res = linprog(c=[0, 0, 0, -1.0], A_ub=np.hstack([-pts, np.ones((n, 1))]), b_ub=np.zeros(n),
                  bounds=[(-1, 1)] * 3 + [(None, 1)], method="highs")
    if not res.success:
        raise RuntimeError(f"hemisphere LP failed: {res.message}")
    c = res.x[:3]
    nc = np.linalg.norm(c)
    if nc < 1e-12:
        return np.array([0.0, 0.0, 1.0]), -1.0
    c = c / nc
    return c, float((pts @ c).min())


def spherical_convex_hull_gnomonic(points: np.ndarray, tol: float = 1e-9) -> SphericalHull:
    """Independent spherical hull: LP hemisphere centre + gnomonic projection + qhull.

    points : (n, 3) unit vectors.  Returns a :class:`SphericalHull` with
    vertices CCW seen from outside.  Collinear (one great circle) sets give the
    two end points; coincident sets give one point.
    """
    pts = unit_rows(points, "points")
    c, margin = hemisphere_center(pts)
    if margin <= tol:
        return SphericalHull(False, np.zeros(0, dtype=int), "gnomonic")
    e1, e2 = tangent_frame(c)
    g = pts / (pts @ c)[:, None]
    xy = np.stack([g @ e1, g @ e2], axis=1)
    centered = xy - xy.mean(axis=0)
    sv = np.linalg.svd(centered, compute_uv=False) if xy.shape[0] > 1 else np.zeros(2)
    scale = max(1.0, float(np.abs(xy).max()))
    if sv[0] <= tol * scale * np.sqrt(xy.shape[0]):
        return SphericalHull(True, np.array([0]), "gnomonic")
    if xy.shape[0] < 3 or sv[1] <= tol * scale * np.sqrt(xy.shape[0]):
        _, _, vt = np.linalg.svd(centered)
        s = centered @ vt[0]
        return SphericalHull(True, np.array([int(np.argmin(s)), int(np.argmax(s))]), "gnomonic")
    hull = ConvexHull(xy)
    return SphericalHull(True, np.asarray(hull.vertices, dtype=int), "gnomonic")


def same_cycle(a: np.ndarray, b: np.ndarray) -> bool:
    """True if index sequences a and b are the same cyclic sequence (same orientation)."""
    la = [int(x) for x in a]
    lb = [int(x) for x in b]
    if len(la) != len(lb):
        return False
    if not la:
        return True
    if len(la) <= 2:
        return sorted(la) == sorted(lb)
    if la[0] not in lb:
        return False
    k = lb.index(la[0])
    return lb[k:] + lb[:k] == la
