"""Minimal enclosing circle on the sphere (seed 003 sec. 4.2) against brute force."""
import numpy as np
import pytest

from planner.structured_light.enclosing_circle import enclosing_cap_brute_force, minimal_enclosing_cap
from planner.structured_light.gaussian_map import GaussianMapError, sample_cap
from planner.structured_light.spherical_hull import spherical_convex_hull


def test_welzl_matches_brute_force(rng):
    for trial in range(60):
        n = int(rng.integers(1, 11))
        pts = sample_cap(rng.normal(size=3), rng.uniform(0.05, 1.5), n, rng)
        a = minimal_enclosing_cap(pts, rng)
        b = enclosing_cap_brute_force(pts)
        assert a.radius == pytest.approx(b.radius, abs=1e-9)
        assert np.arccos(np.clip(a.center @ b.center, -1, 1)) < 1e-6 or b.radius < 1e-9
        assert np.all(a.contains(pts, 1e-9))


def test_cap_of_set_equals_cap_of_hull_and_known_circle(rng):
    c = np.array([0.2, 0.3, 0.9])
    c /= np.linalg.norm(c)
    pts = sample_cap(c, np.radians(35), 500, rng)
    hull = spherical_convex_hull(pts)
    a = minimal_enclosing_cap(pts, rng)
    b = minimal_enclosing_cap(pts[hull.vertices], rng)
    assert a.radius == pytest.approx(b.radius, abs=1e-12)
    assert a.radius <= np.radians(35) + 1e-12
    # three points 120 deg apart on a 30 deg circle: the cap is that circle
    e1 = np.cross(c, [1, 0, 0]); e1 /= np.linalg.norm(e1); e2 = np.cross(c, e1)
    ang = np.radians([0, 120, 240])
    tri = np.cos(0.5) * c + np.sin(0.5) * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
    cap = minimal_enclosing_cap(tri, 1)
    assert cap.radius == pytest.approx(0.5, abs=1e-12)
    assert cap.center @ c == pytest.approx(1.0, abs=1e-12)


def test_degenerate_inputs():
    p = np.tile([0.0, 0.0, 1.0], (5, 1))
    cap = minimal_enclosing_cap(p, 0)
    assert cap.radius == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(GaussianMapError, match="antipodal"):
        minimal_enclosing_cap(np.array([[0, 0, 1.0], [0, 0, -1.0]]), 0)
    with pytest.raises(GaussianMapError, match="hemisphere"):
        minimal_enclosing_cap(np.vstack([np.eye(3), [[-1, -1, -1]]]), 0)
