"""Entity-based aspect graph (seed 001 sec. 3.4): cube, stepped block, agreement with the
exact visibility test, bad input."""
from __future__ import annotations

import os
from collections import Counter

import numpy as np
import pytest
import trimesh

from controller.recipe import load_recipe
from planner.aspect_graph import (AspectGraphError, aspect_graph_from_recipe, build_aspect_graph,
                                  candidate_groups, partition_planes)
from planner.geometry import transform
from planner.mesh import mesh_from_arrays, mesh_from_recipe
from planner.visibility import VisibilityModel

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
STEPPED = os.path.join(ROOT, "config", "recipes", "stepped_block.yaml")
POCKET = os.path.join(ROOT, "config", "recipes", "pocket_block.yaml")


def _cube():
    box = trimesh.creation.box(extents=(100, 100, 100))
    pm = mesh_from_arrays(box.vertices, box.faces)
    # one entity (a segment inside the face) per face: +z, -z, +x, -x, +y, -y
    A = np.array([[-20, 0, 50], [-20, 0, -50], [50, -20, 0], [-50, -20, 0], [0, 50, -20], [0, -50, -20]], float)
    B = A.copy()
    B[0, 0] = B[1, 0] = 20
    B[2, 1] = B[3, 1] = 20
    B[4, 2] = B[5, 2] = 20
    return pm, A, B, ["+z", "-z", "+x", "-x", "+y", "-y"]


@pytest.fixture(scope="module")
def cube_graph():
    pm, A, B, names = _cube()
    return build_aspect_graph(pm, A, B, names, centre=np.zeros(3), radius=300.0)


def test_cube_domains(cube_graph):
    g = cube_graph
    # from a sphere of radius 300 > 50 sqrt(3), every face, edge and corner region exists:
    # 6 domains with one face, 12 with two adjacent faces, 8 with three
    assert len(g.domains) == 26
    assert Counter(len(d.visible) for d in g.domains) == {1: 6, 2: 12, 3: 8}
    opposite = {"+z": "-z", "+x": "-x", "+y": "-y", "-z": "+z", "-x": "+x", "-y": "+y"}
    for d in g.domains:
        assert not any(opposite[a] in d.visible for a in d.visible)     # never two opposite faces
    assert len({frozenset(d.visible) for d in g.domains}) == 26
    # adjacency: face-domain <-> 4 edge-domains, edge <-> 2 corners; 6*4 + 8*3 = 48 pairs
    assert len(g.adjacency) == 48
    for i, j in g.adjacency:
        a, b = set(g.domains[i].visible), set(g.domains[j].visible)
        assert (a < b or b < a) and abs(len(a) - len(b)) == 1
    # each axis direction lies in the domain of that face alone
    for axis, name in ((np.array([0, 0, 1.0]), "+z"), (np.array([-1.0, 0, 0]), "-x"), (np.array([0, -1.0, 0]), "-y")):
        d = g.domain_of(300 * axis[None])[0]
        assert g.domains[d].visible == (name,)
    assert all(len(d.boundary) >= 1 for d in g.domains)


def test_cube_area_fractions_match_geometry(cube_graph):
    # independent: a point of the sphere sees face +x exactly when x > 50
    g = cube_graph
    one = [d for d in g.domains if d.visible == ("+x",)][0]
    # cap x > 50 minus the parts with |y| > 50 or |z| > 50, by Monte Carlo
    rng = np.random.default_rng(3)
    U = rng.normal(size=(200000, 3))
    U = 300 * U / np.linalg.norm(U, axis=1, keepdims=True)
    frac = np.mean((U[:, 0] > 50) & (np.abs(U[:, 1]) < 50) & (np.abs(U[:, 2]) < 50))
    assert one.area_fraction == pytest.approx(frac, abs=0.004)


def test_candidate_groups_cube(cube_graph):
    groups = candidate_groups(cube_graph)
    assert len(groups) == 8 and all(len(g) == 3 for g in groups)      # the corner views


def _dir_point(g, v):
    v = np.asarray(v, float)
    return g.centre + g.radius * v / np.linalg.norm(v)


@pytest.fixture(scope="module")
def stepped_graph():
    return aspect_graph_from_recipe(load_recipe(STEPPED))


def test_stepped_block_visible_sets(stepped_graph):
    g = stepped_graph
    sets = {d.visible for d in g.domains}
    # hand-derived (see the recipe's comment for the entities):
    # above, a little right of the riser: everything but e7 (front-right vertical edge needs y < 0 or x > 300)
    d = g.domain_of(_dir_point(g, [0.3, 0.1, 1.0])[None])[0]
    assert g.domains[d].visible == ("e1", "e2", "e3", "e4", "e5", "e6")
    # front-right-above: all seven
    d = g.domain_of(_dir_point(g, [0.2, -1.0, 0.4])[None])[0]
    assert g.domains[d].visible == ("e1", "e2", "e3", "e4", "e5", "e6", "e7")
    # from the left, a little behind and above: only the two top edges of the high part
    d = g.domain_of(_dir_point(g, [-1.0, 0.2, 0.3])[None])[0]
    assert g.domains[d].visible == ("e1", "e2")
    # from below-behind nothing
    assert () in sets
    # the concave edge e3 is never seen without e2 (both need x > 150 and z above the step's top)
    assert all("e2" in s for s in sets if "e3" in s)
    assert candidate_groups(g) == [["e1", "e2", "e3", "e4", "e5", "e6", "e7"]]
    assert g.never_visible == ()


@pytest.mark.parametrize("recipe", [STEPPED, POCKET])
def test_sampled_viewpoints_see_their_domain(recipe, stepped_graph):
    r = load_recipe(recipe)
    g = stepped_graph if recipe == STEPPED else aspect_graph_from_recipe(r)
    A, B = r.endpoints
    names = [e.name for e in r.entities]
    vm = VisibilityModel(mesh_from_recipe(r), A, B, names)
    rng = np.random.default_rng(11)
    U = rng.normal(size=(2500, 3))
    X = g.centre + g.radius * U / np.linalg.norm(U, axis=1, keepdims=True)
    dom = g.domain_of(X)
    assert np.all(dom >= 0), "every sampled viewpoint falls in a cell the construction found"
    N = np.array([p.normal for p in g.planes])
    b = np.array([p.offset for p in g.planes])
    clear = np.abs(X @ N.T + b).min(axis=1)
    # away from the boundaries by > 3 mm at ~400 mm (0.4 deg): the ray test is unreliable for
    # sight lines grazing a face (float32 ray engine) and may differ between samples
    keep = clear > 3.0
    assert keep.mean() > 0.6
    vis = vm.visible(transform(np.broadcast_to(np.eye(3), (len(X), 3, 3)), -X), n_samples=33)
    expected = np.array([[n in g.domains[i].visible for n in names] for i in dom])
    assert np.array_equal(vis[keep], expected[keep])
    # and every domain holds viewpoints of its own
    assert len(set(dom.tolist())) >= 0.6 * len(g.domains)


def test_partition_planes_are_entity_based():
    r = load_recipe(STEPPED)
    pm = mesh_from_recipe(r)
    A, B = r.endpoints
    all_planes = partition_planes(pm, A, B)
    one = partition_planes(pm, A[:1], B[:1])
    assert len(one) < len(all_planes)
    kinds = Counter(p.kind for p in all_planes)
    # on this axis-aligned part every entity-vertex plane coincides with an endpoint-edge plane
    # (kept once); a tilted vertex makes new ones
    assert {"face", "endpoint-edge"} <= set(kinds) <= {"face", "endpoint-edge", "entity-vertex"}
    N = np.array([p.normal for p in all_planes])
    b = np.array([p.offset for p in all_planes])
    for a, e in zip(A, B):
        for v in pm.mesh.vertices:             # type C: the plane through the entity and a vertex
            n = np.cross(e - a, v - a)
            if np.linalg.norm(n) < 1e-6:
                continue
            on = np.abs(np.stack([a, e, v]) @ N.T + b).max(axis=0) < 1e-6
            assert on.any()
    for p in all_planes:
        assert np.linalg.norm(p.normal) == pytest.approx(1.0)


def test_no_entity_visible_anywhere_is_a_clear_error():
    outer = trimesh.creation.box(extents=(100, 100, 100))
    inner = trimesh.creation.box(extents=(20, 20, 20))
    mesh = trimesh.util.concatenate([outer, inner])
    pm = mesh_from_arrays(mesh.vertices, mesh.faces)
    A = np.array([[-10.0, -10.0, 10.0]])
    B = np.array([[10.0, -10.0, 10.0]])
    with pytest.raises(AspectGraphError, match="no entity is visible"):
        build_aspect_graph(pm, A, B, ["hidden"], centre=np.zeros(3), radius=300.0)


def test_sphere_inside_the_part_is_rejected():
    pm, A, B, names = _cube()
    with pytest.raises(ValueError, match="must exceed"):
        build_aspect_graph(pm, A, B, names, centre=np.zeros(3), radius=60.0)


def test_cli_table_json_and_picture(tmp_path, capsys):
    import argparse
    import json

    from controller.cli import aspect as cmd_aspect
    parser = argparse.ArgumentParser()
    cmd_aspect.register(parser.add_subparsers())
    png = tmp_path / "aspect.png"
    args = parser.parse_args(["aspect", STEPPED, "-o", str(png)])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "Node" in out and "Visibility" in out and "e1, e2, e3, e4, e5, e6, e7" in out and "None" in out
    assert png.stat().st_size > 10000
    args = parser.parse_args(["aspect", STEPPED, "--json"])
    assert args.func(args) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["recipe"] == "stepped_block" and len(d["nodes"]) >= 10 and d["adjacency"]
    assert ["e1", "e2"] in [n["visible"] for n in d["nodes"]]
    args = parser.parse_args(["aspect", str(tmp_path / "missing.yaml")])
    assert args.func(args) == 2
    assert capsys.readouterr().err.startswith("viper: ")
    args = parser.parse_args(["aspect", STEPPED, "--radius", "50"])
    assert args.func(args) == 2
    assert "must exceed" in capsys.readouterr().err


def test_domain_directions_see_their_group(cube_graph):
    from planner.aspect_graph import domain_directions
    U = domain_directions(cube_graph, ["+x", "+y"])
    assert len(U) == 3                      # the +x+y edge domain and two corners
    assert np.all(U[:, 0] > 0) and np.all(U[:, 1] > 0)
    assert domain_directions(cube_graph, ["+x", "-x"]).shape == (0, 3)
    with pytest.raises(ValueError, match="unknown"):
        domain_directions(cube_graph, ["nope"])


@pytest.mark.parametrize("recipe", [STEPPED, POCKET])
def test_every_cell_centre_sees_its_domain(recipe, stepped_graph):
    """Exhaustive over the arrangement: at the LP centre of every cell (its deepest point on the
    sphere) the exact 33-sample ray test gives the visible set of the cell's domain."""
    from planner import aspect_arrangement as ag
    r = load_recipe(recipe)
    g = stepped_graph if recipe == STEPPED else aspect_graph_from_recipe(r)
    pm = mesh_from_recipe(r)
    A, B = r.endpoints
    names = [e.name for e in r.entities]
    N = np.array([p.normal for p in g.planes])
    b = np.array([p.offset for p in g.planes])
    P, _ = ag.arrangement_probes(N, b, g.centre, g.radius, 1e-6 * g.radius)
    S = P @ N.T + b
    first: dict = {}
    for q, k in enumerate(r_.tobytes() for r_ in np.packbits(S > 0, axis=1)):
        first.setdefault(k, q)
    qs = np.array(list(first.values()))
    assert len(qs) == g.n_cells
    X = ag.deepen(P[qs], S[qs] > 0, N, b, g.centre, g.radius, min_depth=np.inf)
    assert np.mean(np.abs(X @ N.T + b).min(axis=1) > 1e-3) > 0.99     # a few slivers stay thin
    vis = VisibilityModel(pm, A, B, names).visible(transform(np.broadcast_to(np.eye(3), (len(X), 3, 3)), -X),
                                                   n_samples=33)
    expected = np.array([[n in g.domains[i].visible for n in names] for i in g.domain_of(X)])
    assert np.array_equal(vis, expected)
    if recipe == POCKET:
        # issue 19: float32 ray casting counted the faces containing an edge as occluders at
        # grazing sight lines and gave the pocket block 4 spurious single-entity domains
        assert [d.visible for d in g.domains if len(d.visible) == 1] == []


def test_stepped_block_in_space(stepped_graph):
    """space=True: the arrangement's convex cells in the box of half-size r; random viewpoints in
    the box (outside the part) see exactly their domain's entities; the visible sets on the
    sphere all occur in space."""
    r = load_recipe(STEPPED)
    pm = mesh_from_recipe(r)
    A, B = r.endpoints
    names = [e.name for e in r.entities]
    g = build_aspect_graph(pm, A, B, names, space=True)
    assert {d.visible for d in stepped_graph.domains} <= {d.visible for d in g.domains}
    rng = np.random.default_rng(5)
    X = rng.uniform(g.centre - g.radius, g.centre + g.radius, size=(2500, 3))
    X = X[~pm.mesh.contains(X)]
    dom = g.domain_of(X)
    assert np.all(dom >= 0)
    N = np.array([p.normal for p in g.planes])
    b = np.array([p.offset for p in g.planes])
    keep = np.abs(X @ N.T + b).min(axis=1) > 3.0
    vis = VisibilityModel(pm, A, B, names).visible(transform(np.broadcast_to(np.eye(3), (len(X), 3, 3)), -X),
                                                   n_samples=33)
    expected = np.array([[n in g.domains[i].visible for n in names] for i in dom])
    assert np.array_equal(vis[keep], expected[keep])
    assert sum(d.area_fraction for d in g.domains) == pytest.approx(1.0, abs=1e-9)
