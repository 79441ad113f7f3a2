"""Minimal enclosing circle (spherical cap) of points on the unit sphere.

Seed 003 sec. 4.2: the laser direction of the near-optimal setup is the centre
of the smallest circle on the sphere that encloses the Gaussian map; its
angular radius is the minimal possible maximum laser incidence angle.  The
paper cites an O(n log n) method; this is Welzl's randomised incremental
algorithm (expected O(n)) with spherical primitives, valid for points in an
open hemisphere (then the minimal cap is unique and has radius < 90 deg).
:func:`enclosing_cap_brute_force` checks it on small sets.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from .gaussian_map import GaussianMapError, unit_rows


@dataclass(frozen=True)
class Cap:
    """Spherical cap: unit ``center`` (3,) and angular ``radius`` (rad)."""

    center: np.ndarray
    radius: float

    def contains(self, pts: np.ndarray, tol: float = 1e-12) -> np.ndarray:
        """(n,) bool for unit pts (n, 3)."""
        inside: np.ndarray = pts @ self.center >= np.cos(self.radius) - tol
        return inside


def _cap1(p: np.ndarray) -> Cap:
    return Cap(p.copy(), 0.0)


def _cap2(p: np.ndarray, q: np.ndarray) -> Cap:
    m = p + q
    nm = np.linalg.norm(m)
    if nm < 1e-12:
        raise GaussianMapError("antipodal normals: no open hemisphere holds them")
    c = m / nm
    return Cap(c, float(np.arccos(np.clip(c @ p, -1, 1))))


def _cap3(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> Cap:
    n = np.cross(q - p, r - p)
    nn = np.linalg.norm(n)
    if nn < 1e-14:  # collinear on a great circle: the widest pair decides
        best = max((_cap2(a, b) for a, b in ((p, q), (p, r), (q, r))), key=lambda c: c.radius)
        return best
    n = n / nn
    if n @ p < 0:
        n = -n
    return Cap(n, float(np.arccos(np.clip(n @ p, -1, 1))))


def minimal_enclosing_cap(points: np.ndarray, rng: np.random.Generator | int | None = 0,
                          tol: float = 1e-12) -> Cap:
    """Smallest spherical cap containing all unit ``points`` (n, 3), n >= 1.

    Welzl's algorithm (iterative, move-to-front free form) on a random
    permutation from ``rng`` (Generator or seed).  Requires the points to lie
    in an open hemisphere (check with the hull first); raises
    GaussianMapError when the enclosing cap would reach 90 deg or more.
    """
    pts = unit_rows(points, "points")
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    pts = pts[gen.permutation(pts.shape[0])]
    n = pts.shape[0]
    cap = _cap1(pts[0])
    for i in range(1, n):
        if cap.contains(pts[i:i + 1], tol)[0]:
            continue
        cap = _cap1(pts[i])
        for j in range(i):
            if cap.contains(pts[j:j + 1], tol)[0]:
                continue
            cap = _cap2(pts[i], pts[j])
            bad = np.nonzero(~cap.contains(pts[:j], tol))[0]
            while bad.size:
                k = int(bad[0])
                cap = _cap3(pts[i], pts[j], pts[k])
                nxt = np.nonzero(~cap.contains(pts[k + 1:j], tol))[0]
                bad = nxt + k + 1
    if cap.radius >= np.pi / 2 - 1e-9 or not np.all(cap.contains(pts, 1e-9)):
        raise GaussianMapError("the normals do not fit in an open hemisphere "
                               f"(enclosing circle radius {np.degrees(cap.radius):.3f} deg)")
    return cap


def enclosing_cap_brute_force(points: np.ndarray, tol: float = 1e-10) -> Cap:
    """Reference: try every cap through 1, 2 or 3 points, keep the smallest that
    contains all.  points (n, 3) unit, n small (O(n^4))."""
    pts = unit_rows(points, "points")
    best: Cap | None = None
    cands = [_cap1(p) for p in pts]
    cands += [_cap2(pts[a], pts[b]) for a, b in combinations(range(len(pts)), 2)]
    cands += [_cap3(pts[a], pts[b], pts[c]) for a, b, c in combinations(range(len(pts)), 3)]
    for c in cands:
        if np.all(c.contains(pts, tol)) and (best is None or c.radius < best.radius):
            best = c
    assert best is not None
    return best
