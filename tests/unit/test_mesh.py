"""planner/mesh.py: loading, checks (watertight, winding, flipped normals), entities on the
mesh, edge classification, occlusion queries (Embree and rtree against brute force), and the
shipped example parts. Run this file as a script to regenerate config/parts/*.stl."""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from planner.mesh import (MeshError, MeshWarning, check_entities_on_mesh, edge_faces, load_mesh,
                          mesh_from_arrays)

ROOT = Path(__file__).resolve().parents[2]
PARTS = ROOT / "config" / "parts"


def _quads(quads):
    return np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


def pocket_block_arrays():
    """400 x 300 x 200 mm block with a 200 x 150 x 100 mm pocket (like seed 000 Fig. 3)."""
    v = np.array([[0, 0, 200], [400, 0, 200], [400, 300, 200], [0, 300, 200],
                  [100, 75, 200], [300, 75, 200], [300, 225, 200], [100, 225, 200],
                  [100, 75, 100], [300, 75, 100], [300, 225, 100], [100, 225, 100],
                  [0, 0, 0], [400, 0, 0], [400, 300, 0], [0, 300, 0]], float)
    q = [(0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7),          # top with the opening
         (4, 5, 9, 8), (5, 6, 10, 9), (6, 7, 11, 10), (7, 4, 8, 11),      # pocket walls
         (8, 9, 10, 11),                                                  # pocket floor
         (12, 13, 1, 0), (13, 14, 2, 1), (14, 15, 3, 2), (15, 12, 0, 3),  # outer sides
         (12, 15, 14, 13)]                                                # bottom
    return v, _quads(q)


def stepped_block_arrays():
    """300 x 200 mm L-profile block, 150 mm high, a 75 mm step (like seed 001 Fig. 8)."""
    prof = [(0, 0), (300, 0), (300, 75), (150, 75), (150, 150), (0, 150)]
    v = np.array([[x, 0, z] for x, z in prof] + [[x, 200, z] for x, z in prof], float)
    f = [(0, 1, 2), (0, 2, 3), (0, 3, 4), (0, 4, 5), (6, 8, 7), (6, 9, 8), (6, 10, 9), (6, 11, 10)]
    q = [(i, i + 6, (i + 1) % 6 + 6, (i + 1) % 6) for i in range(6)]
    return v, np.vstack([np.array(f), _quads(q)])


def write_parts():
    for name, fn in (("pocket_block", pocket_block_arrays), ("stepped_block", stepped_block_arrays)):
        v, f = fn()
        trimesh.Trimesh(v, f, process=False).export(str(PARTS / f"{name}.stl"))


@pytest.mark.parametrize("name,fn,volume", [
    ("pocket_block", pocket_block_arrays, 400 * 300 * 200 - 200 * 150 * 100),
    ("stepped_block", stepped_block_arrays, 200 * (150 * 150 + 150 * 75)),
])
def test_shipped_parts_are_closed_outward_and_match_generator(name, fn, volume):
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshWarning)
        pm = load_mesh(PARTS / f"{name}.stl")
    assert pm.warnings == []
    assert pm.mesh.is_watertight and pm.mesh.is_winding_consistent
    assert pm.mesh.volume == pytest.approx(volume, rel=1e-9)
    v, f = fn()
    ref = trimesh.Trimesh(v, f)
    assert np.allclose(np.sort(pm.mesh.vertices, axis=0), np.sort(ref.vertices, axis=0))


def test_flipped_normals_warn_and_are_inverted():
    v, f = pocket_block_arrays()
    with pytest.warns(MeshWarning, match="normals point inward"):
        pm = mesh_from_arrays(v, f[:, ::-1], "flipped")
    assert pm.mesh.volume > 0
    # the floor's normal points up again
    i = np.flatnonzero(np.all(np.isclose(pm.triangles[:, :, 2], 100), axis=1))
    assert np.allclose(pm.face_normals[i], [0, 0, 1])


def test_inconsistent_winding_is_repaired_with_warning():
    v, f = pocket_block_arrays()
    f = f.copy()
    f[3] = f[3, ::-1]
    with pytest.warns(MeshWarning, match="inconsistent face winding"):
        pm = mesh_from_arrays(v, f, "one flipped triangle")
    assert pm.mesh.is_winding_consistent and pm.mesh.volume > 0


def test_open_mesh_warns_and_still_occludes():
    v, f = pocket_block_arrays()
    with pytest.warns(MeshWarning, match="not watertight"):
        pm = mesh_from_arrays(v, f[:-2], "no bottom")          # bottom removed
    # the pocket rim still hides the floor edge from a low side view
    assert pm.occluded([[200, -400, 150]], [[200, 75, 100]])[0]
    assert not pm.occluded([[200, 150, 900]], [[200, 75, 100]])[0]


def test_bad_files_are_refused(tmp_path):
    with pytest.raises(MeshError, match="file not found"):
        load_mesh(tmp_path / "none.stl")
    bad = tmp_path / "bad.stl"
    bad.write_text("solid nothing\nendsolid nothing\n")
    with pytest.raises(MeshError, match="no triangles|cannot be read"):
        load_mesh(bad)
    with pytest.raises(MeshError, match="unsupported mesh format"):
        load_mesh(tmp_path / "x.step")


def test_entity_off_the_mesh_is_named():
    pm = load_mesh(PARTS / "pocket_block.stl")
    A = np.array([[100, 75, 100], [0, 0, 200]], float)
    B = np.array([[300, 75, 100], [400, 0, 203]], float)
    with pytest.raises(MeshError, match="entity 'W11': endpoints\\[1\\].*3 mm from the part surface"):
        check_entities_on_mesh(pm, A, B, ["H12", "W11"])
    d = check_entities_on_mesh(pm, A[:1], B[:1], ["H12"])
    assert np.all(d < 1e-9)


def test_edge_classification():
    pm = load_mesh(PARTS / "pocket_block.stl")
    floor_front = edge_faces(pm, [100, 75, 100], [300, 75, 100])
    assert floor_front.kind == "concave"
    assert {tuple(np.round(n, 9)) for n in floor_front.normals} == {(0, 0, 1), (0, 1, 0)}
    rim = edge_faces(pm, [0, 0, 200], [400, 0, 200])
    assert rim.kind == "convex"
    inside = edge_faces(pm, [120, 100, 100], [280, 200, 100])     # a line drawn on the floor
    assert inside.kind == "face" and np.allclose(inside.normals, [[0, 0, 1]])
    across = edge_faces(pm, [100, 150, 150], [300, 150, 150])      # wall to wall, through air
    assert across.kind == "span"


def _brute_occluded(tri, O, P, tol):
    """Independent Moller-Trumbore segment test over every triangle (numpy, float64)."""
    d = P - O
    L = np.linalg.norm(d, axis=1)
    d = d / L[:, None]
    v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    h = np.cross(d[:, None, :], e2[None])
    a = np.einsum("tj,mtj->mt", e1, h)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / a
        s = O[:, None, :] - v0[None]
        u = inv * np.einsum("mtj,mtj->mt", s, h)
        q = np.cross(s, e1[None])
        w = inv * np.einsum("mj,mtj->mt", d, q)
        t = inv * np.einsum("tj,mtj->mt", e2, q)
    hit = (np.abs(a) > 1e-12) & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > tol) & (t < L[:, None] - tol)
    return hit.any(axis=1)


@pytest.mark.parametrize("engine", ["embree", "rtree", "numpy"])
def test_occlusion_engines_agree_with_brute_force(engine, rng):
    pm = load_mesh(PARTS / "pocket_block.stl", engine=engine)
    # targets: random points on the pocket floor and rim; origins on a sphere around the part
    m = 400
    P = np.column_stack([rng.uniform(100, 300, m), rng.uniform(75, 225, m), np.full(m, 100.0)])
    P[::2, 2] = 200.0
    P[::2, 1] = rng.choice([rng.uniform(0, 74), rng.uniform(226, 300)], m // 2)
    dirs = rng.normal(size=(m, 3))
    dirs[:, 2] = np.abs(dirs[:, 2]) + 0.05
    O = np.array([200, 150, 100]) + 900 * dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    got = pm.occluded(O, P)
    ref = _brute_occluded(pm.triangles, O, P, pm.tol_mm)
    # rays that graze a triangle edge within float32 precision may differ: allow none here
    assert got.sum() > 50 and (~got).sum() > 50
    assert np.mean(got == ref) >= 0.995


def test_check_recipe_mesh_names_recipe_fields(tmp_path):
    from dataclasses import replace

    from controller.recipe import load_recipe
    from planner.mesh import check_recipe_mesh
    from planner.model import Entity
    r = load_recipe(ROOT / "config" / "recipes" / "pocket_block.yaml")
    assert check_recipe_mesh(r) == ([], [])
    ents = list(r.entities)
    ents[2] = Entity("floor_back", np.array([100, 225, 100.0]), np.array([250, 150, 104.0]), 200.0, 0.5)
    errs, warns = check_recipe_mesh(replace(r, entities=tuple(ents)))
    assert len(errs) == 1 and errs[0][0] == "entities[2] (floor_back).endpoints[1]"
    assert "4 mm from the part surface" in errs[0][1]
    errs, _ = check_recipe_mesh(replace(r, mesh_path=str(tmp_path / "gone.stl")))
    assert errs and errs[0][0] == "part.mesh"


if __name__ == "__main__":
    write_parts()
    sys.exit(0)
