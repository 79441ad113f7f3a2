"""Seed 003 Algorithms 1-2 (hemispherical test, spherical convex hull) against
an independent LP + gnomonic-projection hull and against constructed answers."""
import numpy as np
import pytest

from planner.structured_light.gaussian_map import (GaussianMapError, gaussian_map, sample_cap,
                                                   tangent_frame)
from planner.structured_light.spherical_hull import (angle_span, hemisphere_center, hemispherical_test,
                                                     same_cycle, spherical_convex_hull,
                                                     spherical_convex_hull_gnomonic)


def _circle(center, radius, k, phase=0.0):
    c = np.asarray(center, float) / np.linalg.norm(center)
    e1, e2 = tangent_frame(c)
    a = phase + 2 * np.pi * np.arange(k) / k
    return np.cos(radius) * c + np.sin(radius) * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2)


def _az(deg):
    a = np.radians(deg)
    return np.stack([0.5 * np.cos(a), 0.5 * np.sin(a), np.full_like(a, np.sqrt(0.75))], axis=1)


def test_angle_span_two_pass_and_low_bound():
    # points around the pole at azimuths 10, 100, 170 deg: span 160, low bound = the 10 deg point
    pts = np.vstack([[0, 0, 1.0], _az(np.array([100.0, 10.0, 170.0]))])
    s = angle_span(pts, 0)
    assert s.span == pytest.approx(np.radians(160), abs=1e-12)
    assert s.low == 2 and s.high == 3
    # 300, 20, 80 deg: the plain difference is 280 deg, the amended one 140 deg (gap across 0)
    pts = np.vstack([[0, 0, 1.0], _az(np.array([300.0, 20.0, 80.0]))])
    s = angle_span(pts, 0)
    assert s.span == pytest.approx(np.radians(140), abs=1e-12)
    assert s.low == 1 and s.high == 3
    # 10, 100, 200 deg: no half-plane holds them -> span >= 180 deg
    pts = np.vstack([[0, 0, 1.0], _az(np.array([10.0, 100.0, 200.0]))])
    assert angle_span(pts, 0).span >= np.pi


def test_hull_of_points_on_a_known_cap(rng):
    center, r, k = np.array([0.3, -0.5, 0.8]), np.radians(40), 17
    boundary = _circle(center, r, k, phase=0.3)
    inside = sample_cap(center, r * 0.97, 400, rng)
    pts = np.vstack([inside, boundary])
    rng.shuffle(pts)
    for hull in (spherical_convex_hull(pts), spherical_convex_hull_gnomonic(pts)):
        assert hull.hemispherical
        got = pts[hull.vertices]
        assert len(got) == k
        # every vertex is one of the boundary points
        assert np.all(np.max(got @ boundary.T, axis=1) > 1 - 1e-12)
    a, b = spherical_convex_hull(pts), spherical_convex_hull_gnomonic(pts)
    assert same_cycle(a.vertices, b.vertices)


@pytest.mark.parametrize("radius_deg", [3.0, 30.0, 70.0, 88.0])
def test_two_methods_agree_and_every_point_is_left_of_every_edge(rng, radius_deg):
    for _ in range(5):
        pts = sample_cap(rng.normal(size=3), np.radians(radius_deg), int(rng.integers(5, 300)), rng)
        a = spherical_convex_hull(pts)
        b = spherical_convex_hull_gnomonic(pts)
        assert a.hemispherical and b.hemispherical
        assert same_cycle(a.vertices, b.vertices), (a.vertices, b.vertices)
        v = pts[a.vertices]
        for i in range(len(v)):
            n = np.cross(v[i], v[(i + 1) % len(v)])
            assert np.all(pts @ n >= -1e-12)


def test_non_hemispherical_sets_are_detected():
    octahedron = np.vstack([np.eye(3), -np.eye(3)])
    # a ring 100 deg from the pole lies in the southern hemisphere; adding the pole puts
    # the origin inside the convex hull of the set
    wide = np.vstack([[0, 0, 1.0], _circle([0, 0, 1], np.radians(100), 9)])
    tetra = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3)
    antipodal = np.array([[0, 0, 1.0], [0.2, 0.1, 0.97], [0, 0, -1.0]])
    for pts in (octahedron, wide, tetra, antipodal):
        pts = pts / np.linalg.norm(pts, axis=1)[:, None]
        assert hemispherical_test(pts) == (False, -1)
        assert not spherical_convex_hull(pts).hemispherical
        assert not spherical_convex_hull_gnomonic(pts).hemispherical
        assert hemisphere_center(pts)[1] <= 1e-9
    near = _circle([0, 0, 1], np.radians(89), 9)              # just inside a hemisphere
    assert spherical_convex_hull(near).n_vertices == 9
    assert spherical_convex_hull_gnomonic(near).n_vertices == 9


def test_degenerate_maps_have_defined_hulls():
    # all normals equal: the map merges them into one point, hull = that point
    g = gaussian_map(np.tile([0.0, 0.6, 0.8], (50, 1)), np.ones(50))
    assert g.n_points == 1
    assert spherical_convex_hull(g.points).vertices.tolist() == [0]
    assert spherical_convex_hull_gnomonic(g.points).vertices.tolist() == [0]
    # two normals: both are vertices
    two = np.array([[0, 0, 1.0], [0, np.sin(0.5), np.cos(0.5)]])
    assert sorted(spherical_convex_hull(two).vertices.tolist()) == [0, 1]
    # points on one great-circle arc: only the two end points are vertices
    t = np.radians(np.array([5.0, -30.0, 40.0, 0.0, 12.0]))
    arc = np.stack([np.sin(t), np.zeros_like(t), np.cos(t)], axis=1)
    for hull in (spherical_convex_hull(arc), spherical_convex_hull_gnomonic(arc)):
        assert sorted(hull.vertices.tolist()) == [1, 2]
    # empty selection: a clear error
    with pytest.raises(GaussianMapError, match="empty selection"):
        gaussian_map(np.zeros((0, 3)), np.zeros(0))


def test_mesh_map_float32_scatter_is_merged_and_hulls_agree(rng):
    import trimesh

    from planner.structured_light.enclosing_circle import minimal_enclosing_cap
    from planner.structured_light.gaussian_map import gaussian_map_from_mesh, merge_normals

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=50.0)
    V, F = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    sel = np.asarray(sphere.face_normals) @ [0, 0, 1.0] >= np.cos(np.radians(50))
    g = gaussian_map_from_mesh(V.astype(np.float32).astype(float), F, sel)
    assert g.n_points == sel.sum()                         # a sphere has no two equal normals
    a, b = spherical_convex_hull(g.points), spherical_convex_hull_gnomonic(g.points)
    assert same_cycle(a.vertices, b.vertices)
    assert minimal_enclosing_cap(g.points[a.vertices], rng).radius <= np.radians(50)
    # 200 copies of a normal scattered by 1e-7 rad (float32 round-off) merge into one point
    base = np.array([0.3, 0.4, np.sqrt(0.75)])
    noisy = base + rng.normal(size=(200, 3)) * 1e-7
    noisy /= np.linalg.norm(noisy, axis=1)[:, None]
    pts, inv = merge_normals(np.vstack([noisy, [[0, 0, 1.0]]]))
    assert pts.shape[0] == 2 and np.all(inv[:200] == inv[0]) and inv[200] != inv[0]


def test_rotating_plane_does_one_angle_span_per_vertex(rng, monkeypatch):
    # O(n F): after the first convex point, one O(n) angle span per hull vertex
    import planner.structured_light.spherical_hull as sh

    calls = []
    real = sh.angle_span
    monkeypatch.setattr(sh, "angle_span", lambda pts, j, tol=sh.ANGLE_TOL: calls.append(j) or real(pts, j, tol))
    pts = np.vstack([sample_cap([0, 0, 1], 0.6, 2000, rng), _circle([0, 0, 1], 0.65, 40)])
    hull = sh.spherical_convex_hull(pts)
    assert hull.n_vertices == 40
    assert len(calls) <= 40 + 2          # first-vertex trials (1 here) + one per vertex
